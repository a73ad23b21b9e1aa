"""The oracles and the harness of movemo.fuzz find what they are meant to find.

Each oracle is shown a planted fault (a wrong verdict, a tampered trace, a crash)
and must report it; on correct input it must stay quiet.
"""

from __future__ import annotations

from dataclasses import replace
from fractions import Fraction
from pathlib import Path

from movemo import load_model
from movemo.fuzz import oracles
from movemo.fuzz.generator import generate_model
from movemo.fuzz.harness import CaseOutcome, FuzzOptions, QueryOutcome, run_case, run_case_isolated
from movemo.lang.build import ModelBuilder
from movemo.lang.properties import parse_property
from movemo.verify import VerifyOptions, verify_properties

ROOT = Path(__file__).resolve().parents[2]
FIG1 = load_model(ROOT / "models" / "fig1.yaml")
FAST = FuzzOptions(depth=4, timeout=5.0, search_runs=10, search_steps=300, monitor_runs=2, monitor_depth=5,
                   uppaal=True, replay=True)


def _sliver_model():
    """Reward -1 only for x in (0.3, 0.3 + 1e-9]: uniform sampling misses it, boundary values do not."""
    b = ModelBuilder("sliver")
    b.signal("x", 0, 1)
    a = b.automaton("A", "s")
    a.location("s", reward="ite(x > 0.3 && x <= 0.300000001, -1, 1)")
    return b.build()


def test_search_finds_a_boundary_counterexample():
    m = _sliver_model()
    p = parse_property("A[] reward > 0", m)
    res = oracles.search(m, p.body, p.kind, depth=2, runs=10, seed=0)
    assert res.hit is not None and res.hit.hit == 1
    x = Fraction(res.hit.steps[0]["x"])
    assert Fraction(3, 10) < x <= Fraction(300000001, 10 ** 9)


def test_search_finds_nothing_against_a_true_property():
    p = parse_property("A[] reward == 1 || reward == -1", FIG1)
    res = oracles.search(FIG1, p.body, p.kind, depth=6, runs=20, seed=1)
    assert res.hit is None and res.model_error is None and res.steps > 0


def test_search_in_float64_sees_the_float_gap():
    """x + y > 0.3 never holds over the reals (x <= 0.1, y <= 0.2) but does at the floats."""
    b = ModelBuilder("gap")
    b.signal("x", 0, 0.1)
    b.signal("y", 0, 0.2)
    a = b.automaton("A", "s")
    a.location("s", reward="ite(x + y > 0.3, 1, 0)")
    m = b.build()
    p = parse_property("A[] reward == 0", m)
    assert oracles.search(m, p.body, p.kind, 1, 20, exact=True).hit is None
    assert oracles.search(m, p.body, p.kind, 1, 20, exact=False).hit is not None


def test_search_reports_a_reachable_division_by_zero():
    b = ModelBuilder("div")
    b.signal("x", 0, 40)
    a = b.automaton("A", "s")
    a.location("s", reward="1 / (x - 10)")
    m = b.build()
    p = parse_property("A[] true", m)
    res = oracles.search(m, p.body, p.kind, 2, 10)
    assert res.model_error is not None and "ZeroDivisionError" in res.model_error[0]


def test_trace_check_accepts_verifier_traces_and_rejects_tampered_ones():
    p = parse_property("A[] reward == 1", FIG1)
    r = verify_properties(FIG1, [p], VerifyOptions(depth=5, timeout=20, jobs=1))[0]
    assert r.verdict.value == "violated"
    rj = r.to_json()
    assert oracles.check_trace_json(FIG1, p, rj) == []
    tampered = dict(rj, trace=dict(rj["trace"]))
    tampered["trace"]["steps"] = [dict(s, rewards={**s["rewards"], "reward": 7}) for s in rj["trace"]["steps"]]
    assert any("recorded 7" in t for t in oracles.check_trace_json(FIG1, p, tampered))
    quiet = dict(rj, trace=dict(rj["trace"]))
    quiet["trace"]["steps"] = [dict(s, signals={"x": 3}) for s in rj["trace"]["steps"]]
    assert oracles.check_trace_json(FIG1, p, quiet)  # the goal no longer holds, rewards differ
    assert oracles.replay_problems(FIG1, rj["trace"]) == []


def test_monitor_and_uppaal_agree_on_fig1():
    runs = oracles.random_runs(FIG1, 3, 10, seed=2)
    assert len(runs) == 3 and all(len(r) == 10 for r in runs)
    assert oracles.monitor_mismatches(FIG1, runs, ("scalar", "vector")) == []
    assert oracles.uppaal_mismatches(FIG1, (), runs) == ("ok", [])


def test_input_plan_aims_at_boundaries():
    plan = oracles.input_plan(FIG1, exact=True)["x"]
    assert {Fraction(0), Fraction(40), Fraction(20)} <= set(plan)
    assert any(Fraction(20) < v < Fraction(20) + Fraction(1, 10 ** 6) for v in plan)
    fplan = oracles.input_plan(FIG1, exact=False)["x"]
    import math
    assert math.nextafter(20.0, math.inf) in fplan and math.nextafter(20.0, -math.inf) in fplan


def test_problems_classify_outcomes():
    crash = CaseOutcome(seed=1, status="crash", stage="verify",
                        message=('Traceback\n  File "/x/movemo/verify/encode.py", line 3, in walk_Signal\n'
                                 "KeyError: 's0'"))
    [p] = crash.problems()
    assert (p.kind, p.area, p.signature) == ("crash", "verify", "crash:verify:KeyError:encode.py:walk_Signal")
    q = QueryOutcome("A[] x > 1", "A[]", "proved", "", "kind", 0.1, unsound="counterexample at step 1")
    assert [p.kind for p in CaseOutcome(seed=2, status="ok", queries=(q,)).problems()] == ["unsound"]
    assert CaseOutcome(seed=3, status="rejected", message="m.yaml:3:4: bad").problems() == []
    assert CaseOutcome(seed=3, status="rejected", message="bad").problems()[0].kind == "unlocated-error"


def test_run_case_on_a_generated_model():
    spec = generate_model(4)
    o = run_case(spec, FAST, tag="test-run-case")
    assert o.status == "ok", o.message
    assert len(o.queries) == len(spec.queries)
    assert o.uppaal in ("ok", "unsupported", "mismatch", "import-error")
    assert {"load", "verify", "search", "monitor"} <= dict(o.stage_seconds).keys()


def test_a_crash_becomes_an_outcome_with_its_stage(monkeypatch):
    import movemo.fuzz.oracles as orc

    def boom(*a, **k):
        raise RuntimeError("planted")

    monkeypatch.setattr(orc, "monitor_mismatches", boom)
    o = run_case(generate_model(4), replace(FAST, uppaal=False, replay=False), tag="test-crash")
    assert o.status == "crash" and o.stage == "monitor" and "planted" in o.message
    assert o.problems()[0].signature.startswith("crash:monitor:RuntimeError")


def test_isolated_case_survives_a_hang(monkeypatch):
    import time

    import movemo.fuzz.harness as h

    monkeypatch.setattr(h, "run_case", lambda *a, **k: time.sleep(30))
    o = run_case_isolated(generate_model(4), replace(FAST, case_timeout=1.0))
    assert o.status == "hang" and o.problems()[0].kind == "hang"


def test_isolated_hang_names_its_stage(monkeypatch):
    """(Seed 4000460: the UPPAAL round trip never returned; the hang only said "timeout".)
    A hang is reported with the stage the case was in when it was killed."""
    import time

    monkeypatch.setattr(oracles, "uppaal_mismatches", lambda *a, **k: time.sleep(60))
    quick = replace(FAST, verify=False, uppaal=False)
    spec = next(s for s in map(generate_model, range(4, 40)) if run_case(s, quick).status == "ok")  # accepted
    o = run_case_isolated(spec, replace(FAST, verify=False, case_timeout=5.0))
    assert (o.status, o.stage) == ("hang", "uppaal"), o
    assert o.problems()[0].signature == "hang:uppaal" and "(in stage uppaal)" in o.message


def test_sanity_claims_are_refuted_when_false():
    """A variable range with no finding is a claimed proof: a run leaving it is reported;
    a reward-range finding narrower than what the model reaches too."""
    from movemo.verify.sanity import Finding

    b = ModelBuilder("claims")
    b.signal("x", 0, 10)
    b.variable("n", "int", 0, range=(0, 3))
    a = b.automaton("A", "s")
    a.location("s", reward="x")
    a.edge("s", "s", do=["n = n + 1"])
    m = b.build()
    claims = oracles.sanity_claims(m, [])
    assert [label.split(" ")[1] for label, _ in claims] == ["n"]
    broken = oracles.refute_claims(m, claims, depth=6, runs=3)
    assert broken is not None and broken[1].hit == 4
    narrow = Finding("info", "reward-range", "A in [0, 5]", "", (("automaton", "A"), ("range", [0.0, 5.0])))
    ok = Finding("warning", "range", "m.yaml:1:1: variable n stays in its range [0, 3] could not be proved", "")
    claims = oracles.sanity_claims(m, [narrow, ok])
    assert [label.split(" ")[0] for label, _ in claims] == ["reward"]
    broken = oracles.refute_claims(m, claims, depth=2, runs=4)
    assert broken is not None and broken[0].startswith("reward range of A")
    wide = Finding("info", "reward-range", "", "", (("automaton", "A"), ("range", [0.0, 10.0])))
    assert oracles.refute_claims(m, oracles.sanity_claims(m, [wide, ok]), depth=3, runs=8) is None
    # a structure part cut off by its time limit claimed nothing about ranges or invariants
    cut = Finding("warning", "sanity", "m.yaml: sanity checks (structure) did not finish: timeout", "m.yaml")
    assert [label.split(" ")[0] for label, _ in oracles.sanity_claims(m, [narrow, cut])] == ["reward"]


def test_lasso_and_bound_oracles():
    """A verifier lasso (E[]) and an attained sup pass; a tampered lasso and a too-low bound do not."""
    from movemo.lang.properties import loads_properties

    props = loads_properties("E[] reward == 1\nsup: reward\n", FIG1)
    lasso, sup = verify_properties(FIG1, props, VerifyOptions(depth=5, timeout=20, jobs=1))
    assert lasso.verdict.value == "reachable" and sup.verdict.value == "proved", (lasso, sup)
    rj = lasso.to_json()
    assert oracles.check_lasso_json(FIG1, props[0], rj) == []
    bad = dict(rj, trace=dict(rj["trace"], steps=[dict(s, signals={"x": 30}) for s in rj["trace"]["steps"]]))
    assert oracles.check_lasso_json(FIG1, props[0], bad)
    assert sup.value == 1 and sup.attained and sup.trace is not None
    assert oracles.check_bound_trace(FIG1, props[1], sup.value, sup.trace.to_json()) == []
    assert oracles.check_bound_trace(FIG1, props[1], Fraction(2), sup.trace.to_json())
    too_low = oracles.bound_claim(props[1], Fraction(0), True)
    assert oracles.search(FIG1, too_low, "A[]", 3, 5).hit is not None
    assert oracles.search(FIG1, oracles.bound_claim(props[1], Fraction(1), True), "A[]", 3, 10).hit is None


def test_uppaal_oracle_maps_reserved_names_back(monkeypatch):
    """UPPAAL renames its reserved words (`select` -> `select_`, documented): not a mismatch;
    a changed reward is."""
    import movemo.uppaal.importer as imp
    from movemo.uppaal.exporter import export_model

    def model(reward):
        b = ModelBuilder("names")
        b.signal("select", 0, 1)
        b.automaton("E", "s").location("s", reward=reward)
        return b.build()

    m = model("select")
    runs = oracles.random_runs(m, 2, 3)
    assert oracles.uppaal_mismatches(m, (), runs) == ("ok", [])
    real = imp.imports_uppaal
    monkeypatch.setattr(imp, "imports_uppaal", lambda xml, file: real(export_model(model("select + 1")).xml, file))
    status, details = oracles.uppaal_mismatches(m, (), runs)
    assert status == "mismatch" and "reward" in details[0]


def test_an_undefined_assumption_is_a_model_error():
    """`assume: 1 / x > 0` is undefined at x = 0: the search reports it (as the sanity checks do)."""
    b = ModelBuilder("assume0")
    b.signal("x", 0, 1)
    b.assume("1 / x > 0")
    b.automaton("A", "s").location("s", reward="x")
    m = b.build()
    res = oracles.search(m, parse_property("A[] true", m).body, "A[]", 2, 10)
    assert res.model_error is not None and res.model_error[1].steps[-1]["x"] == 0


def test_error_trace_check_accepts_float64_only_errors():
    """1 / (x * x) at x = 1e-200 is defined over the reals but divides by 0 in float64."""
    b = ModelBuilder("tiny")
    b.signal("x", 0, 1)
    b.automaton("A", "s").location("s", reward="1 / (x * x + 0)")
    m = b.build()

    def trace(x):
        return {"movemo_trace": 1, "model": "tiny", "query": "", "steps": [{"k": 1, "signals": {"x": x}}]}

    assert oracles.check_error_trace(m, trace(1e-200)) == []
    assert oracles.check_error_trace(m, trace(0)) == []
    assert "does not raise" in oracles.check_error_trace(m, trace(0.5))[0]


def test_search_exp_of_an_argument_beyond_float64_is_a_model_error_not_a_crash():
    # fuzz run seed 2000291: exp(1 / s0) with s0 a tiny rational; the message's float()
    # of the argument overflowed (OverflowError: a crash of the oracle)
    for x in (Fraction(10) ** 400, Fraction(10 ** 500, 7), Fraction(800)):
        try:
            oracles._SearchExactOps.fn("exp", x)
        except ValueError as e:
            assert "exp overflows float64" in str(e)
        else:
            raise AssertionError(f"exp({x}) did not raise")
    assert oracles._short_float(Fraction(10) ** 400) == "> 1.8e308"
    assert oracles._short_float(Fraction(-(10 ** 400))) == "< -1.8e308"
    assert oracles._short_float(Fraction(3, 2)) == "1.5"


def _bracketed_sup():
    """``sup: sqrt(x)`` over x in [0, 2]: sqrt(2) has no exact rational, so verify answers a bracket."""
    b = ModelBuilder("bracket")
    b.signal("x", 0, 2)
    b.automaton("A", "s").location("s", reward="sqrt(x)")
    m = b.build()
    p = parse_property("sup: reward", m)
    return m, p, verify_properties(m, [p], VerifyOptions(depth=2, timeout=10, jobs=1))[0]


def test_bracket_answers_are_checked_not_counted_as_problems():
    from movemo.fuzz.harness import _check_bound

    m, p, r = _bracketed_sup()
    assert r.bracket is not None and r.trace is not None, r
    lo, hi = r.bracket
    assert r.verdict.value == "proved" and lo <= Fraction(14142135623730951, 10 ** 16) <= hi + Fraction(1, 10 ** 15)

    def check(res):
        return _check_bound(m, p, res, FAST, 1, lambda stage, fn, *a, **kw: fn(*a, **kw))

    assert check(r) == {}   # a right bracket: no problem, and its verdict stays "proved"
    # planted faults: a proved end below what a run reaches, a wide or reversed bracket, no trace
    low = check(replace(r, bracket=(Fraction(13, 10), Fraction(14, 10))))
    assert "unsound" in low and "beyond" in low["unsound"]
    assert any("wider" in t for t in check(replace(r, bracket=(Fraction(1), hi)))["trace_problems"])
    assert any("lo > hi" in t for t in check(replace(r, bracket=(hi + 1, hi)))["trace_problems"])
    assert check(replace(r, trace=None))["trace_problems"] == ("bracket without a trace",)


def test_bracket_trace_must_reach_its_end():
    m, p, r = _bracketed_sup()
    assert r.bracket is not None and r.trace is not None, r
    lo, hi = r.bracket
    tj = r.trace.to_json()
    assert oracles.check_bracket_trace(m, p, lo, hi, tj) == []
    bad = oracles.check_bracket_trace(m, p, lo + 1, hi + 1, tj)
    assert bad and "needs >=" in bad[0]
    assert oracles.bracket_problems(p, lo, hi) == []
    inf = parse_property("inf: reward", m)
    assert oracles.bracket_problems(inf, Fraction(0), Fraction(0)) == []


def test_batched_monitor_check_runs_the_c_chunks_and_sees_a_wrong_env(monkeypatch):
    """The C kernel steps 4 environments per chunk (and the rest one by one): the oracle
    also runs every model's runs side by side in one monitor of 5 or more environments,
    and a wrong value in any one environment is a mismatch."""
    import movemo.monitor as monitor
    from movemo.errors import MovemoError
    from movemo.lang.loader import loads_model

    checked = 0
    for seed in range(3, 12):
        try:
            model = loads_model(generate_model(seed).yaml(), "m.yaml")
        except MovemoError:
            continue
        checked += 1
        runs = oracles.random_runs(model, 3, 5, seed=seed)
        assert oracles.monitor_mismatches(model, runs, ("c", "vector")) == []
    assert checked >= 5
    runs = oracles.random_runs(FIG1, 2, 5, seed=1)
    real = monitor.compile_model

    def broken(*args, **kw):
        mon = real(*args, **kw)
        if mon.n_envs >= 5:
            step = mon.step

            def bad(x):
                total = step(x).copy()
                total[4] += 1.0
                return total
            mon.step = bad
        return mon

    monkeypatch.setattr(monitor, "compile_model", broken)
    bad = oracles.monitor_mismatches(FIG1, runs, ("c",))
    assert bad and "batched (5 envs) env 4" in bad[0], bad
