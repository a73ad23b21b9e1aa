"""Houdini part by part (:func:`movemo.verify.invariants.lemma_groups`): sound, and the
same lemmas as one Houdini run on the whole model.

The lemmas of a model of independent parts are derived on each part's cone alone (the
solver's rounds on one encoding of the whole step grew faster than the model). These
tests check the pieces on generated models (hypothesis, through the fuzz generator)
and on the shipped TORCS model: the parts share no state, the kept lemmas hold on
simulated runs of the exact semantics, and the answer is the whole-model Houdini's.
"""

from __future__ import annotations

import random
from pathlib import Path

from hypothesis import HealthCheck, given, settings

from movemo.errors import MovemoError
from movemo.fuzz.generator import GenConfig, generate_model, model_specs
from movemo.fuzz.oracles import uses_transcendental
from movemo.lang.loader import load_model, loads_model
from movemo.semantics import Interpreter
from movemo.verify import invariants, lemma_cache
from movemo.verify.cone import components, cone_of
from movemo.verify.invariants import Candidate, candidates, houdini, lemma_groups

ROOT = Path(__file__).resolve().parents[2]
SETTINGS = settings(max_examples=12, deadline=None, derandomize=True, database=None,
                    suppress_health_check=list(HealthCheck))
SEVERAL = GenConfig(max_automata=4, many_automata=0.3, max_many=6)  # models of several parts


def _model(spec):
    try:
        return loads_model(spec.yaml(), "fuzz.yaml")
    except MovemoError:
        return None


def _whole(model, cands):
    """One group: the whole model's cone with every candidate (Houdini as it was)."""
    return [(cone_of(model, (), everything=True), list(range(len(cands))))]


def _houdini_whole(model, monkeypatch) -> tuple[int, ...]:
    with monkeypatch.context() as m:
        m.setattr(invariants, "lemma_groups", _whole)
        return houdini(model, timeout=10)


@SETTINGS
@given(spec=model_specs(SEVERAL))
def test_parts_share_no_state_and_cover_every_automaton(spec):
    model = _model(spec)
    if model is None:
        return
    parts = components(model)
    names = [a for p in parts for a in p.automata]
    assert sorted(names) == sorted(a.name for a in model.automata)  # each automaton in one part
    for i, p in enumerate(parts):
        for other in parts[i + 1:]:
            assert not (p.variables | p.clocks) & (other.variables | other.clocks)
    for a in model.automata:  # a part holds everything its automata depend on
        part = next(p for p in parts if a.name in p.automata)
        dep = cone_of(model, [invariants.At(a.name, a.initial, ty=invariants.BOOL)])
        assert dep.automata <= part.automata and dep.variables <= part.variables and dep.clocks <= part.clocks


def _holds(it: Interpreter, c: Candidate, locations: dict) -> bool:
    if c.kind == "init":
        return True
    if c.kind == "locfact":
        if locations[c.automaton] != c.location:
            return True
        assert c.atom is not None  # a location fact has its atom
        return bool(it.evaluate(c.atom)) == c.polarity
    name = str(c.name)
    if c.kind == "const":  # a boolean variable that keeps its value
        return it.variables[name] == c.polarity
    v = it.variables[name] if name in it.variables else it.clocks[name]
    if c.lo is not None:
        return v >= c.lo
    assert c.hi is not None  # a range or interval candidate has one bound
    return v <= c.hi


def _exact_runs(model, kept: list[Candidate], seed: int, runs: int = 4, steps: int = 25) -> None:
    """Every kept lemma holds after every step of random exact runs (signals at their ends,
    the middle and random rationals); a run restarts where the environment's assumptions fail."""
    rng = random.Random(seed)
    it = Interpreter(model, exact=True)
    for _ in range(runs):
        it.reset()
        for k in range(steps):
            sig = {}
            for el in model.signal_elements:
                sig[el.key] = rng.choice([el.lo, el.hi, (el.lo + el.hi) / 2,
                                          el.lo + (el.hi - el.lo) * rng.randrange(0, 1001) / 1000])
            try:
                r = it.step(sig)
            except (ZeroDivisionError, ValueError, ArithmeticError):
                break
            if any(v.startswith("assumption") for v in r.violations):
                break
            for c in kept:
                try:
                    ok = _holds(it, c, r.locations)
                except (ZeroDivisionError, ValueError, ArithmeticError):
                    continue
                assert ok, f"lemma {c.text} false after step {k + 1} of an exact run"


@SETTINGS
@given(spec=model_specs(SEVERAL))
def test_kept_lemmas_hold_on_exact_runs_of_generated_models(spec):
    model = _model(spec)
    if model is None or uses_transcendental(model):
        return
    cands = candidates(model)
    kept = [cands[i] for i in houdini(model, timeout=10)]
    _exact_runs(model, kept, seed=len(spec.yaml()))


def test_parts_give_the_whole_models_lemmas_on_generated_models(monkeypatch):
    """Part by part, Houdini keeps exactly what it keeps on the whole model (seeded models
    of several parts; the parts' answer is always a subset: each part's is inductive)."""
    checked = 0
    for seed in range(40):
        model = _model(generate_model(7000 + seed, SEVERAL))
        if model is None or len(components(model)) < 2:
            continue
        parts = houdini(model, timeout=10)
        assert set(parts) <= set(_houdini_whole(model, monkeypatch))
        assert parts == _houdini_whole(model, monkeypatch), f"seed {7000 + seed}"
        checked += 1
        if checked == 6:
            break
    assert checked >= 3


def test_torcs_lemmas_are_the_whole_models_and_pass_the_cache_check(monkeypatch):
    model = load_model(ROOT / "models" / "torcs.yaml")
    cands = candidates(model)
    assert len(lemma_groups(model, cands)) > 1  # TORCS has independent parts
    kept = houdini(model, timeout=30)
    assert kept == _houdini_whole(model, monkeypatch)
    assert lemma_cache.inductive(model, cands, kept, timeout=30)
    # a candidate Houdini dropped makes the set fail the check (in its part)
    dropped = next(i for i, c in enumerate(cands) if i not in kept and c.kind == "locfact")
    assert not lemma_cache.inductive(model, cands, tuple(sorted((*kept, dropped))), timeout=30)


def test_a_variable_that_only_grows_keeps_its_initial_value_as_a_bound():
    """The intervals lose ``r``'s lower bound to ``1 / s`` (guarded by ``s >= 1/3``, which
    they do not use to bound ``s``): the ``r >= init`` candidate brings it back, and
    Houdini drops the upper one (``r`` grows)."""
    from movemo.lang.build import ModelBuilder

    b = ModelBuilder("grows")
    b.signal("s", 0, 1)
    b.variable("r", "real", "-0.5")
    a = b.automaton("A", "l0")
    a.location("l0", reward="r")
    a.edge("l0", "l0", when="s >= 1/3", do=["r = 1 / s"])
    m = b.build()
    cands = candidates(m)
    kept = {cands[i].text for i in houdini(m, timeout=10)}
    assert "r >= -1/2" in kept and "r <= -1/2" not in kept
    _exact_runs(m, [c for c in cands if c.text in kept], seed=1)
