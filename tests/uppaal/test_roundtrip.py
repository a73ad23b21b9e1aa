"""export -> import gives a model with the same semantics (same random signals, same steps)."""

import random
from fractions import Fraction
from pathlib import Path

import pytest

from movemo import load_model
from movemo.lang.build import ModelBuilder
from movemo.lang.properties import load_properties, loads_properties
from movemo.semantics import Interpreter
from movemo.uppaal.exporter import DOCTYPE, export_model
from movemo.uppaal.importer import import_uppaal, imports_uppaal
from movemo.uppaal.xmltree import parse_xml

ROOT = Path(__file__).resolve().parents[2]
FIX = Path(__file__).resolve().parent / "fixtures"


def _builder_model():
    """Every construct the exporter has to encode: prev, At in guards, Auto.reward, int/bool
    variables, clamp/min/max on ints and reals, powers, ite, invariants, weights, an assumption."""
    b = ModelBuilder("features", dt=Fraction(1, 4))
    b.constant("lim", Fraction(3, 2))
    b.signal("x", -2, 2)
    b.signal("v", 0, 1, shape=3)
    b.assume("x - prev(x) <= 3")
    b.variable("n", "int", 0, range=(0, 5))
    b.variable("flag", "bool", False)
    b.variable("acc", "real", 0)
    b.clock("c")
    a = b.automaton("Gate", "lo")
    a.location("lo", reward="x ** 2 - 1 / 3")
    a.location("hi", reward="clamp(x, -1, lim) + min(n, 2)", invariant="n <= 5")
    a.edge("lo", "hi", when="x > prev(x) && v[1] > 0.5", do=["n = min(n + 1, 5)", "c = 0"])
    a.edge("lo", "lo", when="c > 1", do=["flag = !flag"])
    a.edge("hi", "lo", when="x < 0 || n >= 4", do=["n = max(n - 2, 0)"])
    bb = b.automaton("Follow", "wait")
    bb.location("wait", reward="Gate.reward / 2")
    bb.location("go", reward="ite(flag, 1, -1) + acc")
    bb.edge("wait", "go", when="Gate.hi && x > 0", do=["acc = acc + sum(v[0:3]) / 3"])
    bb.edge("go", "wait", when="Gate.lo || abs(x) < 0.1")
    b.reward_weights({"Gate": 2, "Follow": Fraction(1, 2)})
    return b.build()


def _signals(model, rng, grid_steps=None):
    """Random signals: uniform, on the export grid, or exactly at a range end."""
    out = {}
    for el in model.signal_elements:
        lo, hi = float(el.lo), float(el.hi)
        r = rng.random()
        if r < 0.15:
            out[el.key] = lo if r < 0.075 else hi
        elif grid_steps and r < 0.6:
            step = float(grid_steps[el.name])
            out[el.key] = min(hi, max(lo, step * rng.randint(int(lo // step), int(-(-hi // step)))))
        else:
            out[el.key] = rng.uniform(lo, hi)
    if "damage" in out:  # keep the TORCS assumption damage >= prev(damage) mostly true
        out["damage"] = _signals.damage = max(getattr(_signals, "damage", 0.0), out["damage"] * 0.001 +
                                              getattr(_signals, "damage", 0.0))
        if out["damage"] > 10000:
            out["damage"] = _signals.damage = 10000.0
    return out


def _kinds(violations) -> list[str]:
    return [v.split(":")[0].split(" ")[0] for v in violations if not v.startswith("invariant")]


def assert_same_semantics(original, imported, steps=400, seed=0, grid=None, reward_vars=True):
    a, b = Interpreter(original), Interpreter(imported)
    rng = random.Random(seed)
    _signals.damage = 0.0
    for k in range(steps):
        sig = _signals(original, rng, grid)
        ra, rb = a.step(sig), b.step(sig)
        assert ra.locations == rb.locations, (k, sig)
        assert ra.rewards["reward"] == rb.rewards["reward"], (k, sig, ra.rewards, rb.rewards)
        # same broken assumptions and ranges (texts differ: the import parenthesises; invariants
        # become queries in UPPAAL, so the imported model has none)
        assert _kinds(ra.violations) == _kinds(rb.violations), (k, ra.violations, rb.violations)
        for auto in ra.rewards:
            if auto != "reward" and reward_vars:
                assert ra.rewards[auto] == rb.rewards[auto], (k, auto, sig)
        for v, val in ra.variables.items():
            assert rb.variables[v] == val, (k, v)
        for c, val in ra.clocks.items():
            assert rb.clocks[c] == val, (k, c)


def _roundtrip(model, props=(), steps=None):
    res = export_model(model, props, steps)
    back = imports_uppaal(res.xml, f"{model.name}.xml")
    return res, back


@pytest.mark.parametrize("name", ["fig1", "torcs"])
def test_shipped_models_roundtrip(name):
    path = ROOT / "models" / f"{name}.yaml"
    if not path.exists():
        pytest.skip(f"{path} not written yet")
    m = load_model(path)
    qfile = ROOT / "properties" / f"{name}.q"
    props = load_properties(qfile, m) if qfile.exists() else ()
    res, back = _roundtrip(m, props)
    # fig1 has integers only (int network: UPPAAL's symbolic verifier can check it); torcs has reals
    assert res.integral == (name == "fig1")
    assert ("int[0, 40] x = 0;" in res.xml) == (name == "fig1")
    assert [a.name for a in back.model.automata] == [a.name for a in m.automata]
    shapes = {(s.name, s.lo, s.hi, s.shape) for s in m.signals}
    assert {(s.name, s.lo, s.hi, s.shape) for s in back.model.signals} == shapes
    assert back.model.dt == m.dt and back.model.clocks == m.clocks
    assert_same_semantics(m, back.model, steps=300, grid=dict(res.steps))
    # the queries survive (Environment.Idle imply ... comes back as the body)
    back_props = loads_properties(back.properties, back.model)
    assert [p.kind for p in back_props] == [p.kind for p in props]


def test_builder_model_roundtrip():
    m = _builder_model()
    res, back = _roundtrip(m, steps={"*": Fraction(1, 2)})
    assert res.stages == (("Gate",), ("Follow",))  # Follow's guards read A's location: a second broadcast
    assert any(a.startswith("(((x - prev(x))") or "prev(x)" in a for a in back.model.assumption_texts)
    assert_same_semantics(m, back.model, steps=600, seed=3, grid=dict(res.steps))


def test_import_export_import_fixture():
    first = import_uppaal(FIX / "driving.xml")
    res, back = _roundtrip(first.model)
    assert_same_semantics(first.model, back.model, steps=400, seed=5, grid=dict(res.steps))


def test_export_is_wellformed_uppaal_xml():
    res = export_model(_builder_model())
    assert res.xml.splitlines()[1] == DOCTYPE
    root = parse_xml(res.xml, "x.xml")
    assert root.tag == "nta"
    names = [t.find("name").text for t in root.findall("template")]
    assert names == ["Environment", "Gate", "Follow"]
    for t in root.findall("template"):
        ids = {l.attrib["id"] for l in t.findall("location")}
        assert all("x" in l.attrib and "y" in l.attrib for l in t.findall("location"))
        assert t.find("init").attrib["ref"] in ids
        for tr in t.findall("transition"):
            assert tr.find("source").attrib["ref"] in ids and tr.find("target").attrib["ref"] in ids
    a = next(t for t in root.findall("template") if t.find("name").text == "Gate")
    syncs = {l.text for tr in a.findall("transition") for l in tr.findall("label")
             if l.attrib["kind"] == "synchronisation"}
    assert syncs == {"event?"}
    env = root.findall("template")[0]
    selects = [l.text for tr in env.findall("transition") for l in tr.findall("label") if l.attrib["kind"] == "select"]
    assert "i_x : int[-20, 20]" in selects[0]  # x in [-2, 2], default step 0.1 (~100 points at most)
    assert root.find("system").text.strip() == "system Environment, Gate, Follow;"


def test_priority_encoded_as_negated_guards():
    res = export_model(load_model(ROOT / "models" / "fig1.yaml")) if (ROOT / "models" / "fig1.yaml").exists() \
        else pytest.skip("fig1 not written yet")
    assert "(x &lt;= 20) &amp;&amp; !(x &gt; 20)" in res.xml   # the second edge excludes the first
    assert "!(x &gt; 20) &amp;&amp; !(x &lt;= 20)" in res.xml  # the stay edge keeps the reward up to date


def test_queries_file():
    m = _builder_model()
    from movemo.lang.properties import parse_property
    p = parse_property("A[] Gate.hi imply reward > -10", m)
    res = export_model(m, [p])
    lines = [l for l in res.queries.splitlines() if not l.startswith("/*")]
    assert lines[0] == "A[] Environment.Idle imply (Gate.hi imply (reward > -10))"
    assert lines[1].startswith("A[] (Environment.Idle && Gate.hi) imply")  # the location invariant


def test_reward_reading_a_later_automaton_is_set_after_the_last_stage():
    b = ModelBuilder("order")
    b.signal("x", 0, 1)
    first = b.automaton("First", "s")
    first.location("s", reward="Second.reward")
    second = b.automaton("Second", "t")
    second.location("t", reward="x")
    m = b.build()
    res, back = _roundtrip(m)
    assert "r_First = r_Second" in res.xml  # the environment computes it (SPEC 3.4)
    assert_same_semantics(m, back.model, steps=50, grid=dict(res.steps))


def _clock_model(reader_reward: bool):
    b = ModelBuilder("clocks")
    b.signal("x", 0, 1)
    b.clock("c0")
    if reader_reward:  # FZ-2: an earlier automaton's reward reads a clock a later one writes
        a0 = b.automaton("A0", "l0")
        a0.location("l0", reward="c0")
        a1 = b.automaton("A1", "l0")
        a1.location("l0")
        a1.edge("l0", "l0", do=["c0 = c0 - 0.1"])
    else:  # FZ-1: A0 resets c0 every step, A1's guard reads it in the same step
        a0 = b.automaton("A0", "l0")
        a0.location("l0")
        a0.edge("l0", "l0", do=["c0 = 0"])
        a1 = b.automaton("A1", "l0")
        a1.location("l0")
        a1.location("l1", reward="1")
        a1.edge("l0", "l1", when="c0 > 0.5")
    return b.build()


def test_clock_written_earlier_in_the_step_starts_a_new_stage():
    m = _clock_model(reader_reward=False)
    res, back = _roundtrip(m)
    assert res.stages == (("A0",), ("A1",))  # the clock write counts like a variable's
    assert_same_semantics(m, back.model, steps=50, grid=dict(res.steps))


def test_reward_reading_a_clock_a_later_automaton_writes_keeps_its_value():
    m = _clock_model(reader_reward=True)  # FZ-2: A0.reward is c0 after A1's update
    res, back = _roundtrip(m)
    assert_same_semantics(m, back.model, steps=50, grid=dict(res.steps))


def test_integral_export_of_a_reward_reading_a_signal_imports_back():
    # I-1: the int-only network declares `int r_A0`, assigned from the int signal u; movemo's
    # signals are reals, so the import widens r_A0 to a real variable (with a note)
    b = ModelBuilder("g")
    b.signal("u", 0, 6)
    a = b.automaton("A0", "l0")
    a.location("l0", reward="2 * u + 1")
    a.edge("l0", "l0", when="u < 3")
    m = b.build()
    res, back = _roundtrip(m, steps={"*": Fraction(1)})
    assert res.integral
    assert back.model.variable("r_A0").type == "real"
    assert any("become real variables" in n and "r_A0" in n for n in back.notes)  # noted
    assert_same_semantics(m, back.model, steps=60, grid=dict(res.steps))


def test_uppaal_reserved_names_renamed():
    b = ModelBuilder("names")
    b.signal("select", 0, 1)
    a = b.automaton("E", "s")
    a.location("s", reward="select")
    m = b.build()
    res = export_model(m)
    assert "double select_ = 0.0;" in res.xml and "<name x=\"5\" y=\"5\">E_</name>" in res.xml
    assert any("select is called select_" in n for n in res.notes)
    back = imports_uppaal(res.xml, "n.xml").model  # the UPPAAL names stay (a known limit of the round trip)
    assert [s.name for s in back.signals] == ["select_"] and [a.name for a in back.automata] == ["E_"]
    it = Interpreter(back)
    assert it.step({"select_": 0.25}).rewards["reward"] == 0.25


SEED_8000114 = """movemo: 1
name: fuzz
signals:
  s0: [-0.44999999999999999999, 0.45]
variables:
  n1: {type: int, init: -1}
  n2: {type: int, init: -1}
  n3: {type: int, init: 1}
functions:
  "f0": "s0"
  "g0(a, b)": "a"
automata:
  A1:
    initial: l0
    locations:
      l0: {reward: "(A3.l2 ? f0 : sin(n2))"}
    edges:
      - {from: l0, to: l0, do: ["n3 = n2"]}
  A2:
    initial: l0
    locations:
      l0: {reward: "n2"}
  A3:
    initial: l1
    locations:
      l0: {reward: "A2.reward"}
      l1: {reward: "g0((tanh(abs(n1)) * 0.33333333333333333333), s0)"}
      l2: {reward: "(1 + (((5 - n2) * n3) - 3))"}
    edges:
      - {from: l0, to: l2, do: ["n2 = clamp(ite((s0 < 0.000000000000000000005), 5, n1), 0, 5)"]}
"""


def test_an_int_variable_set_from_a_signal_only_in_a_condition_stays_int():
    """Fuzz seed 8000114 (61-minute run of 0301b23, shrunk): ``n2 = clamp(ite(s0 < 5e-21, 5, n1),
    0, 5)`` reads the signal only in a condition, so its value stays an int; A2's reward being
    ``n2`` made the import widen n2 to a real, and ``n3 = n2`` (an int n3) was refused."""
    from movemo.lang.loader import loads_model

    m = loads_model(SEED_8000114, "w.yaml")
    _res, back = _roundtrip(m)
    assert back.model.variable("n2").type == "int" and back.model.variable("n3").type == "int"
    assert_same_semantics(m, back.model, steps=60)
