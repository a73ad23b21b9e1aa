"""A lasso met only where a transcendental function is rational (issue 11, long run seed
7000195): ``r = 1`` is set only where ``y == cos(x - 0.5) * exp(w)``, which rational inputs
meet only at ``x = 0.5, w = 0`` (Lindemann). Every lasso the solver finds near its own
irrational points is spurious; the retry at the exact points finds one the replay confirms."""

from __future__ import annotations

from movemo import loads_model
from movemo.lang.properties import parse_property
from movemo.verify.engines import Budget, Lemmas
from movemo.verify.liveness import check_lasso_trace, check_liveness
from movemo.verify.results import Verdict, VerifyOptions

MODEL = """movemo: 1
dt: 0.2
signals: {x: [0.5, 3], w: [0, 3], y: [-3, 3]}
variables:
  r: {type: real, init: 0}
automata:
  A:
    initial: a
    locations: {a: {reward: "r"}}
    edges:
      - {from: a, to: a, when: "y != cos(x - 0.5) * exp(w)"}
      - {from: a, to: a, do: ["r = 1"]}
"""


def _check(query: str):
    model = loads_model(MODEL, "m.yaml")
    prop = parse_property(query, model)
    r = check_liveness(model, prop, VerifyOptions(depth=6, timeout=10.0, jobs=1), Lemmas(), Budget(10.0))
    return model, prop, r


def test_a_lasso_at_the_exact_points_is_found_and_replays():
    model, prop, r = _check("reward >= 0.5 --> (r != r)")
    assert r.verdict is Verdict.VIOLATED, r
    assert r.trace is not None and check_lasso_trace(model, prop, r.trace) is None
    assert any(s.signals["w"] == 0 for s in r.trace.steps)


def test_the_retry_does_not_make_a_true_leads_to_false():
    # r >= 0.5 leads to r >= 0.5 (it never drops again): proved, never violated
    _, _, r = _check("reward >= 0.5 --> (r >= 0.5)")
    assert r.verdict is Verdict.PROVED, r
