"""The sanity check ``float-band`` (movemo.verify.sanity): guards that float64 decides
differently from the reals at reachable values, with the band and the fix. On small
models with known answers, the shipped models (which warnings, and that they are real),
and generated models (every warning's witness really is decided differently)."""

from __future__ import annotations

import math
import time
from fractions import Fraction
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings

from movemo.errors import MovemoError
from movemo.fuzz.generator import model_specs
from movemo.lang.expr import to_text
from movemo.lang.loader import load_model, loads_model
from movemo.semantics import StepResult, evaluate
from movemo.verify.sanity import _comparisons, check_float_bands, run_sanity_checks
from tests.lane import BELOW, lane

ROOT = Path(__file__).resolve().parents[2]



def bands(model):
    return check_float_bands(model, timeout=5.0)


def decided(model, comparison: str, point) -> tuple[bool, bool]:
    """The comparison (by its text) at the witness point, in both semantics, independently
    of the search: the reference semantics' ``evaluate`` on a post-step record."""
    [atom] = {a for au in model.automata for e in au.edges for a in _comparisons(e.guard)
              if to_text(a) == comparison}
    now = {el.key: float(el.lo) for el in model.signal_elements}
    prev, state = dict(now), {}
    for name, kind, v in point:
        {"now": now, "prev": prev}.get(kind, state)[name] = v
    if not any(kind == "prev" for _, kind, _ in point):
        prev.update(now)
    out = []
    for exact in (True, False):
        conv = Fraction if exact else float
        rec = StepResult(1, {k: conv(v) for k, v in now.items()}, {}, {k: conv(v) for k, v in state.items()},
                         {k: conv(v) for k, v in state.items()}, {})
        out.append(bool(evaluate(model, atom, rec, {k: conv(v) for k, v in prev.items()}, exact=exact)))
    return out[0], out[1]


def test_a_guard_with_rounding_warns_with_its_witness_band_and_margin():
    model = lane("abs(tp) * inv >= 1", "abs(tp) * inv < 1")
    fs = bands(model)
    assert [f.kind for f in fs] == ["float-band", "float-band"] and all(f.severity == "warning" for f in fs)
    j = fs[0].to_json()
    assert j["pos"] == "lane.yaml:12:9" and j["edges"] == ["Lane#0 Inside->Edge"]
    assert abs(j["witness_point"][0][2]) == BELOW
    assert 1e-16 < j["band"] < 1e-15 and j["margin"] >= j["band"]
    assert "its float64 band is ±3.5e-16 around the boundary" in j["message"]
    assert "move the boundary by 7e-16 (`abs(tp) * (20/9) >= 1 + 7e-16`" in j["message"]
    assert decided(model, j["comparison"], j["witness_point"]) == (False, True)


def test_the_margin_keeps_float64_on_the_reals_side():
    """With the suggested boundary, wherever float64 takes the edge the reals' original
    guard holds (every float64 within 64 ulps of the boundary, both signs)."""
    m = bands(lane("abs(tp) * inv >= 1", "abs(tp) * inv < 1"))[0].to_json()["margin"]
    moved = lane(f"abs(tp) * inv >= 1 + {m!r}", "abs(tp) * inv < 1")
    [new] = _comparisons(moved.automata[0].edges[0].guard)
    [orig] = _comparisons(lane("abs(tp) * inv >= 1", "false").automata[0].edges[0].guard)
    seen = 0
    for start in (0.45, -0.45):
        x = start
        for _ in range(64):
            x = math.nextafter(x, 0.0)
        for _ in range(128):
            rec = StepResult(1, {"tp": x}, {}, {}, {}, {})
            if evaluate(moved, new, rec, exact=False):
                seen += 1
                assert evaluate(moved, orig, StepResult(1, {"tp": Fraction(x)}, {}, {}, {}, {}), exact=True)
            x = math.nextafter(x, math.copysign(1.0, start))
    assert seen > 0


def test_the_issue_model_guards_are_decided_alike():
    """`abs(tp) >= 0.45`: no float64 lies between 0.45 and its float64 value, so both decide
    alike (the issue's difference is the reward, which `movemo replay` shows)."""
    assert bands(lane("abs(tp) >= 0.45", "abs(tp) < 0.45")) == []


def test_an_inexact_constant_warns_and_its_exact_value_makes_it_vanish():
    model = lane("tp >= 1.001 - 0.002", "tp < 0.5")
    [f] = bands(model)
    j = f.to_json()
    exact = j["exact_constant"]
    assert exact == "0.99899999999999999911182158029987476766109466552734375"
    assert "write the constant as its float64 value, " + exact in j["message"]
    assert decided(model, j["comparison"], j["witness_point"]) == (False, True)
    assert bands(lane(f"tp >= {exact}", "tp < 0.5")) == []


def test_exact_comparisons_do_not_warn():
    assert bands(lane("tp >= 0.5", "tp * 4 < 1.25")) == []  # dyadic constants, exact products


def test_a_clock_that_float64_sums_late():
    text = ("movemo: 1\nname: c\ndt: DT\nsignals: {x: [0, 1]}\nclocks: [c]\nautomata:\n  T:\n    initial: w\n"
            "    locations: {w: {reward: 0}, d: {reward: 1}}\n    edges:\n"
            "      - {from: w, to: d, when: \"c >= 1\"}\n"
            "      - {from: d, to: w, when: \"x > 0.5\", do: [\"c = 0\"]}\n")
    [f] = bands(loads_model(text.replace("DT", "0.1"), "c.yaml"))
    assert f.kind == "float-band" and "c = 0.9999999999999999 in float64 and 1 over the reals" in f.message
    assert "(10 step(s) after it was 0)" in f.message and "a power of two" in f.message
    assert bands(loads_model(text.replace("DT", "0.125"), "c.yaml")) == []


@pytest.mark.parametrize("name, expected", [("torcs", 0), ("fig1", 0), ("brf", 0), ("torcs_planted_bug", 1)])
def test_shipped_models(name, expected):
    """TORCS, fig1 and brf: none (their constants are exact in float64 or no float64 input
    lies between a constant and its float64 value). The planted bug: one, real:
    float(1.001) < 1.001, so at trackPos = 1.001 (the float64) the monitor leaves the road
    and the reals do not."""
    model = load_model(ROOT / "models" / f"{name}.yaml")
    fs = bands(model)
    assert len(fs) == expected, [f.message for f in fs]
    for f in fs:
        j = f.to_json()
        assert j["comparison"] == "trackPos >= 1.001" and len(j["edges"]) == 3
        assert decided(model, j["comparison"], j["witness_point"]) == (False, True)


def test_run_sanity_checks_reports_it():
    fs = run_sanity_checks(lane("abs(tp) * inv >= 1", "abs(tp) < 0.1"), timeout=10)
    assert [f.kind for f in fs if f.kind == "float-band"] == ["float-band"]


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(spec=model_specs())
def test_every_witness_on_generated_models_is_real(spec):
    try:
        model = loads_model(spec.yaml(), "fuzz.yaml")
    except MovemoError:  # the generator does not promise a valid model (tests/fuzz covers this)
        return
    t0 = time.monotonic()
    fs = bands(model)
    assert time.monotonic() - t0 < 10
    for f in fs:
        j = f.to_json()
        assert f.kind == "float-band" and f.severity == "warning" and j["pos"].startswith("fuzz.yaml:")
        point = j["witness_point"]
        if point and all(kind in ("now", "prev", "state") for _, kind, _ in point):
            assert decided(model, j["comparison"], point) != (None, None)
            e, fl = decided(model, j["comparison"], point)
            assert e != fl, j["message"]


def test_a_variable_that_carries_rounding_is_a_may():
    """`r = x / 3` rounds: the reals' and the monitor's r differ, so no input is searched;
    the band (from the update's error bound) is reachable, and the warning says "may"."""
    model = loads_model("movemo: 1\nname: v\nsignals: {x: [0, 1]}\nvariables: {r: {type: real, init: 0}}\n"
                        "automata:\n  A:\n    initial: a\n    locations: {a: {reward: r}, b: {reward: 1}}\n"
                        "    edges:\n      - {from: a, to: b, when: \"r > 0.1\", do: [\"r = x / 3\"]}\n"
                        "      - {from: a, to: a, do: [\"r = x / 3\"]}\n", "v.yaml")
    [f] = bands(model)
    j = f.to_json()
    assert "float64 may decide `r > 0.1`" in j["message"] and j["witness_point"] is None
    assert 0 < j["band"] < 1e-16
    # an exact update (a float64 number assigned) carries nothing: the comparison is searched
    exact = loads_model("movemo: 1\nname: v\nsignals: {x: [0, 1]}\nvariables: {r: {type: real, init: 0}}\n"
                        "automata:\n  A:\n    initial: a\n    locations: {a: {reward: r}, b: {reward: 1}}\n"
                        "    edges:\n      - {from: a, to: b, when: \"r > 0.1\", do: [\"r = 0.5\"]}\n", "v.yaml")
    assert bands(exact) == []
