"""The exact-semantics search counts a hit only where the reals confirm it.

Fuzz seed 12000461: ``assume (s0 / s0) >= exp(s0)`` with ``s0`` in [0, 1] admits no
input over the reals (``exp(s0) > 1`` for ``s0 > 0``, and ``s0 / s0`` is undefined at 0),
so the model has no run: ``A[] c0 == -10`` was proved. At 60 digits ``exp(1e-70)`` is 1,
so the search's runs met the assumption there, and the proof was counted unsound.
"""

from __future__ import annotations

from movemo.fuzz import oracles
from movemo.lang.loader import loads_model
from movemo.lang.properties import loads_properties

MODEL = """movemo: 1
name: none
signals:
  s0: [0, 1]
assume:
  - "((s0 / s0) >= exp(clamp(s0, -20, 5)))"
automata:
  A0:
    initial: l1
    locations:
      l1: {reward: "s0"}
"""


def test_a_run_that_only_the_60_digit_evaluation_allows_refutes_nothing():
    model = loads_model(MODEL, "none.yaml")
    (prop,) = loads_properties("A[] false\n", model, "q.q")
    plan = oracles.input_plan(model, [prop.body])
    plan["s0"] = plan["s0"] + [type(plan["s0"][0])(1, 10 ** 70)] * 40   # (where exp rounds to 1)
    res = oracles.search(model, prop.body, prop.kind, depth=3, runs=60, seed=0, plan=plan)
    assert res.hit is None, res.hit


def test_a_real_counterexample_is_still_found():
    model = loads_model(MODEL.replace("(s0 / s0) >= exp(clamp(s0, -20, 5))", "s0 >= 0.5"), "half.yaml")
    (prop,) = loads_properties("A[] reward < 0.9\n", model, "q.q")
    res = oracles.search(model, prop.body, prop.kind, depth=3, runs=60, seed=0)
    assert res.hit is not None
