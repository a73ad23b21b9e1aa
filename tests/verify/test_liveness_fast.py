"""Liveness queries whose solver search stalls get a lasso of the exact semantics found by
simulation (issue 11: fuzz seed 5000097, ``E[] true`` ended ``unknown`` at depth 0 after a
20 s nonlinear first check). A simulated lasso is taken only where it replays, so it is
never a verdict the semantics does not show."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from movemo import loads_model
from movemo.errors import MovemoError
from movemo.fuzz.generator import LONG_CONFIG, generate_model, model_specs
from movemo.lang.properties import parse_property
from movemo.verify import liveness
from movemo.verify.engines import Budget, Lemmas
from movemo.verify.liveness import _kind_judge, _simulated_lasso, check_lasso_trace, check_liveness, loop_rule
from movemo.verify.results import Verdict, VerifyOptions


def _simulate(model, query: str, seconds: float = 1.0, seed: int = 0):
    prop = parse_property(query, model)
    exprs, values, judge = _kind_judge(prop)
    rule = loop_rule(model, exprs)
    return prop, _simulated_lasso(model, prop, rule, judge, values, Budget(seconds + 2), seconds, seed)


def test_stalled_first_check_gets_a_simulated_lasso(monkeypatch):
    """Seed 5000097's model: the first depth's check is a nonlinear query (``sqrt(f) * f``,
    ``f`` an ``exp``) that ran for the whole budget; a run standing still answers ``E[] true``."""
    monkeypatch.setattr(liveness, "SHORT_TRY", 0.2)  # the stall shows after the short tries
    model = loads_model(generate_model(5000097, LONG_CONFIG).yaml(), "m.yaml")
    prop = parse_property("E[] true", model)
    r = check_liveness(model, prop, VerifyOptions(depth=15, timeout=10.0, jobs=1), Lemmas(), Budget(10.0))
    assert r.verdict == Verdict.REACHABLE, r
    assert r.engine == "lasso-simulation"
    assert r.trace is not None and r.trace.loop_start is not None
    assert check_lasso_trace(model, prop, r.trace) is None


STOPS = """movemo: 1
signals:
  s: [0, 1]
variables:
  n: {type: int, init: 0}
automata:
  A:
    initial: a
    locations:
      a: {reward: "1 / (3 - n)"}
    edges:
      - {from: a, to: a, do: ["n = n + 1"]}
"""


def test_no_simulated_lasso_where_every_run_stops():
    """Every run divides by zero at step 3 (a model error ends it): no infinite run, no lasso."""
    model = loads_model(STOPS, "m.yaml")
    for query in ("E[] true", "A<> false", "true --> false"):
        _prop, r = _simulate(model, query, seconds=0.5)
        assert r is None, (query, r)


HOLD = """movemo: 1
signals:
  s: [0, 1]
automata:
  A:
    initial: a
    locations:
      a: {reward: "s"}
      b: {reward: "1 - s"}
    edges:
      - {from: a, to: b, when: "s > 0.5"}
      - {from: b, to: a, when: "s < 0.25"}
"""


@pytest.mark.parametrize("query, verdict, found", [
    ("E[] A.a", Verdict.REACHABLE, True),
    ("E[] A.b && reward <= 0.5", Verdict.REACHABLE, True),
    ("A<> A.b", Verdict.VIOLATED, True),
    ("A.b --> A.a", Verdict.VIOLATED, True),
    ("E[] reward > 1", None, False),          # no step has it: nothing to find
    ("A<> true", None, False),                # holds on every run: no counterexample
])
def test_simulated_lassos_replay(query, verdict, found):
    model = loads_model(HOLD, "m.yaml")
    prop, r = _simulate(model, query)
    assert (r is not None) == found, (query, r)
    if r is not None:
        assert r.verdict == verdict
        assert r.trace is not None and check_lasso_trace(model, prop, r.trace) is None


@settings(max_examples=6, deadline=None, suppress_health_check=list(HealthCheck))
@given(model_specs(), st.sampled_from(["E[] true", "A<> false", "E[] reward >= 0", "A<> reward > 0"]),
       st.integers(0, 3))
def test_simulated_lasso_is_sound_on_generated_models(spec, query, seed):
    """Whatever the simulation returns on a generated model replays as the lasso it claims."""
    try:
        model = loads_model(spec.yaml(), "m.yaml")
    except MovemoError:  # (the strategy draws some models `movemo check` refuses)
        assume(False)
    prop, r = _simulate(model, query, seconds=0.3, seed=seed)
    if r is not None:
        assert r.verdict == (Verdict.REACHABLE if prop.kind == "E[]" else Verdict.VIOLATED)
        assert r.trace is not None and check_lasso_trace(model, prop, r.trace) is None
