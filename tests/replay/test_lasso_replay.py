"""``movemo replay`` of a lasso (``loop_start``): the loop is checked exactly and reported in
replay.json and the CLI, the plot and the GIF show a few rounds of it (marked), and a
trace whose loop does not close is flagged (status ``loop-open``, exit 1)."""

import json

import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from movemo import load_model
from movemo.cli import cli
from movemo.replay.replay import LOOP_ROUNDS, Status, replay_trace, shown_rounds
from movemo.replay.run import replay_to_dir
from movemo.replay.traces import as_trace_doc
from movemo.semantics import Interpreter
from movemo.verify.testing import answer
from tests.verify.test_farm import OSCILLATE
from tests.verify.test_liveness import OPTS, cycle, small_models, timer


@pytest.fixture(scope="module")
def cycle_lasso():
    m = cycle()
    r = answer(m, "A<> C.goal", OPTS)
    assert r.trace is not None and r.trace.loop_start == 1 and len(r.trace.steps) == 3
    return m, r.trace.to_json()


def test_a_lasso_replays_with_its_loop_checked(cycle_lasso, tmp_path):
    m, doc = cycle_lasso
    rep = replay_to_dir(doc, m, tmp_path, sim=False)
    s = rep.facts["summary"]
    assert s["status"] == Status.REPRODUCED and s["reproduced"]
    lasso = s["lasso"]
    assert (lasso["loop_start"], lasso["loop_length"], lasso["closes"], lasso["problem"]) == (1, 3, True, None)
    assert lasso["loop_reward_exact"] == "3" and lasso["loop_reward"] == 3.0  # a, b, c pay 1 each
    assert lasso["monitor_rounds"] == LOOP_ROUNDS and lasso["monitor_repeats"] is True
    assert "closes (exact)" in s["message"]
    assert rep.facts["replay"]["hit_meaning"] == "violation"  # a counterexample of A<>
    # the plot and unrolled.json show the prefix and 1 + LOOP_ROUNDS rounds, marked
    unrolled = json.loads((tmp_path / "unrolled.json").read_text())
    rounds = shown_rounds(3)
    assert rounds == 4  # about 12 steps of loop, at least 3 rounds
    assert "loop_start" not in unrolled and len(unrolled["steps"]) == 3 * rounds
    assert [st["locations"]["C"] for st in unrolled["steps"]] == ["b", "c", "a"] * rounds
    loop = rep.facts["plot"]["loop"]
    assert [(r["first_step"], r["last_step"]) for r in loop["rounds"]] == [(1, 3), (4, 6), (7, 9), (10, 12)]
    assert rep.facts["plot"]["k"] == list(range(1, 13))
    assert json.loads((tmp_path / "trace.json").read_text())["loop_start"] == 1  # the lasso itself


def test_the_loop_is_drawn_as_spans(cycle_lasso, tmp_path, monkeypatch):
    """The artists, not pixels: one shaded span per round on every panel."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    m, doc = cycle_lasso
    figs = []
    monkeypatch.setattr(plt, "close", lambda fig=None: figs.append(fig))
    replay_to_dir(doc, m, tmp_path, sim=False)
    (fig,) = figs
    spans = [p for ax in fig.axes for p in ax.patches if (p.get_gid() or "").startswith("loop-")]
    assert sorted({p.get_gid() for p in spans}) == ["loop-1", "loop-2", "loop-3", "loop-4"]
    assert len(spans) == 4 * len(fig.axes)
    assert "lasso: steps 1..3 repeat for ever" in fig._suptitle.get_text()


def test_a_loop_that_does_not_close_is_flagged(cycle_lasso, tmp_path):
    m, doc = cycle_lasso
    bad = dict(doc, loop_start=2)  # after step 3 the automaton is in a, after step 1 in b
    rep = replay_to_dir(bad, m, tmp_path, sim=False)
    s = rep.facts["summary"]
    assert s["status"] == Status.LOOP_OPEN and not s["reproduced"]
    assert s["lasso"]["closes"] is False and "location of C: b vs a" in s["lasso"]["problem"]
    assert s["lasso"]["monitor_repeats"] is None
    assert "unrolled" not in rep.files and rep.facts["plot"]["loop"]["closes"] is False
    assert len(rep.facts["plot"]["k"]) == 3  # shown as it is


@pytest.mark.parametrize("length, rounds", [(1, 12), (2, 6), (3, 4), (4, 3), (40, 3)])
def test_short_loops_are_shown_with_more_rounds(length, rounds):
    assert shown_rounds(length) == rounds


def test_a_lasso_over_a_clock_replays(tmp_path):
    """Wait/Fire with a clock reset on Fire: the loop closes with the clock equal at both ends."""
    m = timer()
    r = answer(m, "E[] T.reward >= 0", OPTS)
    assert r.verdict.value == "reachable" and r.trace.loop_start is not None
    res = replay_trace(as_trace_doc(r.trace.to_json(), m), m)
    assert res.lasso["closes"] and res.lasso["monitor_repeats"], res.lasso
    assert res.status == Status.REPRODUCED


def test_a_finite_trace_of_a_liveness_query_is_no_evidence(cycle_lasso):
    m, doc = cycle_lasso
    finite = {k: v for k, v in doc.items() if k != "loop_start"}
    res = replay_trace(as_trace_doc(finite, m), m)
    assert res.lasso is None and any("no evidence for A<>" in n for n in res.notes)


def test_farm_lasso_through_the_cli(tmp_path):
    model = tmp_path / "osc.yaml"
    model.write_text(OSCILLATE)
    runner = CliRunner()
    r = runner.invoke(cli, ["farm", str(model), "--progress", "x >= 5", "--json"])
    assert r.exit_code == 1, r.output
    farmed = json.loads(r.output)
    trace = tmp_path / "lasso.json"
    trace.write_text(json.dumps(farmed["trace"]))
    out = tmp_path / "out"
    r = runner.invoke(cli, ["replay", str(trace), "--model", str(model), "-o", str(out), "--no-sim", "--json"])
    assert r.exit_code == 0, r.output
    lasso = json.loads(r.output)["summary"]["lasso"]
    assert lasso["closes"] and lasso["loop_reward"] == pytest.approx(farmed["loop_reward"]) and lasso["loop_reward"] > 0
    r = runner.invoke(cli, ["replay", str(trace), "--model", str(model), "-o", str(out), "--no-sim"])
    assert r.exit_code == 0 and "repeat for ever (checked exactly)" in r.output
    assert lasso["reward_loops"] is True
    # L, R: a loop of the last step alone still avoids progress (the query's cone has no
    # automaton), but the oscillator does not repeat: no loop reward is claimed
    assert [st["locations"]["Osc"] for st in farmed["trace"]["steps"]] == ["R", "L"]
    trace.write_text(json.dumps(dict(farmed["trace"], loop_start=2)))
    r = runner.invoke(cli, ["replay", str(trace), "--model", str(model), "-o", str(out), "--no-sim", "--json"])
    lasso = json.loads(r.output)["summary"]["lasso"]
    assert lasso["closes"] and lasso["reward_loops"] is False and lasso["loop_reward"] is None
    assert "location of Osc" in lasso["reward_problem"]


def test_a_loop_that_does_not_close_exits_1(cycle_lasso, tmp_path):
    _m, _doc = cycle_lasso
    model = tmp_path / "cycle.yaml"
    model.write_text(CYCLE_YAML)
    m2 = load_model(model)
    trace = tmp_path / "bad.json"
    trace.write_text(json.dumps(dict(answer(m2, "A<> C.goal", OPTS).trace.to_json(), loop_start=2)))
    r = CliRunner().invoke(cli, ["replay", str(trace), "--model", str(model), "-o", str(tmp_path / "o"), "--no-sim"])
    assert r.exit_code == 1 and "do NOT loop" in r.output and "loop-open" in r.output, r.output
    assert "Traceback" not in r.output


CYCLE_YAML = """movemo: 1
name: cycle
signals: {u: [0, 1]}
automata:
  C:
    initial: a
    locations: {a: {reward: 1}, b: {reward: 1}, c: {reward: 1}, goal: {reward: 0}}
    edges:
      - {from: a, to: b}
      - {from: b, to: c}
      - {from: c, to: a, when: "u < 1/2"}
      - {from: c, to: goal}
"""


def _states(model, doc):
    """The interpreter's full state (locations, variables) after each step, from step 0."""
    it = Interpreter(model, exact=True)
    out = [(tuple(sorted(it.state().locations)), tuple(sorted(it.state().variables)))]
    for s in doc["steps"]:
        it.step(dict(s["signals"]))
        out.append((tuple(sorted(it.state().locations)), tuple(sorted(it.state().variables))))
    return out


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(small_models(), st.integers(0, 2), st.integers(1, 12))
def test_generated_lassos_replay_and_moved_loops_are_judged(mn, target, shift):
    """Every lasso the verifier finds replays with its loop closed; moving loop_start
    elsewhere gives a loop that closes whenever the full states agree (and is flagged
    otherwise, never a traceback)."""
    m, n = mn
    r = answer(m, f"A<> A.l{target % n}", OPTS)
    if r.trace is None:
        return
    doc = r.trace.to_json()
    res = replay_trace(as_trace_doc(doc, m), m)
    assert res.lasso["closes"] and res.status == Status.REPRODUCED, res.message
    steps = len(doc["steps"])
    k = (doc["loop_start"] - 1 + shift) % steps + 1
    moved = replay_trace(as_trace_doc(dict(doc, loop_start=k), m), m)
    states = _states(m, doc)
    if states[k - 1] == states[steps]:
        assert moved.lasso["closes"], moved.message
    if not moved.lasso["closes"]:
        assert moved.status == Status.LOOP_OPEN and not moved.reproduced


def test_unrolling_keeps_the_trace_step_limit(cycle_lasso, monkeypatch):
    from movemo.replay import traces
    from movemo.replay.replay import unroll_lasso

    m, doc = cycle_lasso
    monkeypatch.setattr(traces, "MAX_STEPS", 7)  # room for 2 rounds of the 3-step loop
    assert len(unroll_lasso(as_trace_doc(doc, m), m).steps) == 6


def test_a_lasso_whose_reward_reads_a_growing_clock(tmp_path):
    """The loop closes by the clock proof while the reward (the clock itself) grows: the
    replay says the reward does not repeat, and compares the monitor's rounds on locations
    only (no alarming "does NOT repeat" for a difference the lasso allows)."""
    from tests.verify.test_unknowns_liveness import growing

    m = growing("c")
    r = answer(m, "E[] reward >= 0", OPTS)
    assert r.verdict.value == "reachable" and r.trace.loop_start is not None
    res = replay_trace(as_trace_doc(r.trace.to_json(), m), m)
    assert res.status == Status.REPRODUCED
    assert res.lasso["closes"] and res.lasso["reward_loops"] is False and res.lasso["loop_reward"] is None
    assert res.lasso["monitor_repeats"] is True, res.lasso
    assert "does not repeat with it" in res.message and "does NOT repeat" not in res.message
