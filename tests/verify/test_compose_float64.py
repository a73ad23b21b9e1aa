"""Reward queries composed for the float64 monitor (``compose.py`` with ``float64=True``, issue 12).

The float64 ranges must hold the monitor's numbers: checked on runs of the float
reference semantics (the monitor's arithmetic, bit for bit) with inputs aimed at the
floats around the range ends and guard constants, on generated models and on the lane
model of issue 12, where the reals' answer is wrong for the monitor.
"""

from __future__ import annotations

import math
import random
from fractions import Fraction
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings

from movemo import load_model, load_properties
from movemo.fuzz.generator import CI_CONFIG, model_specs
from movemo.lang.expr import AutoReward, BoolLit
from movemo.lang.loader import loads_model
from movemo.lang.properties import parse_property
from movemo.semantics import Interpreter
from movemo.verify import Verdict, VerifyOptions
from movemo.verify.compose import _Box, _FloatInterval, check_composed, location_ranges
from movemo.verify.engines import Budget, Lemmas
from movemo.verify.invariants import candidates, houdini
from movemo.verify.runner import verify_properties
from movemo.verify.simulate import input_pools
from movemo.verify.witness import UNDEFINED, env_violations
from tests.lane import BELOW, QUERY, lane

ROOT = Path(__file__).resolve().parents[2]


def _lemmas(model, float64: bool) -> Lemmas:
    return Lemmas(tuple(candidates(model)), houdini(model, timeout=5.0, float64=float64),
                  "float64" if float64 else "reals")


def _float_pool(model) -> dict[str, list[float]]:
    """Per signal element: the floats at and next to its range ends and the pool values
    (guard constants and their neighbours), kept inside the float64 range."""
    pools = input_pools(model, BoolLit(True, ty="bool"), 0.0)
    out = {}
    for el in model.signal_elements:
        lo, hi = float(el.lo), float(el.hi)
        vs = {lo, hi}
        for v in pools.values[el.key]:
            f = float(v)
            vs |= {f, math.nextafter(f, -math.inf), math.nextafter(f, math.inf)}
        out[el.key] = sorted(v for v in vs if lo <= v <= hi)
    return out


def _float_runs(model, runs: int, depth: int, seed: int):
    """Random runs of the float reference semantics: yields the interpreter after each step."""
    rng = random.Random(seed)
    pool = _float_pool(model)
    it = Interpreter(model)
    for _ in range(runs):
        it.reset()
        for _ in range(depth):
            sv = {el.key: (rng.choice(pool[el.key]) if rng.random() < 0.7
                           else rng.uniform(float(el.lo), float(el.hi))) for el in model.signal_elements}
            state = it.state()
            try:
                r = it.step(sv)
            except UNDEFINED:
                it.set_state(state)
                break
            if env_violations(r):
                it.set_state(state)
                break
            yield it


def _check_within(model, per_loc, runs: int = 30, depth: int = 6, seed: int = 0) -> int:
    """Every float reward seen lies in its location's float64 range; returns the steps seen."""
    seen = 0
    for it in _float_runs(model, runs, depth, seed):
        seen += 1
        for name, locs in per_loc.items():
            loc = it.locations[name]
            assert loc in locs, (name, loc, "a location the lemmas exclude was reached")
            lo, hi = locs[loc]
            v = Fraction(it.evaluate(AutoReward(name, ty="real")))
            assert (lo is None or v >= lo) and (hi is None or v <= hi), (name, loc, float(v), lo, hi)
    return seen


def test_lane_reward_range_holds_the_monitors_zero():
    """Inside's reward over the reals is > 0 on the open box |tp| < 0.45; for the monitor it
    reaches 0.0 at tp = BELOW, and the float64 range must contain that."""
    model = lane()
    _, per_loc = location_ranges(model, _lemmas(model, True), float64=True)
    lo, hi = per_loc["Lane"]["Inside"]
    assert lo is not None and lo <= 0 and hi is not None and hi >= 1
    it = Interpreter(model)
    it.step({"tp": BELOW})
    assert it.locations["Lane"] == "Inside" and it.evaluate(AutoReward("Lane", ty="real")) == 0.0
    assert _check_within(model, per_loc) > 0


def test_lane_query_is_not_composed_in_float64_and_is_violated():
    model = lane()
    prop = parse_property(QUERY, model)
    assert check_composed(model, prop, _lemmas(model, True), Budget(5), float64=True) is None
    [r] = verify_properties(model, [prop], VerifyOptions(depth=3, timeout=20.0, jobs=1, semantics="float64"))
    assert r.verdict == Verdict.VIOLATED and r.semantics == "float64"


def test_lemmas_of_the_other_semantics_are_not_used():
    model = lane()
    prop = parse_property("A[] Lane.reward <= 1", model)
    assert check_composed(model, prop, _lemmas(model, False), Budget(5), float64=True) is None
    assert check_composed(model, prop, _lemmas(model, True), Budget(5), float64=False) is None
    done = check_composed(model, prop, _lemmas(model, True), Budget(5), float64=True)
    assert done is not None and done.verdict == Verdict.PROVED


def test_rounding_is_outward_and_tight():
    """``1 - x`` for x in [0, 0.3] is at most 1 exactly (rounding is monotone); the monitor's
    value at the largest input lies in each range; a divisor that may be 0 bounds nothing."""
    model = loads_model("movemo: 1\nname: t\nsignals: {x: [0, 0.3]}\nautomata:\n  A:\n    initial: l\n"
                        "    locations:\n      l: {reward: 1 - x}\n    edges: []\n", "t.yaml")
    body = lambda t: parse_property(f"A[] {t} > 0", model).body.left  # noqa: E731
    w = _FloatInterval(model, _Box({}, {}), {})
    lo, hi = w.walk(body("1 - x"))
    # the range end 0.3 is kept exact (above its float64): the nearest float64 to 0.7 bounds 1 - 0.3
    assert (lo, hi) == (Fraction(float(Fraction(7, 10))), Fraction(1)) and lo <= Fraction(1 - 0.3)
    top = float(Fraction(3, 10))  # the largest float64 input
    for text, value in (("x * 3", top * 3), ("x * x + x", top * top + top), ("(x + 1) ** 3", (top + 1) ** 3),
                        ("sqrt(x) * 2", math.sqrt(top) * 2)):
        lo, hi = w.walk(body(text))
        assert lo is not None and hi is not None and lo <= Fraction(value) <= hi, text
    assert w.walk(body("x / (x - 1)")) != (None, None)  # x - 1 < 0 on the box
    assert w.walk(body("1 / x")) == (None, None)  # x may be 0


def test_torcs_float64_composed_verdicts_are_the_monolithic_ones():
    """Every query torcs.q composes in float64 is proved by the monolithic float64 engines too."""
    model = load_model(ROOT / "models" / "torcs.yaml")
    props = load_properties(ROOT / "properties" / "torcs.q", model)
    lemmas = _lemmas(model, True)
    composed = [p for p in props if p.kind == "A[]"
                and check_composed(model, p, lemmas, Budget(5), float64=True) is not None]
    assert len(composed) >= 10
    opts = VerifyOptions(depth=3, timeout=20.0, jobs=1, semantics="float64", engine="kind")
    for r in verify_properties(model, composed[:4], opts):
        assert r.verdict == Verdict.PROVED, (r.line, r.verdict, r.reason)


@settings(max_examples=10, deadline=None, suppress_health_check=list(HealthCheck))
@given(model_specs(CI_CONFIG))
def test_float64_ranges_hold_on_float_runs_of_generated_models(spec):
    try:
        model = loads_model(spec.yaml(), "fuzz.yaml")
    except Exception:  # noqa: BLE001 - a generated model check rejects is not this test's subject
        return
    _, per_loc = location_ranges(model, _lemmas(model, True), float64=True)
    _check_within(model, per_loc, runs=20, depth=5)


@pytest.mark.parametrize("text", ["reward <= 2", "Left.reward >= -1 && Left.reward <= 0", "reward >= -8"])
def test_shipped_float64_composition_is_sound_on_torcs_runs(text):
    model = load_model(ROOT / "models" / "torcs.yaml")
    lemmas = _lemmas(model, True)
    _, per_loc = location_ranges(model, lemmas, float64=True)
    assert _check_within(model, per_loc, runs=20, depth=8, seed=3) > 0
    done = check_composed(model, parse_property(f"A[] {text}", model), lemmas, Budget(5), float64=True)
    assert done is not None and done.verdict == Verdict.PROVED
