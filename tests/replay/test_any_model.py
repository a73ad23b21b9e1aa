"""Replay for any model (issue 11 item 4): arbitrary signal names, vectors, no rewards.

Models are generated (hypothesis): signal names that are and are not simulator
quantities, vector signals of the simulator's shape and of others, int/bool/real
variables, clocks, locations without rewards, every ``reward:`` form. Whatever the
model, replay writes ``replay.json`` and the plot, drives the simulator for the
signals it produces and lists the rest as not simulated.
"""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from movemo.cli import cli
from movemo.errors import ModelError
from movemo.lang.loader import loads_model
from movemo.replay.run import replay_to_dir
from movemo.replay.traces import as_trace_doc
from movemo.sim.mapping import SIM_QUANTITIES, parse_declarations, signal_map
from tests.replay.helpers import make_trace

PNG = b"\x89PNG\r\n\x1a\n"
GIF = b"GIF8"

# (name, shape): simulator names with their shape, with another shape, and others
SIGNALS = [("trackPos", 0), ("speedX", 0), ("angle", 0), ("damage", 0), ("track", 19),
           ("track", 3), ("steer", 0), ("x", 0), ("lateral", 0), ("sig_7", 0), ("v", 2),
           ("Ranges", 4), ("oppAhead", 0)]


@st.composite
def models(draw):
    chosen = draw(st.lists(st.sampled_from(SIGNALS), min_size=0, max_size=4,
                           unique_by=lambda s: s[0]))
    names = st.from_regex(r"[a-z][A-Za-z0-9_]{0,7}", fullmatch=True)  # arbitrary names
    for name in draw(st.lists(names, min_size=0 if chosen else 1, max_size=2)):
        if name not in dict(chosen):
            chosen.append((name, draw(st.sampled_from([0, 0, 2, 19]))))
    sig_lines, refs = [], []
    for name, shape in chosen:
        lo, hi = draw(st.sampled_from([(-1, 1), (0, 40), (-5, 5), (0, 0), (0, 200)]))
        if shape:
            sig_lines.append(f"  {name}: {{shape: {shape}, range: [{lo}, {hi}]}}")
            refs.append((f"{name}[{draw(st.integers(0, shape - 1))}]", lo, hi))
        else:
            sig_lines.append(f"  {name}: [{lo}, {hi}]")
            refs.append((name, lo, hi))
    var_kind = draw(st.sampled_from(["int", "bool", "real", "int_range", "none"]))
    variables = {"int": "n: {type: int, init: 0}", "bool": "n: {type: bool, init: false}",
                 "real": "n: {type: real, init: 0.5}", "int_range": "n: {type: int, init: 0, range: [0, 9]}",
                 "none": ""}[var_kind]
    update = {"int": "n = n + 1", "bool": "n = !n", "real": "n = n * 2", "int_range": "n = min(n + 1, 9)",
              "none": ""}[var_kind]
    clocks = draw(st.booleans())
    n_auto = draw(st.integers(1, 2))
    autos = []
    for a in range(n_auto):
        key, lo, hi = refs[draw(st.integers(0, len(refs) - 1))]
        mid = (lo + hi) / 2
        with_rewards = draw(st.booleans())
        locs = "{l0: {reward: 1}, l1: {reward: -0.5}}" if with_rewards else "{l0: {}, l1: {}}"
        do = [u for u in (update if a == 0 else "", "c = 0" if clocks else "") if u]
        autos.append(f"""  A{a}:
    initial: l0
    locations: {locs}
    edges:
      - {{from: l0, to: l1, when: "{key} > {mid}", do: {json.dumps(do)}}}
      - {{from: l1, to: l0, when: "{key} <= {mid}"}}""")
    reward = draw(st.sampled_from(["", "reward: sum", "reward: {weights: {A0: 2}}",
                                   'reward: "A0.reward - 0.25"']))
    # sometimes a declared mapping: a signal with its own name is a free scalar quantity
    own = [n for n, shape in chosen if shape == 0 and n not in SIM_QUANTITIES]
    free = [q for q, (shape, _, _) in SIM_QUANTITIES.items() if shape == 0 and q not in dict(chosen)]
    declared = {}
    if own and draw(st.booleans()):
        declared[own[0]] = draw(st.sampled_from(free))
    sim_lines = ["simulator:", "  signals:", *[f"    {k}: {v}" for k, v in declared.items()]]
    text = "\n".join(["movemo: 1", "name: gen", "dt: 0.2", "signals:", *sig_lines,
                      *(sim_lines if declared else []),
                      *(["variables:", "  " + variables] if variables else []),
                      *(["clocks: [c]"] if clocks else []), "automata:", *autos, reward])
    try:
        model = loads_model(text, "gen.yaml")
    except ModelError:  # a generated name is reserved or taken (n, c): not a valid model
        assume(False)
    values = [{k: draw(st.sampled_from([lo, hi, (lo + hi) / 2])) for k, lo, hi in
               [(el.key, float(el.lo), float(el.hi)) for el in model.signal_elements]}
              for _ in range(draw(st.integers(1, 3)))]
    return model, values


def _steps(model, values):
    """Per step: scalars as numbers, vectors as lists (SPEC 5)."""
    out = []
    for flat in values:
        step = {}
        for s in model.signals:
            step[s.name] = flat[s.name] if s.shape == 0 else [flat[k] for k in s.keys]
        out.append(step)
    return out


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(models())
def test_signal_map_covers_every_signal_once(generated):
    model, _ = generated
    smap = signal_map(model)
    keys = [el.key for el in model.signal_elements]
    mapped = [k for k, _ in smap.pairs]
    assert sorted(mapped + list(smap.not_simulated)) == sorted(keys)
    assert len({q for _, q in smap.pairs}) == len(smap.pairs)
    declared = {name: q for name, q, _ in model.simulator}
    for s in model.signals:  # the default (same name and shape) or the declaration
        expected = s.name in declared or (s.name in SIM_QUANTITIES
                                          and SIM_QUANTITIES[s.name][0] == s.shape)
        assert all((k in mapped) == expected for k in s.keys), (s.name, s.shape)
        if s.name in declared:
            assert smap.quantity(s.name) == declared[s.name]


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                   HealthCheck.function_scoped_fixture])
@given(models())
def test_replay_writes_json_and_plot_for_any_model(tmp_path_factory, generated):
    pytest.importorskip("highway_env")
    model, values = generated
    doc = as_trace_doc(make_trace(model, "A[] reward >= -100", _steps(model, values)), model)
    out = tmp_path_factory.mktemp("r")
    rep = replay_to_dir(doc, model, out, render=False)
    assert (out / "plot.png").read_bytes()[:8] == PNG
    facts = json.loads((out / "replay.json").read_text())
    assert facts["summary"]["status"] == "not-reproduced"  # the query holds on every step
    sim = facts["summary"]["sim"]
    smap = signal_map(model)
    assert sim["not_simulated"] == list(smap.not_simulated)
    if smap.empty:
        assert "none of model gen's signals" in sim["skipped"] and rep.sim is None
    else:
        assert "skipped" not in sim and sim["mapping"] == dict(smap.pairs)
        assert set(facts["sim"]["steps"][0]["achieved"]) == {k for k, _ in smap.pairs}
        # the replay on the simulator's signals ran the whole trace
        assert len(facts["sim"]["replay"]["steps"]) == len(values)


PARTIAL = """
movemo: 1
name: partial
dt: 0.2
signals: {trackPos: [-2, 2], lateral: [-1, 1], v: {shape: 3, range: [0, 10]}}
variables: {b: {type: bool, init: false}}
clocks: [c]
automata:
  A:
    initial: on
    locations: {on: {}, off: {}}
    edges:
      - {from: on, to: off, when: "abs(trackPos) > 1 && v[1] >= 0", do: ["b = true"]}
      - {from: off, to: on, when: "abs(trackPos) <= 1", do: ["c = 0"]}
"""


def test_partly_simulated_model_gets_gif_plot_and_the_rest_listed(tmp_path):
    pytest.importorskip("highway_env")
    model = loads_model(PARTIAL, "partial.yaml")
    steps = [{"trackPos": 0.2, "lateral": 0.0, "v": [1, 2, 3]},
             {"trackPos": 1.5, "lateral": 0.5, "v": [1, 2, 3]}]
    doc = as_trace_doc(make_trace(model, "A[] A.on", steps), model)
    rep = replay_to_dir(doc, model, tmp_path)
    assert (tmp_path / "replay.gif").read_bytes()[:4] == GIF
    assert (tmp_path / "plot.png").read_bytes()[:8] == PNG
    s = rep.facts["summary"]
    assert s["status"] == "reproduced" and s["sim"]["shows_hit"]
    assert s["sim"]["not_simulated"] == ["lateral", "v[0]", "v[1]", "v[2]"]
    assert s["sim"]["mapping"] == {"trackPos": "trackPos"}
    assert not s["sim"]["all_signals_matched"] and s["sim"]["unmatched"] == {}
    assert any("not produced by the simulator" in n for n in rep.facts["sim"]["notes"])
    # the plot draws the simulator's values only for what it produced
    assert set(rep.facts["plot"]["sim_signals"]) <= {"trackPos"}


def test_declared_mapping_drives_a_renamed_signal(tmp_path):
    pytest.importorskip("highway_env")
    model = loads_model(PARTIAL, "partial.yaml")
    steps = [{"trackPos": 0.0, "lateral": 0.25, "v": [0, 0, 0]}]
    doc = as_trace_doc(make_trace(model, "A[] A.on", steps), model)
    smap = signal_map(model, parse_declarations(["lateral=angle", "v=none", "trackPos=none"]))
    assert smap.pairs == (("lateral", "angle"),)
    rep = replay_to_dir(doc, model, tmp_path, render=False, smap=smap)
    achieved = rep.facts["sim"]["steps"][0]["achieved"]
    assert achieved == {"lateral": pytest.approx(0.25, abs=1e-6)}


def test_model_with_no_simulator_signal_gets_plot_and_a_clear_note(tmp_path):
    model = loads_model(PARTIAL.replace("trackPos", "tp"), "nosim.yaml")
    doc = as_trace_doc(make_trace(model, "A[] A.on", [{"tp": 1.5, "lateral": 0, "v": [0, 0, 0]}]), model)
    rep = replay_to_dir(doc, model, tmp_path)
    assert (tmp_path / "plot.png").read_bytes()[:8] == PNG and not (tmp_path / "replay.gif").exists()
    assert "simulator: signals:" in rep.facts["summary"]["sim"]["skipped"]
    assert rep.facts["summary"]["reproduced"]


@pytest.mark.parametrize("decl, message", [
    ("lateral=wheelSpin", "unknown simulator quantity 'wheelSpin'"),
    ("v=trackPos", "'v' is a vector of 3 but 'trackPos' is a scalar"),
    ("lateral=track", "is a scalar but 'track' is a vector of 19"),
    ("lateral=track[19]", "track has no element 19"),
    ("nothere=angle", "'nothere' is not a signal of model partial"),
    ("lateral=trackPos", "'trackPos' and 'lateral' are both mapped"),
    ("lateral", "expected MODEL_SIGNAL=QUANTITY"),
])
def test_bad_declarations_are_model_errors(decl, message):
    model = loads_model(PARTIAL, "partial.yaml")
    with pytest.raises(ModelError) as e:
        signal_map(model, parse_declarations([decl]))
    assert message in str(e.value)


def test_element_declarations_map_vector_elements_to_scalars():
    model = loads_model(PARTIAL, "partial.yaml")
    smap = signal_map(model, parse_declarations(["v[1]=track[9]", "v[2]=speedX"]))
    assert smap.pairs == (("trackPos", "trackPos"), ("v[1]", "track[9]"), ("v[2]", "speedX"))
    assert smap.not_simulated == ("lateral", "v[0]")


def test_cli_bad_sim_signal_is_exit_2(tmp_path):
    (tmp_path / "m.yaml").write_text(PARTIAL)
    model = loads_model(PARTIAL, "partial.yaml")
    trace = make_trace(model, "A[] A.on", [{"trackPos": 0, "lateral": 0, "v": [0, 0, 0]}])
    (tmp_path / "t.json").write_text(json.dumps(trace))
    r = CliRunner().invoke(cli, ["replay", str(tmp_path / "t.json"), "--model", str(tmp_path / "m.yaml"),
                                 "--sim-signal", "lateral=nope", "-o", str(tmp_path / "o")])
    assert r.exit_code == 2 and "unknown simulator quantity" in r.output, r.output


def test_model_file_declares_its_mapping():
    text = PARTIAL.replace("automata:", "simulator:\n  signals: {lateral: angle, trackPos: null}\nautomata:")
    smap = signal_map(loads_model(text, "decl.yaml"))
    assert smap.pairs == (("lateral", "angle"),)
    assert smap.not_simulated == ("trackPos", "v[0]", "v[1]", "v[2]")
    # the caller's declarations win over the model's
    smap = signal_map(loads_model(text, "decl.yaml"), parse_declarations(["trackPos=trackPos"]))
    assert smap.pairs == (("trackPos", "trackPos"), ("lateral", "angle"))


@pytest.mark.parametrize("block, message, line", [
    ("simulator:\n  signals: {lateral: wheelSpin}", "unknown simulator quantity 'wheelSpin'", 16),
    ("simulator:\n  signals: {v: speedX}", "'v' is a vector of 3", 16),
    ("simulator:\n  maps: {}", "unknown key 'maps' in simulator", 16),
    ("simulator:\n  signals: {lateral: 3}", "must be a name", 16),
])
def test_bad_model_declarations_are_located(block, message, line):
    text = PARTIAL.rstrip() + "\n" + block + "\n"
    with pytest.raises(ModelError) as e:
        signal_map(loads_model(text, "decl.yaml"))
    assert message in str(e.value) and str(e.value).startswith(f"decl.yaml:{line}:"), str(e.value)


def test_long_traces_are_bounded_in_the_simulator(tmp_path, monkeypatch):
    pytest.importorskip("highway_env")
    import movemo.replay.sim as sim

    monkeypatch.setattr(sim, "MAX_SIM_STEPS", 5)
    monkeypatch.setattr(sim, "MAX_FRAMES", 2)
    model = loads_model(PARTIAL, "partial.yaml")
    steps = [{"trackPos": 0.1 * k, "lateral": 0, "v": [0, 0, 0]} for k in range(4)]
    steps.append({"trackPos": 1.5, "lateral": 0, "v": [0, 0, 0]})  # the hit: step 5
    rep = replay_to_dir(as_trace_doc(make_trace(model, "A[] A.on", steps), model), model, tmp_path / "a")
    assert rep.facts["summary"]["sim"]["hit_step"] == 5
    assert any("the GIF shows steps 4..5 of 5" in n for n in rep.facts["sim"]["notes"])
    assert (tmp_path / "a" / "replay.gif").read_bytes()[:4] == GIF
    steps.append(steps[0])
    rep = replay_to_dir(as_trace_doc(make_trace(model, "A[] A.on", steps), model), model, tmp_path / "b")
    assert "at most 5" in rep.facts["summary"]["sim"]["skipped"]
    assert (tmp_path / "b" / "plot.png").exists() and rep.facts["summary"]["reproduced"]


def test_falsify_drives_a_model_with_its_own_signal_names():
    pytest.importorskip("highway_env")
    from movemo.lang.properties import parse_property
    from movemo.replay.falsify import FalsifyOptions, falsify

    text = PARTIAL.replace("trackPos", "lat").replace(", lateral: [-1, 1], v: {shape: 3, range: [0, 10]}",
                                                      "")
    text = text.replace(" && v[1] >= 0", "").replace(
        "automata:", "simulator: {signals: {lat: trackPos}}\nautomata:")
    model = loads_model(text, "own.yaml")
    trace = as_trace_doc(make_trace(model, "A[] A.on", [{"lat": 0.5}]), model)
    rep = falsify(model, [parse_property("E<> A.on", model)], FalsifyOptions(episodes=1, steps=3),
                  traces=[trace])
    assert rep.steps_driven >= 1 and rep.properties[0].episodes_hit == 1
    assert rep.starts[0]["trackPos"] == pytest.approx(0.5, abs=0.11)  # perturbed by <= 0.1


def test_simulator_values_outside_the_model_range_are_notes_not_warnings(tmp_path, recwarn):
    pytest.importorskip("highway_env")
    model = loads_model(PARTIAL.replace("trackPos: [-2, 2]", "trackPos: [-2, 2], damage: [0, 0]"),
                        "partial.yaml")
    # off the road the adapter's damage counter adds a point: 1, outside the model's [0, 0]
    steps = [{"trackPos": 1.5, "damage": 0, "lateral": 0, "v": [0, 0, 0]}]
    rep = replay_to_dir(as_trace_doc(make_trace(model, "A[] A.on", steps), model), model, tmp_path,
                        render=False)
    assert not [w for w in recwarn if "outside its declared range" in str(w.message)]
    assert [u["achieved"] for u in rep.facts["sim"]["unmatched"]] == [1.0]
    assert any("damage" in n and "outside its declared range" in n for n in rep.facts["sim"]["notes"])


GROWTH = """\
movemo: 1
name: growth
dt: 1
signals:
  x: [0, 1]
variables:
  n: {type: int, init: 1}
clocks: [c]
automata:
  A:
    initial: l0
    locations:
      l0: {reward: "x"}
    edges:
      - {from: l0, to: l0, do: ["n = n * 1000000"]}
reward: sum
"""


def test_replay_of_a_value_past_float64_writes_its_json_and_plot(tmp_path):
    """An int variable times 10^6 at every step passes float64's largest at step 52 of a
    60-step counterexample (fuzz seed 14000673, ``n0 = n0 * 100``): the replay raised
    OverflowError converting the exact value for replay.json; it is ``"inf"`` there now,
    and the float run's departure from the exact one is reported, not a crash."""
    (tmp_path / "m.yaml").write_text(GROWTH)
    (tmp_path / "q.q").write_text("A[] c < 60\n")
    v = CliRunner().invoke(cli, ["verify", str(tmp_path / "m.yaml"), str(tmp_path / "q.q"), "--json",
                                 "--no-sanity", "--jobs", "1"])
    assert v.exit_code == 1, v.output
    res = json.loads(v.output)["results"][0]
    assert res["verdict"] == "violated" and len(res["trace"]["steps"]) == 60
    (tmp_path / "t.json").write_text(json.dumps(res["trace"]))
    r = CliRunner().invoke(cli, ["replay", str(tmp_path / "t.json"), "--model", str(tmp_path / "m.yaml"),
                                 "--no-sim", "--out", str(tmp_path / "out")])
    assert r.exit_code == 0, r.output
    doc = json.loads((tmp_path / "out" / "replay.json").read_text())
    assert doc["summary"]["status"] == "reproduced"
    assert (tmp_path / "out" / "plot.png").read_bytes().startswith(PNG)
    last = doc["replay"]["steps"][-1]
    assert last["exact"]["variables"]["n"] == "inf"
    assert last["trace"]["variables"]["n"] == 10 ** 360  # the trace keeps it exact
