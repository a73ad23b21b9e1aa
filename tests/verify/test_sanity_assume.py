"""An ``assume`` that is undefined on inputs inside the signal ranges (fuzz seed 5000153).

The reference semantics evaluates every assumption of a step and raises where one
divides by zero or takes the ``sqrt`` of a negative number: a model error at step 1
(SPEC 6), whatever the other assumptions say. The division search asked for the
assumptions to hold, which an undefined one cannot, so the shrunk model below read as
"no run" and its error was missed. The rewards of a model with no run have no range
(they used to print bounds with the low end above the high one).
"""

from __future__ import annotations

import pytest

from movemo.fuzz import oracles
from movemo.lang.loader import loads_model
from movemo.verify.sanity import run_sanity_checks

SHRUNK = """movemo: 1
name: fuzz
signals:
  s0: {range: [-100, -0.5], typical: -100}
assume:
  - "(s0 == g0(s0, s0))"
functions:
  "g0(a, b)": "exp(clamp(sqrt(a), -20, 5))"
automata:
  A1:
    initial: l0
    locations:
      l0: {reward: "abs(s0)"}
"""


def _model(signal: str, assume: str):
    return loads_model(f"""movemo: 1
name: a
signals:
  s0: {signal}
assume:
  - "{assume}"
automata:
  A:
    initial: l0
    locations:
      l0: {{reward: "s0"}}
""", "a.yaml")


def _errors(model):
    found = run_sanity_checks(model, timeout=10.0, depth=3)
    errs = [f for f in found if f.severity == "error"]
    for f in errs:  # each with the run that reaches it
        assert oracles.check_error_trace(model, dict(f.data)["trace"]) == [], f
    return found, errs


def test_the_shrunk_fuzz_model_reports_the_assumptions_sqrt():
    model = loads_model(SHRUNK, "model.yaml")
    found, errs = _errors(model)
    assert [f.message for f in errs] == [
        "model.yaml: sqrt of a negative number in the assumption `(s0 == g0(s0, s0))` can happen (reached at step 1)"]
    assert "model.yaml: the combined reward: no bound found (the solver gave up on both ends)" in [
        f.message for f in found if f.kind == "reward-range"]  # not "[?, ?] (a proved bound ...)"
    ranges = [f.message for f in found if f.kind == "reward-range" and "A1" in f.message]
    assert ranges == [("model.yaml: the reward of A1 has no value: no step is possible (no input meets the signal "
                       "ranges and the assumptions)")]


@pytest.mark.parametrize(("signal", "assume", "error"), [
    ("[-1, 1]", "sqrt(s0) >= 0", True),          # undefined for s0 < 0 only
    ("[-1, 1]", "s0 > 2 || 1 / s0 > 0", True),   # undefined at s0 = 0 (the left side is false there)
    ("[-1, 1]", "sqrt(s0 + 2) >= 0", False),     # defined everywhere
    ("[0, 1]", "s0 < 0.5 || sqrt(s0 - 0.5) >= 0", False),  # short-circuit: sqrt only where defined
    # exp overflowing float64 in an assume (fuzz seed 7000126): the comparison with +inf is
    # merely false in float64, so the overflow went unseen
    ("[-1e9, 1e9]", "(s0 / 7.5) == exp(s0)", True),
    ("[0, 800]", "s0 < 700 || exp(s0) > 0", True),
    ("[0, 800]", "s0 > 700 || exp(s0) > 0", False),   # exp only below 700
    ("[0, 709]", "(s0 / 7.5) == exp(s0)", False),
])
def test_assumptions_undefined_on_some_input(signal, assume, error):
    _, errs = _errors(_model(signal, assume))
    assert bool(errs) is error, errs
    if error:
        assert "in the assumption" in errs[0].message and "(reached at step 1)" in errs[0].message
