"""``A[]``/``E<>`` queries that ended ``unknown`` with a cheap, sound answer (issue 11,
item 5): one test per class of the last long fuzz run, on a small model written for it
and on the generated model of the run (``generate_model(seed, LONG_CONFIG)``), and a
check on generated models that the new lemma candidates are only kept where they hold."""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

from hypothesis import HealthCheck, given, settings

from movemo import loads_model
from movemo.errors import MovemoError
from movemo.fuzz.generator import model_specs
from movemo.fuzz.oracles import MODEL_ERRORS, random_runs
from movemo.lang.loader import load_model
from movemo.lang.model import Model
from movemo.lang.properties import parse_property
from movemo.semantics import Interpreter
from movemo.verify import witness
from movemo.verify.engines import Budget, Lemmas, check_property
from movemo.verify.invariants import candidates, houdini, intervals
from movemo.verify.results import QueryResult, Verdict, VerifyOptions
from movemo.verify.runner import derive_lemmas

OPTS = VerifyOptions(depth=15, timeout=20.0, jobs=1)


def ask(model: Model, query: str, lemmas: Lemmas | None = None) -> QueryResult:
    prop = parse_property(query, model)
    return check_property(model, prop, OPTS, derive_lemmas(model, 5.0) if lemmas is None else lemmas,
                          Budget(OPTS.timeout))


MODELS = Path(__file__).parent / "models_long_run"


def generated(seed: int) -> Model:
    """The long run's model of ``seed`` (``generate_model(seed, LONG_CONFIG)`` when it was
    found; kept as a file, so that a later change of the generator does not change it)."""
    return load_model(MODELS / f"fuzz_{seed}.yaml")


# -- a division by zero on every run: the model error is the answer ------------------------
DIVIDES = """movemo: 1
signals: {x: [0.1, 0.3]}
functions: {"f": "(x - x)"}
automata:
  A:
    initial: a
    locations: {a: {reward: "x"}}
    edges:
      - {from: a, to: a, when: "(x / f) == 2", do: []}
  B:
    initial: a
    locations: {a: {reward: "1"}, b: {reward: "2"}}
    edges:
      - {from: a, to: b, when: "A.a && x <= 0.2"}
"""


def _assert_model_error(r: QueryResult, where: str) -> None:
    assert r.verdict is Verdict.UNKNOWN, r
    assert (r.reason or "").startswith("model error") and where in (r.reason or ""), r.reason
    assert r.model_error and r.error_trace is not None
    trace_inputs = [dict(s.signals) for s in r.error_trace.steps]
    assert trace_inputs, r.error_trace


def test_a_division_by_zero_at_every_step_is_the_model_error_not_no_violation():
    # before: "unknown (no violation up to depth 15)": BMC only looks at defined runs, and
    # every run divides by zero at step 1 (SPEC 3 and 6: a model error, exit status 2)
    model = loads_model(DIVIDES, "m.yaml")
    for query in ("A[] !B.b", "E<> B.b"):
        r = ask(model, query)
        _assert_model_error(r, "division by zero in the guard of edge A#0")
        assert "at step 1" in (r.reason or "")


def test_a_division_that_is_never_by_zero_is_no_model_error():
    model = loads_model(DIVIDES.replace("(x - x)", "(x + 1)"), "m.yaml")
    assert ask(model, "A[] !B.b").verdict is Verdict.VIOLATED
    assert ask(model, "A[] B.a || B.b").verdict is Verdict.PROVED


def test_generated_model_errors_of_the_long_run():
    # 2000088 `A[] !A1.l2`, 2000156 `E<> reward <= -0.1`: both "no ... up to depth 15" before
    m88, m156 = generated(2000088), generated(2000156)
    r = ask(m88, "A[] !A1.l2")
    _assert_model_error(r, "division by zero in the guard of edge A0#0")
    r = ask(m156, "E<> reward <= -0.1")
    _assert_model_error(r, "division by zero in the reward of A2.l1")
    # no run of these cones has a defined step: what k-induction proves stays proved
    assert ask(m88, "A[] c0 >= 0.44999999999999999999").verdict is Verdict.PROVED
    assert ask(m156, "A[] A1.reward == 100").verdict is Verdict.PROVED


# -- a location no edge enters, a clock kept >= 0 past a dead edge ------------------------
UNENTERED = """movemo: 1
dt: 0.1
signals: {x: [0, 0.45]}
clocks: [c]
automata:
  A:
    initial: c
    locations: {a: {reward: "0.5"}, b: {reward: "-5"}, c: {reward: "exp(clamp(1 + exp(x), -20, 5))"}}
  B:
    initial: a
    locations: {a: {reward: "c - x"}}
    edges:
      - {from: a, to: a, when: "x > 1", do: ["c = c - 1"]}
      - {from: a, to: a, when: "x != 0.45", do: ["c = 0"]}
"""


def test_lemmas_that_an_unentered_location_and_a_dead_edge_give():
    model = loads_model(UNENTERED, "m.yaml")
    assert intervals(model, prune=True)["c"][0] == 0  # the edge `x > 1` never fires: c - 0.1 is not a bound
    assert intervals(model)["c"][0] is None  # (the analysis other callers use is unchanged)
    texts = {c.text for c in candidates(model)}
    assert {"A.a => false", "A.b => false"} <= texts and "A.c => false" not in texts
    lemmas = derive_lemmas(model, 5.0)
    kept = {lemmas.candidates[i].text for i in lemmas.keep}
    assert {"A.a => false", "A.b => false", "c >= 0"} <= kept
    # reward >= exp(2) - 0.45 everywhere; without the lemmas k-induction starts in A.b (reward -5)
    for query in ("A[] reward != 1", "A[] reward > 2"):
        assert ask(model, query, lemmas).verdict is Verdict.PROVED, query
    assert ask(model, "A[] reward > 8", lemmas).verdict is Verdict.VIOLATED  # exp(2) < 8 at x = 0


RESET = """movemo: 1
dt: 0.1
signals: {x: [0, 1]}
clocks: [c]
automata:
  A:
    initial: a
    locations: {a: {reward: "0"}, b: {reward: "-1"}}
    edges:
      - {from: a, to: b, when: "c > 0.05"}
  B:
    initial: a
    locations: {a: {}}
    edges:
      - {from: a, to: a, do: ["c = 0"]}
"""


def test_a_location_entered_through_a_clock_guard_is_not_unentered():
    # c is 0 after every step but 0.1 where the guards read it: A.b is entered at step 1
    model = loads_model(RESET, "m.yaml")
    # (every location but the initial one is a candidate; Houdini must not keep A.b's)
    cands = candidates(model)
    assert not [cands[i].text for i in houdini(model) if cands[i].text.endswith("=> false")]
    assert ask(model, "A[] reward >= 0").verdict is Verdict.VIOLATED


def test_generated_reward_lower_bounds_of_the_long_run():
    # 2000133 (timeout / no violation up to depth 15 before), 2000003 (timeout before)
    m = generated(2000133)
    lemmas = derive_lemmas(m, 5.0)
    for query in ("A[] reward != 1", "A[] ((3 - 1) != reward)"):
        assert ask(m, query, lemmas).verdict is Verdict.PROVED, query
    assert ask(m, "A[] (s0 != K0)", lemmas).verdict is Verdict.VIOLATED
    assert ask(generated(2000003), "A[] A2.l0 imply reward > 0.3").verdict is Verdict.PROVED


# -- an environment no input meets: no run, every E<> unreachable -------------------------
NO_RUN = """movemo: 1
dt: "1/3"
signals: {x: [-5, -1], y: [0, 1]}
assume: ["tanh(x) < -4.9"]
clocks: [c]
automata:
  A:
    initial: a
    locations: {a: {reward: "y"}}
"""


def test_an_environment_no_input_meets_has_no_reachable_step():
    # before: "unknown (no witness up to depth 15)": the query's cone (the clock) kept no
    # assumption, and c >= 100 needs 300 steps
    model = loads_model(NO_RUN, "m.yaml")
    r = ask(model, "E<> c >= 100")
    assert r.verdict is Verdict.UNREACHABLE, r
    assert ask(model, "A[] y < 0").verdict is Verdict.PROVED
    ok = loads_model(NO_RUN.replace("-4.9", "-0.5"), "m.yaml")
    assert ask(ok, "A[] y < 0").verdict is Verdict.VIOLATED
    assert ask(ok, "E<> c >= 100").verdict is not Verdict.UNREACHABLE  # reachable at step 300
    r = ask(generated(2000105), "E<> c1 >= 100")
    assert r.verdict is Verdict.UNREACHABLE, r


# -- on generated models: the new candidates Houdini keeps hold on every run -------------
def _runs(model: Model):
    for inputs in random_runs(model, 3, 12, seed=5):
        it = Interpreter(model, exact=True)
        for sv in inputs:
            try:
                r = it.step({k: Fraction(v) for k, v in sv.items()})
            except MODEL_ERRORS:
                break
            if witness.env_violations(r):
                break
            yield r


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(model_specs())
def test_kept_location_and_clock_lemmas_hold_on_generated_runs(spec):
    try:
        model = loads_model(spec.yaml(), "fuzz.yaml")
    except MovemoError:
        return
    cands = candidates(model)
    keep = houdini(model, timeout=3.0)
    never = {(c.automaton, c.location) for i, c in enumerate(cands)
             if i in keep and c.kind == "locfact" and c.text.endswith("=> false")}
    nonneg = {c.name for i, c in enumerate(cands) if i in keep and c.kind == "interval" and c.lo == 0}
    for r in _runs(model):
        entered = set(r.locations.items())
        assert not (never & entered), (never & entered, spec.yaml())
        for name in nonneg:
            assert r.clocks.get(name, r.variables.get(name, 0)) >= 0, (name, spec.yaml())
