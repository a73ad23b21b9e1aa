"""The falsifier resumed across the engines' tries (issue 11: targets thousands of steps deep).

``movemo verify`` tries the simulation several times per query, each for a second or
two. A fresh search per try restarted every long periodic run at step 0, so a clock
compared with 1000 at ``dt = 0.1`` (10,000 steps) was never reached; one
:class:`movemo.verify.simulate.Falsifier` per query continues its runs where the last
try stopped. What it finds is a real run: replayed exactly, like every trace.

The resumption tests run on a fake clock (every ``time.monotonic()`` of the falsifier
advances it by a fixed tick), so how far a call gets is counted, not timed.
"""

from __future__ import annotations

from fractions import Fraction

import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from movemo import loads_model
from movemo.lang.properties import parse_property
from movemo.limits import exact_decimal
from movemo.verify import VerifyOptions, engines, simulate, witness
from movemo.verify.engines import Budget, Lemmas, check_property
from movemo.verify.testing import assert_replays

# A clock that must run `need` steps without the reset (x > hi_reset); a counter beside it
# that counts the steps since the last reset. Both kinds of deep target of the fuzz models.
PUMP = """movemo: 1
dt: "{dt}"
signals: {{x: [0, 1], y: [-1, 1]}}
variables: {{n: {{type: int, init: 0}}}}
clocks: [c]
automata:
  A:
    initial: a
    locations: {{a: {{reward: "c"}}, b: {{}}}}
    edges:
      - {{from: a, to: b, when: "x > {reset}", do: ["c = 0", "n = 0"]}}
      - {{from: a, to: a, do: ["n = n + 1"]}}
      - {{from: b, to: a}}
"""


def _pump(dt: Fraction, reset: str = "0.9") -> str:
    return PUMP.format(dt=f"{dt.numerator}/{dt.denominator}", reset=reset)


class _FakeTime:
    """``time.monotonic`` that advances ``tick`` seconds per call (a deterministic budget)."""

    def __init__(self, tick: float = 1e-3):
        self.now, self.tick = 0.0, tick

    def monotonic(self) -> float:
        self.now += self.tick
        return self.now


def _setup(text: str, query: str):
    model = loads_model(text, "m.yaml")
    prop = parse_property(query, model)
    pools = simulate.input_pools(model, prop.body, float("inf"))
    return model, prop, pools


def test_a_deep_clock_or_counter_comparison_is_a_deep_target():
    model = loads_model(_pump(Fraction(1, 10)), "m.yaml")
    deep = {q: simulate.deep_target(model, parse_property(q, model).body, 45)
            for q in ("E<> c >= 1000", "A[] c <= 1000", "A[] -1000 < c", "A[] n < 3000",
                      "E<> c >= 4", "A[] n < 45", "E<> x > 0.5")}
    assert deep == {"E<> c >= 1000": True, "A[] c <= 1000": True, "A[] -1000 < c": True,
                    "A[] n < 3000": True, "E<> c >= 4": False, "A[] n < 45": False,
                    "E<> x > 0.5": False}
    falsifier = simulate.Falsifier(model, parse_property("E<> c >= 4", model).body, "E<>", 45,
                                   simulate.Pools({"x": [Fraction(0)], "y": [Fraction(0)]}))
    assert falsifier.long_share == simulate.LONG_SHARE
    falsifier = simulate.Falsifier(model, parse_property("E<> c >= 1000", model).body, "E<>", 45,
                                   simulate.Pools({"x": [Fraction(0)], "y": [Fraction(0)]}))
    assert falsifier.long_share == simulate.DEEP_SHARE > simulate.LONG_SHARE


@pytest.mark.parametrize("query, steps", [("E<> c >= 150", 1500), ("A[] n < 1200", 1200)])
def test_resumed_runs_add_up_over_calls_that_each_end_far_too_early(monkeypatch, query, steps):
    # every call ends after ~400 ticks: a few hundred steps at most. Resumed, the calls
    # add up to the 1,200 or 1,500 steps the target needs; fresh ones never get there.
    model, prop, pools = _setup(_pump(Fraction(1, 10)), query)
    monkeypatch.setattr(simulate, "time", _FakeTime())
    calls, per_call = 80, 0.4
    fresh = [simulate.falsify(model, prop.body, prop.kind, 45, per_call, seed=k, pools=pools)
             for k in range(10)]
    assert fresh == [None] * 10
    falsifier = simulate.Falsifier(model, prop.body, prop.kind, 45, pools, seed=1)
    found, used = None, 0
    while found is None and used < calls:
        found, used = falsifier.run(per_call), used + 1
    assert found is not None and used > 1
    assert len(found) == steps
    r = witness.replay(model, prop.body, prop.kind, found)
    assert r.ok and len(r.steps) == steps
    # the run that met the goal is dropped: the next call finds another run (met first at
    # the same step), not that run one step longer
    again = None
    while again is None and used < 2 * calls:
        again, used = falsifier.run(per_call), used + 1
    assert again is not None and len(again) == steps


@settings(max_examples=4, deadline=None, suppress_health_check=list(HealthCheck),
          phases=(Phase.explicit, Phase.generate))  # (a failing case shows itself: no shrinking of slow runs)
@given(st.sampled_from([Fraction(1, 10), Fraction(1, 5), Fraction(1, 4), Fraction(1, 2)]),
       st.integers(1000, 2500), st.sampled_from(["0.9", "0.5", "0.999"]), st.integers(0, 5))
def test_a_clock_pumped_thousands_of_steps_is_reached_by_resumed_calls(monkeypatch, dt, steps, reset, seed):
    # generated: the step size, the depth of the target (steps) and the reset's threshold
    target = steps * dt
    model, prop, pools = _setup(_pump(dt, reset), f"E<> c >= {exact_decimal(target)}")
    monkeypatch.setattr(simulate, "time", _FakeTime())
    falsifier = simulate.Falsifier(model, prop.body, prop.kind, 45, pools, seed=seed)
    found = None
    for _ in range(200):
        found = falsifier.run(0.4)
        if found is not None:
            break
    assert found is not None and len(found) == steps
    r = witness.replay(model, prop.body, prop.kind, found)
    assert r.ok and r.steps[-1].clocks["c"] == target


def _check(text: str, query: str, timeout: float = 10.0):
    model = loads_model(text, "m.yaml")
    prop = parse_property(query, model)
    options = VerifyOptions(depth=5, timeout=timeout, jobs=1)
    return model, prop, check_property(model, prop, options, Lemmas(), Budget(timeout))


@pytest.mark.parametrize("query, verdict, steps", [("E<> c >= 150", "reachable", 1500),
                                                   ("A[] n < 2000", "violated", 2000)])
def test_verify_answers_a_target_thousands_of_steps_deep_with_a_replayed_trace(monkeypatch, query, verdict,
                                                                               steps):
    made = []
    real = simulate.Falsifier.__init__

    def counting(self, *args, **kwargs):
        made.append(self)
        real(self, *args, **kwargs)

    monkeypatch.setattr(simulate.Falsifier, "__init__", counting)
    model, _prop, res = _check(_pump(Fraction(1, 10)), query)
    assert res.verdict.value == verdict and res.engine == "simulation"
    assert len(made) == 1  # one search per query, resumed by every try
    assert res.trace is not None and len(res.trace.steps) == steps
    assert_replays(model, res)


def test_a_true_deep_property_is_never_answered_by_the_runs():
    # the reset is forced every 3000 steps (c never passes 300): no run may be returned
    text = _pump(Fraction(1, 10)).replace('when: "x > 0.9"', 'when: "x > 0.9 || c >= 300"')
    model, prop, pools = _setup(text, "A[] c <= 300")
    falsifier = simulate.Falsifier(model, prop.body, prop.kind, 45, pools)
    assert all(falsifier.run(0.2) is None for _ in range(3))
    assert engines.SIM_DEEP > 0


def test_a_model_whose_every_input_is_refused_still_gives_the_time_back(monkeypatch):
    # no input meets the environment: no run gets a step, yet every call ends (a run
    # generator without a deadline yields at the end of each run, even an empty one)
    text = _pump(Fraction(1, 10)).replace("signals:", 'assume: ["x > 2"]\nsignals:')
    model, prop, pools = _setup(text, "E<> c >= 1000")
    monkeypatch.setattr(simulate, "time", _FakeTime())
    falsifier = simulate.Falsifier(model, prop.body, prop.kind, 45, pools)
    assert [falsifier.run(0.2) for _ in range(3)] == [None] * 3
