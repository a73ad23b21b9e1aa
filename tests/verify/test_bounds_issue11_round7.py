"""sup / inf unknowns of the 60-minute fuzz run (issue 11), classes fixed in round 7:

- the relaxation's optimum is proved but no step reaches it, while the exact unrollings'
  optimum (shallower depths, before Optimize gave up) is the answer (5000603);
- the bound's proof timed out in the monolithic BMC while the per-automaton composition
  proves it, once its reward ranges are tight enough: locations no edge leads to, ``ite``
  conditions the box decides, ``exp`` / ``sqrt`` of bounded arguments (5000592), and the
  highest run brackets the value.

Each composed range is checked against exact runs (and mpmath), so a range that is too
narrow fails here."""

import random
import time
from fractions import Fraction

import mpmath
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from movemo.fuzz.generator import CI_CONFIG, LONG_CONFIG, generate_model, model_specs
from movemo.lang.build import ModelBuilder
from movemo.lang.expr import AutoReward, BoolLit
from movemo.lang.loader import loads_model
from movemo.lang.properties import parse_property
from movemo.verify import VerifyOptions
from movemo.verify.compose import _monotone_call, check_composed, location_ranges
from movemo.verify.engines import Budget
from movemo.verify.runner import derive_lemmas
from movemo.verify.simulate import _runs, input_pools
from movemo.verify.testing import answer
from movemo.verify.witness import exact_interpreter

OPTS = VerifyOptions(depth=15, timeout=20.0, jobs=1)


def _end_value(model, query: str, trace):
    """The query's expression at the trace's last step, by the exact reference semantics."""
    it = exact_interpreter(model)
    for step in trace.steps:
        r = it.step(step.signal_dict())
        assert not [v for v in r.violations if v.startswith(("signal", "assumption"))], r.violations
    return it.evaluate(parse_property(query, model).target)


def _mp(v: Fraction):
    return mpmath.mpf(v.numerator) / v.denominator


# -- compose: exp / sqrt of an interval ----------------------------------------------------------
ENDS = st.fractions(min_value=-30, max_value=30, max_denominator=10 ** 12)


@settings(max_examples=200, deadline=None)
@given(ENDS, ENDS, st.sampled_from(["exp", "sqrt"]), st.fractions(min_value=0, max_value=1, max_denominator=1000))
def test_monotone_call_encloses_the_real_values(a, b, fn, t):
    lo, hi = min(a, b), max(a, b)
    if fn == "sqrt":
        lo, hi = abs(lo), (abs(hi) + abs(lo)) * 10 ** 6  # (arguments up to 6e7)
    r = _monotone_call(fn, [(lo, hi)])
    assert r is not None
    f = mpmath.exp if fn == "exp" else mpmath.sqrt
    with mpmath.workdps(60):
        for x in (lo, hi, lo + t * (hi - lo)):  # the ends and a point inside
            y = f(_mp(x))
            assert _mp(r[0]) <= y <= _mp(r[1]), (fn, x, r)


def test_monotone_call_declines_what_it_cannot_bound():
    assert _monotone_call("sqrt", [(Fraction(-1), Fraction(1))]) is None  # a negative argument
    assert _monotone_call("exp", [(Fraction(0), None)]) is None
    assert _monotone_call("exp", [(Fraction(0), Fraction(800))]) is None  # beyond float64's exp
    assert _monotone_call("cos", [(Fraction(0), Fraction(1))]) is None
    assert _monotone_call("sqrt", [(Fraction(0), Fraction(10) ** 9)]) is not None  # a wide one is fine


# -- compose: locations no edge leads to, decided ite conditions -----------------------------------
def _unlinked(big: int, guard: str):
    """``A`` stays in ``s`` unless ``guard`` (to ``t``, paying ``big``); ``u`` pays ``10 * big`` and no
    edge enters it. ``s`` pays an ``ite`` whose condition holds at every point."""
    b = ModelBuilder("unlinked")
    b.signal("x", 0, 1)
    a = b.automaton("A", "s")
    a.location("s", reward="ite((1 != 2) || (x == 3), 1, 5) + sqrt(x)")
    a.location("t", reward=str(big))
    a.location("u", reward=str(10 * big))
    a.edge("s", "t", when=guard)
    a.edge("u", "s")
    a.edge("t", "s")
    return b.build()


@settings(max_examples=6, deadline=None)
@given(st.integers(min_value=3, max_value=10 ** 6), st.sampled_from(["x > 2", "x > 0.5"]))
def test_ranges_skip_unlinked_locations_only(big, guard):
    model = _unlinked(big, guard)
    lemmas = derive_lemmas(model, timeout=5)
    ranges, per_loc = location_ranges(model, lemmas)
    assert "u" not in per_loc["A"]                     # no edge enters it: no step is in it
    assert per_loc["A"]["s"] == (Fraction(1), per_loc["A"]["s"][1]) and per_loc["A"]["s"][1] <= Fraction(201, 100)
    if guard == "x > 0.5":                             # t is entered: its reward bounds the automaton
        assert ranges["A"][1] == big
    prop = parse_property(f"A[] reward <= {10 * big - 1}", model)
    assert check_composed(model, prop, lemmas, Budget(5)) is not None


@settings(max_examples=6, deadline=None, suppress_health_check=list(HealthCheck))
@given(model_specs(CI_CONFIG))
def test_tighter_ranges_hold_on_runs_of_generated_models(spec):
    try:
        model = loads_model(spec.yaml())
    except Exception:  # noqa: BLE001 - a generated model check rejects is not this test's subject
        return
    lemmas = derive_lemmas(model, timeout=3)
    ranges, _ = location_ranges(model, lemmas)
    pools = input_pools(model, BoolLit(True, ty="bool"), time.monotonic() + 0.3)
    for _inputs, it in _runs(model, pools, 6, time.monotonic() + 1.0, random.Random(0)):
        if it is None:
            continue
        for name, (lo, hi) in ranges.items():
            v = it.evaluate(AutoReward(name, ty="real"))
            assert (lo is None or v >= lo) and (hi is None or v <= hi), (name, v, lo, hi)


# -- bounds: the fuzz run's models -------------------------------------------------------------------
def test_exact_optimum_before_the_relaxation_is_the_answer():
    """5000603: ``clamp(A0.reward * min(K0, ...), 1, 2)`` with ``K0 < 0`` and ``A0.reward >= 0``
    is 1 at every step; the relaxation's 2 is proved but no step reaches it."""
    model = loads_model(generate_model(5000603, LONG_CONFIG).yaml())
    q = "sup: ite((K1 <= 0.0000005), K1, A2.reward)"
    r = answer(model, q, OPTS)
    assert r.verdict.value == "proved" and r.value == 1 and r.attained, r
    assert _end_value(model, q, r.trace) == 1


def test_composed_bound_and_a_run_bracket_the_sup():
    """5000592: ``reward = A0 / 3 + 0.45 A1 + A2``, with ``A1 = s3 / (abs(...) + 0.5)``: the sup is
    ``11/3 + 0.45 * 4e-9``; the composition proves a bound, a replayed run comes within 1e-9."""
    model = loads_model(generate_model(5000592, LONG_CONFIG).yaml())
    r = answer(model, "sup: reward", VerifyOptions(depth=15, timeout=60.0, jobs=1))  # (its BMC step is slow)
    assert r.verdict.value == "proved", r
    sup = Fraction(11, 3) + Fraction(45, 100) * Fraction(4, 10 ** 9)
    if r.bracket is not None:
        lo, hi = r.bracket
        assert lo <= sup <= hi and hi - lo <= sup * Fraction(1, 10 ** 9), (r.bracket, sup)
    else:
        assert r.value == sup, r
    assert Fraction(r.bracket[0] if r.bracket else sup) <= _end_value(model, "sup: reward", r.trace) <= sup
