"""The SIMD chunks' memory side (:func:`movemo.monitor.ccode._vector_chunk`): locations
read and written as 64-bit words of each env's row (:func:`ccode._location_words`), the
reward rows and sums written from transposed lane vectors (:func:`ccode._reward_rows`),
the rows of ``R`` and ``sums`` prefetched ahead.

Each test steps one kernel with the chunks and one with the scalar body only on the same
rows, every chunk path forced (the lanes whatever the source size or libm calls, the
prefetches at any N), and asks for every state array equal byte for byte: locations,
variables, clocks, rewards, reward sums, changes, stints, step counts.
"""

from __future__ import annotations

import contextlib
import random
import warnings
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
from movemo.monitor.runtime import Monitor, _CBackend
from tests.monitor.rows import signal_rows

pytestmark = pytest.mark.skipif(cc.find_compiler() is None, reason="no C compiler")


@contextlib.contextmanager
def every_chunk_path():
    """The lanes for any source size and libm count, the prefetches from N = 1."""
    saved = cc.VECTOR_MAX_SOURCE_BYTES, cc.VECTOR_MAX_LIBM, cc.PREFETCH_MIN_ENVS
    cc.VECTOR_MAX_SOURCE_BYTES, cc.VECTOR_MAX_LIBM, cc.PREFETCH_MIN_ENVS = 10 ** 9, 10 ** 6, 0
    try:
        yield
    finally:
        cc.VECTOR_MAX_SOURCE_BYTES, cc.VECTOR_MAX_LIBM, cc.PREFETCH_MIN_ENVS = saved


def backends(model, n: int):
    """(with chunks, scalar body only): two C backends of ``model`` over ``n`` envs."""
    out = []
    for vector in (True, False):
        host = Monitor(model, n, policy="warn", path="scalar")
        out.append(_CBackend(model, n, host, kernel=cc.load_kernel(cc.c_source(model, vector=vector))))
    return out


def assert_same_runs(model, rows: np.ndarray) -> None:
    simd, plain = backends(model, rows.shape[1])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for k, S in enumerate(rows):
            a, b = simd.step(S), plain.step(S)
            assert np.array_equal(a.view(np.int64), b.view(np.int64)), k
    sa, sb = simd.get_state(), plain.get_state()
    assert sa.keys() == sb.keys()
    for key in sa:
        x, y = np.ascontiguousarray(sa[key]), np.ascontiguousarray(sb[key])
        assert x.dtype == y.dtype and np.array_equal(x.view(np.uint8), y.view(np.uint8)), key
    for arr in ("LT", "RT", "sumsT", "changesT", "enteredT", "countsT", "k"):
        assert np.array_equal(getattr(simd, arr), getattr(plain, arr)), arr
    n = rows.shape[1]
    assert [simd.episode(i) for i in range(n)] == [plain.episode(i) for i in range(n)]


def wide_model(extra: int):
    """One automaton of 130 locations (int16 location indices: four per word) and
    ``extra`` small ones (words of 4 and of fewer automata)."""
    b = ModelBuilder("wide_locations")
    b.signal("x", -1, 1)
    b.signal("y", -2, 2)
    a = b.automaton("A", "l0")
    for j in range(130):
        a.location(f"l{j}", reward=f"{j} * x")
        a.edge(f"l{j}", f"l{(j + 1) % 130}", when="x > 0")
        a.edge(f"l{j}", f"l{(j + 7) % 130}", when="x < -0.5")
    for m in range(extra):
        c = b.automaton(f"B{m}", "u")
        c.location("u", reward=f"{m} + y")
        c.location("w", reward="1 - x")
        c.edge("u", "w", when=f"y > {m / 4}")
        c.edge("w", "u", when=f"y <= {m / 4} || x < -0.75")
    return b.build()


@pytest.mark.parametrize("extra", [0, 3, 4])
def test_int16_locations_in_words(extra):
    model = wide_model(extra)
    with every_chunk_path():
        src = cc.c_source(model)
    assert "int16_t *L" in src and "mv_lw(L" in src and "mv_t4(" in src and "MV_PF(&sums[(i + " in src
    rng = np.random.default_rng(extra)
    n = 11  # two chunks and a scalar tail
    rows = np.stack([rng.uniform([-1, -2], [1, 2], size=(n, 2)) for _ in range(40)])
    with every_chunk_path():
        assert_same_runs(model, rows)


@pytest.mark.parametrize("name", ["torcs", "fig1"])
def test_shipped_models_with_every_chunk_path(name):
    """TORCS: 9 automata (int8 locations: a word of 8 and one of 1), 10-element reward
    rows (two whole pieces and one of 2); fig1 the small end."""
    model = movemo.load_model(Path(__file__).resolve().parents[2] / "models" / f"{name}.yaml")
    n = 23
    rows = signal_rows(model, n, random.Random(5))
    with every_chunk_path():
        assert "mv_lw(L" in cc.c_source(model)
        assert_same_runs(model, rows)


SETTINGS = settings(max_examples=25, deadline=None, derandomize=True, database=None,
                    phases=(Phase.explicit, Phase.generate), suppress_health_check=list(HealthCheck))


@st.composite
def chunk_cases(draw):
    spec = draw(model_specs(CI_CONFIG))
    try:
        model = loads_model(spec.yaml(), "generated.yaml")
    except MovemoError:
        reject()
    if not cc.vector_ok(model):
        reject()
    note(f"model:\n{spec.yaml()}")
    n_envs = draw(st.integers(cc.LANES, 3 * cc.LANES - 1))
    return model, signal_rows(model, n_envs, random.Random(draw(st.integers(0, 2 ** 32 - 1))))


@SETTINGS
@given(case=chunk_cases())
def test_generated_models_with_every_chunk_path(case):
    model, rows = case
    with every_chunk_path():
        assert_same_runs(model, rows)
