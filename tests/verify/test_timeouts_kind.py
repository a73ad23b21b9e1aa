"""A[] queries that timed out because induction started from states it need not consider
(issue 11): a step where the model is undefined (Z3's ``x / 0`` is any value; fuzz seed
5000321) and a boolean variable that never changes (fuzz seed 5000136). Both are now
proved at k = 0, and neither turns a false property into a proved one."""

from __future__ import annotations

from hypothesis import HealthCheck, assume, given, settings

from movemo import loads_model
from movemo.errors import MovemoError
from movemo.fuzz.generator import model_specs
from movemo.fuzz.oracles import random_runs
from movemo.lang.properties import parse_property
from movemo.verify import engines
from movemo.verify.engines import Budget, Lemmas, check_property
from movemo.verify.invariants import candidates, constant_bools, houdini
from movemo.verify.results import Verdict, VerifyOptions
from movemo.verify.witness import exact_interpreter

OPTS = VerifyOptions(depth=4, timeout=10.0, jobs=1)


def lemmas_of(model) -> Lemmas:
    return Lemmas(tuple(candidates(model)), houdini(model, timeout=5.0))


def ask(model, query: str, lemmas: Lemmas | None = None, engine: str = "auto"):
    prop = parse_property(query, model)
    opts = VerifyOptions(depth=OPTS.depth, timeout=OPTS.timeout, jobs=1, engine=engine)
    return check_property(model, prop, opts, lemmas_of(model) if lemmas is None else lemmas, Budget(OPTS.timeout))


# -- induction over the defined steps ------------------------------------------------------
POWER = """movemo: 1
signals: {s: [-1, 1]}
automata:
  A:
    initial: a
    locations: {a: {reward: "sin(s) ** -2"}}
"""


def test_induction_assumes_the_step_defined():
    """``sin(s) ** -2 >= 1`` wherever it is defined; at ``s = 0`` the step is a model error,
    where Z3's division is any value (k = 0 used to fail there, for every k)."""
    model = loads_model(POWER, "m.yaml")
    r = ask(model, "A[] reward >= 1")
    assert r.verdict is Verdict.PROVED, r
    assert r.engine == "k-induction"
    assert ("defined", "induction over the defined steps") in r.details


def test_induction_over_defined_steps_still_finds_violations():
    model = loads_model(POWER, "m.yaml")
    r = ask(model, "A[] reward >= 1.5")   # s = 1 or s = -1: 1 / sin(1)^2 = 1.41...
    assert r.verdict is Verdict.VIOLATED, r
    r = ask(model, "A[] reward != 2")     # sin(s)^2 = 1/2 at an irrational s only: unknown, never proved
    assert r.verdict is not Verdict.PROVED, r


def test_defined_step_induction_needs_a_defined_first_step(monkeypatch):
    """Where every first step is undefined the model error stays the answer (no vacuous proof)."""
    model = loads_model(POWER.replace("sin(s) ** -2", "1 / (s - s)"), "m.yaml")
    calls: list = []
    real = engines._kind0_defined

    def counted(search):
        calls.append(search)
        return real(search)

    monkeypatch.setattr(engines, "_kind0_defined", counted)
    r = ask(model, "A[] reward >= s")  # (1 / 0 is one value to Z3: not inductive for every s)
    assert r.verdict is Verdict.UNKNOWN and r.model_error, r
    assert not calls


# -- constant booleans ---------------------------------------------------------------------
FLAG = """movemo: 1
signals: {s: [-1, 1]}
variables:
  b: {type: bool, init: false}
  c: {type: bool, init: true}
automata:
  A:
    initial: a
    locations: {a: {reward: "s"}, b: {reward: "100"}}
    edges:
      - {from: a, to: b, when: "b && s > 0"}
      - {from: a, to: a, do: ["c = true"]}
"""


def test_a_boolean_that_never_changes_is_a_lemma():
    model = loads_model(FLAG, "m.yaml")
    assert constant_bools(model) == {"b": False, "c": True}
    lem = lemmas_of(model)
    kept = {lem.candidates[i].text for i in lem.keep}
    assert {"b == false", "c == true"} <= kept
    assert "A.b => false" in kept  # entered only when b holds: never
    r = ask(model, "A[] reward <= 1", lem, engine="kind")
    assert r.verdict is Verdict.PROVED and r.engine == "k-induction", r


def test_a_boolean_that_changes_is_no_constant():
    model = loads_model(FLAG.replace('do: ["c = true"]', 'do: ["b = s > 0.5"]'), "m.yaml")
    assert constant_bools(model) == {"c": True}
    r = ask(model, "A[] reward <= 1")
    assert r.verdict is Verdict.VIOLATED, r
    assert r.trace is not None and dict(r.trace.steps[-1].locations)["A"] == "b"


@settings(max_examples=8, deadline=None, suppress_health_check=list(HealthCheck))
@given(model_specs())
def test_constant_booleans_hold_on_generated_runs(spec):
    """A boolean :func:`constant_bools` names keeps its value on every run of the exact semantics."""
    try:
        model = loads_model(spec.yaml(), "m.yaml")
    except MovemoError:  # (the strategy draws some models `movemo check` refuses)
        assume(False)
    consts = constant_bools(model)
    for inputs in random_runs(model, 4, 12, seed=1):
        it = exact_interpreter(model)
        for sv in inputs:
            try:
                it.step(sv)
            except (ZeroDivisionError, ValueError, ArithmeticError):
                break
            for name, value in consts.items():
                assert it.variables[name] == value, (name, spec.yaml())


# -- Houdini: a round that gives up drops the hard candidates, not every candidate ---------
HARD = """movemo: 1
signals: {s: [-3, 3]}
variables:
  r: {type: real, init: 0, range: [0, 9]}
automata:
  A:
    initial: a
    locations: {a: {reward: "r"}, b: {reward: "-r"}}
    edges:
      - {from: a, to: b, when: "sqrt(abs(s)) >= s * s", do: ["r = s * s"]}
      - {from: b, to: a, when: "r * r >= 0 && s > 0"}
"""


def test_houdini_keeps_the_easy_lemmas_where_a_round_gives_up(monkeypatch):
    """Seed 5000783: one round with ``sqrt(abs(f)) >= s * s`` among the candidates timed out
    and the part kept nothing. Where a round gives up now (forced here), the hard candidates
    go and the rest is decided as usual, and what is kept is inductive."""
    import z3

    from movemo.verify import invariants, lemma_cache

    model = loads_model(HARD, "m.yaml")
    cands = candidates(model)
    hard = {i for i, c in enumerate(cands) if invariants._hard(c)}
    assert hard
    real = z3.Solver.check

    def gives_up(self, *assumptions):  # Z3 giving up on every round with a hard candidate
        if any(str(a).startswith("houdini!") and int(str(a).split("!")[1]) in hard for a in assumptions):
            return z3.unknown
        return real(self, *assumptions)

    monkeypatch.setattr(z3.Solver, "check", gives_up)
    kept = houdini(model, timeout=5.0)
    monkeypatch.undo()
    texts = {cands[i].text for i in kept}
    assert {"r >= 0", "r <= 9"} <= texts, texts
    assert not any(invariants._hard(cands[i]) for i in kept)
    assert lemma_cache.inductive(model, cands, kept, timeout=5.0)
