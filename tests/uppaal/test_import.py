"""Importing realistic UPPAAL files: structure, semantics on hand-computed traces, queries."""

from fractions import Fraction
from pathlib import Path

import pytest

from movemo.errors import ModelError
from movemo.lang.loader import loads_model
from movemo.lang.properties import loads_properties
from movemo.semantics import Interpreter
from movemo.uppaal.importer import import_uppaal, imports_uppaal
from movemo.uppaal.mapping import Mapping

FIX = Path(__file__).resolve().parent / "fixtures"


@pytest.fixture(scope="module")
def fig1():
    return import_uppaal(FIX / "fig1_clock.xml")


@pytest.fixture(scope="module")
def driving():
    return import_uppaal(FIX / "driving.xml")


def test_fig1_structure(fig1):
    m = fig1.model
    assert [(s.name, s.lo, s.hi) for s in m.signals] == [("x", 0, 40)]   # from select i : int[0, 40]
    assert m.dt == 1                                                     # the environment's period t == 1
    assert m.clocks == ("stay",)                                         # t (the environment's) is dropped
    a = m.automaton("Reward")
    assert a.location_names == ("low", "high") and a.initial == "low" and len(a.edges) == 4
    assert {v.name for v in m.variables} == {"reward_v", "shaped"}       # `reward` is reserved in movemo
    assert any("environment" in n for n in fig1.notes)
    assert any("reward_v" in n for n in fig1.notes)
    # the generated YAML is a valid model on its own
    assert loads_model(fig1.yaml).automaton("Reward").location_names == ("low", "high")


def test_fig1_trace_with_function_and_clock(fig1):
    it = Interpreter(fig1.model)
    # x, location, reward (the paper's +1/-1), shaped = rewardFor(x, stay)
    rows = [(25, "high", -1, -1.0),   # x > 20: to high, stay = 0, rewardFor = -1
            (10, "low", 1, 1.0),      # back to low: stay = 0, 1 - 0/10
            (5, "low", 1, 0.9),       # stays: stay = 1 (dt 1), 1 - 1/10
            (20, "low", 1, 0.8)]      # boundary 20 <= 20, stay = 2
    for x, loc, r, shaped in rows:
        res = it.step({"x": x})
        assert res.locations["Reward"] == loc
        assert res.rewards["Reward"] == r
        assert res.variables["shaped"] == pytest.approx(shaped)
    for _ in range(12):               # stay reaches 14: 1 - 14/10 < 0 -> the function returns 0
        res = it.step({"x": 0})
    assert res.variables["shaped"] == 0


def test_fig1_queries(fig1):
    props = loads_properties(fig1.properties, fig1.model)
    assert [p.kind for p in props] == ["A[]", "A[]"]
    assert props[0].text == "A[] Reward.reward == 1 || Reward.reward == (-1)"  # reward is Reward's reward
    assert props[1].description == "Above 20 the reward is negative."


def test_driving_structure(driving):
    m = driving.model
    assert {s.name: (s.lo, s.hi) for s in m.signals} == {"speedX": (-20, 300),
                                                         "trackPos": (Fraction(-3, 2), Fraction(3, 2))}
    assert m.dt == Fraction(1, 5) and m.clocks == ("slowTime",)         # slowTime = slowTime + 0.2
    assert len(m.assumptions) == 2 and "prev(speedX)" in m.assumption_texts[0]
    assert m.reward_kind == "expression"                                 # total = r_TrackPos + 0.5 * r_Speed
    assert [a.name for a in m.automata] == ["TrackPos", "Speed"]
    assert {v.name for v in m.variables} >= {"r_TrackPos", "r_Speed", "offRoad", "visits"}


def test_driving_trace(driving):
    it = Interpreter(driving.model)
    res = it.step({"speedX": 100, "trackPos": 0})
    assert res.rewards == {"TrackPos": 1, "Speed": 1, "reward": 1.5}
    res = it.step({"speedX": 95, "trackPos": 0.8})                       # edge band: 1 - 0.8; speed 1 - 5/10
    assert res.locations == {"TrackPos": "Edge", "Speed": "Moving"}
    assert res.rewards["TrackPos"] == pytest.approx(0.2) and res.rewards["Speed"] == pytest.approx(0.5)
    assert res.variables["visits"] == 1
    res = it.step({"speedX": 30, "trackPos": -1.2})                      # off road: -1; err 70 -> max(-1, -1.2)
    assert res.variables["offRoad"] is True and res.rewards["TrackPos"] == -1 and res.rewards["Speed"] == -1
    assert res.violations == ()
    res = it.step({"speedX": 0, "trackPos": 0})
    assert res.locations["Speed"] == "Slow" and res.rewards["Speed"] == pytest.approx(-0.1)
    locs = [it.step({"speedX": 0, "trackPos": 0}).locations["Speed"] for _ in range(8)]
    # slowTime: 0 on entering Slow, + 0.2 per step; Stuck once slowTime > 1.5, i.e. at 1.6 (8th step)
    assert locs == ["Slow"] * 7 + ["Stuck"]


def test_driving_assumption_checked(driving):
    it = Interpreter(driving.model)
    it.step({"speedX": 0, "trackPos": 0})
    assert it.step({"speedX": 100, "trackPos": 0}).violations  # speedX - prev(speedX) <= 50 broken


def test_driving_queries_env_location_is_dropped(driving):
    props = loads_properties(driving.properties, driving.model)
    assert props[0].text == "A[] reward >= (-1.5) && reward <= 1.5"  # Env.Idle imply ... -> the body
    assert props[1].text == "E<> Speed.Stuck"


def test_mapping_signal_and_reward(tmp_path):
    mp = Mapping(signals={"x": (Fraction(0), Fraction(50))}, rewards={"Reward": "shaped"}, reward="sum")
    r = import_uppaal(FIX / "fig1_clock.xml", mapping=mp)
    assert r.model.signal("x").hi == 50
    it = Interpreter(r.model)
    assert it.step({"x": 45}).rewards["Reward"] == -1.0
    assert it.step({"x": 0}).rewards["Reward"] == 1.0


def test_query_file_replaces_embedded(tmp_path):
    q = tmp_path / "f.q"
    q.write_text("/* only this one */\nE<> Reward.high\n")
    r = import_uppaal(FIX / "fig1_clock.xml", q)
    props = loads_properties(r.properties, r.model)
    assert [p.text for p in props] == ["E<> Reward.high"] and props[0].description == "only this one"
    assert any("ignored" in n for n in r.notes)


def test_overlapping_guards_warned():
    from movemo.uppaal.importer import imports_uppaal

    text = (FIX / "fig1_clock.xml").read_text().replace(
        '<label kind="guard" x="-220" y="60">x &lt;= limit</label>',
        '<label kind="guard" x="-220" y="60">x &lt;= 30</label>')
    r = imports_uppaal(text, "over.xml")
    warn = [n for n in r.notes if n.startswith("warning: Reward.low")]
    assert len(warn) == 1 and "can both be enabled" in warn[0] and "x = " in warn[0], r.notes
    x = float(warn[0].split("x = ")[1].split(")")[0].split(",")[0])
    assert 20 < x <= 30                                   # Z3's witness enables both guards
    assert not any(n.startswith("warning") for n in import_uppaal(FIX / "fig1_clock.xml").notes)


def test_template_parameters_instantiated():
    mp = Mapping(rewards={"Left": "r", "Right": "r"})
    r = import_uppaal(FIX / "opponents.xml", mapping=mp)
    m = r.model
    assert {s.name: (s.lo, s.hi) for s in m.signals} == {"oppLeft": (0, 200), "oppRight": (0, 200)}
    assert [v.name for v in m.variables] == ["r", "Right_r"]          # the template-local r, once per process
    assert any("Right.r is called Right_r" in n for n in r.notes)
    it = Interpreter(m)
    res = it.step({"oppLeft": 2, "oppRight": 3})                      # close = 4 on the left, 6 on the right
    assert res.locations == {"Left": "Busy", "Right": "Busy"}
    assert res.rewards["Left"] == -0.5 and res.rewards["Right"] == -0.5
    res = it.step({"oppLeft": 5, "oppRight": 5})
    assert res.locations == {"Left": "Free", "Right": "Busy"} and res.rewards["reward"] == pytest.approx(-1 / 6)


def test_template_parameters_missing_arguments():
    from movemo.errors import ModelError
    from movemo.uppaal.importer import imports_uppaal

    text = (FIX / "opponents.xml").read_text().replace("Right = SideT(oppRight, 6, tick);\n", "").replace(
        "system Env, Left, Right;", "system Env, Left, SideT;")
    with pytest.raises(ModelError, match=r"opponents.xml:\d+:\d+: process SideT: template SideT takes 3 parameter"):
        imports_uppaal(text, "opponents.xml")


def test_instantiation_element_of_older_files():
    from movemo.uppaal.importer import imports_uppaal

    text = (FIX / "fig1_clock.xml").read_text().replace(
        "<system>Reward = RewardT();\nEnvironment = EnvT();\n",
        "<instantiation>Reward = RewardT();\nEnvironment = EnvT();</instantiation>\n<system>")
    r = imports_uppaal(text, "old.xml")
    assert [a.name for a in r.model.automata] == ["Reward"] and r.model.dt == 1


def test_mapping_reward_for_unknown_process():
    from movemo.errors import ModelError

    with pytest.raises(ModelError, match="'Nobody', which is not a reward automaton"):
        import_uppaal(FIX / "fig1_clock.xml", mapping=Mapping(rewards={"Nobody": "1"}, file="map.yaml"))


@pytest.mark.parametrize("select, value, rng", [
    ("i : int[0, 40]", "i", (0, 40)),
    ("i : int[0, 40]", "fmax(2.0, fmin(30.0, 0.5 * i + 1))", (2, 21)),
    ("i : int[-4, 40]", "3 - i / 4", (-7, 4)),
    ("i : int[0, 40], j : int[-2, 2]", "i + j", (-2, 42)),      # each select value read once: exact
])
def test_sampled_signal_range(select, value, rng):
    """A signal's range is the exact range of its sampling expression over the select values."""
    base = (FIX / "fig1_clock.xml").read_text()
    xml = base.replace("i : int[0, 40]", select, 1).replace("x = i, t = 0", f"x = {value}, t = 0", 1)
    assert [(s.name, s.lo, s.hi) for s in imports_uppaal(xml, "m.xml").model.signals] == [("x", *rng)]


@pytest.mark.parametrize("value", ["i * i", "i - i", "cos(i)"])
def test_sampled_signal_range_refused(value):
    """Where interval arithmetic would not be exact the range is asked for."""
    xml = (FIX / "fig1_clock.xml").read_text().replace("x = i, t = 0", f"x = {value}, t = 0", 1)
    with pytest.raises(ModelError, match="give its range in the mapping file"):
        imports_uppaal(xml, "m.xml")


def test_location_invariant_becomes_a_checked_invariant():
    text = (FIX / "fig1_clock.xml").read_text().replace(
        '<name x="126" y="-34">high</name>',
        '<name x="126" y="-34">high</name><label kind="invariant" x="0" y="0">stay &lt;= 100</label>', 1)
    r = imports_uppaal(text, "inv.xml")
    inv = loads_model(r.yaml).automaton("Reward").location("high").invariant
    assert inv == r.model.automaton("Reward").location("high").invariant and inv is not None
    assert r.model.automaton("Reward").location("low").invariant is None
    assert any("invariant of Reward.high" in n and "as a property" in n for n in r.notes), r.notes


def test_mapping_rewards_per_location():
    mp = Mapping(rewards={"Reward": {"high": "-7", "low": "shaped"}})
    r = import_uppaal(FIX / "fig1_clock.xml", mapping=mp)
    it = Interpreter(r.model)
    high = it.step({"x": 30})                                    # x > limit: high, shaped = -1
    assert (high.locations["Reward"], high.rewards["Reward"], high.variables["shaped"]) == ("high", -7, -1)
    low = it.step({"x": 0})
    assert low.locations["Reward"] == "low" and low.rewards["Reward"] == low.variables["shaped"] == 1
    with pytest.raises(ModelError, match="unknown locations of Reward: nowhere"):
        import_uppaal(FIX / "fig1_clock.xml", mapping=Mapping(rewards={"Reward": {"nowhere": "1"}}))
