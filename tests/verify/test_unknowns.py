"""Unknowns that have a cheap, sound answer (issue 11, item 5), one test per class the
fuzz runs found; each also checks that the answer is not claimed where it does not hold."""

from __future__ import annotations

from fractions import Fraction

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from movemo import loads_model
from movemo.lang.properties import parse_property
from movemo.verify.bounds import check_bound
from movemo.verify.engines import Budget, Lemmas
from movemo.verify.liveness import check_liveness, loop_rule
from movemo.verify.results import QueryResult, Verdict, VerifyOptions

OPTS = VerifyOptions(depth=8, timeout=20.0, jobs=1)


def ask(text: str, query: str) -> QueryResult:
    model = loads_model(text, "m.yaml")
    prop = parse_property(query, model)
    budget = Budget(OPTS.timeout)
    if prop.kind in ("sup", "inf"):
        return check_bound(model, prop, OPTS, Lemmas(), budget)
    return check_liveness(model, prop, OPTS, Lemmas(), budget)


COUNTER = """movemo: 1
signals: {x: [0, 4]}
variables: {n: {type: int, init: 0}}
automata:
  A:
    initial: a
    locations: {a: {reward: "x"}, b: {reward: "n"}}
    edges:
      - {from: a, to: a, when: "n < DEPTH", do: ["n = n + 1"]}
      - {from: a, to: b}
"""


def test_sup_over_a_condition_that_never_holds_is_unreachable():
    # before: "unknown (φ holds at no step up to depth 6)" for a condition never true
    for cond in ("false", "A.b && x > 5"):
        r = ask(COUNTER.replace("DEPTH", "3"), f"sup{{{cond}}}: reward")
        assert r.verdict is Verdict.UNREACHABLE, r
        assert r.value is None and "no reachable step" in (r.reason or "")


def test_sup_over_a_condition_first_true_beyond_the_explored_depth_is_found():
    # A.b is reached after 8 steps (n counts to 7): Optimize explores 6 steps; the E<>
    # witness says where to look, and the value is then the one over all steps
    r = ask(COUNTER.replace("DEPTH", "7"), "sup{A.b}: reward")
    assert r.verdict is Verdict.PROVED, r
    assert r.value == 7 and r.attained and r.trace is not None
    assert len(r.trace.steps) == 8


SQRT = """movemo: 1
signals: {x: [0, HI], y: [-1, 1]}
automata:
  A:
    initial: a
    locations: {a: {reward: "sqrt(x) + ite(y > 0.5, 1, 0)"}}
"""


def test_sup_where_the_optimiser_gives_up_comes_from_a_run_and_a_proof():
    # sqrt: Optimize and its linear relaxation give up; the largest value a run of the
    # exact semantics reaches (x = 4, y > 0.5: 3) is proved to bound every step
    r = ask(SQRT.replace("HI", "4"), "sup: reward")
    assert r.verdict is Verdict.PROVED, r
    assert r.value == 3 and r.attained and r.trace is not None
    # (whether Optimize gives up on sqrt depends on the solver's path): the runs' candidate itself
    from movemo.verify.bounds import _from_runs

    model = loads_model(SQRT.replace("HI", "4"), "m.yaml")
    prop = parse_property("sup: reward", model)
    assert prop.target is not None
    ran = _from_runs(model, prop, OPTS, Lemmas(), Budget(OPTS.timeout), 1, prop.target)
    assert ran is not None and ran.verdict is Verdict.PROVED and ran.value == 3, ran
    assert ran.engine.startswith("simulation"), ran


def test_an_irrational_sup_is_never_reported_as_a_close_rational():
    # sqrt(3) + 1 is irrational: the exact semantics' 60-digit rational for it must not
    # become the value (it is neither the sup nor attained); a bracket around it is an answer
    r = ask(SQRT.replace("HI", "3"), "sup: reward")
    assert r.value is None and r.attained is None
    assert r.verdict is Verdict.UNKNOWN or (r.verdict is Verdict.PROVED and r.bracket is not None), r
    if r.bracket is not None:  # (SPEC 4.1) lo <= sqrt(3) + 1 <= hi
        lo, hi = r.bracket
        assert (lo - 1) ** 2 <= 3 <= (hi - 1) ** 2 and lo >= 1


GROWING_CLOCK = """movemo: 1
signals: {s: [-1, 1]}
variables: {r: {type: real, init: 1}}
clocks: [c]
automata:
  A:
    initial: l0
    locations: {l0: {reward: "r"}}
    edges:
      - {from: l0, to: l0, when: "s == 0.5"}
      - {from: l0, to: l0, do: ["r = -1", "c = c - 0.1"]}
  B:
    initial: m
    locations: {m: {reward: "0"}}
    edges:
      - {from: m, to: m, do: ["c = c * 0.5"]}
"""


def test_a_lasso_ignores_a_clock_that_cannot_change_the_query():
    # before: "no lasso counterexample ... and no proof": the clock c (assigned in
    # arithmetic, so compared exactly) grows for ever, but nothing the query reads
    # depends on it; s = 0.5 for ever keeps r = 1 (A<> r < 0.5 is violated)
    r = ask(GROWING_CLOCK, "A<> r < 0.5")
    assert r.verdict is Verdict.VIOLATED, r
    assert r.trace is not None and r.trace.loop_start is not None
    rule = loop_rule(loads_model(GROWING_CLOCK, "m.yaml"), [parse_property("A<> r < 0.5",
                                                                         loads_model(GROWING_CLOCK, "m.yaml")).body])
    assert "c" not in rule.cone.clocks and "B" not in rule.cone.automata
    assert "c" in rule.encoded.clocks  # still encoded: only the comparison is smaller


DIVIDING_COUNTER = """movemo: 1
signals: {s: [-1, 1]}
variables: {r: {type: real, init: 1}, n: {type: int, init: 0}}
automata:
  A:
    initial: l0
    locations: {l0: {reward: "r"}}
    edges:
      - {from: l0, to: l0, when: "s == 0.5"}
      - {from: l0, to: l0, do: ["r = -1"]}
  B:
    initial: m
    locations: {m: {reward: "1 / (N - n)"}}
    edges:
      - {from: m, to: m, do: ["n = n + 1"]}
"""


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(min_value=2, max_value=5))
def test_no_lasso_whose_later_rounds_divide_by_zero(limit):
    # B divides by N - n, n counts up: every run stops with a model error at step N, so
    # there is no infinite run; a loop that compared only what the query reads (A, r)
    # would claim one. B's reward can fail, so B and n are compared: no lasso closes.
    text = DIVIDING_COUNTER.replace("N", str(limit))
    rule = loop_rule(loads_model(text, "m.yaml"), [parse_property("A<> r < 0.5", loads_model(text, "m.yaml")).body])
    assert "B" in rule.cone.automata and "n" in rule.cone.variables
    r = ask(text, "A<> r < 0.5")
    assert r.verdict is not Verdict.VIOLATED, r


def test_fuzz_tally_counts_model_errors_as_their_own_class():
    from movemo.fuzz.campaign import Tally, summary
    from movemo.fuzz.harness import CaseOutcome, QueryOutcome

    qs = (QueryOutcome("sup: reward", "sup", "unknown", "model error: m.yaml:3:4: division by zero", "optimize", 0.1),
          QueryOutcome("A[] x < 1", "A[]", "unknown", "timeout", "bmc", 0.1),
          QueryOutcome("A[] x < 2", "A[]", "proved", "", "k-induction", 0.1))
    t = Tally()
    t.add(CaseOutcome(seed=1, status="ok", queries=qs))
    s = summary(t)
    assert s["verdicts"] == {"model error": 1, "unknown": 1, "proved": 1}
    assert s["unknown_rate"] == round(1 / 3, 4) and s["model_error_queries"] == 1
    assert list(s["unknown_reasons"]) == ["timeout"]
    assert s["unknown_examples"] == {"timeout": [[1, "A[] x < 1"]]}


def test_simulated_extreme_values_are_exact():
    from movemo.verify import simulate

    model = loads_model(SQRT.replace("HI", "4"), "m.yaml")
    prop = parse_property("sup: reward", model)
    assert prop.target is not None
    found = simulate.extreme(model, prop.body, prop.target, 3, 1.0, seed=1)
    assert found is not None
    v, inputs = found
    assert v == simulate.exact_end_value(model, prop.body, prop.target, inputs)
    assert v <= 3 and isinstance(v, Fraction)
    # a value through sqrt(2) changes with the precision: not exact
    assert simulate.exact_end_value(model, prop.body, prop.target, [{"x": Fraction(2), "y": Fraction(0)}]) is None


DIVIDES_LATE = """movemo: 1
signals: {x: [0, 2], y: [-1, 1]}
variables: {n: {type: int, init: 0}}
automata:
  A:
    initial: a
    locations: {a: {reward: "0"}, b: {reward: "1 / x + exp(abs(y) / 1e-9)"}}
    edges:
      - {from: a, to: a, when: "n < 2", do: ["n = n + 1"]}
      - {from: a, to: b}
"""


def test_a_division_the_solver_left_open_is_found_by_a_run_with_its_place_and_trace():
    # the fuzz run's missed-model-error class (seeds 1000114, 1000241 of the long run):
    # the solver gave up on every division of a 9-automaton model, and the exp overflow
    # reachable at step 1 was only a warning; runs of the exact semantics find it
    from movemo.fuzz.oracles import check_error_trace
    from movemo.verify.sanity import Finding, _simulated_error

    model = loads_model(DIVIDES_LATE, "m.yaml")
    open_ = [Finding("warning", "division-by-zero", "m.yaml:7:30: could not decide (solver gave up)", "m.yaml:7:30")]
    out = _simulated_error(model, open_, 6, 2.0)
    [err] = [f for f in out if f.severity == "error"]
    data = dict(err.data)
    assert data["step"] == 3 and err.kind in ("division-by-zero", "exp-overflow")
    assert err.message.startswith("m.yaml:7:") and "by a run of the exact semantics" in err.message
    assert check_error_trace(model, data["trace"]) == []
    # a model without a reachable error: nothing is claimed
    safe = loads_model(DIVIDES_LATE.replace("1 / x + exp(abs(y) / 1e-9)", "1 / (x + 1)"), "m.yaml")
    assert _simulated_error(safe, open_, 6, 0.5) == open_


def test_a_reached_value_at_the_interval_bound_needs_no_solver_proof():
    # every location's reward is at most 5 (interval analysis: 5 in a, x - x <= 4 in b); a
    # step reaching 5 makes it the sup without an A[] proof; a bound the intervals do not
    # reach (x - x >= -4, but it is always 0) still needs one
    text = ("movemo: 1\nsignals: {x: [0, 4]}\n"
            "automata:\n  A:\n    initial: a\n    locations: {a: {reward: \"ite(x > 1, 5, 2)\"}, "
            "b: {reward: \"x - x\"}}\n    edges:\n      - {from: a, to: b, when: \"x > 3.5\"}\n")
    r = ask(text, "sup: reward")
    assert r.verdict is Verdict.PROVED and r.value == 5 and r.attained and "intervals" in r.engine, r
    r = ask(text, "inf: reward")
    assert r.verdict is Verdict.PROVED and r.value == 0 and "intervals" not in r.engine, r


def test_expressions_that_cannot_fail_are_recognised_in_their_checked_form():
    # clamp arrives as min(max(x, lo), hi): exp of a clamp, sqrt of a clamp at 0 and a
    # division by abs(x) + 0.5 cannot fail; sqrt(x) and 1 / x can (they make their
    # automaton part of every loop comparison)
    from movemo.verify.liveness import _partial

    def rewards(*exprs):
        locs = ", ".join(f"l{i}: {{reward: \"{e}\"}}" for i, e in enumerate(exprs))
        text = f"movemo: 1\nsignals: {{x: [-1, 1]}}\nautomata:\n  A:\n    initial: l0\n    locations: {{{locs}}}\n"
        return [_partial(loc.reward) for loc in loads_model(text, "m.yaml").automata[0].locations]

    assert rewards("exp(clamp(x, -20, 5))", "sqrt(clamp(x, 0, 1))", "1 / (abs(x) + 0.5)", "x / 4") == [False] * 4
    assert rewards("sqrt(x)", "1 / x", "exp(x * 1000)", "x ** -2") == [True] * 4
