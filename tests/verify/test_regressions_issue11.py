"""Issue 11, the verifier's classes: models written from SPEC alone, unlike the shipped ones.

1. a combined reward that does not read every automaton's reward (``weights`` leaving
   one out, ``A.reward - 0.1 * x``) crashed the encoder and the reward-range check;
2. a reachable division by zero (sqrt of a negative number, exp overflow) crashed the
   witness completion instead of being SPEC 6's model error (exit 2, location, trace);
3. ``E<>`` with a 2-step rational witness ended ``unknown (spurious ... irrational
   values)`` because depth 1 only had irrational witnesses;
4. violations at depth 10-30 (and beyond the depth bound) that a simulation finds in
   milliseconds ended ``unknown (timeout)``.

Queries run in-process through :func:`check_property` (no worker processes) unless
the CLI's exit status is the point.
"""

from __future__ import annotations

import json
from fractions import Fraction

import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from movemo import loads_model
from movemo.cli import cli
from movemo.lang.build import ModelBuilder
from movemo.lang.properties import parse_property
from movemo.semantics import Interpreter
from movemo.verify.engines import Budget, Lemmas, check_property
from movemo.verify.invariants import candidates, houdini
from movemo.verify.results import Verdict, VerifyOptions
from movemo.verify.sanity import run_sanity_checks
from movemo.verify.simulate import falsify, input_pools
from movemo.verify.testing import assert_replays

OPTS = VerifyOptions(depth=30, timeout=10.0, jobs=1)


def ask(model, query: str, options: VerifyOptions = OPTS, lemmas: bool = True):
    """One query in this process, with the derived lemmas (as the runner passes them)."""
    lem = Lemmas(tuple(candidates(model)), houdini(model, timeout=5)) if lemmas else Lemmas()
    r = check_property(model, parse_property(query, model), options, lem, Budget(options.timeout))
    if r.trace is not None:
        assert_replays(model, r)
    return r


def verdict(model, query: str, **kw) -> str:
    return ask(model, query, **kw).verdict.value


# --------------------------------------------------------------------------- 1. combined rewards
WEIGHTS = """movemo: 1
signals: {x: [0, 40]}
automata:
  A:
    initial: s0
    locations: {s0: {reward: 1}, s1: {reward: 2}}
    edges:
      - {from: s0, to: s1, when: "x > 20"}
      - {from: s1, to: s0, when: "x <= 20"}
  B:
    initial: t0
    locations: {t0: {reward: x}}
reward: {weights: {A: 1}}
"""

EXPRESSION = WEIGHTS.replace("reward: {weights: {A: 1}}", 'reward: "A.reward - 0.1 * x"')


@pytest.mark.parametrize("text, queries", [
    (WEIGHTS, {"A[] reward >= 1": "proved", "E<> reward == 2": "reachable", "A[] reward == 1": "violated",
               "A[] B.reward <= 40": "proved"}),
    (EXPRESSION, {"A[] reward >= -3": "proved", "A[] reward <= 1": "proved", "E<> reward < -1": "reachable",
                  "A[] A.reward <= 1": "violated"}),
])
def test_combined_reward_reading_only_some_automata(text, queries):
    m = loads_model(text, "m.yaml")
    for q, want in queries.items():
        assert verdict(m, q) == want, q


@pytest.mark.parametrize("text, lo, hi", [(WEIGHTS, 1, 2), (EXPRESSION, -2, 1)])
def test_reward_ranges_of_a_partial_combined_reward(text, lo, hi):
    fs = run_sanity_checks(loads_model(text, "m.yaml"), timeout=10)
    total = [f for f in fs if f.kind == "reward-range" and dict(f.data)["automaton"] == "reward"]
    assert len(total) == 1 and dict(total[0].data)["range"] == [lo, hi], fs


def test_grid_engine_on_a_partial_combined_reward():
    from movemo.verify.grid import grid_check

    m = loads_model(WEIGHTS, "m.yaml")
    r = grid_check(m, parse_property("A[] reward == 1", m), 1.0, 5.0)
    assert r.verdict == Verdict.VIOLATED


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(n=st.integers(2, 3), data=st.data())
def test_generated_partial_rewards_answer(n, data):
    """Random weights (some automata left out, weight 0 included) or an expression over
    some rewards and a signal: every query gets a verdict, every trace replays."""
    b = ModelBuilder("gen")
    b.signal("x", -5, 5)
    names = [f"A{i}" for i in range(n)]
    for i, name in enumerate(names):
        a = b.automaton(name, "s0")
        a.location("s0", reward=str(i))
        a.location("s1", reward=f"x * {i + 1}")
        a.edge("s0", "s1", when=f"x > {i}")
        a.edge("s1", "s0", when=f"x < {-i}")
    used = data.draw(st.lists(st.sampled_from(names), min_size=1, max_size=n, unique=True))
    if data.draw(st.booleans()):
        b.reward_weights({u: data.draw(st.sampled_from([0, 1, -2, Fraction(1, 3)])) for u in used})
    else:
        b.reward_expression(" + ".join(f"{u}.reward" for u in used) + " - 0.1 * x")
    m = b.build()
    for q in ("A[] reward <= 100", "E<> reward > 1", "A[] reward != 0.5"):
        r = ask(m, q, VerifyOptions(depth=5, timeout=3.0, jobs=1), lemmas=False)
        assert r.verdict in (Verdict.PROVED, Verdict.VIOLATED, Verdict.REACHABLE, Verdict.UNREACHABLE), (q, r)


# --------------------------------------------------------------------------- 2. model errors
DIV = """movemo: 1
signals: {x: [0, 40]}
automata:
  A:
    initial: s0
    locations: {s0: {reward: "1 / (x - 10)"}}
"""

DIV_GUARD = """movemo: 1
signals: {x: [0, 40]}
variables: {r: {type: real, init: 0}}
automata:
  A:
    initial: s0
    locations: {s0: {reward: r}, s1: {reward: 0}}
    edges:
      - {from: s0, to: s1, when: "1 / (x - 10) > 5"}
      - {from: s1, to: s0, when: "x > 30", do: ["r = 2 / (x - 35)"]}
"""

SQRT = """movemo: 1
signals: {x: [0, 40]}
automata:
  A:
    initial: s0
    locations: {s0: {reward: "sqrt(x - 10)"}}
"""

EXP = """movemo: 1
signals: {x: [0, 1000]}
automata:
  A:
    initial: s0
    locations: {s0: {reward: "exp(x)"}}
"""


def verify_json(tmp_path, model_text: str, queries: str, *args):
    (tmp_path / "m.yaml").write_text(model_text)
    (tmp_path / "p.q").write_text(queries)
    r = CliRunner().invoke(cli, ["verify", str(tmp_path / "m.yaml"), str(tmp_path / "p.q"), "--json", *args])
    assert "Traceback" not in r.output, r.output
    return r.exit_code, json.loads(r.output)


def errors(j, kind):
    return [f for f in j["sanity"] if f["kind"] == kind and f["severity"] == "error"]


def exact_signals(step: dict) -> dict:
    """A JSON step's signals, exact (``"x_exact": "1/6"`` beside ``"x": 0.1666...``)."""
    sig = step["signals"]

    def exact(k, v):
        ex = sig.get(k + "_exact")
        if ex is None:  # a JSON number means the decimal it shows (2.8 is 14/5), as the trace reader reads it
            return [Fraction(repr(x)) for x in v] if isinstance(v, list) else Fraction(repr(v))
        return [Fraction(x) for x in ex] if isinstance(ex, list) else Fraction(ex)

    return {k: exact(k, v) for k, v in sig.items() if not k.endswith("_exact")}


def replay_to_error(model, trace: dict):
    """Every step but the last replays; the last raises where the model is undefined."""
    it = Interpreter(model, exact=True)
    steps = trace["steps"]
    for s in steps[:-1]:
        it.step(exact_signals(s))
    with pytest.raises((ZeroDivisionError, ValueError)):
        it.step(exact_signals(steps[-1]))


def test_reachable_division_by_zero_is_exit_2_with_location_and_trace(tmp_path):
    code, j = verify_json(tmp_path, DIV, "A[] reward <= 100\nE<> reward > 1\n")
    assert code == 2
    [f] = errors(j, "division-by-zero")
    assert f["message"].startswith(str(tmp_path / "m.yaml") + ":6:") and f["step"] == 1
    assert f["trace"]["steps"][-1]["signals"]["x"] == 10
    replay_to_error(loads_model(DIV, "m.yaml"), f["trace"])
    # the queries still get verdicts, from runs that do not divide by zero
    assert [r["verdict"] for r in j["results"]] == ["violated", "reachable"]
    assert all(s["signals"]["x"] != 10 for r in j["results"] for s in r["trace"]["steps"])


def test_division_in_a_guard_and_in_an_update(tmp_path):
    code, j = verify_json(tmp_path, DIV_GUARD, "A[] reward <= 100\n")
    assert code == 2
    found = sorted((f["step"], f["message"]) for f in errors(j, "division-by-zero"))
    assert [s for s, _ in found] == [1, 2]
    assert "guard of edge A#0" in found[0][1] and "update of edge A#1" in found[1][1]
    m = loads_model(DIV_GUARD, "m.yaml")
    for f in errors(j, "division-by-zero"):
        replay_to_error(m, f["trace"])


def test_sqrt_of_a_negative_number_is_a_model_error(tmp_path):
    code, j = verify_json(tmp_path, SQRT, "E<> reward > 1\n")
    assert code == 2 and errors(j, "division-by-zero")
    assert "sqrt of a negative number" in errors(j, "division-by-zero")[0]["message"]
    assert j["results"][0]["verdict"] == "reachable"


def test_exp_overflow_is_a_model_error(tmp_path):
    code, j = verify_json(tmp_path, EXP, "A[] reward >= 1\n")
    assert code == 2
    [f] = errors(j, "exp-overflow")
    x = f["trace"]["steps"][-1]["signals"]["x"]
    assert x >= 709.7827128933841
    code, j = verify_json(tmp_path, EXP.replace("[0, 1000]", "[0, 709]"), "A[] reward >= 1\n")
    assert code == 0 and not [f for f in j["sanity"] if f["kind"] == "exp-overflow"]


UNAVOIDABLE = """movemo: 1
signals: {x: [0, 40], y: [0, 1]}
automata:
  A:
    initial: s0
    locations: {s0: {reward: 0}, s1: {reward: 5}}
    edges:
      - {from: s0, to: s1, when: "x > 38"}
  B:
    initial: t0
    locations: {t0: {reward: 0}, t1: {reward: "1 / (y - y)"}}
    edges:
      - {from: t0, to: t1, when: "x > 35"}
"""


def test_query_that_runs_into_a_division_outside_its_cone(tmp_path):
    """The cone of ``A.s1`` leaves B out, and every run that reaches A.s1 makes B divide
    by zero (a divisor that simplifies to 0 counts too): SPEC 6's model error, from the
    query itself, also without the sanity checks."""
    code, j = verify_json(tmp_path, UNAVOIDABLE, "E<> A.s1\n", "--no-sanity")
    assert code == 2
    [r] = j["results"]
    assert r["verdict"] == "unknown" and "model error" in r["reason"]
    assert r["model_error"].startswith(str(tmp_path / "m.yaml") + ":11:") and "B.t1" in r["model_error"]
    replay_to_error(loads_model(UNAVOIDABLE, "m.yaml"), r["error_trace"])


def test_completion_keeps_other_automata_defined():
    """Signals outside the cone get plain values (0 for y here), unless that divides by zero."""
    b = ModelBuilder("other")
    b.signal("x", 0, 40)
    b.signal("y", 0, 1)
    a = b.automaton("A", "s0")
    a.location("s0")
    a.location("s1", reward="5")
    a.edge("s0", "s1", when="x > 38")
    b.automaton("B", "t0").location("t0", reward="1 / y")
    m = b.build()
    r = ask(m, "E<> A.s1")
    assert r.verdict == Verdict.REACHABLE
    assert all(dict(s.signals)["y"] != 0 for s in r.trace.steps)


# --------------------------------------------------------------------------- 3. irrational witnesses
IRRATIONAL = """movemo: 1
signals: {x: [-3, 3], y: [-3, 3]}
variables: {v: {type: real, init: 0}}
automata:
  A:
    initial: s0
    locations: {s0: {reward: 0}, s1: {reward: "v * x"}}
    edges:
      - {from: s0, to: s1, when: "x * x > 1.5", do: ["v = x"]}
"""


@pytest.mark.parametrize("query", ["E<> A.s1 && v * v * x == 3", "E<> reward == 2 && x * y == 1"])
def test_rational_witness_after_an_irrational_one(query):
    """Depth 1 needs x = 3^(1/3) (or sqrt 2): only depth 2 has rational witnesses. (One
    equality at step 1 is certified there by the intermediate value theorem instead,
    movemo/verify/ivt.py: a 1-step trace with "exists"; two at once are not.)"""
    r = ask(loads_model(IRRATIONAL, "m.yaml"), query)
    assert r.verdict == Verdict.REACHABLE, r
    if r.trace.exists is not None:
        assert len(r.trace.steps) == 1 and "&&" not in r.trace.exists.atom, r
    else:
        assert len(r.trace.steps) == 2, r


@settings(max_examples=6, deadline=None)
@given(c=st.sampled_from([2, 3, 5, 6, 7]), e=st.sampled_from([2, 3]))
def test_generated_irrational_first_steps(c, e):
    """``v^(e-1) * x == c`` at step 1 means x^e == c (irrational); step 2 has x1 = 3/2."""
    m = loads_model(IRRATIONAL, "m.yaml")
    lhs = " * ".join(["v"] * (e - 1))
    r = ask(m, f"E<> A.s1 && {lhs} * x == {c}", VerifyOptions(depth=4, timeout=10.0, jobs=1), lemmas=False)
    assert r.verdict == Verdict.REACHABLE, r


def test_rationalised_model_near_a_curved_boundary():
    """x * y == 2 with both inputs free: Z3 may answer sqrt 2 for both; a rational point
    beside it (x fixed to a short decimal, y following) is a real witness."""
    b = ModelBuilder("curve")
    b.signal("x", 1, 2)
    b.signal("y", 1, 2)
    b.automaton("A", "s").location("s", reward="x * y")
    r = ask(b.build(), "E<> reward == 2 && x == y * 1", VerifyOptions(depth=30, timeout=3.0, jobs=1))
    # x == y forces x = sqrt 2: no rational witness at any depth, an honest unknown
    assert r.verdict == Verdict.UNKNOWN and "irrational" in r.reason
    r = ask(b.build(), "E<> reward == 2")
    assert r.verdict == Verdict.REACHABLE


# --------------------------------------------------------------------------- 4. deep violations
DEEP = """movemo: 1
signals: {x: [0, 10], y: [0, 10]}
variables: {n: {type: int, init: 0}, acc: {type: real, init: 0}}
automata:
  A:
    initial: s0
    locations: {s0: {reward: acc}}
    edges:
      - {from: s0, to: s0, when: "x * y > 50 && x * x < 80", do: ["n = n + 1", "acc = acc + x * y / (y + 1)"]}
"""

TIMER = """movemo: 1
dt: 0.1
signals: {x: [-5, 5], y: [-5, 5]}
clocks: [c]
variables: {p: {type: real, init: 1}, k: {type: int, init: 0}}
automata:
  A:
    initial: s0
    locations: {s0: {reward: p}, s1: {reward: "p * p"}}
    edges:
      - {from: s0, to: s1, when: "x * y > 20 && c > 1.5", do: ["p = p * 1.1 + x / 10", "c = 0"]}
      - {from: s1, to: s0, when: "x * x + y * y < 2", do: ["k = k + 1"]}
"""


@pytest.mark.parametrize("query", [
    "A[] n < 25 || acc < 100",   # depth 25, nonlinear: BMC is slow there
    "A[] acc < 40",              # depth 5, but each BMC depth takes seconds
])
def test_deep_violations_are_found(query):
    r = ask(loads_model(DEEP, "m.yaml"), query)
    assert r.verdict == Verdict.VIOLATED, r


def test_violation_beyond_the_depth_bound():
    """Four cycles through a 1.5 s timer at dt = 0.1: about 68 steps, more than --depth.
    (The simulation itself, on the pools it builds without Z3: seeded, so the run found
    does not depend on the machine's speed; it is found after about 0.3 s.)"""
    m = loads_model(TIMER, "m.yaml")
    body = parse_property("E<> k >= 4 && p > 1.2", m).body
    inputs = falsify(m, body, "E<>", 90, 60.0, seed=0, pools=input_pools(m, body, deadline=0.0))
    assert inputs is not None and len(inputs) > 30
    it = Interpreter(m, exact=True)
    for sv in inputs:
        it.step(sv)
    assert it.variables["k"] >= 4 and it.variables["p"] > Fraction(6, 5)


def test_simulation_finds_and_never_claims():
    m = loads_model(DEEP, "m.yaml")
    inputs = falsify(m, parse_property("A[] n < 25", m).body, "A[]", 30, 5.0, seed=1)
    assert inputs is not None and len(inputs) >= 25
    it = Interpreter(m, exact=True)
    for sv in inputs:
        it.step(sv)
    assert it.variables["n"] >= 25
    # a true property: nothing to find (the simulation only ever reports runs it made)
    assert falsify(m, parse_property("A[] n >= 0", m).body, "A[]", 30, 0.3, seed=1) is None


# --------------------------------------------------------------------------- FZ-3 (fuzzer finding)
NO_RUN = """movemo: 1
signals: {x: [0, 1], y: [0, 1]}
assume: ["x > 2"]
variables: {r: {type: real, init: 0}}
automata:
  A:
    initial: s
    locations: {s: {reward: y}}
"""


@pytest.mark.parametrize("lemmas", [True, False])
@pytest.mark.parametrize("query, want", [("A[] r >= 100", "proved"), ("E<> r == 0", "unreachable"),
                                         ("A[] reward < 0.5", "proved")])
def test_assumptions_that_no_input_meets(query, want, lemmas):
    """The cone of ``r`` leaves x and its assumption out, so BMC finds a "trace" whose x
    cannot be completed; the query is searched again with every assumption: no run at
    all, every A[] holds (vacuously). The sanity checks say so."""
    m = loads_model(NO_RUN, "m.yaml")
    assert verdict(m, query, lemmas=lemmas) == want


def test_assumptions_that_no_input_meets_are_a_warning():
    fs = run_sanity_checks(loads_model(NO_RUN, "m.yaml"), timeout=10)
    assert [f.severity for f in fs if f.kind == "assume"] == ["warning"]
    fs = run_sanity_checks(loads_model(NO_RUN.replace("x > 2", "x > 0.5"), "m.yaml"), timeout=10)
    assert not [f for f in fs if f.kind == "assume"]


ASSUME_DIV = """movemo: 1
signals: {s0: [0, 1e-6]}
assume: ["(s0 - 1) != (0.45 / s0)"]
automata:
  A:
    initial: s
    locations: {s: {reward: "max(clamp(s0, -1, 0.3), s0)"}}
"""


def test_division_in_an_assumption(tmp_path):
    """(Found by the fuzzer.) The reference semantics checks the assumptions first, so
    s0 = 0 is a division by zero there: a located model error, and BMC keeps away from
    it (the query used to end ``unknown (model error ...)`` without a location)."""
    code, j = verify_json(tmp_path, ASSUME_DIV, "A[] reward < -0.1\nE<> reward > 0\n")
    assert code == 2
    [f] = errors(j, "division-by-zero")
    assert "the assumption" in f["message"] and f["trace"]["steps"][-1]["signals"]["s0"] == 0
    assert [r["verdict"] for r in j["results"]] == ["violated", "reachable"]


@settings(max_examples=6, deadline=None)
@given(c=st.fractions(min_value=-2.5, max_value=3, max_denominator=7),
       where=st.sampled_from(["reward", "guard", "update"]), fn=st.sampled_from(["div", "sqrt"]))
def test_generated_reachable_model_errors(c, where, fn):
    """``1 / (x - c)`` or ``sqrt(x - c)`` (x in [-3, 3], so reachable) in a reward, a
    guard or an update: an error finding whose run replays to the undefined step."""
    arg = f"(x - ({c.numerator} / {c.denominator}))"
    bad = f"1 / {arg}" if fn == "div" else f"sqrt{arg}"
    b = ModelBuilder("gen_err")
    b.signal("x", -3, 3)
    b.variable("r", "real", 0)
    a = b.automaton("A", "s")
    a.location("s", reward=bad if where == "reward" else "r")
    a.edge("s", "s", when=f"{bad} > 0" if where == "guard" else "true", do=[f"r = {bad}"] if where == "update" else [])
    m = b.build()
    [f] = [f for f in run_sanity_checks(m, timeout=10) if f.kind == "division-by-zero"]
    assert f.severity == "error", f
    replay_to_error(m, dict(f.data)["trace"])


@pytest.mark.parametrize("query, want", [("E<> reward <= 0.9", "unreachable"), ("A[] reward >= 0.94", "proved"),
                                         ("E<> reward >= 1.9", "reachable")])
def test_transcendental_of_a_constant(query, want):
    """(Found by re-running the fuzzer.) ``cos(7)`` is a constant (0.7539...), but the
    lemmas valid for every argument only give [-1, 1] and loose Taylor bounds there:
    these ended ``unknown (timeout)``. A constant argument now gets its value."""
    b = ModelBuilder("cos7")
    b.signal("x", 0, 1)
    b.automaton("A", "s").location("s", reward="1 / abs(0.3 + cos(7)) + x")
    assert verdict(b.build(), query, options=VerifyOptions(depth=10, timeout=5.0, jobs=1)) == want


@settings(max_examples=30, deadline=None)
@given(x=st.fractions(-10, 10, max_denominator=4), lo=st.fractions(-10, 10, max_denominator=4),
       hi=st.fractions(-10, 10, max_denominator=4))
def test_clamp_interval_contains_the_value(x, lo, hi):
    """(Found by the fuzzer: ``clamp(96, 0, 5)`` got the interval [96, 5], and the reward
    range check, which starts its bisection from that interval, printed [96, 5].)"""
    from movemo.verify.invariants import _Interval, intervals

    lo, hi = min(lo, hi), max(lo, hi)   # the checker refuses a constant clamp with lo > hi
    b = ModelBuilder("clamp")
    b.signal("u", -10, 10)
    text = f"clamp({x.numerator}/{x.denominator}, {lo.numerator}/{lo.denominator}, {hi.numerator}/{hi.denominator})"
    b.automaton("A", "s").location("s", reward=text)
    m = b.build()
    ilo, ihi = _Interval(m, intervals(m)).walk(m.automata[0].locations[0].reward)
    v = min(max(x, lo), hi)
    assert (ilo is None or ilo <= v) and (ihi is None or v <= ihi), (ilo, ihi, v)


def test_reward_range_of_a_clamp_whose_bounds_cross():
    b = ModelBuilder("clamp96")
    b.signal("u", 0, 1)
    b.automaton("A", "s").location("s", reward="clamp(max(96, u), 0, 5)")
    [f] = [f for f in run_sanity_checks(b.build(), timeout=10)
           if f.kind == "reward-range" and dict(f.data)["automaton"] == "A"]
    assert dict(f.data)["range"] == [5, 5], f
