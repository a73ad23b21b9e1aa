"""Liveness queries that used to end ``unknown`` although the answer is cheap (issue 11,
item 5): the counterexample or witness is an infinite run on which a clock grows for
ever (never reset), so no state repeats and no lasso closes under equality. Such a loop
closes on everything but the clocks, and Z3 proves from every state with each clock at
least its value on the loop that the loop's inputs repeat the query's observations
(``liveness._clock_tail``). Each class has a small written model and the generated
model of the long fuzz run (seed 2, LONG_CONFIG) that showed it; every lasso is replayed
exactly and by the fuzz harness' own lasso oracle, and the proof must refuse loops on
which a later round differs."""

from __future__ import annotations

from fractions import Fraction

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from movemo.fuzz.generator import LONG_CONFIG, generate_model
from movemo.fuzz.oracles import check_lasso_json
from movemo.lang.build import ModelBuilder
from movemo.lang.loader import loads_model
from movemo.lang.properties import parse_property
from movemo.verify import VerifyOptions
from movemo.verify.liveness import _judge_all, check_lasso, check_lasso_trace, lasso_rule, loop_rule
from movemo.verify.testing import answer

OPTS = VerifyOptions(depth=15, timeout=20.0, jobs=1)


def stuck(reward_away: str = "c", leave: str = "u > 2"):
    """A stays in Here unless ``leave`` (never, by default: u is in [0, 1]); the reward of
    the other location reads the clock c, which is never reset."""
    b = ModelBuilder("stuck", dt=Fraction(1, 3))
    b.signal("u", 0, 1)
    b.clock("c")
    a = b.automaton("A", "Here")
    a.location("Here", reward="0")
    a.location("Away", reward=reward_away)
    a.edge("Here", "Away", when=leave)
    a.edge("Away", "Away", do=["c = c * 0.5"])
    return b.build()


def growing(reward: str, dt: Fraction = Fraction(1)):
    """One location whose reward reads the clock c, never reset."""
    b = ModelBuilder("growing", dt=dt)
    b.signal("u", 0, 1)
    b.clock("c")
    a = b.automaton("G", "s")
    a.location("s", reward=reward)
    a.edge("s", "s")
    return b.build()


def replays(model, r) -> None:
    """The lasso closes (exact replay, as ``movemo replay`` checks it) and the fuzz
    harness' independent oracle accepts it (three more rounds, the same observations)."""
    prop = parse_property(r.query, model)
    assert r.trace is not None and r.trace.loop_start is not None, r
    assert check_lasso_trace(model, prop, r.trace) is None
    assert check_lasso_json(model, prop, r.to_json()) == []


# -- written models ---------------------------------------------------------------------
def test_inevitability_violated_by_a_location_never_left():
    """A<> of a location that is never entered: the run stays in Here while c grows."""
    m = stuck()
    r = answer(m, "A<> A.Away", OPTS)
    assert r.verdict.value == "violated", r
    replays(m, r)
    cs = [dict(s.clocks)["c"] for s in r.trace.steps]
    assert cs[-1] != (cs[r.trace.loop_start - 2] if r.trace.loop_start > 1 else 0)  # no equal clocks


def test_always_witnessed_while_a_clock_grows():
    m = stuck()
    r = answer(m, "E[] A.Here && reward == 0", OPTS)
    assert r.verdict.value == "reachable", r
    replays(m, r)


def test_leads_to_violated_with_a_clock_in_the_premise():
    """φ reads the clock in arithmetic (the 2000245 class): φ at step 1, ψ never."""
    m = stuck()
    r = answer(m, "(c + reward) >= 0.1 --> reward > 0", OPTS)
    assert r.verdict.value == "violated", r
    replays(m, r)


def test_always_witnessed_with_a_reward_that_grows():
    """The reward is the clock; φ (reward >= 0) holds in every round although the reward
    itself never repeats."""
    m = growing("c")
    r = answer(m, "E[] reward >= 0", OPTS)
    assert r.verdict.value == "reachable", r
    replays(m, r)


def loop_reward_repeats(model, r) -> bool:
    """What ``movemo replay`` asks before it sums a lasso's loop reward as paid for ever."""
    prop = parse_property(r.query, model)
    inputs = [s.signal_dict() for s in r.trace.steps]
    rule = lasso_rule(model, prop, with_reward=True)
    return check_lasso(model, rule, inputs, r.trace.loop_start, lambda per_step, k: None, {})[0] is None


def test_a_loop_reward_is_summed_only_where_it_repeats():
    """The loop of E[] reward >= 0 on a reward ``c`` shows φ for ever, but its reward grows:
    replay must not call the loop's reward repeated; where the reward is 0 it repeats."""
    m = growing("c")
    r = answer(m, "E[] reward >= 0", OPTS)
    assert r.verdict.value == "reachable" and not loop_reward_repeats(m, r)
    m = stuck()
    r = answer(m, "A<> A.Away", OPTS)
    assert r.verdict.value == "violated" and loop_reward_repeats(m, r)


def test_leaving_is_still_inevitable_when_it_must_happen():
    """Control: where Away is entered at step 1 on every run, A<> A.Away is proved."""
    r = answer(stuck(leave="true"), "A<> A.Away", OPTS)
    assert r.verdict.value == "proved", r


@pytest.mark.parametrize("query", ["E[] reward <= 5", "A<> reward > 5"])
def test_a_growing_clock_that_crosses_a_bound_gives_no_lasso(query):
    """c > 5 from step 6 on every run: no lasso may claim reward <= 5 for ever."""
    r = answer(growing("c"), query, VerifyOptions(depth=8, timeout=10.0, jobs=1))
    assert r.verdict.value not in ("reachable", "violated"), r


@settings(max_examples=25, deadline=None)
@given(bound=st.integers(0, 12), dt=st.sampled_from([Fraction(1), Fraction(1, 3), Fraction(1, 2), Fraction(2)]),
       start=st.integers(1, 6), length=st.integers(1, 3))
def test_the_clock_proof_refuses_a_loop_a_later_round_breaks(bound, dt, start, length):
    """E[] reward == 0 with reward ``c > bound ? 1 : 0``: false on every run from some step
    on, so no loop may be accepted, wherever it starts and however long it is; and the
    same loop is accepted for E[] reward >= 0 (true for ever)."""
    m = growing(f"c > {bound} ? 1 : 0", dt)
    inputs = [{"u": Fraction(1, 2)}] * (start + length - 1)
    for query, want in (("E[] reward == 0", False), ("E[] reward >= 0", True)):
        prop = parse_property(query, m)
        rule = loop_rule(m, [prop.body])
        problem, _ = check_lasso(m, rule, inputs, start, _judge_all("phi", True), {"phi": prop.body})
        assert (problem is None) == want, (query, problem)


def test_a_lasso_avoids_a_model_error_outside_the_query():
    """The reward of D divides by zero unless u < 0; E[] true reads nothing, but an infinite
    run must keep every step defined, so the lasso is searched with D's step encoded (it
    was left out: the lasso ran into the division, `unknown`)."""
    b = ModelBuilder("divides")
    b.signal("u", -1, 1)
    d = b.automaton("D", "s")
    d.location("s", reward="1 / clamp(u, -1, 0)")
    m = b.build()
    r = answer(m, "E[] true", OPTS)
    assert r.verdict.value == "reachable", r
    replays(m, r)
    assert all(s.signal_dict()["u"] < 0 for s in r.trace.steps)


# -- the generated models of the long run ------------------------------------------------
#: seed -> (query index, verdict): were "unknown" in the 60-minute run (depth 15, 20 s), and
#: one of a short run of later seeds (2000500..2000999, liveness queries only, 5 s)
GENERATED = {
    2000301: (0, "violated"),     # A<> !A0.l0: A0 never leaves l0, whose sibling's reward is c0
    2000245: (0, "violated"),     # ((c0 + reward) >= 0.1) --> reward > 0
    2000226: (2, "reachable"),    # E[] reward < 10
    2000248: (0, "reachable"),    # E[] A0.l1 imply reward >= 1
    2000028: (4, "violated"),     # A<> b0 (was a timeout)
    2000044: (0, "violated"),     # reward != 1 --> A1.l0 imply reward < 2 (was a timeout)
    2000075: (2, "violated"),     # A3.l0 imply reward != -0.1 --> n0 >= 2 (was a timeout)
    2000995: (1, "reachable"),    # E[] true: A2's reward divides by clamp(speedX, -1, 0) (a later seed)
}


@pytest.mark.parametrize("seed", sorted(GENERATED))
def test_generated_model_of_the_long_run(seed):
    spec = generate_model(seed, LONG_CONFIG)
    m = loads_model(spec.yaml(), f"<seed {seed}>")
    index, verdict = GENERATED[seed]
    r = answer(m, spec.queries[index].text(), OPTS)
    assert r.verdict.value == verdict, r
    replays(m, r)
