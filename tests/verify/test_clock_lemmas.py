"""Clock lemmas and deep clock targets (issue 11, long run seeds 7000481, 7000167, 7000297).

- A clock halved on every step stays small: the whole-step interval analysis
  (:func:`sequential_intervals`) gives the bound k-induction needs (``A[] c != 25``).
- A clock only ever reset to multiples of ``dt`` is on the grid of ``dt``
  (:func:`grid_lemmas`): ``A[] c != 199.999999999`` at ``dt = 0.05`` is proved.
- A long periodic run that keeps resetting the watched clock stops early, so the
  falsifier gets to try the runs that may reach a deep target.
"""

from __future__ import annotations

from fractions import Fraction

from hypothesis import HealthCheck, assume, given, settings

from movemo import loads_model
from movemo.errors import MovemoError
from movemo.fuzz.generator import model_specs
from movemo.fuzz.oracles import random_runs
from movemo.lang.properties import parse_property
from movemo.verify import simulate
from movemo.verify.engines import Budget, Lemmas, check_property
from movemo.verify.invariants import candidates, grid_lemmas, houdini, sequential_intervals
from movemo.verify.results import Verdict, VerifyOptions
from movemo.verify.witness import exact_interpreter

OPTS = VerifyOptions(depth=4, timeout=10.0, jobs=1)


def lemmas_of(model) -> Lemmas:
    return Lemmas(tuple(candidates(model)), houdini(model, timeout=5.0))


def ask(model, query: str):
    prop = parse_property(query, model)
    return check_property(model, prop, OPTS, lemmas_of(model), Budget(OPTS.timeout))


# -- a clock halved on every step -----------------------------------------------------------
HALVED = """movemo: 1
dt: "1/3"
signals: {s: [-100, -0.5]}
clocks: [c]
automata:
  A:
    initial: a
    locations: {a: {reward: "c"}}
    edges:
      - {from: a, to: a, when: "s <= -50", do: ["c = 0"]}
      - {from: a, to: a, do: ["c = c * 0.5"]}
"""


def test_a_clock_halved_every_step_is_bounded_and_the_far_value_is_proved_unreachable():
    model = loads_model(HALVED, "m.yaml")
    lo, hi = sequential_intervals(model)["c"]
    assert lo is not None and hi is not None and lo >= 0 and Fraction(1, 3) <= hi <= 1  # c < 1/3 always
    r = ask(model, "A[] c != 25")
    assert r.verdict is Verdict.PROVED and r.engine == "k-induction", r


def test_the_bound_does_not_prove_what_is_false():
    # c: 1/6, 1/4, 7/24, 5/16 > 0.3 at step 4 (s > -50 throughout)
    model = loads_model(HALVED, "m.yaml")
    r = ask(model, "A[] c < 0.3")
    assert r.verdict is Verdict.VIOLATED, r
    assert r.trace is not None and len(r.trace.steps) == 4


# -- a clock on the grid of dt --------------------------------------------------------------
GRID = """movemo: 1
dt: 0.05
signals: {s: [0, 1]}
clocks: [c]
automata:
  A:
    initial: a
    locations: {a: {reward: "c"}, b: {}}
    edges:
      - {from: a, to: a, when: "s > 0.5", do: ["c = 0"]}
      - {from: b, to: b, do: ["c = c * 0.5"]}
"""


def test_a_clock_reset_to_zero_is_on_the_grid_and_a_value_between_grid_points_is_unreachable():
    model = loads_model(GRID, "m.yaml")
    lem = lemmas_of(model)
    assert [c.name for c in grid_lemmas(model, list(lem.candidates), lem.keep)] == ["c"]
    assert all(c.kind != "grid" for c in (lem.candidates[i] for i in lem.keep))  # (kept apart)
    r = ask(model, "A[] c != 199.999999999")
    assert r.verdict is Verdict.PROVED and r.engine == "k-induction", r
    assert ("grid", "induction with the clocks on the grid of dt") in r.details
    r = ask(model, "A[] c != 0.15")  # three steps without a reset
    assert r.verdict is Verdict.VIOLATED, r


def test_a_reachable_update_off_the_grid_means_no_grid_lemma():
    model = loads_model(GRID.replace("initial: a", "initial: b"), "m.yaml")
    lem = lemmas_of(model)
    assert grid_lemmas(model, list(lem.candidates), lem.keep) == []
    # c: 0.025, 0.0375, 0.04375, ...: never a multiple of 0.05 again, but nothing says so
    r = ask(model, "A[] c != 199.999999999")
    assert r.verdict is not Verdict.VIOLATED, r


@settings(max_examples=8, deadline=None, suppress_health_check=list(HealthCheck))
@given(model_specs())
def test_whole_step_bounds_and_grid_lemmas_hold_on_generated_runs(spec):
    """The bounds :func:`sequential_intervals` gives and the grid lemmas Houdini's lemmas
    prove hold after every step of runs of the exact semantics."""
    try:
        model = loads_model(spec.yaml(), "m.yaml")
    except MovemoError:  # (the strategy draws some models `movemo check` refuses)
        assume(False)
    bounds = sequential_intervals(model)
    cands = candidates(model)
    grid = [str(c.name) for c in grid_lemmas(model, cands, houdini(model, timeout=2.0))]
    for inputs in random_runs(model, 3, 12, seed=1):
        it = exact_interpreter(model)
        for sv in inputs:
            try:
                it.step(sv)
            except (ZeroDivisionError, ValueError, ArithmeticError):
                break
            values = {**it.variables, **it.clocks}
            for name, (lo, hi) in bounds.items():
                v = values[name]
                assert (lo is None or v >= lo) and (hi is None or v <= hi), (name, v, lo, hi, spec.yaml())
            for clock in grid:
                assert (Fraction(it.clocks[clock]) / model.dt).denominator == 1, (clock, spec.yaml())


# -- long runs that keep resetting the watched clock stop early ------------------------------
RESET = """movemo: 1
dt: 1
signals: {x: [0.6, 1]}
variables:
  n: {type: int, init: 0, range: [0, 10000]}
clocks: [c, d]
automata:
  A:
    initial: a
    locations: {a: {}}
    edges:
      - {from: a, to: a, when: "x > 0.5", do: ["c = 0"]}
"""


def _run_lengths(model, watch) -> list[int]:
    import random

    pools = simulate.Pools({"x": [Fraction(1)]})  # every input resets c (d grows: no state repeats)
    lengths, n = [], 0
    for inputs, _it in simulate._long_runs(model, pools, float("inf"), random.Random(0), watch):
        if inputs is None:
            lengths.append(n)
            if len(lengths) == 2:
                return lengths
        else:
            n = len(inputs)
    return lengths


def test_a_long_run_that_resets_the_watched_clock_stops_early():
    model = loads_model(RESET, "m.yaml")
    prop = parse_property("E<> c >= 1000", model)
    assert simulate.deep_names(model, prop.body, 45) == {"c"}
    assert all(n <= simulate.STALL_STEPS + 2 for n in _run_lengths(model, frozenset({"c"})))
    # watching d (which grows on every step), the same runs go on
    assert all(n > 4 * simulate.STALL_STEPS for n in _run_lengths(model, frozenset({"d"})))


def test_the_long_runs_watch_the_clocks_of_a_deep_target_not_its_counters():
    model = loads_model(RESET, "m.yaml")
    pools = simulate.Pools({"x": [Fraction(1)]})
    clock = simulate.Falsifier(model, parse_property("E<> c >= 1000", model).body, "E<>", 45, pools)
    assert clock.deep and clock.watch == {"c"}
    counter = simulate.Falsifier(model, parse_property("A[] n < 3000", model).body, "A[]", 45, pools)
    assert counter.deep and counter.watch == frozenset()
