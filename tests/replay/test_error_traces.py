"""Traces that end where the model is undefined (FZ-B1).

``movemo verify --json`` reports a reachable division by zero (sqrt of a negative
number) with the run that reaches it; its last step has signals only. ``movemo
replay`` replays the defined steps and reports the located model error (exit 2).
"""

from __future__ import annotations

import dataclasses
import json
import random
from fractions import Fraction

import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from movemo.cli import cli
from movemo.errors import MovemoError
from movemo.fuzz.generator import AutomatonSpec, EdgeSpec, LocationSpec, VariableSpec, leaf, model_specs
from movemo.fuzz.oracles import input_plan
from movemo.lang.loader import loads_model
from movemo.replay import replay_trace
from movemo.replay.replay import Status, ends_undefined
from movemo.replay.runner import MonitorRunner
from movemo.replay.traces import as_trace_doc
from movemo.verify import witness

ONE_STEP = """movemo: 1
name: divz
signals: {x: [0, 40]}
automata:
  A:
    initial: s0
    locations:
      s0: {reward: "1 / (x - 10)"}
reward: sum
"""

THREE_STEPS = """movemo: 1
name: divz3
signals: {x: [0, 40]}
variables:
  n: {type: int, init: 0}
automata:
  A:
    initial: s0
    locations:
      s0: {reward: "%s"}
    edges:
      - {from: s0, to: s0, do: ["n = n + 1"]}
reward: sum
"""


def _model(text: str, tmp_path, name: str = "m.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return loads_model(text, str(path)), path


def _error_trace(model, inputs: list[dict], query: str = "") -> dict:
    """The trace verify attaches to a model error (same function as movemo.verify.sanity)."""
    n = witness.first_error(model, inputs)
    assert n is not None, "the inputs must reach the model error"
    return witness.error_trace(model, query, inputs, n).to_json()


def _write(tmp_path, doc: dict, name: str = "t.json") -> str:
    path = tmp_path / name
    path.write_text(json.dumps(doc))
    return str(path)


def test_verify_json_division_trace_replays_with_located_error(tmp_path):
    """The FZ-B1 repro end to end: verify's sanity trace, then movemo replay."""
    _, mpath = _model(ONE_STEP, tmp_path)
    (tmp_path / "p.q").write_text("A[] reward <= 100\n")
    runner = CliRunner()
    v = runner.invoke(cli, ["verify", str(mpath), str(tmp_path / "p.q"), "--json"])
    assert v.exit_code == 2, v.output
    sanity = [s for s in json.loads(v.stdout)["sanity"] if s["kind"] == "division-by-zero"]
    trace = sanity[0]["trace"]
    assert trace["steps"][-1]["locations"] == {}
    tpath = _write(tmp_path, trace)
    r = runner.invoke(cli, ["replay", tpath, "--model", str(mpath), "-o", str(tmp_path / "out"),
                             "--no-sim", "--json"])
    assert r.exception is None or isinstance(r.exception, SystemExit), r.output
    assert r.exit_code == 2
    assert "Traceback" not in r.output
    assert f"{mpath}:8:7: division by zero in the reward of A.s0 at step 1" in r.stderr
    facts = json.loads((tmp_path / "out" / "replay.json").read_text())
    assert facts["summary"]["status"] == Status.MODEL_ERROR
    assert facts["summary"]["error_step"] == 1 and facts["summary"]["steps"] == 0
    assert (tmp_path / "out" / "plot.png").exists()


def test_error_trace_through_the_simulator(tmp_path):
    """The simulator drives every step (the undefined one too); its replay stops at the error."""
    pytest.importorskip("highway_env")
    text = ONE_STEP.replace("x: [0, 40]", "trackPos: [-1, 1]").replace("1 / (x - 10)", "1 / (trackPos - 0.5)")
    model, mpath = _model(text, tmp_path)
    trace = _error_trace(model, [{"trackPos": Fraction(1, 10)}, {"trackPos": Fraction(1, 2)}])
    r = CliRunner().invoke(cli, ["replay", _write(tmp_path, trace), "--model", str(mpath), "-o",
                                 str(tmp_path / "o"), "--no-render", "--json"])
    assert r.exit_code == 2, r.output
    facts = json.loads((tmp_path / "o" / "replay.json").read_text())
    assert facts["summary"]["error_step"] == 2 and facts["sim"]["replay"]["error_step"] == 2
    assert (tmp_path / "o" / "plot.png").exists()


def test_defined_steps_are_replayed_before_the_error(tmp_path):
    model, _ = _model(THREE_STEPS % "x / (n - 3)", tmp_path)
    inputs = [{"x": Fraction(0)}, {"x": Fraction(5)}, {"x": Fraction(18)}]
    doc = as_trace_doc(_error_trace(model, inputs), model)
    assert ends_undefined(doc)
    res = replay_trace(doc, model, "A[] reward >= 0")
    assert res.status == Status.MODEL_ERROR
    assert res.error_step == 3 and [s.k for s in res.steps] == [1, 2]
    assert res.model_error.endswith("m.yaml:10:7: division by zero in the reward of A.s0 at step 3")
    assert res.exact_hit == 2  # the query's violation on the defined steps is still shown (5 / -1)
    assert not res.disagreements


def test_sqrt_of_a_negative_number_is_located(tmp_path):
    model, _ = _model(THREE_STEPS % "sqrt(x - 2 * n)", tmp_path)
    inputs = [{"x": Fraction(40)}, {"x": Fraction(3)}]
    doc = as_trace_doc(_error_trace(model, inputs), model)
    res = replay_trace(doc, model)
    assert res.status == Status.MODEL_ERROR and res.error_step == 2
    assert "m.yaml:10:7: sqrt of a negative number in the reward of A.s0 at step 2" in res.model_error


def test_float64_only_division_by_zero_is_a_model_error(tmp_path):
    """1 + 1e-20 - 1 is 0 in float64 but not over the reals: the monitor divides by 0."""
    model, _ = _model(ONE_STEP.replace("[0, 40]", "[0, 1]").replace("1 / (x - 10)", "1 / ((1 + x) - 1)"),
                      tmp_path)
    doc = as_trace_doc({"movemo_trace": 1, "model": "divz", "query": "",
                        "steps": [{"k": 1, "signals": {"x": 1e-20}}]}, model)
    res = replay_trace(doc, model, "A[] reward > 0")
    assert res.status == Status.MODEL_ERROR and res.error_step == 1
    assert "in float64 (defined over the reals) at step 1" in res.model_error


def test_exp_overflow_trace_stops_where_the_monitor_refuses_inf(tmp_path):
    """Over the reals exp(710) is a number; in float64 the reward is inf, which the monitor refuses."""
    model, _ = _model(ONE_STEP.replace("[0, 40]", "[0, 1000]").replace("1 / (x - 10)", "exp(x)"), tmp_path)
    doc = as_trace_doc({"movemo_trace": 1, "model": "divz", "query": "",
                        "steps": [{"k": 1, "signals": {"x": 1}}, {"k": 2, "signals": {"x": 710}}]}, model)
    res = replay_trace(doc, model, "A[] reward <= 100")
    assert res.status == Status.MODEL_ERROR and res.error_step == 2 and len(res.steps) == 1
    assert "m.yaml:8:7: the reward of A.s0 is inf in float64 at step 2" in res.model_error


def test_a_fixed_model_replays_the_whole_trace(tmp_path):
    """The trace of the error on a model where the divisor cannot be 0: every step is defined."""
    model, _ = _model(THREE_STEPS % "x / (n - 3)", tmp_path)
    trace = _error_trace(model, [{"x": Fraction(1)}] * 3)
    _fixed, fpath = _model(THREE_STEPS % "x / (n + 1)", tmp_path, "fixed.yaml")
    tpath = _write(tmp_path, trace)
    r = CliRunner().invoke(cli, ["replay", tpath, "--model", str(fpath), "-o", str(tmp_path / "o"),
                                  "--no-sim", "--json"])
    assert r.exit_code == 1, r.output  # nothing to reproduce: the error is gone
    summary = json.loads(r.stdout)["summary"]
    assert summary["status"] == Status.NOT_REPRODUCED and summary["model_error"] is None
    assert summary["steps"] == 3
    assert "does not occur" in summary["message"]


def test_a_trace_without_query_and_without_error_step_still_needs_a_query(tmp_path):
    _, model_file = _model(THREE_STEPS % "x / (n + 1)", tmp_path)
    tpath = _write(tmp_path, {"movemo_trace": 1, "model": "divz3", "query": "",
                              "steps": [{"k": 1, "signals": {"x": 1}, "locations": {"A": "s0"},
                                         "variables": {"n": 1}, "clocks": {}, "rewards": {"A": 0.5}}]})
    r = CliRunner().invoke(cli, ["replay", tpath, "--model", str(model_file), "--no-sim",
                                  "-o", str(tmp_path / "o")])
    assert r.exit_code == 2 and "names no query" in r.output


def _with_error_at(spec, k: int):
    """``spec`` plus an automaton whose reward divides by zero at step ``k`` (a counter),
    whatever the signals: generated models rarely reach a model error on their own."""
    zerr = AutomatonSpec("Zerr", "z0", (LocationSpec("z0", leaf("real", f"(1 / (nzerr - {k}))")),),
                         (EdgeSpec("z0", "z0", None, (("nzerr", leaf("int", "(nzerr + 1)")),)),))
    counter = VariableSpec("nzerr", "int", "0", owner=len(spec.automata))
    return dataclasses.replace(spec, automata=spec.automata + (zerr,), variables=spec.variables + (counter,))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(model_specs(), st.integers(1, 3), st.integers(0, 2**16))
def test_generated_models_replay_their_error_traces(spec, k, seed):
    """On generated models, the run to a model error replays up to it, never raising."""
    try:
        model = loads_model(_with_error_at(spec, k).yaml(), "fuzz.yaml")
    except MovemoError:  # the generator does not promise a valid model (tests/fuzz covers this)
        return
    rng = random.Random(seed)
    plan = input_plan(model, (), exact=True)  # range ends and the model's numbers: aimed at guards
    inputs = [{el.key: rng.choice(plan[el.key]) for el in model.signal_elements} for _ in range(k)]
    n = witness.first_error(model, inputs)
    if n is None:  # inputs outside assume before step k: no legal run to the error
        return
    assert n <= k
    doc = as_trace_doc(witness.error_trace(model, "", inputs, n).to_json(), model)
    res = replay_trace(doc, model, monitor=MonitorRunner(model, prefer_compiled=False))
    assert res.status == Status.MODEL_ERROR, res.message
    assert res.error_step == n and len(res.steps) == n - 1
    assert res.model_error and not res.disagreements
    if n == k and "Zerr" in res.model_error:
        assert "the reward of Zerr.z0" in res.model_error


def test_a_query_error_trace_replays_as_the_querys_error(tmp_path):
    """``A[] sqrt(x - 50) <= 3`` is undefined on every step (x <= 40): verify answers the
    property file's error with a run of defined steps, and replay says the query is
    undefined there (not the model), exit 2."""
    _, mpath = _model(ONE_STEP.replace("1 / (x - 10)", "x"), tmp_path)
    (tmp_path / "p.q").write_text("A[] sqrt(x - 50) <= 3\n")
    runner = CliRunner()
    v = runner.invoke(cli, ["verify", str(mpath), str(tmp_path / "p.q"), "--json", "--no-sanity"])
    assert v.exit_code == 2, v.output
    res = json.loads(v.stdout)["results"][0]
    assert res["model_error"].startswith(f"{tmp_path / 'p.q'}:1:1: sqrt of a negative number in the property")
    trace = res["error_trace"]
    assert trace["steps"][-1]["locations"] == {"A": "s0"}  # the model is defined at the last step
    r = runner.invoke(cli, ["replay", _write(tmp_path, trace), "--model", str(mpath), "-o", str(tmp_path / "out"),
                            "--no-sim", "--json"])
    assert r.exit_code == 2 and "Traceback" not in r.output, r.output
    facts = json.loads((tmp_path / "out" / "replay.json").read_text())
    assert facts["summary"]["status"] == Status.MODEL_ERROR and facts["summary"]["error_in"] == "query"
    assert "the query is undefined (sqrt of a negative number" in facts["summary"]["model_error"]
    assert (tmp_path / "out" / "plot.png").exists()
    text = runner.invoke(cli, ["replay", _write(tmp_path, trace), "--model", str(mpath), "-o", str(tmp_path / "o2"),
                               "--no-sim"])
    # the human summary counts the steps before the query's undefined step, not "defined steps"
    assert "the query is undefined at step 1" in text.output and "the model is defined there" in text.output
    assert "defined step(s)" not in text.output
