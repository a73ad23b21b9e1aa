"""Violations and witnesses far deeper than BMC goes (issue 11, the deep-target unknowns).

A counter that must be bumped hundreds of times in a row, or a clock that must reach a
constant, was ``unknown (no violation up to depth 15)``: the random runs of the
simulation falsifier are a few dozen steps long. Long periodic runs
(:func:`movemo.verify.simulate._long_runs`) repeat one input pattern until time runs
out; what they find is a real run, replayed like every trace, and they never prove
anything (a true property stays unanswered by them).
"""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from movemo import loads_model
from movemo.lang.properties import parse_property
from movemo.verify import simulate, witness

STREAK = """movemo: 1
signals: {x: [0, 1], y: [-2, 2]}
variables: {n: {type: int, init: 0}}
automata:
  A:
    initial: a
    locations: {a: {reward: "n"}}
    edges:
      - {from: a, to: a, when: "x == 1", do: ["n = n + 1"]}
      - {from: a, to: a, do: ["n = 0"]}
"""


def _falsify(text: str, query: str, seconds: float = 3.0, seed: int = 0):
    model = loads_model(text, "m.yaml")
    prop = parse_property(query, model)
    return model, prop, simulate.falsify(model, prop.body, prop.kind, 10, seconds, seed=seed)


@settings(max_examples=4, deadline=None, suppress_health_check=list(HealthCheck))
@given(st.integers(60, 400), st.integers(0, 3))
def test_a_streak_far_beyond_the_random_runs_is_found_and_replays(n, seed):
    # n steps of x == 1 in a row: random runs (10 steps here, 3 x the BMC depth in verify) cannot
    model, prop, inputs = _falsify(STREAK, f"A[] n < {n}", seed=seed)
    assert inputs is not None
    assert len(inputs) == n
    r = witness.replay(model, prop.body, prop.kind, inputs)
    assert r.ok and r.steps[-1].variables["n"] == n


def test_long_runs_never_answer_a_true_property():
    # the counter never goes past its bound: no run may be returned
    bounded = STREAK.replace('do: ["n = n + 1"]', 'do: ["n = min(n + 1, 50)"]')
    _model, _prop, inputs = _falsify(bounded, "A[] n <= 50", seconds=1.0)
    assert inputs is None


CLOCK = """movemo: 1
dt: "1/3"
signals: {x: [0, 40]}
clocks: [c]
automata:
  A:
    initial: a
    locations: {a: {reward: "c"}, b: {reward: 0}}
    edges:
      - {from: a, to: b, when: "x > 39.9", do: ["c = 0"]}
      - {from: b, to: a}
"""


def test_a_clock_reaching_a_constant_hundreds_of_steps_deep_is_reachable():
    # c == 100 at dt = 1/3 needs 300 steps without x > 39.9; the cycle detection ends
    # runs that come back to a state they were in (here: every run that resets c)
    model, prop, inputs = _falsify(CLOCK, "E<> c == 100")
    assert inputs is not None and len(inputs) >= 300
    assert witness.replay(model, prop.body, prop.kind, inputs).ok
