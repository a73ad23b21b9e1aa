"""Where the reals and float64 differ on a trace (movemo.replay.float_diff): the issue's
model (a reward that is 0.0 in float64 and positive over the reals), a guard decided
differently, a range end, traces without any difference, the replay's JSON, table and
plot, and, on generated models, that the report is exactly what two independent runs of
the reference semantics show."""

from __future__ import annotations

import io
import json
import math
from fractions import Fraction

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from movemo.errors import MovemoError
from movemo.fuzz.generator import generate_model, model_specs
from movemo.fuzz.oracles import random_runs
from movemo.lang.loader import load_model, loads_model
from movemo.replay import replay_to_dir, replay_trace
from movemo.replay.float_diff import VALUE_RTOL, float_diff, sign
from movemo.replay.traces import as_trace_doc
from movemo.semantics import Interpreter
from tests.lane import BELOW, QUERY, lane

from .helpers import FIG1, FIXTURES


def trace(model, values, query: str = QUERY):
    return as_trace_doc({"movemo_trace": 1, "model": model.name, "query": query,
                         "steps": [{"k": k, "signals": {"tp": v}} for k, v in enumerate(values, 1)]}, model)


def test_issue_model_reward_is_zero_in_float64_and_positive_over_the_reals():
    d = float_diff(lane(), [{"tp": BELOW}, {"tp": 0.5}, {"tp": BELOW}])
    assert not d.none and d.differing == 2 and [s.k for s in d.steps] == [1, 3]
    step1 = {(x.what, x.name): x for x in d.steps[0].differences}
    assert set(step1) == {("reward", "Lane"), ("reward", "reward")}  # the guards and locations agree
    r = step1[("reward", "Lane")]
    assert r.why == "sign" and r.float64 == 0.0 and r.exact > 0
    assert r.exact == 1 - Fraction(BELOW) * Fraction(20, 9)  # the float input read exactly
    assert "differ at 2 of 3 step(s), first at step 1 (reward)" in d.message()


def test_a_guard_decided_differently_parts_the_locations():
    d = float_diff(lane("abs(tp) * inv >= 1", "abs(tp) * inv < 1"), [{"tp": BELOW}, {"tp": 0.2}])
    assert [s.k for s in d.steps] == [1]
    kinds = {(x.what, x.why) for x in d.steps[0].differences}
    assert ("guard", "decision") in kinds and ("location", "location") in kinds
    g = next(x for x in d.steps[0].differences if x.what == "guard")
    assert "Lane#0 Inside->Edge" in g.name and (g.exact, g.float64) == (False, True)
    loc = next(x for x in d.steps[0].differences if x.what == "location")
    assert (loc.exact, loc.float64) == ("Inside", "Edge")
    assert d.steps[0].after is None


def test_later_steps_name_the_step_the_states_parted_at():
    model = lane("abs(tp) * inv >= 1", "abs(tp) < 0.1")
    d = float_diff(model, [{"tp": BELOW}, {"tp": 0.3}, {"tp": 0.05}, {"tp": 0.3}])
    # float64 went to Edge at step 1 and stays until tp < 0.1; the reals stay Inside
    assert [s.k for s in d.steps] == [1, 2]
    assert d.steps[1].after == 1


def test_a_range_end_is_a_different_number_in_the_two():
    model = loads_model("movemo: 1\nname: m\nsignals: {x: [0, 0.1]}\nautomata: {A: {initial: a, "
                        "locations: {a: {reward: x}}}}\n", "m.yaml")
    d = float_diff(model, [{"x": 0.1}])
    (c,) = [x for x in d.steps[0].differences if x.what == "check"]
    assert c.why == "fails over the reals only" and "outside" in c.name


def test_no_difference_where_the_reals_and_float64_agree():
    d = float_diff(lane(), [{"tp": 0.3}, {"tp": 0.5}, {"tp": -0.7}, {"tp": 0.0}, {"tp": 0.45}])
    assert d.none and d.checked == 5 and d.first is None
    assert d.message().startswith("no difference between the reals and float64 on the 5 step(s)")


def test_fig1_fixture_has_no_difference():
    model = load_model(FIG1)
    doc = as_trace_doc(json.loads((FIXTURES / "fig1_violation.json").read_text()), model)
    r = replay_trace(doc, model)
    assert r.float_diff is not None and r.float_diff.none and r.to_json()["float_diff"]["none"] is True
    assert replay_trace(doc, model, compare_float=False).float_diff is None


def test_the_comparison_stops_where_the_model_is_undefined():
    model = loads_model("movemo: 1\nname: m\nsignals: {x: [-1, 1]}\nautomata: {A: {initial: a, "
                        "locations: {a: {reward: 1 / x}}}}\n", "m.yaml")
    d = float_diff(model, [{"x": 0.5}, {"x": 0.0}, {"x": 0.5}])
    assert d.checked == 1 and d.stopped is not None and "step 2" in d.stopped


def test_replay_json_table_and_plot_show_it(tmp_path):
    from movemo.cli.replay import print_report

    model = lane()
    rep = replay_to_dir(trace(model, [0.3, BELOW]), model, tmp_path / "out", sim=False)
    facts = json.loads((tmp_path / "out" / "replay.json").read_text())
    s = facts["summary"]["float_diff"]
    assert (s["none"], s["differing"], s["first"], s["steps"]) == (False, 1, 2, [2])
    steps = facts["replay"]["float_diff"]["steps"]
    assert steps[0]["differences"][0]["exact_text"] == str(1 - Fraction(BELOW) * Fraction(20, 9))
    plot = facts["plot"]["float_diff"]
    assert plot["steps"] == [2] and plot["what"] == {"2": ["reward"]} and plot["reward_exact"]["2"] > 0
    assert (tmp_path / "out" / "plot.png").stat().st_size > 0
    out = io.StringIO()
    print_report(rep.facts, out)
    text = out.getvalue()
    assert "reals vs float64 (same float64 inputs): 1 of 2 step(s) differ" in text
    assert "sign" in text
    same = replay_to_dir(trace(model, [0.3, 0.5]), model, tmp_path / "same", sim=False)
    out = io.StringIO()
    print_report(same.facts, out)
    assert "reals vs float64: no difference" in out.getvalue()
    assert same.facts["plot"]["float_diff"] == {"none": True, "differing": 0, "steps": [], "what": {},
                                                "reward_exact": {}, "message": same.facts["summary"]["float_diff"][
                                                    "message"]}


# ---------------------------------------------------------------- generated models
UNDEFINED = (ZeroDivisionError, ValueError, OverflowError)


def _runs(model, inputs):
    """The two reference semantics on the same float64 inputs, independently, up to the
    first step either is undefined at."""
    ex, fl = Interpreter(model, exact=True), Interpreter(model, exact=False)
    out = []
    for sig in inputs:
        try:
            out.append((ex.step(sig), fl.step(sig)))
        except UNDEFINED:
            break
    return out


def _reward_differs(e, f) -> bool:
    return sign(e) != sign(f) or not math.isclose(float(e), f, rel_tol=VALUE_RTOL, abs_tol=0.0)


def check_report(model, inputs) -> set[str]:
    """The report agrees with two independent runs; returns the kinds of difference it names."""
    d = float_diff(model, inputs)
    pairs = _runs(model, inputs)
    assert d.checked == len(pairs)
    named = {s.k: s for s in d.steps}
    prev = {a.name: a.initial for a in model.automata}
    for k, (e, f) in enumerate(pairs, 1):
        locs = [a for a in e.locations if e.locations[a] != f.locations[a]]
        signs = [r for r in e.rewards if sign(e.rewards[r]) != sign(f.rewards[r])]
        # an automaton that took another edge from the same location: a guard decided differently
        fired = [a for a in e.fired if e.fired[a] != f.fired.get(a) and prev[a] != "?"]
        if d.none or k not in named:
            assert not locs and not signs and not fired, (k, locs, signs, fired)
        else:
            for x in named[k].differences:
                if x.what == "location":
                    assert e.locations[x.name] == x.exact != x.float64 == f.locations[x.name]
                elif x.what == "reward":
                    assert x.exact == e.rewards[x.name] and x.float64 == f.rewards[x.name]
                    assert _reward_differs(e.rewards[x.name], f.rewards[x.name])
                elif x.what == "guard":
                    auto, _, edge = x.name.partition("#")
                    source = edge.split(" ")[1].split("->")[0]
                    assert x.exact != x.float64 and prev[auto] == source
                elif x.what == "check":
                    assert (x.name in e.violations) != (x.name in f.violations)
            shown = {(x.what, x.name) for x in named[k].differences}
            assert all(("location", a) in shown for a in locs) and all(("reward", r) in shown for r in signs)
            assert all(any(w == "guard" and n.startswith(a + "#") for w, n in shown) for a in fired), (k, shown)
        prev = {a: e.locations[a] if e.locations[a] == f.locations[a] else "?" for a in e.locations}
    return {x.what for s in d.steps for x in s.differences}


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(spec=model_specs(), seed=st.integers(0, 1000))
def test_report_matches_two_independent_runs_on_generated_models(spec, seed):
    try:
        model = loads_model(spec.yaml(), "fuzz.yaml")
    except MovemoError:  # the generator does not promise a valid model (tests/fuzz covers this)
        return
    for inputs in random_runs(model, 2, 4, seed=seed):
        check_report(model, inputs)


def test_generated_models_do_show_differences():
    """The property above is not vacuous: boundary-aimed runs of seeded generated models
    hit steps where the two semantics differ, and the report names them."""
    kinds: set[str] = set()
    for i in range(40):
        try:
            model = loads_model(generate_model(1200 + i).yaml(), "fuzz.yaml")
        except MovemoError:
            continue
        for inputs in random_runs(model, 2, 4, seed=i):
            kinds |= check_report(model, inputs)
    assert {"guard", "reward", "check"} <= kinds
