"""Timeouts of the 61-minute fuzz run (issue 11): a goal that depends on a few guards,
searched on the query's value cone (``engines._value_cone_witness``) instead of the
whole automata that its cone holds, and only ever reported once it replays; a ``-->``
counterexample whose loop repeats a corner of the signal ranges
(``liveness._tail_seeds``)."""

from __future__ import annotations

from fractions import Fraction

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from movemo import loads_model
from movemo.lang.properties import parse_property
from movemo.verify import engines, liveness
from movemo.verify.results import VerifyOptions
from movemo.verify.testing import answer, assert_replays

# T's location depends on three signals only; its rewards read H's nonlinear reward, so
# the query's cone (whole automata) encodes H's sin, exp and division at every step
# (fuzz seed 8000292 in small: BMC's check at depth 2 did not end in 6 s)
MODEL = """\
movemo: 1
name: slice
dt: 1
signals:
  x: [-3, 3]
  y: ["-1/3", "1/3"]
  z: [0, 0.3]
assume:
  - "y <= (-7/30) and z > y"
variables:
  r: {type: real, init: 0}
clocks: [c]
automata:
  H:
    initial: l0
    locations:
      l0: {reward: "HREWARD"}
      l1: {reward: "exp(clamp(x * z, -20, 5)) / (abs(sin(x)) + 0.5)"}
    edges:
      - {from: l0, to: l1, when: "sin(x * z) > 0.3", do: ["c = c * 0.5", "r = r + sin(c * x)"]}
      - {from: l1, to: l0, when: "exp(clamp(x, -20, 5)) * z > 1.2", do: ["r = r * cos(x)"]}
  T:
    initial: l0
    locations:
      l0: {reward: "x * H.reward"}
      l1: {reward: "(x - y) * (z - 5) / (abs(H.reward) + 0.5)"}
      l2: {reward: "cos(clamp(z, -1, 1)) * H.reward"}
      l3: {reward: "H.reward ** 2"}
    edges:
      - {from: l0, to: l1, when: "x == prev(y)", do: ["c = c * 0.5"]}
      - {from: l1, to: l2, when: "x != -1"}
      - {from: l2, to: l1, when: "z != 0.3"}
      - {from: l2, to: l3}
reward: sum
"""
OPTS = VerifyOptions(depth=15, timeout=6.0, jobs=1)


def model(h_reward: str = "sin(((max(y, z) - abs(r)) + 1e-9))"):
    return loads_model(MODEL.replace("HREWARD", h_reward))


def test_location_goal_found_on_the_value_cone():
    """3 steps deep: ``x == prev(y)``, then ``z == 0.3`` in T.l2 (timed out before)."""
    m = model()
    r = answer(m, "E<> T.l3", OPTS)
    assert r.verdict.value == "reachable", r
    assert dict(r.details).get("value cone", "").startswith("1/2 automata")
    assert_replays(m, r)


def test_location_violation_found_on_the_value_cone():
    m = model()
    r = answer(m, "A[] !T.l3", OPTS)
    assert r.verdict.value == "violated", r
    assert_replays(m, r)


def test_undefined_rest_of_the_model_is_no_witness():
    """Every run into T.l1 divides by zero in H's reward (left out of the value cone):
    the slice's goal does not replay, so it is no witness: the verdict is ``unknown``,
    never ``reachable``.

    Its reason is the model error where the search after the engines finds it in time.
    That search runs in the last 0.3-0.8 s of the budget (about 5.8 s of 6 here, 11.2 s
    of 12), and a loaded machine had the worker killed at the budget's end plus the
    runner's grace: ``timeout`` then, honest too."""
    m = model("sin(max(y, z)) / (x - prev(y))")
    r = answer(m, "E<> T.l3", OPTS)
    assert r.verdict.value == "unknown", r
    assert r.model_error or r.reason.startswith("timeout"), r


def test_value_cone_needs_a_smaller_slice():
    """A query that reads a reward keeps the whole cone (the try does nothing)."""
    m = model()
    search = engines._Search(m, parse_property("E<> T.reward > 100", m), OPTS, engines.Lemmas(),
                             engines.Budget(2.0))
    assert engines._value_cone_witness(search) is None
    assert "value cone" not in search.details


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(["-1/3", "-0.3", "-7/30", "0", "1/3", "0.3"]), st.booleans())
def test_value_cone_witness_replays_or_is_dropped(value, trap):
    """Whatever the constant T's last edge waits for (in range or not) and whether H's
    reward divides by zero on the way, a goal from the value cone is a verdict only with a
    trace that the exact semantics shows on the whole model."""
    text = MODEL.replace('"z != 0.3"', f'"z != {value}"').replace(
        "HREWARD", "sin(max(y, z)) / (x - prev(y))" if trap else "sin(((max(y, z) - abs(r)) + 1e-9))")
    m = loads_model(text)
    search = engines._Search(m, parse_property("E<> T.l3", m), OPTS, engines.Lemmas(), engines.Budget(3.0))
    search.full_budget = search.budget
    r = engines._value_cone_witness(search)
    if r is not None:
        assert not trap
        assert r.verdict.value == "reachable"
        assert_replays(m, r)


# A leaves its trap l2 only while s <= 1/3 and the environment never lets s decrease; the
# dead self-loop's `r = c` makes the clock c part of the loop's state, compared exactly
# (fuzz seed 8000298 in small: "timeout (no lasso counterexample up to depth 7)")
TRAP = """\
movemo: 1
name: trap
dt: "1/3"
signals:
  s: [-0.45, 0.45]
assume:
  - "prev(s) <= s"
variables:
  r: {type: real, init: 0, range: [0, 100]}
clocks: [c]
automata:
  A:
    initial: l1
    locations:
      l0: {reward: "1"}
      l1: {reward: "0"}
      l2: {reward: "-1"}
    edges:
      - {from: l0, to: l2, when: "(100 + r) != 2"}
      - {from: l2, to: l1, when: "s <= 1/3 and 0.45 > prev(s)"}
      - {from: l1, to: l0, do: ["r = clamp(s, 0, 100)"]}
      - {from: l2, to: l2, when: "clamp(s, 0, 0.3) < -0.15", do: ["r = c"]}
"""


def test_leads_to_counterexample_with_a_range_corner_tail():
    """Violated by a run that stays above 1/3 after a step below it: the path to ``φ``
    ends below 1/3, so repeating its last input leads back to l0; the top of the range,
    repeated (a loop closed by the clock tail's proof), never does."""
    m = loads_model(TRAP)
    r = answer(m, "(s < 1/3) --> A.l0", VerifyOptions(depth=15, timeout=10.0, jobs=1))
    assert r.verdict.value == "violated", r
    assert liveness.check_lasso_trace(m, parse_property("(s < 1/3) --> A.l0", m), r.trace) is None


def test_tail_seeds_add_the_range_corners():
    m = loads_model(TRAP)
    prefix = [{"s": Fraction(0)}]
    seeds = liveness._tail_seeds(m, prefix)
    assert seeds[0] == prefix
    assert [x[-1]["s"] for x in seeds[1:]] == [Fraction("-0.45"), Fraction("0.45")]
    assert len(liveness._tail_seeds(m, [{"s": Fraction("0.45")}])) == 2  # (a corner already last)
