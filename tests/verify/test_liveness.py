"""A<>, E[] and --> on small models with known answers; every lasso is replayed through
the exact reference semantics (loop closed under the documented loop equivalence) and
through the compiled monitor (the repeated rounds give the same locations and rewards)."""

import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from movemo.lang.build import ModelBuilder
from movemo.lang.properties import parse_property
from movemo.replay.runner import MonitorRunner
from movemo.verify import VerifyOptions
from movemo.verify.liveness import check_lasso_trace, loop_rule
from movemo.verify.testing import answer

OPTS = VerifyOptions(depth=12, timeout=20.0, jobs=1)


def assert_lasso_replays(model, result, rounds: int = 3) -> None:
    """Exact replay (the loop closes, the formulas are as claimed), then the monitor runs the
    prefix and the loop ``rounds`` times: every round shows the first round's observations."""
    trace = result.trace
    assert trace is not None and trace.loop_start is not None, result
    prop = parse_property(result.query, model)
    assert check_lasso_trace(model, prop, trace) is None
    k, n = trace.loop_start, len(trace.steps)
    mon = MonitorRunner(model)
    keys = [el.key for el in model.signal_elements]
    flat = []
    for s in trace.steps:
        sd, d = s.signal_dict(), {}
        for el in model.signal_elements:
            name = el.key.split("[")[0]
            d[el.key] = float(sd[name][el.index] if el.key != name else sd[name])
        flat.append(d)
    assert set(flat[0]) == set(keys)
    cone = loop_rule(model, [prop.body] + ([prop.target] if prop.target is not None else [])).cone
    first = []
    for i, s in enumerate(trace.steps):
        locs, rew = mon.step(flat[i])
        assert math.isclose(rew["reward"], float(dict(s.rewards)["reward"]), rel_tol=1e-9, abs_tol=1e-9)
        if i >= k - 1:
            first.append(({a: locs[a] for a in cone.automata}, {a: rew[a] for a in cone.automata}))
    for _ in range(rounds):
        for j, i in enumerate(range(k - 1, n)):
            locs, rew = mon.step(flat[i])
            want_locs, want_rew = first[j]
            assert {a: locs[a] for a in cone.automata} == want_locs
            for a in cone.automata:
                assert math.isclose(rew[a], want_rew[a], rel_tol=1e-9, abs_tol=1e-12)


def check(model, query, verdict, engine=None):
    r = answer(model, query, OPTS)
    assert r.verdict.value == verdict, (query, r)
    if engine is not None:
        assert r.engine == engine, (query, r)
    if r.trace is not None:
        assert_lasso_replays(model, r)
    return r


def cycle():
    """a -> b -> c -> (a if u < 1/2, else goal): a lasso needs the three-step loop."""
    b = ModelBuilder("cycle")
    b.signal("u", 0, 1)
    a = b.automaton("C", "a")
    for loc in ("a", "b", "c"):
        a.location(loc, reward="1")
    a.location("goal", reward="0")
    a.edge("a", "b")
    a.edge("b", "c")
    a.edge("c", "a", when="u < 1/2")
    a.edge("c", "goal")
    return b.build()


def timer():
    """A clock reset on every Fire: Wait lasts until c > 2."""
    b = ModelBuilder("timer")
    b.signal("u", 0, 1)
    b.clock("c")
    a = b.automaton("T", "Wait")
    a.location("Wait", reward="0")
    a.location("Fire", reward="1")
    a.edge("Wait", "Fire", when="c > 2", do=["c = 0"])
    a.edge("Fire", "Wait")
    return b.build()


def growing(reward: str):
    """A clock that is never reset; the reward reads it (in a comparison, or in arithmetic)."""
    b = ModelBuilder("growing")
    b.signal("u", 0, 1)
    b.clock("c")
    a = b.automaton("G", "s")
    a.location("s", reward=reward)
    a.edge("s", "s")
    return b.build()


def countdown():
    """d is set once from x in [0, 1000], then drops by 1 a step until d <= 0: Done is
    inevitable, but after up to 1000 steps (no bounded count at depth 12: a ranking)."""
    b = ModelBuilder("countdown")
    b.signal("x", 0, 1000)
    b.variable("d", "real", 0)
    a = b.automaton("R", "Start")
    for loc in ("Start", "Count", "Done"):
        a.location(loc)
    a.edge("Start", "Count", do=["d = x"])
    a.edge("Count", "Done", when="d <= 0")
    a.edge("Count", "Count", do=["d = d - 1"])
    return b.build()


def test_lasso_needs_a_loop_of_three_steps():
    r = check(cycle(), "A<> C.goal", "violated", "lasso-bmc")
    assert r.trace.loop_start == 1 and len(r.trace.steps) == 3
    assert [dict(s.locations)["C"] for s in r.trace.steps] == ["b", "c", "a"]
    assert r.trace.to_json()["loop_start"] == 1


@pytest.mark.parametrize("query, verdict", [
    ("E[] !C.goal", "reachable"),
    ("E[] C.goal", "unreachable"),
    ("A<> C.c", "proved"),
    ("A<> C.a || C.b", "proved"),
    ("C.a --> C.goal", "violated"),
    ("C.a --> C.c", "proved"),
    ("C.c --> C.b", "violated"),
])
def test_cycle_known_answers(query, verdict):
    check(cycle(), query, verdict)


def test_clock_reset_in_the_loop():
    m = timer()
    check(m, "A<> T.Fire", "proved")
    check(m, "E[] T.Wait", "unreachable")
    check(m, "T.Wait --> T.Fire", "proved")
    r = check(m, "A<> T.Fire && u > 1/2", "violated")
    clocks = [dict(s.clocks)["c"] for s in r.trace.steps]
    assert 0 in clocks  # the loop passes the reset


def test_unbounded_clock_compared_with_a_constant_loops_by_region():
    """c is never reset: the loop closes once c > 3 at both ends (equal values are impossible)."""
    r = check(growing("c > 3 ? 1 : 0"), "E[] reward >= 0", "reachable")
    cs = [dict(s.clocks)["c"] for s in r.trace.steps]
    assert cs[r.trace.loop_start - 2] > 3 and cs[-1] > 3
    assert r.trace.loop_start >= 5


def test_unbounded_clock_in_arithmetic_loops_by_a_proof():
    """A clock read in arithmetic is never equal at the loop ends; the loop closes on the rest
    of the state and Z3 proves that every round keeps φ (tests/verify/test_unknowns_liveness.py).
    The reward itself grows, so the monitor's rounds are not compared here."""
    m = growing("c")
    r = answer(m, "E[] reward >= 0", OPTS)
    assert r.verdict.value == "reachable", r
    assert check_lasso_trace(m, parse_property(r.query, m), r.trace) is None


def test_inevitability_that_needs_a_ranking_function():
    m = countdown()
    r = check(m, "A<> R.Done", "proved", "ranking")
    assert "d" in dict(r.details)["ranking"]
    check(m, "E[] !R.Done", "unreachable", "ranking")
    check(m, "R.Count --> R.Done", "proved")


def test_leads_to_same_step_is_a_safety_proof():
    r = check(cycle(), "C.goal --> reward == 0", "proved")
    assert "A[]" in r.engine


def test_json_of_a_lasso_round_trips():
    from movemo.replay.traces import as_trace_doc
    from movemo.verify.results import Trace

    m = cycle()
    r = answer(m, "A<> C.goal", OPTS)
    doc = r.trace.to_json()
    again = Trace.from_json(doc, m)
    assert again.loop_start == r.trace.loop_start and again == r.trace
    assert as_trace_doc(doc, m).loop_start == r.trace.loop_start
    old = dict(doc)
    old.pop("loop_start")
    assert Trace.from_json(old, m).loop_start is None  # finite traces stay valid


# -- generated models ----------------------------------------------------------------------
@st.composite
def small_models(draw):
    """One automaton, 2-3 locations, guards on one signal, an int counter capped at 3."""
    n = draw(st.integers(2, 3))
    b = ModelBuilder("gen")
    b.signal("u", 0, 4)
    b.variable("c", "int", 0)
    a = b.automaton("A", "l0")
    for i in range(n):
        a.location(f"l{i}", reward=str(draw(st.integers(-2, 2))))
    for i in range(n):
        for _ in range(draw(st.integers(1, 2))):
            j = draw(st.integers(0, n - 1))
            t = draw(st.integers(0, 4))
            op = draw(st.sampled_from(["<", ">=", "<=", ">"]))
            upd = draw(st.sampled_from([[], ["c = min(c + 1, 3)"], ["c = 0"]]))
            a.edge(f"l{i}", f"l{j}", when=f"u {op} {t}", do=upd)
    return b.build(), n


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(small_models(), st.integers(0, 2))
def test_generated_models_agree_and_lassos_replay(mn, target):
    """A<> φ violated iff E[] !φ reachable; every lasso replays (exact and monitor)."""
    m, n = mn
    loc = f"A.l{target % n}"
    r1 = answer(m, f"A<> {loc}", OPTS)
    r2 = answer(m, f"E[] !{loc}", OPTS)
    for r in (r1, r2):
        if r.trace is not None:
            assert_lasso_replays(m, r)
    decided = {"violated": "reachable", "proved": "unreachable"}
    if r1.verdict.value in decided and r2.verdict.value != "unknown":
        assert decided[r1.verdict.value] == r2.verdict.value, (r1, r2)


# -- the query forms -----------------------------------------------------------------------
@pytest.mark.parametrize("text, kind, shown", [
    ("A<> C.goal", "A<>", "A<> C.goal"),
    ("E [ ] !C.goal", "E[]", "E[] !C.goal"),
    ("C.a-->C.goal", "-->", "C.a --> C.goal"),
    ("sup: reward", "sup", "sup: reward"),
    ("inf:C.reward", "inf", "inf: C.reward"),
    ("sup{C.a}: reward * 2", "sup", "sup{C.a}: reward * 2"),
])
def test_parse_new_forms(text, kind, shown):
    p = parse_property(text, cycle())
    assert (p.kind, p.text) == (kind, shown)
    assert (p.target is not None) == (kind in ("-->", "sup", "inf"))


@pytest.mark.parametrize("text, message, col", [
    ("C.a -->", "needs a formula on each side", 5),
    ("sup: ", "needs an expression", 5),
    ("sup: C.a", "must be a number", 6),
    ("A[] C.a --> C.b", "two state formulas", 1),
    ("sup{nope}: reward", "unknown name", 5),
    ("C.a --> nope", "unknown name", 9),
])
def test_parse_errors_are_located(text, message, col):
    from movemo.errors import PropertyError
    from movemo.lang.properties import loads_properties

    with pytest.raises(PropertyError) as e:
        loads_properties(f"// c\n{text}\n", cycle(), "p.q")
    assert message in e.value.message
    assert str(e.value).startswith(f"p.q:2:{col}:"), str(e.value)
