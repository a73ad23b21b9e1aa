"""Reward queries decided by composing per-automaton reward ranges (movemo/verify/compose.py).

The ranges must hold at every reachable step (checked against runs of the exact
semantics on generated models), and a composed verdict must agree with the monolithic
engines wherever both decide.
"""

from __future__ import annotations

import random
import sys
import time
from dataclasses import replace
from fractions import Fraction
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings

from movemo import load_model, load_properties
from movemo.fuzz.generator import CI_CONFIG, generate_model, model_specs
from movemo.lang.expr import AutoReward, BoolLit, TotalReward
from movemo.lang.loader import loads_model
from movemo.lang.properties import parse_property
from movemo.verify import Verdict, VerifyOptions
from movemo.verify.compose import (
    _atom_facts,
    _value_range,
    applies,
    automaton_ranges,
    check_composed,
    decide,
    location_ranges,
)
from movemo.verify.engines import Budget, Lemmas, check_property
from movemo.verify.invariants import candidates, houdini
from movemo.verify.runner import verify_properties
from movemo.verify.simulate import _runs, input_pools

ROOT = Path(__file__).resolve().parents[2]
OPTS = VerifyOptions(depth=4, timeout=5.0, jobs=1)


def _lemmas(model) -> Lemmas:
    return Lemmas(tuple(candidates(model)), houdini(model, timeout=5.0))


def _lit(v: Fraction) -> str:
    return f"({v.numerator}/{v.denominator})" if v.denominator != 1 else f"({v.numerator})"


def _load(spec):
    try:
        return loads_model(spec.yaml(), "fuzz.yaml")
    except Exception:  # noqa: BLE001 - a generated model check rejects is not this test's subject
        return None


# -- the pieces ----------------------------------------------------------------------------
def test_decide_is_three_valued():
    model = load_model(ROOT / "models" / "fig1.yaml")
    ranges = {"Reward": (Fraction(-1), Fraction(1))}
    body = lambda q: parse_property(q, model).body  # noqa: E731
    assert decide(model, body("A[] reward >= -1 && reward <= 1"), ranges) is True
    assert decide(model, body("A[] reward > 1 || reward < -1"), ranges) is False
    assert decide(model, body("A[] reward == 1 || reward == -1"), ranges) is None  # needs the model
    assert decide(model, body("A[] reward < 1"), ranges) is None
    assert decide(model, body("A[] !(reward > 2) && Reward.reward * 2 <= 2"), ranges) is True
    assert decide(model, body("A[] reward <= 1"), {"Reward": (Fraction(2), Fraction(1))}) is None  # empty


def test_atom_facts_read_intervals_only():
    model = load_model(ROOT / "models" / "torcs.yaml")
    atom = lambda t: parse_property(f"A[] {t}", model).body  # noqa: E731
    assert _atom_facts(atom("oppAhead < 10"), True) == [("signal", "oppAhead", (None, Fraction(10)))]
    assert _atom_facts(atom("oppAhead < 10"), False) == [("signal", "oppAhead", (Fraction(10), None))]
    assert _atom_facts(atom("abs(trackPos) <= 0.6"), True) == [("signal", "trackPos",
                                                                 (Fraction(-3, 5), Fraction(3, 5)))]
    assert _atom_facts(atom("abs(trackPos) > 0.6"), True) == []  # not an interval
    assert _atom_facts(atom("oppAhead >= 10 && oppAhead < 30"), False) == []  # a disjunction
    assert len(_atom_facts(atom("oppAhead >= 10 && oppAhead < 30"), True)) == 2


def test_torcs_ranges_and_the_combined_bound():
    model = load_model(ROOT / "models" / "torcs.yaml")
    lemmas = _lemmas(model)
    ranges = automaton_ranges(model, lemmas)
    assert ranges["Ahead"] == (-1, 0) and ranges["Overtake"] == (0, 0)
    assert ranges["TrackPos"][1] == 1 and ranges["TrackPos"][0] >= -1
    prop = parse_property("A[] reward >= -8 && reward <= 2", model)
    r = check_composed(model, prop, lemmas, Budget(10))
    assert r is not None and r.verdict == Verdict.PROVED and r.engine == "composition"
    # a bound the ranges do not show is left to the monolithic engines (here it is reached)
    assert check_composed(model, parse_property("E<> reward > 1.9", model), lemmas, Budget(10)) is None
    r = check_composed(model, parse_property("E<> reward > 2", model), lemmas, Budget(10))
    assert r is not None and r.verdict == Verdict.UNREACHABLE


def test_only_reward_queries_are_composed():
    model = load_model(ROOT / "models" / "torcs.yaml")
    for text, ok in (("A[] reward <= 2", True), ("A[] TrackPos.reward <= 1", True), ("A[] trackPos <= 5", False),
                     ("A[] TrackPos.CenterRoad imply TrackPos.reward > 0.2", True),
                     ("A[] TrackPos.CenterRoad && trackPos > 0 imply TrackPos.reward > 0.2", False),
                     ("A[] TrackPos.CenterRoad", False), ("sup: reward", False)):
        assert applies(model, parse_property(text, model)) is ok, text


def test_without_lemmas_the_ranges_are_looser_and_still_sound():
    model = load_model(ROOT / "models" / "torcs.yaml")
    loose, tight = automaton_ranges(model, Lemmas()), automaton_ranges(model, _lemmas(model))
    for n, (lo, hi) in tight.items():
        llo, lhi = loose[n]
        assert llo is None or (lo is not None and llo <= lo), n
        assert lhi is None or (hi is not None and lhi >= hi), n


def test_shipped_model_verdicts_through_the_runner():
    """The composed queries of torcs.q answer as before (proved), fig1's equality is left to k-induction."""
    model = load_model(ROOT / "models" / "torcs.yaml")
    props = [p for p in load_properties(ROOT / "properties" / "torcs.q", model) if applies(model, p)]
    assert len(props) == 17  # lines 18-24, 64-95 (a location and its reward), 106-124 and 141
    res = verify_properties(model, props, VerifyOptions(jobs=1, timeout=20))
    got = {r.line: (r.verdict, r.engine) for r in res}
    assert got.pop(141)[0] == Verdict.REACHABLE  # E<> reward > 1.9: a witness, found by BMC
    # LimitRoad's box is |trackPos| <= 1 (0.6 < |trackPos| is no interval): 0.2 is not excluded
    assert got.pop(21) == (Verdict.PROVED, "k-induction")
    assert set(got.values()) == {(Verdict.PROVED, "composition")}, got
    fig1 = load_model(ROOT / "models" / "fig1.yaml")
    r = verify_properties(fig1, [parse_property("A[] reward == 1 || reward == -1", fig1)], OPTS)[0]
    assert r.verdict == Verdict.PROVED and r.engine != "composition"


def test_scaled_model_combined_query():
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from verify import scaled_torcs, scaling_queries

    model = scaled_torcs(1)
    lemmas = _lemmas(model)
    prop = parse_property(scaling_queries(1)[-1], model)
    r = check_composed(model, prop, lemmas, Budget(10))
    assert r is not None and r.verdict == Verdict.PROVED
    too_tight = parse_property("A[] reward <= 1", model)  # 2 is reached
    assert check_composed(model, too_tight, lemmas, Budget(10)) is None


# -- generated models ------------------------------------------------------------------------
def _observed_within(model, ranges, seconds: float, seed: int) -> None:
    """Every reward that runs of the exact semantics (boundary-aimed inputs) reach lies in its range."""
    pools = input_pools(model, BoolLit(True, ty="bool"), time.monotonic() + seconds / 3)
    for _inputs, it in _runs(model, pools, 6, time.monotonic() + seconds, random.Random(seed)):
        if it is None:  # (the end of a run)
            continue
        for name, (lo, hi) in ranges.items():
            v = it.evaluate(AutoReward(name, ty="real"))
            assert (lo is None or v >= lo) and (hi is None or v <= hi), (name, v, lo, hi)


@settings(max_examples=8, deadline=None, suppress_health_check=list(HealthCheck))
@given(model_specs(CI_CONFIG))
def test_ranges_hold_on_runs_of_generated_models(spec):
    model = _load(spec)
    if model is None:
        return
    lemmas = _lemmas(model)
    _observed_within(model, automaton_ranges(model, lemmas), 0.3, seed=1)


def _queries(model, ranges) -> list[str]:
    """Bounds at, inside and beyond the composed ranges (some composed, some not)."""
    out = []
    for name, (lo, hi) in ranges.items():
        if hi is not None:
            out += [f"A[] {name}.reward <= {_lit(hi)}", f"A[] {name}.reward < {_lit(hi)}",
                    f"E<> {name}.reward > {_lit(hi)}", f"E<> {name}.reward >= {_lit(hi)}"]
        if lo is not None:
            out += [f"A[] {name}.reward >= {_lit(lo)}", f"A[] {name}.reward > {_lit(lo + Fraction(1, 10))}"]
    return out


def _location_queries(model, lemmas) -> list[str]:
    """Per location: its reward bounds under ``A.l imply``, and beyond them under ``E<> A.l &&``."""
    out = []
    for name, locs in location_ranges(model, lemmas)[1].items():
        for loc, (lo, hi) in locs.items():
            if hi is not None:
                out += [f"A[] {name}.{loc} imply {name}.reward <= {_lit(hi)}",
                        f"E<> {name}.{loc} && {name}.reward > {_lit(hi)}"]
            if lo is not None:
                out += [f"A[] !{name}.{loc} || {name}.reward >= {_lit(lo)}"]
    return out


@pytest.mark.parametrize("seed", (3, 4, 7, 8))
def test_location_cases_agree_with_the_monolithic_ones(seed):
    model = _load(generate_model(seed))
    if model is None:
        pytest.skip("the generator made a model check rejects")
    lemmas = _lemmas(model)
    decided = 0
    for text in _location_queries(model, lemmas)[:8]:
        prop = parse_property(text, model)
        composed = check_composed(model, prop, lemmas, Budget(5))
        if composed is None:
            continue
        decided += 1
        assert composed.verdict in (Verdict.PROVED, Verdict.UNREACHABLE), text
        mono = check_property(model, prop, OPTS, lemmas, Budget(5))
        assert mono.verdict not in (Verdict.VIOLATED, Verdict.REACHABLE), (text, mono)
    assert decided


@pytest.mark.parametrize("seed", range(6))
def test_composed_verdicts_agree_with_the_monolithic_ones(seed):
    spec = generate_model(seed)
    model = _load(spec)
    if model is None:
        pytest.skip("the generator made a model check rejects")
    lemmas = _lemmas(model)
    ranges = automaton_ranges(model, lemmas)
    texts = _queries(model, ranges)
    combined = [t.replace(f"{n}.reward", "reward") for t in texts[:2] for n in ranges]
    decided = 0
    for text in texts + combined:
        try:
            prop = parse_property(text, model)
        except Exception:  # noqa: BLE001 - e.g. `reward` where the model names none
            continue
        composed = check_composed(model, prop, lemmas, Budget(5))
        mono = check_property(model, prop, OPTS, lemmas, Budget(5))
        if composed is None:
            continue
        decided += 1
        assert composed.verdict in (Verdict.PROVED, Verdict.UNREACHABLE), text
        assert mono.verdict not in (Verdict.VIOLATED, Verdict.REACHABLE), (text, mono)
    assert decided or not ranges or all(lo is None and hi is None for lo, hi in ranges.values())


MANY = replace(CI_CONFIG, many_automata=1.0, max_many=6)


@pytest.mark.parametrize("seed", (3, 4, 7))  # 4 to 5 automata; weights, a sum, weights
def test_combined_bounds_agree_on_models_with_many_automata(seed):
    """The combined reward's composed range, as A[] / E<> queries, against the monolithic engines."""
    model = _load(generate_model(seed, MANY))
    if model is None:
        pytest.skip("the generator made a model check rejects")
    lemmas = _lemmas(model)
    total = _value_range(model, automaton_ranges(model, lemmas), TotalReward(ty="real"))
    texts = []
    if total[1] is not None:
        texts += [f"A[] reward <= {_lit(total[1])}", f"E<> reward > {_lit(total[1])}"]
    if total[0] is not None:
        texts += [f"A[] reward >= {_lit(total[0])}", f"E<> reward < {_lit(total[0])}"]
    for text in texts:
        prop = parse_property(text, model)
        if not applies(model, prop):  # a combined reward that reads signals too: not composed
            assert check_composed(model, prop, lemmas, Budget(5)) is None
            continue
        composed = check_composed(model, prop, lemmas, Budget(5))
        assert composed is not None and composed.verdict in (Verdict.PROVED, Verdict.UNREACHABLE), text
        mono = check_property(model, prop, OPTS, lemmas, Budget(5))
        assert mono.verdict not in (Verdict.VIOLATED, Verdict.REACHABLE), (text, mono)
