"""sup / inf that used to end ``unknown`` although the answer is cheap (issue 11, item 5):
an irrational value (``sup: sqrt(7)``) and a supremum approached but not reached through
transcendental terms are answered with a proved bracket (SPEC 4.1): ``hi`` bounds every
step (checked here by exact runs that try to go beyond it), a replayed trace reaches ``lo``
(checked by replaying it), and the bracket is within 1e-9 relative."""

import math
from fractions import Fraction

import mpmath
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from movemo.fuzz.generator import LONG_CONFIG, generate_model
from movemo.lang.build import ModelBuilder
from movemo.lang.loader import loads_model
from movemo.lang.properties import parse_property
from movemo.semantics import Interpreter
from movemo.verify import VerifyOptions
from movemo.verify.bounds import BRACKET_REL
from movemo.verify.testing import answer

OPTS = VerifyOptions(depth=8, timeout=20.0, jobs=1)


def one_location(name: str, reward: str, signals: dict, assume: str | None = None):
    """One automaton in one location paying ``reward``, over ``signals`` (name -> (lo, hi))."""
    b = ModelBuilder(name)
    for sig, (lo, hi) in signals.items():
        b.signal(sig, lo, hi)
    if assume is not None:
        b.assume(assume)
    a = b.automaton("A", "s")
    a.location("s", reward=reward)
    a.edge("s", "s")
    return b.build()


def encloses(lo: Fraction, exact, hi: Fraction) -> bool:
    """``lo <= exact <= hi`` with ``exact`` an mpmath number (compared in the current precision)."""
    return mpmath.mpf(lo.numerator) / lo.denominator <= exact <= mpmath.mpf(hi.numerator) / hi.denominator


def plain():
    """One automaton with reward x over x in [0, 1]: no model error, every step reachable."""
    return one_location("plain", "x", {"x": (0, 1)})


def open_top():
    """v = x on steps where x < 1 (and exp(x) > 0, which keeps Optimize off the exact path),
    else 0: sup 1 is approached, never attained."""
    b = ModelBuilder("open_top")
    b.signal("x", 0, 1)
    b.variable("v", "real", 0)
    a = b.automaton("A", "s")
    a.location("s", reward="v")
    a.edge("s", "s", when="x < 1 && exp(x) > 0", do=["v = x"])
    a.edge("s", "s", do=["v = 0"])
    return b.build()


def end_value(model, trace, query: str) -> Fraction:
    """The target's exact value at the trace's last step (the trace replays, φ holds there)."""
    p = parse_property(query, model)
    assert p.target is not None
    it = Interpreter(model, exact=True)
    for s in trace.steps:
        r = it.step(s.signal_dict())
        assert not [v for v in r.violations if v.startswith(("signal", "assumption"))], r.violations
    assert it.evaluate(p.body)
    return Fraction(it.evaluate(p.target))


def check_bracket(model, query: str, r, true_value: Fraction | None = None) -> tuple[Fraction, Fraction]:
    assert r.verdict.value == "proved", r
    assert r.value is None and r.bracket is not None, r  # neither end is claimed to be the value
    lo, hi = r.bracket
    proved_end = hi if query.startswith("sup") else lo
    assert lo <= hi and hi - lo <= max(max(abs(hi), abs(lo)) * BRACKET_REL, 3 * Fraction(math.ulp(float(proved_end))))
    assert Fraction(float(lo)) == lo and Fraction(float(hi)) == hi  # float64 ends: the JSON numbers are exact
    j = r.to_json()
    assert j["bracket_exact"] == [str(lo), str(hi)] and "value" not in j
    reached = end_value(model, r.trace, query)
    if query.startswith("sup"):
        assert reached >= lo
    else:
        assert reached <= hi
    if true_value is not None:
        assert lo <= true_value <= hi
    return lo, hi


def test_sqrt_of_a_constant_is_a_tight_bracket():
    """sup: sqrt(7) is irrational: a bracket far narrower than a float64 ulp around it."""
    m = plain()
    r = answer(m, "sup: sqrt(7)", OPTS)
    lo, hi = check_bracket(m, "sup: sqrt(7)", r)
    root = mpmath.mpf(7) ** mpmath.mpf("0.5")
    with mpmath.workdps(80):
        assert encloses(lo, mpmath.sqrt(7), hi)
    assert float(lo) <= float(root) <= float(hi)
    assert "sup in [" in r.reason


def test_open_supremum_through_a_transcendental_guard():
    """sup 1 of an open set with exp in the cone: no exact tightness proof, a bracket [a, 1]."""
    m = open_top()
    r = answer(m, "sup: reward", OPTS)
    lo, hi = check_bracket(m, "sup: reward", r, Fraction(1))
    assert hi == 1 and lo < 1


@settings(max_examples=4, deadline=None)
@given(st.sampled_from(["sqrt", "exp", "tanh"]), st.fractions(Fraction(1, 10), Fraction(5), max_denominator=20),
       st.sampled_from(["sup", "inf"]))
def test_generated_closed_transcendental_targets(fn, c, kind):
    """A closed expression fn(c) (generated): its value lies in the bracket (mpmath at 80 digits)."""
    m = plain()
    query = f"{kind}: {fn}({c.numerator}/{c.denominator})"
    r = answer(m, query, OPTS)
    with mpmath.workdps(80):
        exact = getattr(mpmath, fn)(mpmath.mpf(c.numerator) / c.denominator)
        if r.value is not None:  # a rational value (sqrt(4)): exactly it, attained
            assert r.verdict.value == "proved" and r.attained
            assert mpmath.mpf(r.value.numerator) / r.value.denominator == exact
            return
        lo, hi = check_bracket(m, query, r)
        assert encloses(lo, exact, hi)


def ratio():
    """reward = prev(a) / a with a in (0.15, 0.45] (an assumption): sup 3 as a -> 0.15 after
    a = 0.45, approached, never reached; Optimize gives up on the division and runs only climb
    towards 3 (the class of fuzz seed 2000129): the simplest rational above them is proved."""
    return one_location("ratio", "prev(a) / a", {"a": (0, 0.45)}, assume="a > 0.15")


def test_open_supremum_of_a_ratio_is_bracketed_at_the_simple_bound():
    m = ratio()
    r = answer(m, "sup: reward", OPTS)
    _lo, hi = check_bracket(m, "sup: reward", r, Fraction(3))
    assert hi == 3


def closed_exp():
    """inf of exp(sqrt(1e-9) + 1e-9) + x * x / (abs(x) + 0.5): the closed exp term is irrational
    (the class of fuzz seed 2000126, where only its 40-digit encoding makes a proof possible)."""
    return one_location("closed_exp", "exp(sqrt(1e-9) + 1e-9) + x * x / (abs(x) + 0.5)", {"x": (-1, 1)})


def test_inf_of_a_closed_transcendental_term_is_bracketed():
    m = closed_exp()
    r = answer(m, "inf: reward", OPTS)
    with mpmath.workdps(80):
        exact = mpmath.exp(mpmath.sqrt(mpmath.mpf(10) ** -9) + mpmath.mpf(10) ** -9)
        lo, hi = check_bracket(m, "inf: reward", r)
        assert encloses(lo, exact, hi)


def exp_end():
    """sup of exp(s) + t over s in [0, 0.3], t in [0, 1/2]: attained at the range ends, irrational
    (the class of fuzz seed 2000157: exp of a signal is bounded by its range's ends)."""
    return one_location("exp_end", "exp(s) + t", {"s": (0, 0.3), "t": (0, 0.5)})


def test_sup_of_exp_at_a_range_end_is_bracketed():
    m = exp_end()
    r = answer(m, "sup: reward", OPTS)
    with mpmath.workdps(80):
        exact = mpmath.exp(mpmath.mpf(3) / 10) + mpmath.mpf(1) / 2
        lo, hi = check_bracket(m, "sup: reward", r)
        assert encloses(lo, exact, hi)


def test_a_bound_over_runs_that_all_divide_by_zero_is_the_model_error():
    """Every run divides by zero at step 1 (x is always 0; fuzz seeds 2000018, 2000182): the
    proved bound is attained by no step, and the answer is the model error (exit 2), not a
    bound and not ``unknown (sup <= ... proved; no replayed step attains it)``."""
    m = one_location("zero", "1 / x", {"x": (0, 0)})
    r = answer(m, "sup: sqrt(7)", OPTS)
    assert r.model_error is not None and "division by zero" in r.model_error, r
    assert r.value is None and r.bracket is None


def test_gave_up_with_a_reachable_division_is_the_model_error():
    """exp(1/1000) ** 2 - x ** (-2) over x in [0, 0.3] (fuzz seed 2000469): Optimize gives up and
    no run value is exact; x = 0 divides by zero at step 1: that model error is the answer."""
    m = one_location("gave_up", "exp(1/1000) ** 2 - x ** (-2)", {"x": (0, 0.3)})
    r = answer(m, "sup: reward", OPTS)
    assert r.model_error is not None and "division by zero" in r.model_error, r


# -- fuzz run seed 4 (issue 11, item 5): the relaxation's bound, undefined steps -----------------
LONG_OPTS = VerifyOptions(depth=15, timeout=20.0, jobs=1)


def undefined_at_the_end(model, r) -> None:
    """``r`` is the model error with a run the exact reference semantics ends undefined on."""
    from movemo.verify.witness import first_error

    assert r.verdict.value == "unknown" and r.model_error is not None, r
    assert "division by zero" in r.model_error and r.value is None and r.bracket is None, r
    steps = r.error_trace.steps
    assert first_error(model, [s.signal_dict() for s in steps]) == len(steps)


def sqrt_dip():
    """0.1 - sqrt(10 x) + x / 3.5 over x in [1e-9, 2e-9] (fuzz seed 4000139): Optimize gives up on
    sqrt, the linear relaxation (sqrt >= 0) gives a bound no step reaches; the runs' largest
    value, at x = 1e-9 (sqrt(1e-8) = 1e-4 exactly), is proved and replayed."""
    return one_location("sqrt_dip", "0.1 - sqrt(10 * x) + x / 3.5", {"x": (1e-9, 2e-9)})


def test_a_relaxation_bound_no_step_reaches_gives_way_to_the_runs_value():
    m = sqrt_dip()
    r = answer(m, "sup: reward", OPTS)
    value = Fraction(1, 10) - Fraction(1, 10 ** 4) + Fraction(2, 7 * 10 ** 9)
    assert r.verdict.value == "proved", r
    if r.value is not None:
        assert r.value == value and r.attained and end_value(m, r.trace, "sup: reward") == value
    else:
        check_bracket(m, "sup: reward", r, value)


def test_a_reciprocal_through_zero_is_the_model_error_not_unbounded():
    """x ** (-1) over x in [0, 0.45] (fuzz seeds 4000113, 4000222): every bound's counterexample
    goes higher as x nears 0 (it used to end ``unbounded`` or ``sup >= ... (reached)``), and
    x = 0 divides by zero at step 1: the model error is the answer."""
    m = one_location("recip", "x ** (-1) - z", {"x": (0, 0.45), "z": (0, 0)})
    undefined_at_the_end(m, answer(m, "sup: reward", OPTS))


@settings(max_examples=6, deadline=None)
@given(st.sampled_from([Fraction(0), Fraction(1, 10), Fraction(1, 4)]), st.sampled_from(["sup", "inf"]),
       st.integers(1, 3))
def test_generated_reciprocals(lo, kind, k):
    """k / x over x in [lo, 1/2] (generated): a model error exactly where 0 is in the range, else
    the true bound (sup k / lo, inf 2 k, both attained) or ``unknown``, never a wrong one."""
    m = one_location("recip", f"{k} * x ** (-1)", {"x": (lo, Fraction(1, 2))})
    r = answer(m, f"{kind}: reward", OPTS)
    if lo == 0:
        undefined_at_the_end(m, r)
        return
    assert r.model_error is None, r
    if r.verdict.value == "proved":
        assert r.value == (k / lo if kind == "sup" else 2 * k) and r.attained, r


@settings(max_examples=4, deadline=None)
@given(st.fractions(Fraction(1, 10), Fraction(2), max_denominator=10), st.integers(1, 4), st.integers(1, 3))
def test_generated_sqrt_dips(c, a, w):
    """c - sqrt(x) over x in [a^2 / 100, (a + w)^2 / 100] (generated): sup c - a / 10 at the lower
    end, exact; a proved value is exactly it and replays, a bracket holds it."""
    lo, hi = Fraction(a * a, 100), Fraction((a + w) ** 2, 100)
    m = one_location("dip", f"{c.numerator}/{c.denominator} - sqrt(x)", {"x": (lo, hi)})
    r = answer(m, "sup: reward", OPTS)
    value = c - Fraction(a, 10)
    if r.verdict.value != "proved":
        assert r.verdict.value == "unknown" and r.model_error is None, r
    elif r.value is not None:
        assert r.value == value and r.attained and end_value(m, r.trace, "sup: reward") == value, r
    else:
        check_bracket(m, "sup: reward", r, value)


#: models of the long run (seed 4, LONG_CONFIG) that ended unknown: query index, what is true
GENERATED = {
    4000139: (0, "proved"),       # sup: reward = 349650001/3500000000 (the relaxation's 0.1 reached by no step)
    4000113: (3, "model error"),  # sup: A2.reward: s2 ** (-1), s2 in [0, 0.45] (climbed as s2 -> 0)
    4000222: (2, "model error"),  # inf: reward: prev(s2 ** (-2)), s2 in [0, 0.3]
}


@pytest.mark.parametrize("seed", sorted(GENERATED))
def test_generated_model_of_the_long_run(seed):
    spec = generate_model(seed, LONG_CONFIG)
    m = loads_model(spec.yaml(), f"<seed {seed}>")
    index, what = GENERATED[seed]
    query = spec.queries[index].text()
    r = answer(m, query, LONG_OPTS)
    if what == "model error":
        undefined_at_the_end(m, r)
    elif r.value is not None:
        assert r.verdict.value == "proved" and r.attained and end_value(m, r.trace, query) == r.value, r
    else:
        check_bracket(m, query, r)
