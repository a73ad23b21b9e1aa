"""The C kernel's next-location tables indexed by guard bits, and its block check.

An automaton without updates whose guards are cheap takes its next location from a
compile-time table ``NX[location << g | bits]`` (:meth:`movemo.monitor.ccode.CStep._bits_switch`),
larger ones from ``?:`` chains per location; both must give the reference's first
enabled edge (file-order priority) bit for bit. The signal check accumulates its
comparisons in 64 bits; a value out of range or NaN in any column must still fail it.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import movemo.monitor.ccode as cc
from movemo.lang.build import ModelBuilder
from movemo.monitor import SignalViolation, compile_model
from movemo.monitor.ccode import c_source, find_compiler
from tests.monitor.test_equivalence import random_model, run_and_compare, signal_rows

needs_cc = pytest.mark.skipif(find_compiler() is None, reason="no C compiler")


def priority_model():
    """Overlapping guards (the first enabled edge wins), a guard shared by two
    locations (one bit), a ``true`` guard and a location without edges."""
    b = ModelBuilder("bits")
    b.signal("x", -1, 1)
    b.signal("y", -1, 1)
    a = b.automaton("A", "p")
    a.location("p", reward="x")
    a.location("q", reward="y")
    a.location("r", reward="x - y")
    a.location("s", reward="1")
    a.edge("p", "q", when="x > 0")
    a.edge("p", "r", when="x > 0.5")          # never taken: x > 0 comes first
    a.edge("p", "s", when="y < -0.5 || x < -0.5")
    a.edge("q", "p", when="x > 0.5")          # the same guard text as p -> r: one bit
    a.edge("q", "r", when="true")
    a.edge("r", "p", when="y > 0 && x <= 0")
    c = b.automaton("B", "u")                 # reads A's location
    c.location("u", reward="0")
    c.location("w", reward="-1")
    c.edge("u", "w", when="A.r")
    c.edge("w", "u", when="!A.r && x >= 0")
    return b.build()


def grid_rows(n_steps: int, n_envs: int) -> np.ndarray:
    xs = (-1.0, -0.75, -0.5, -0.0, 0.0, 0.25, 0.5, 0.75, 1.0)
    return np.array([[[xs[(k * 5 + i) % len(xs)], xs[(k * 2 + 3 * i) % len(xs)]] for i in range(n_envs)]
                     for k in range(n_steps)])


@needs_cc
@pytest.mark.parametrize("table_max", [cc.BITS_TABLE_MAX, 0])
def test_priority_and_shared_guards_match_reference(monkeypatch, table_max):
    monkeypatch.setattr(cc, "BITS_TABLE_MAX", table_max)
    model = priority_model()
    src = c_source(model)
    assert ("static const int8_t NX0[" in src) == (table_max > 0)
    assert ("const int32_t nx[" in src) == (table_max == 0)
    # 4 locations, 4 distinct guards (``true`` is no bit, x > 0.5 one): 4 << 4 entries
    assert table_max == 0 or "NX0[64]" in src
    assert run_and_compare(model, grid_rows(60, 5), "c", resets={(7, 1), (30, 4)}) == 300


@needs_cc
def test_large_automata_keep_the_chains():
    """More guard bits than the table may hold: the ``?:`` chain per location."""
    b = ModelBuilder("wide")
    b.signal("x", -1, 1)
    a = b.automaton("A", "l0")
    for j in range(4):
        a.location(f"l{j}", reward=str(j))
    for j in range(4):
        for t in range(9):  # 36 distinct guards
            a.edge(f"l{j}", f"l{(j + 1 + t % 3) % 4}", when=f"x > {(j * 9 + t) / 40 - 0.5}")
    model = b.build()
    src = c_source(model)
    assert "const int32_t nx[" in src and " NX0[" not in src
    rows = np.linspace(-1, 1, 40 * 3).reshape(40, 3, 1)
    assert run_and_compare(model, rows, "c") == 120


@needs_cc
@settings(max_examples=12, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(model=random_model(), seed=st.integers(0, 2**16), bits=st.booleans())
def test_random_models_match_reference_with_either_table(monkeypatch, model, seed, bits):
    monkeypatch.setattr(cc, "BITS_TABLE_MAX", cc.BITS_TABLE_MAX if bits else 0)
    n_envs = 2 + seed % 3
    rows = signal_rows(model, 40, n_envs, seed)
    assert run_and_compare(model, rows, "c", resets={(11, 0), (25, n_envs - 1)}) == 40 * n_envs


@needs_cc
@pytest.mark.parametrize("bad", [np.nan, np.inf, 1.5, -1.0000000000000002])
def test_the_check_still_catches_every_column(bad):
    """A bad value in any one column of any env of a block fails the 64-bit check: the
    kernel (called directly, check only) names the env; the monitor raises."""
    model = priority_model()
    n = 1100  # two check blocks
    mon = compile_model(model, n_envs=n, path="c", policy="raise")
    b, out = mon._backend, np.empty(n)
    for col in range(2):
        for env in (0, 517, 1023, 1024, n - 1):
            rows = np.zeros((n, 2))
            assert b.kernel.run(0, n, rows.ctypes.data, b._ctx_addr, 1, b._err_addr, out.ctypes.data) == 0
            rows[env, col] = bad
            rc = b.kernel.run(0, n, rows.ctypes.data, b._ctx_addr, 1, b._err_addr, out.ctypes.data)
            assert rc == -1 - env, (col, env)
    rows = np.zeros((n, 2))
    rows[517, 1] = bad
    with pytest.raises(SignalViolation):
        mon.step(rows)


@needs_cc
def test_the_same_edges_everywhere_need_no_switch():
    """Every location with the same edges (updates too): one chain, no ``switch``;
    a location without them keeps the ``switch``."""
    def model(all_locations: bool):
        b = ModelBuilder("same")
        b.signal("x", -1, 1)
        b.variable("u", "real", 0, None)
        a = b.automaton("A", "l0")
        for j in range(3):
            a.location(f"l{j}", reward=f"u + {j}")
        for j in range(3 if all_locations else 2):
            a.edge(f"l{j}", "l1", when="x > 0.5 || x < -0.5", do=["u = u * 0.5 + x"])
            a.edge(f"l{j}", "l2", when="x > 0 && u < 0.25", do=["u = 1 - u"])
            a.edge(f"l{j}", "l0", when="true", do=["u = x"])
        return b.build()

    rows = np.linspace(-1, 1, 30 * 4).reshape(30, 4, 1)
    for every in (True, False):
        src = c_source(model(every))
        assert ("switch (L0)" in src) != every
        assert run_and_compare(model(every), rows, "c", resets={(9, 2)}) == 120


@needs_cc
def test_prefetching_changes_no_statistics(monkeypatch):
    """The large-N prefetch of the statistics rows, forced on at N = 5 (every env near
    the end: the clamped address) and at N = 40: the same episode statistics."""
    monkeypatch.setattr(cc, "PREFETCH_MIN_ENVS", 0)
    model = priority_model()
    assert "if (pf)" in c_source(model) and "MV_PF(&counts[" in c_source(model)
    assert run_and_compare(model, grid_rows(50, 5), "c", resets={(3, 0), (20, 4)}) == 250
    assert run_and_compare(model, grid_rows(12, 40), "c", resets={(5, 39)}) == 480


@needs_cc
def test_benchmark_times_the_kernel_against_another_source(torcs_model):
    """``benchmarks/monitor.py --against FILE``: alternating rounds, a ratio per N."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "benchmarks" / "monitor.py"
    spec = importlib.util.spec_from_file_location("bench_monitor_against", path)
    assert spec is not None and spec.loader is not None
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    res = bench.kernel_against(torcs_model, c_source(torcs_model), quick=True, sizes=(64,))
    assert res["n64"]["rounds"] == 9 and res["n64"]["median_ratio_current_to_other"] > 0
    assert set(res["n64"]["ns_per_env_step"]) == {"current", "other"}


@needs_cc
def test_wide_location_indices_count_changes_one_by_one(monkeypatch):
    """130 locations (int16 location indices: no 16-byte compare of the copies), the
    prefetch forced on: the same statistics as the reference."""
    monkeypatch.setattr(cc, "PREFETCH_MIN_ENVS", 0)
    b = ModelBuilder("wide_locations")
    b.signal("x", -1, 1)
    a = b.automaton("A", "l0")
    for j in range(130):
        a.location(f"l{j}", reward=f"{j} * x")
        a.edge(f"l{j}", f"l{(j + 1) % 130}", when="x > 0")
        a.edge(f"l{j}", f"l{(j + 7) % 130}", when="x < -0.5")
    c = b.automaton("B", "u")
    c.location("u", reward="0")
    c.location("w", reward="1")
    c.edge("u", "w", when="x > 0.25")
    c.edge("w", "u", when="x <= 0.25")
    model = b.build()
    src = c_source(model)
    assert "int16_t *L" in src and "_mm_cmpeq_epi8" not in src
    assert run_and_compare(model, grid_rows(40, 3)[:, :, :1], "c", resets={(13, 1)}) == 120
