"""benchmarks/monitor.py runs (tiny budget) and its hand-written baseline is the model."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from movemo.semantics import Interpreter

ROOT = Path(__file__).resolve().parents[2]


def _load(name: str):
    """``benchmarks/<name>.py`` (the benchmarks are scripts, not a package on the path)."""
    spec = importlib.util.spec_from_file_location(f"bench_{name}", ROOT / "benchmarks" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _bench():
    return _load("monitor")


def test_hand_written_baseline_is_the_torcs_model(torcs_model):
    base = _load("baselines")
    TORCS_KEYS, TorcsIfElse = base.TORCS_KEYS, base.TorcsIfElse
    assert tuple(e.key for e in torcs_model.signal_elements) == TORCS_KEYS
    steps = _bench().driving_signals(torcs_model, 4, 150, seed=3)
    for i in range(4):
        hand, ref = TorcsIfElse(), Interpreter(torcs_model)
        for k in range(150):
            row = steps[k, i].tolist()
            want = ref.step(dict(zip(TORCS_KEYS, row))).rewards["reward"]
            assert hand.step(row) == pytest.approx(want, abs=1e-12)


@pytest.mark.parametrize("name", ["fig1", "torcs"])
def test_tree_interpreter_is_the_reference(name, fig1_model, torcs_model):
    TreeInterpreter = _load("interp").TreeInterpreter
    model = fig1_model if name == "fig1" else torcs_model
    steps = _bench().driving_signals(model, 3, 100, seed=4)
    keys = [e.key for e in model.signal_elements]
    for i in range(3):
        lean, ref = TreeInterpreter(model), Interpreter(model)
        for k in range(100):
            row = steps[k, i].tolist()
            assert lean.step(row) == ref.step(dict(zip(keys, row))).rewards["reward"]


def test_benchmark_smoke(torcs_model):
    res = _bench().measure(torcs_model, quick=True, n_values=(1, 64), budget=0.01)
    for name in ("compiled", "python_ifelse", "interpreter"):
        assert res[name]["us_per_call_n1"] > 0
        assert np.isfinite(res[name]["ns_per_env_step_n64"]) and res[name]["ns_per_env_step_n64"] > 0


def test_benchmark_ratio_and_floor_smoke(torcs_model):
    bench = _bench()
    r = bench.n1_ratio(torcs_model, quick=True)
    assert set(r["median_ratio_to_python_ifelse"]) == {"compiled", "compiled_no_stats"}
    assert all(v > 0 for v in r["median_ratio_to_python_ifelse"].values())
    f = bench.large_n_floor(torcs_model, 64, quick=True)
    if "reason" not in f:
        assert set(f["ns_per_env_step"]) == {"read_signals_numpy_sum", "compiled_c", "compiled_c_no_stats"}
        assert all(v > 0 for v in f["ns_per_env_step"].values())


def test_kernel_breakdown_smoke(torcs_model):
    res = _bench().kernel_breakdown(torcs_model, 64, quick=True)
    if "reason" in res:
        pytest.skip(res["reason"])
    times = res["ns_per_env_step"]
    assert set(times) >= {"kernel_check_stats", "kernel_step_only", "monitor_step", "c_sum_of_rows",
                          "c_cos_one_signal"}
    assert all(np.isfinite(v) and v > 0 for v in times.values())
    assert all(np.isfinite(v) for v in res["pieces_ns_per_env_step"].values())
