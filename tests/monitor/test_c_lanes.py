"""The C kernel's SIMD chunks (:data:`movemo.monitor.ccode.LANES` envs per vector,
selects instead of the location ``switch``) compute what the reference computes.

Generated models (the fuzz generator's strategy) and aimed expressions (signed zeros,
``min``/``max`` ties, ``?:``, libm calls in two locations, boolean variables) are stepped
at N = 4 .. 11 (whole chunks and a scalar tail) beside one reference interpreter per env:
locations, rewards, variables and clocks equal as float64 bit patterns
(``run_path`` of ``test_backends_vs_reference``), and the SIMD kernel equal bit for bit
to the scalar-only kernel on the same state, statistics included.
"""

from __future__ import annotations

import random
import warnings
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, note, reject, settings
from hypothesis import strategies as st

import movemo
import movemo.monitor.ccode as cc
from movemo.errors import MovemoError
from movemo.fuzz.generator import CI_CONFIG, model_specs
from movemo.lang.build import ModelBuilder
from movemo.lang.loader import loads_model
from movemo.monitor import compile_model
from tests.monitor.rows import STEPS, signal_rows
from tests.monitor.test_backends_vs_reference import run_path

pytestmark = pytest.mark.skipif(cc.find_compiler() is None, reason="no C compiler")
ROOT = Path(__file__).resolve().parents[2]
SETTINGS = settings(max_examples=30, deadline=None, derandomize=True, database=None,
                    phases=(Phase.explicit, Phase.generate), suppress_health_check=list(HealthCheck))


@st.composite
def lane_cases(draw):
    spec = draw(model_specs(CI_CONFIG))
    try:
        model = loads_model(spec.yaml(), "generated.yaml")
    except MovemoError:
        reject()
    note(f"model:\n{spec.yaml()}")
    n_envs = draw(st.integers(cc.LANES, 3 * cc.LANES - 1))
    rng = random.Random(draw(st.integers(0, 2 ** 32 - 1)))
    resets = {(rng.randrange(1, STEPS), rng.randrange(n_envs)) for _ in range(3)}
    return model, signal_rows(model, n_envs, rng), resets


def uses_lanes(model) -> bool:
    return "mv_vsel" in cc.c_source(model)


class any_libm:
    """The chunks whatever libm calls they make (the limit is about speed, not meaning)."""

    def __enter__(self):
        self.saved, cc.VECTOR_MAX_LIBM = cc.VECTOR_MAX_LIBM, 10 ** 6

    def __exit__(self, *exc):
        cc.VECTOR_MAX_LIBM = self.saved


@SETTINGS
@given(case=lane_cases())
def test_lanes_match_the_reference_on_generated_models(case):
    model, rows, resets = case
    with any_libm(), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        small = cc.vector_ok(model) and len(cc.c_source(model, vector=True)) <= cc.VECTOR_MAX_SOURCE_BYTES
        assert uses_lanes(model) == small
        run_path(model, rows, resets, "c")


def _aimed_model():
    b = ModelBuilder("aimed", dt=Fraction(1, 5))
    b.signal("x", -1, 1)
    b.signal("y", -2, 2)
    b.variable("v", "real", 0)
    b.variable("f", "bool", False)
    b.clock("t")
    a = b.automaton("A", "s")
    a.location("s", reward="min(x, -x) + max(-0.0 * y, x * 0) + cos(x) * 0.5")
    a.location("u", reward="ite(f, abs(v), -v) - cos(x) / 4 + x ** 3")
    a.location("w", reward="max(v, y) * t")
    a.edge("s", "u", when="x > 0.25 && !f", do=["v = x * -0.0", "f = y > 0"])
    a.edge("s", "w", when="y < -0.5 || t > 1", do=["t = 0", "v = min(v, y)"])
    a.edge("u", "s", when="x <= 0.25", do=["v = v - y / 3", "f = !f"])
    a.edge("u", "w", when="true", do=["v = tanh(v) + exp(x)"])
    a.edge("w", "s", when="t >= 0.4 && f == (x > 0)")
    c = b.automaton("B", "p")
    c.location("p", reward="A.reward * 2")
    c.location("q", reward="sin(y)")
    c.edge("p", "q", when="A.s && y > 0")
    c.edge("q", "p", when="!A.s || v < 0")
    b.reward_expression("A.reward - B.reward + 0.1")
    return b.build()


ZEROS = (0.0, -0.0, 0.25, -0.25, 0.5, -0.5, 1.0, -1.0, 2.0, -2.0, 0.3)


@pytest.mark.parametrize("n_envs", [4, 7, 9])
def test_lanes_match_the_reference_on_aimed_values(n_envs):
    model = _aimed_model()
    assert cc.vector_ok(model) and not uses_lanes(model)  # 6 libm calls per env: scalar
    rng = np.random.default_rng(n_envs)
    rows = rng.choice(ZEROS, size=(40, n_envs, 2))
    rows[..., 0] = np.clip(rows[..., 0], -1, 1)  # x in [-1, 1], y in [-2, 2]
    with any_libm():
        assert uses_lanes(model)
        assert run_path(model, rows, {(13, 1), (20, n_envs - 1)}, "c") == 40


@pytest.mark.parametrize("name", ["torcs", "fig1", "brf"])
def test_lanes_equal_the_scalar_kernel_bit_for_bit(monkeypatch, name):
    """Two monitors, one with the SIMD chunks and one with the scalar body only, on the
    same rows (N = 4,099: four check blocks, a scalar tail): every state array equal,
    the statistics too."""
    model = movemo.load_model(ROOT / "models" / f"{name}.yaml")
    n = 4099
    with any_libm():
        simd = compile_model(model, n, path="c")
    monkeypatch.setattr(cc, "c_source", lambda m, vector=None: cc._c_source(m, False))
    import movemo.monitor.runtime as rt
    monkeypatch.setattr(rt, "c_source", lambda m, vector=None: cc._c_source(m, False))
    plain = compile_model(model, n, path="c")
    assert "mv_vsel" in simd._backend.source and "mv_vsel" not in plain._backend.source
    rng = random.Random(7)
    rows = signal_rows(model, n, rng)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for k in range(len(rows)):
            if k == 9:
                for mon in (simd, plain):
                    mon.reset(list(range(0, n, 5)))
            a, b = simd.step(rows[k]), plain.step(rows[k])
            assert np.array_equal(a.view(np.int64), b.view(np.int64)), k
    sa, sb = simd.get_state(), plain.get_state()
    assert sa.keys() == sb.keys()
    for key in sa:
        x, y = np.ascontiguousarray(sa[key]), np.ascontiguousarray(sb[key])
        assert x.dtype == y.dtype and np.array_equal(x.view(np.uint8), y.view(np.uint8)), key
    assert [simd.episode_stats(i) for i in (0, 3, n - 1)] == [plain.episode_stats(i) for i in (0, 3, n - 1)]


def test_failing_steps_keep_the_scalar_body():
    """A division by a signal or a root: the scalar body only (evaluating it on every
    lane could raise where the reference does not)."""
    for reward in ("1 / x", "sqrt(x)", "y / (x - 0.5)"):
        b = ModelBuilder("fails")
        b.signal("x", -1, 1)
        b.signal("y", -1, 1)
        a = b.automaton("A", "s")
        a.location("s", reward="0")
        a.location("t", reward=reward)
        a.edge("s", "t", when="x > 0")
        model = b.build()
        assert not cc.vector_ok(model) and not uses_lanes(model)
        with pytest.raises(ValueError):
            cc.c_source(model, vector=True)


def test_known_steps_check_runs_the_lanes(tmp_path, monkeypatch):
    """The check every loaded kernel passes steps a whole chunk of lanes: a kernel whose
    lanes compute a wrong clock is refused (and rebuilt from the right source)."""
    import movemo.monitor.runtime as rt

    assert rt.PROBE_ENVS > cc.LANES
    model = movemo.load_model(ROOT / "models" / "torcs.yaml")
    src = cc.c_source(model)
    good = "mv_d xc0 = mv_vld(C + 0 * n + i);"
    assert src.count(good) == 1
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    bad = src.replace(good, "mv_d xc0 = mv_vld(C + 0 * n + i) + MV_D(1.0);")
    with pytest.raises(cc.CCompileError):
        cc.load_kernel(bad, check=lambda k: rt.check_known_steps(model, k))
