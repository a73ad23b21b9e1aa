"""sup / inf unknowns of the 61-minute fuzz run (issue 11), classes fixed in round 9:

- the interval bound of a reward counts only the locations an edge path leads to: a
  location no edge enters (``1e6``) bounds nothing (8000623);
- a candidate within the bracket's tolerance below that interval bound needs no proof
  of its own (the interval analysis is one): a replayed step near the bound makes the
  bracket, where k-induction timed out on the 40-digit bound of ``cos`` (8000623);
- one bound query decides the same safety check once (8000659 tried ``reward <= 1``
  twice, 10 s and 2 s, to the same timeout).

Every bracket is checked against the true value and the trace's exact end value."""

import random
import time
from fractions import Fraction

import mpmath
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from movemo.fuzz.generator import CI_CONFIG, model_specs
from movemo.lang.expr import AutoReward, TotalReward
from movemo.lang.loader import loads_model
from movemo.lang.properties import parse_property
from movemo.verify import VerifyOptions, bounds
from movemo.verify.bounds import _interval_top, _reachable_locations, check_bound
from movemo.verify.engines import Budget, Lemmas
from movemo.verify.results import QueryResult, Verdict
from movemo.verify.witness import env_violations, exact_interpreter, step_or_error

OPTS = VerifyOptions(depth=15, timeout=20.0, jobs=1)

# 8000623, cut down: A stays in l0 (no edge enters l2, whose reward is 1e6); the
# reward is cos of at most 1/3 * e^3 * 2e-9 under φ (s == c: c is 0.1 at step 1),
# just below 1; k-induction of the 40-digit bound of cos timed out
COS_NEAR_ONE = """movemo: 1
name: cosnearone
dt: 0.1
signals:
  s0: [1e-9, 2e-9]
  s: ["-1/3", "1/3"]
clocks: [c]
automata:
  A:
    initial: l0
    locations:
      l0: {reward: "cos(s * exp(3) * s0)"}
      l1: {reward: "cos(10)"}
      l2: {reward: "1e6"}
    edges:
      - {from: l1, to: l0, when: "s >= 0"}
      - {from: l0, to: l0, when: "false", do: ["c = 0"]}
"""


def _trace_end(model, query: str, trace):
    it = exact_interpreter(model)
    for step in trace.steps:
        r = it.step(step.signal_dict())
        assert not env_violations(r), r.violations
    return it.evaluate(parse_property(query, model).target)


def test_interval_bound_skips_locations_no_edge_leads_to():
    model = loads_model(COS_NEAR_ONE)
    assert _reachable_locations(model.automaton("A")) == ["l0"]
    assert _interval_top(model, AutoReward(ty="real", automaton="A")) == 1


def test_sup_just_below_an_interval_bound_is_bracketed():
    """``sup{s == c}: A.reward`` lies in [1 - 2**-53, 1]: cos is at most 1 (the interval
    bound), and a replayed step comes within the tolerance of it."""
    model = loads_model(COS_NEAR_ONE)
    query = "sup{s == c}: A.reward"
    t0 = time.monotonic()
    r = check_bound(model, parse_property(query, model), OPTS, Lemmas(), Budget(OPTS.timeout))
    assert r.verdict == Verdict.PROVED, r.reason
    assert r.bracket is not None and r.value is None
    lo, hi = r.bracket
    assert hi == 1 and 1 - lo <= Fraction(1, 10 ** 9)
    with mpmath.workdps(50):
        true = mpmath.cos(mpmath.mpf(1) / 10 * mpmath.e ** 3 * mpmath.mpf("1e-9"))
        assert lo <= Fraction(str(true)) <= hi
    assert _trace_end(model, query, r.trace) >= lo
    assert time.monotonic() - t0 < 10  # (the old path spent the whole 20 s)


def test_one_bound_query_decides_a_check_once(monkeypatch):
    """A check decided once is not run again (an ``unknown`` only with more time)."""
    model = loads_model(COS_NEAR_ONE)
    calls: list[str] = []

    def fake(model, p, options, lemmas, budget):
        calls.append(p.text)
        return QueryResult(p.text, p.line, Verdict.UNKNOWN, "bmc", 0.0, "timeout")

    monkeypatch.setattr(bounds, "check_property", fake)
    prop = parse_property("A[] A.reward <= 1", model)
    opts = VerifyOptions(depth=15, timeout=20.0, jobs=1, engine="bmc")
    token = bounds._MEMO.set(bounds._Memo())
    try:
        for seconds in (10.0, 2.0):
            bounds._decide(model, prop, opts, Lemmas(), Budget(seconds))
        assert calls == [prop.text]
        bounds._decide(model, prop, opts, Lemmas(), Budget(15.0))  # more time: tried again
        assert calls == [prop.text, prop.text]
    finally:
        bounds._MEMO.reset(token)
    bounds._decide(model, prop, opts, Lemmas(), Budget(1.0))  # no query around it: no memo
    assert len(calls) == 3


@settings(max_examples=15, deadline=None, suppress_health_check=list(HealthCheck))
@given(model_specs(CI_CONFIG), st.integers(0, 2 ** 16))
def test_runs_stay_in_reachable_locations_and_under_the_interval_bound(spec, seed):
    """On generated models: every location a run of the exact semantics is in is one
    :func:`_reachable_locations` lists, and each step's reward is at most the interval
    bound :func:`_interval_top` (which leaves the others out)."""
    try:
        model = loads_model(spec.yaml())
    except Exception:  # noqa: BLE001 - a generated model check rejects is not this test's subject
        return
    reachable = {a.name: set(_reachable_locations(a)) for a in model.automata}
    total = TotalReward(ty="real")
    top = _interval_top(model, total)
    rng = random.Random(seed)
    it = exact_interpreter(model)
    for _step in range(4):
        sv = {el.key: el.lo + (el.hi - el.lo) * Fraction(rng.randint(0, 8), 8) for el in model.signal_elements}
        r, _why = step_or_error(it, sv)
        if r is None or env_violations(r):
            return
        for name, loc in it.state().locations:
            assert loc in reachable[name]
        if top is not None:
            v = it.evaluate(total)
            assert v <= top


LINEAR_NEAR_TOP = """movemo: 1
name: linearneartop
signals:
  s: [0, 1]
  u: [0, 1]
automata:
  A:
    initial: l0
    locations:
      l0: {reward: "min(s, u) + 1e-12 * (s - u)"}
"""


def test_exact_optimum_just_below_the_interval_bound_stays_a_value():
    """The interval bound is ``1 + 1e-12``, within the tolerance of the exact optimum 1 that
    a step reaches: the answer is still the value 1 (attained), not a bracket."""
    model = loads_model(LINEAR_NEAR_TOP)
    assert _interval_top(model, TotalReward(ty="real")) == 1 + Fraction(1, 10 ** 12)
    r = check_bound(model, parse_property("sup: reward", model), OPTS, Lemmas(), Budget(OPTS.timeout))
    assert r.verdict == Verdict.PROVED and r.value == 1 and r.attained, (r.reason, r.bracket)
