"""``semantics="float64"``: proofs that hold for the float64 monitor (issue 12).

Small models with known float64 answers (the issue's ``1 / 0.45`` lane, a property
false over the reals and true in float64, one whose rounding band cannot be
resolved), float64 traces stepped through every monitor path bit for bit, the
rounding facts of the encoding checked against exact rational arithmetic on values
aimed at ulp boundaries and subnormals, and generated models: a float64 ``proved`` is
never contradicted by boundary-aimed runs of the float reference semantics.
"""

from __future__ import annotations

import math
from fractions import Fraction

import pytest
import z3
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from movemo.fuzz import oracles
from movemo.fuzz.generator import GenConfig, model_specs
from movemo.lang.loader import loads_model
from movemo.lang.properties import loads_properties
from movemo.monitor.ccode import find_compiler
from movemo.verify import VerifyOptions, verify_properties
from movemo.verify.encode import Encoder, error_constant, gap_facts, q, rounding_bound
from movemo.verify.engines import Lemmas, _Search
from movemo.verify.float64 import confirm, replay_float, step_ulps
from movemo.verify.float_error import LIBM_ULPS
from movemo.verify.results import Verdict
from tests.lane import lane_text

LANE = lane_text()

# 1 + x is 1.0 in float64 for every float64 x in [0, 1e-30]; over the reals only at 0
ABSORB = """
movemo: 1
name: absorb
signals: {x: [0, 1e-30]}
automata:
  A:
    initial: S
    locations: {S: {reward: 1 + x}}
reward: sum
"""

# x - (x - 0.5) is exactly 0.5 in float64 for x in [1, 1.5] (x - 0.5 is exact there), a
# fact of the binary format that the rounding bounds do not capture
BAND = """
movemo: 1
name: band
signals: {x: [1, 1.5]}
automata:
  A:
    initial: S
    locations: {S: {reward: x - (x - 0.5)}}
reward: sum
"""

HAS_CC = find_compiler() is not None
PATHS = ("scalar", "vector") + (("c",) if HAS_CC else ())


def _verify(text: str, query: str, semantics: str, timeout: float = 20.0, depth: int = 30):
    m = loads_model(text)
    ps = loads_properties(query, m)
    opts = VerifyOptions(semantics=semantics, timeout=timeout, jobs=1, depth=depth)
    return m, ps[0], verify_properties(m, ps, opts)[0]


def _inputs(m, trace) -> list[dict]:
    from movemo.semantics import Interpreter

    flat = Interpreter(m).normalize_signals
    return [flat(s.signal_dict()) for s in trace.steps]


def test_issue_example_violated_in_float64_proved_over_the_reals():
    m, p, r = _verify(LANE, "A[] Lane.Inside imply Lane.reward > 0", "both")
    assert r.reals is not None and r.reals.verdict == Verdict.PROVED and r.reals.semantics == "reals"
    assert r.verdict == Verdict.VIOLATED and r.semantics == "float64" and r.differs
    j = r.to_json()
    assert j["semantics"] == "float64" and j["reals"]["verdict"] == "proved" and j["differs"] is True
    inputs = _inputs(m, r.trace)
    assert abs(inputs[-1]["tp"]) == math.nextafter(0.45, 0)   # 0.44999999999999996
    # the trace is the float reference semantics' run, and every monitor path computes it bit for bit
    rep = replay_float(m, p.body, p.kind, inputs)
    assert rep.ok and rep.steps[-1].rewards["Lane"] == 0.0
    assert oracles.monitor_mismatches(m, [inputs], PATHS) == []


def test_every_result_states_its_semantics():
    _, _, r = _verify(LANE, "A[] Lane.Inside imply Lane.reward > 0", "reals")
    assert r.verdict == Verdict.PROVED and r.to_json()["semantics"] == "reals" and r.reals is None


def test_false_over_the_reals_true_in_float64():
    _, _, r = _verify(ABSORB, "A[] A.reward == 1", "both")
    assert r.reals is not None and r.reals.verdict == Verdict.VIOLATED
    assert r.verdict == Verdict.PROVED and r.differs


def test_an_unresolved_band_is_unknown_never_violated():
    m, p, r = _verify(BAND, "A[] A.reward == 0.5", "float64", timeout=20.0, depth=3)
    assert r.verdict == Verdict.UNKNOWN, r
    assert r.reason is not None and r.reason.startswith("rounding:")
    # true of the monitor: boundary-aimed float64 runs never break it
    found = oracles.search(m, p.body, p.kind, depth=3, runs=300, seed=1, exact=False)
    assert found.hit is None


def test_confirm_searches_next_to_the_solver_point():
    m = loads_model(LANE)
    p = loads_properties("A[] Lane.Inside imply Lane.reward > 0", m)[0]
    # the solver's exact boundary point 9/20: its nearest float64 (0.45...01) is on the Edge side
    found, rep = confirm(m, p.body, p.kind, [{"tp": Fraction(9, 20)}])
    assert found == [{"tp": math.nextafter(0.45, 0)}] and rep.ok
    assert step_ulps(1.0, 1) == math.nextafter(1.0, 2) and step_ulps(0.0, -1) == -5e-324
    assert step_ulps(-5e-324, 2) == 5e-324


def test_lemmas_of_the_other_semantics_are_not_used():
    m = loads_model(LANE)
    p = loads_properties("A[] Lane.Inside imply Lane.reward > 0", m)[0]
    from movemo.verify.invariants import candidates, houdini

    cands = tuple(candidates(m))
    reals = Lemmas(cands, tuple(range(len(cands))), "reals")  # everything, as if proved over the reals
    search = _Search(m, p, VerifyOptions(semantics="float64"), reals, None)  # type: ignore[arg-type]
    enc = search.encoder(search.enc.cone, "t")
    assert search.lemma_facts(enc, enc.arbitrary_state()) == []
    assert isinstance(houdini(m, timeout=5, float64=True), tuple)


# -- the rounding facts against exact rational arithmetic ----------------------------------
_SPECIAL = [0.0, 5e-324, 2.2250738585072014e-308, 1.0, 0.1, 0.45, 3.0, 1e300, 2.0 ** 53]


@st.composite
def _aimed(draw):
    """A float64 near an ulp boundary or a subnormal: a special value moved a few ulps."""
    if draw(st.booleans()):
        x = draw(st.floats(allow_nan=False, allow_infinity=False, width=64))
    else:
        x = step_ulps(draw(st.sampled_from(_SPECIAL)), draw(st.integers(-3, 3)))
    return -x if draw(st.booleans()) else x


def _holds(fact, r, s, rv: Fraction, sv: Fraction) -> bool:
    return z3.is_true(z3.simplify(z3.substitute(fact, (r, q(rv)), (s, q(sv)))))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_aimed(), _aimed(), st.sampled_from("+-*/"))
def test_rounding_bound_holds_for_every_operation(a, b, op):
    if op == "/" and b == 0:
        return
    import operator

    fn = {"+": operator.add, "-": operator.sub, "*": operator.mul, "/": operator.truediv}[op]
    with_floats = fn(a, b)
    if not math.isfinite(with_floats):
        return  # overflow to inf: outside what the bound is about (a model error)
    sv = fn(Fraction(a), Fraction(b))
    rv = Fraction(with_floats)
    r, s = z3.Real("r"), z3.Real("s")
    pad = Fraction(1, 2 ** 60) + abs(sv) / 8
    ivs = [None, (sv - pad, sv + pad), (sv, sv), (-abs(sv) - 1, abs(sv) + 1)]
    for iv in ivs:
        fact = rounding_bound(r, s, None, iv, exact_zero=op in "+-")
        assert _holds(fact, r, s, rv, sv), (a, op, b, iv)
    # round to nearest is monotone: the interval's ends rounded hold it
    if abs(sv) < 2 ** 1020:
        assert Fraction(float(sv - pad)) <= rv <= Fraction(float(sv + pad))


@settings(max_examples=100, deadline=None)
@given(_aimed(), st.sampled_from(sorted(LIBM_ULPS)))
def test_libm_results_within_the_encoded_bound_and_range(x, fn):
    import mpmath

    if fn == "sqrt":
        x = abs(x)
    if fn == "exp" and not -745 < x < 709:
        return  # overflow (a model error), or a result below the subnormals (exact value: 2^-10^308)
    if fn in ("cos", "sin") and abs(x) > 1e22:
        x = math.copysign(1e22, x)  # (mpmath's argument reduction at 60 digits stays cheap)
    y = getattr(math, fn)(x)
    with mpmath.workdps(60):
        exact = getattr(mpmath, fn)(mpmath.mpf(x))
        sign, man, exp, _ = exact._mpf_
        sv = (Fraction(int(man)) * Fraction(2) ** int(exp)) * (-1 if sign else 1) if man else Fraction(0)
    r, s = z3.Real("r"), z3.Real("s")
    assert _holds(rounding_bound(r, s, LIBM_ULPS[fn], None), r, s, Fraction(y), sv), (fn, x)
    if fn in ("cos", "sin", "tanh"):
        assert -1.0 <= y <= 1.0
    else:
        assert y >= 0.0


@settings(max_examples=100, deadline=None)
@given(_aimed(), _aimed())
def test_gap_facts_hold_for_float64_numbers(x, c):
    if c == 0 or not all(math.isfinite(math.nextafter(c, d)) for d in (-math.inf, math.inf)):
        return
    t = z3.Real("x")
    assert z3.is_true(z3.simplify(z3.substitute(gap_facts(t, Fraction(c)), (t, q(Fraction(x))))))


def test_error_constant_is_a_bound():
    for m in (Fraction(0), Fraction(1, 2 ** 1074), Fraction(1), Fraction(3, 7), Fraction(10 ** 300)):
        for ulps in (Fraction(1, 2), Fraction(1), Fraction(2)):
            assert error_constant(m, ulps) >= ulps * (m / 2 ** 52 + Fraction(1, 2 ** 1074))


def _lane_reward_zero_below(float64: bool):
    """Can the lane's reward be 0 at step 1 with tp just below 0.45, in this encoding?"""
    enc = Encoder(loads_model(LANE), float64=float64)
    u = enc.unroll(1)
    s = z3.Solver()
    s.add(u.constraints)
    s.add(u.environment)
    s.add(enc.fix_inputs(u, [{"tp": math.nextafter(0.45, 0)}]))
    s.add(u.steps[0].rewards["Lane"] == 0)
    return s.check()


def test_float64_constants_and_ranges_are_the_monitors():
    # 1 - |tp| * float(20/9) is exactly 0.0 in float64: the relaxation must allow it
    assert _lane_reward_zero_below(True) == z3.sat
    assert _lane_reward_zero_below(False) == z3.unsat


# -- generated models --------------------------------------------------------------------
SMALL = GenConfig(max_automata=2, max_locations=3, max_edges=4, max_depth=2, max_queries=3)


@pytest.mark.parametrize("semantics", ["float64"])
@settings(max_examples=3, deadline=None, derandomize=True, phases=[Phase.generate],
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much])
@given(spec=model_specs(SMALL))
def test_float64_proofs_hold_on_boundary_aimed_float_runs(semantics, spec):
    from movemo.errors import MovemoError

    try:
        m = loads_model(spec.yaml())
        props = loads_properties(spec.properties(), m)
    except MovemoError:
        return
    props = tuple(p for p in props if p.kind in ("A[]", "E<>"))[:2]
    if not props:
        return
    results = verify_properties(m, props, VerifyOptions(semantics=semantics, timeout=2.0, depth=3, jobs=1))
    for p, r in zip(props, results):
        if r.verdict in (Verdict.PROVED, Verdict.UNREACHABLE):
            found = oracles.search(m, p.body, p.kind, depth=4, runs=60, seed=3, exact=False)
            assert found.hit is None, (spec.yaml(), p.text, r)
        if r.trace is not None:  # a float64 trace: the monitor's own run
            inputs = _inputs(m, r.trace)
            assert replay_float(m, p.body, p.kind, inputs).ok
            assert oracles.monitor_mismatches(m, [inputs], ("scalar", "vector")) == []
