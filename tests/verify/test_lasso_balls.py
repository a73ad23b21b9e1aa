"""Lassos are confirmed over the reals, as counterexample traces are (movemo.balls).

``exp(w) * exp(-w) == 1`` holds for every real ``w``, but its 60-digit value is not 1 at a
rational ``w != 0``. A lasso that stays in ``l0`` because that guard reads false at 60 digits
showed ``E[] A.l0``, which is false over the reals (the edge to ``l1`` is always taken): the
lasso replay must refuse it as undecided, and verify must not answer ``reachable``.
"""

from __future__ import annotations

from fractions import Fraction

from movemo.lang.loader import loads_model
from movemo.lang.properties import loads_properties
from movemo.semantics import Interpreter
from movemo.verify import liveness
from movemo.verify.results import VerifyOptions
from movemo.verify.runner import verify_properties

MODEL = """movemo: 1
name: lid
signals:
  w: [0.1, 2]
automata:
  A:
    initial: l0
    locations:
      l0: {reward: "1"}
      l1: {reward: "0"}
    edges:
      - {from: l0, to: l1, when: "exp(w) * exp(-w) == 1"}
      - {from: l1, to: l0, when: "w > 5"}
"""


def test_a_lasso_resting_on_a_60_digit_comparison_is_not_a_witness():
    model = loads_model(MODEL, "lid.yaml")
    (prop,) = loads_properties("E[] A.l0\n", model, "lid.q")
    inputs = [{"w": Fraction(1, 3)}, {"w": Fraction(1, 3)}]
    it = Interpreter(model, exact=True)  # the unchecked 60-digit semantics stays in l0 ...
    assert [it.step(sv).locations["A"] for sv in inputs] == ["l0", "l0"]
    problem = liveness.check_lasso_inputs(model, prop, inputs, loop_start=2)
    assert problem is not None and "not decided over the reals" in problem  # ... which shows nothing


def test_verify_does_not_claim_the_lasso():
    opts = VerifyOptions(depth=5, timeout=10.0, jobs=1)
    model = loads_model(MODEL, "lid.yaml")
    (res,) = verify_properties(model, loads_properties("E[] A.l0\n", model, "lid.q"), opts)
    assert res.verdict.value in ("unknown", "unreachable"), res
    # a lasso whose comparisons the error bounds decide still counts
    decided = loads_model(MODEL.replace("exp(w) * exp(-w) == 1", "exp(w) > 1"), "dec.yaml")
    (res,) = verify_properties(decided, loads_properties("E[] A.l1\n", decided, "dec.q"), opts)
    assert res.verdict.value == "reachable", res
