"""Benchmark: the JAX monitor (``compile_model(model, backend="jax")``) against the C kernel.

Both step the TORCS reward model (models/torcs.yaml) on the signals of
benchmarks/monitor.py (``driving_signals``: per-env random walks, 16 precomputed steps
used in turn), in this process: ``jax`` is ``jax.jit(jax.vmap(monitor.step))`` with the
state carried from call to call and the signals already on the device, timed after
warm-up (compilation) with ``block_until_ready``; ``c`` is the generated C kernel
(``path="c"``, checks and statistics on, as benchmarks/monitor.py times it). Besides the
times: the equivalence of the two on those steps (rewards compared bit for bit) and the
largest ulp difference from libm of the JAX monitor's ``cos sin tanh exp sqrt``, with
the machine, the load and the jax version. benchmarks/monitor.py puts :func:`measure`'s
dict under ``"jax"`` in monitor.json.

    python benchmarks/monitor_jax.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402

import movemo  # noqa: E402
from movemo.lang.loader import loads_model  # noqa: E402
from movemo.monitor import compile_model  # noqa: E402
from movemo.monitor.jaxgen import ULP_BOUNDS  # noqa: E402

N_VALUES = (1024, 65536)
TINY = 2.2250738585072014e-308


def _timed(call, n_steps: int, min_calls: int, min_seconds: float) -> float:
    """Median seconds of ``call(k)`` (k cycles through the steps) after two warm-up calls."""
    call(0)
    call(1)
    times: list[float] = []
    k, start = 2, time.perf_counter()
    while len(times) < min_calls or time.perf_counter() - start < min_seconds:
        t0 = time.perf_counter()
        call(k % n_steps)
        times.append(time.perf_counter() - t0)
        k += 1
        if len(times) >= 20 * min_calls and time.perf_counter() - start > min_seconds:
            break
    return float(np.median(times))


def _jax_runner(model, steps: np.ndarray):
    mon = compile_model(model, backend="jax")
    step = jax.jit(jax.vmap(mon.step))
    dev = [jax.device_put(jnp.asarray(s)) for s in steps]
    box = {"state": mon.init(steps.shape[1])}

    def call(k: int):
        box["state"], rewards = step(box["state"], dev[k])
        return rewards.block_until_ready()
    return call


def _c_runner(model, steps: np.ndarray):
    mon = compile_model(model, n_envs=steps.shape[1], path="c")
    if mon.path != "c":
        raise RuntimeError(f"no C kernel here (path {mon.path!r})")

    def call(k: int):
        return mon.step(steps[k])
    return call


def ulps(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance in units in the last place (ordered bit patterns); two NaNs count 0."""
    ia, ib = a.view(np.int64), b.view(np.int64)
    ia = np.where(ia < 0, np.int64(-2 ** 63) - ia, ia)
    ib = np.where(ib < 0, np.int64(-2 ** 63) - ib, ib)
    return np.where(np.isnan(a) & np.isnan(b), 0, np.abs(ia - ib))


def _inputs(fn: str, n: int, rng: np.random.Generator) -> np.ndarray:
    if fn in ("cos", "sin"):
        return np.concatenate([rng.uniform(-10, 10, n), rng.uniform(-1e5, 1e5, n)])
    if fn == "tanh":
        return np.concatenate([rng.uniform(-1, 1, n), rng.uniform(-25, 25, n)])
    if fn == "exp":
        return np.concatenate([rng.uniform(-700, 709, n), rng.uniform(-1, 1, n)])
    return np.concatenate([np.exp(rng.uniform(-700, 700, n)), rng.uniform(0, 100, n)])


def _libm(fn: str, x: float) -> float:
    try:
        return getattr(math, fn)(x)
    except OverflowError:
        return math.inf


def transcendental_ulps(n: int) -> dict:
    """Per function: the largest ulp difference of the JAX monitor from libm over ``2 n``
    inputs (subnormal results left out: XLA's CPU runtime flushes them), and the bound
    the tests hold it to."""
    rng = np.random.default_rng(20261217)
    out = {}
    for fn in sorted(ULP_BOUNDS):
        x = _inputs(fn, n, rng)
        model = loads_model(f"movemo: 1\nsignals: {{x: [-1e6, 1e6]}}\nautomata:\n  A:\n    initial: s\n"
                            f"    locations: {{s: {{reward: {fn}(x)}}}}\n", "fn.yaml")
        mon = compile_model(model, backend="jax")
        _, r = jax.jit(jax.vmap(mon.step))(mon.init(len(x)), jnp.asarray(x)[:, None])
        got = np.asarray(r)[:, -1]
        want = np.array([_libm(fn, v) for v in x.tolist()])
        keep = ~((np.abs(want) < TINY) & (want != 0))
        u = ulps(got[keep], want[keep])
        out[fn] = {"max_ulps": int(u.max()), "values": int(keep.sum()), "differ": int((u > 0).sum()),
                   "bound": ULP_BOUNDS[fn]}
    return out


def driving_signals(model, n_envs: int, n_steps: int, seed: int = 0) -> np.ndarray:
    """benchmarks/monitor.py's signals (imported when called: that script imports this one)."""
    from benchmarks.monitor import driving_signals as signals

    return signals(model, n_envs, n_steps, seed)


def equivalence(model, n: int, n_steps: int) -> dict:
    """JAX rewards against the C kernel's (checks on) on the benchmark's steps, bit for bit."""
    steps = driving_signals(model, n, n_steps, seed=n)
    mon = compile_model(model, backend="jax")
    step = jax.jit(jax.vmap(mon.step))
    ref = compile_model(model, n_envs=n, path="c")
    state = mon.init(n)
    compared = differ = 0
    worst = 0
    for k in range(n_steps):
        state, r = step(state, jnp.asarray(steps[k]))
        want = ref.step(steps[k])
        got = np.asarray(r)[:, -1]
        u = ulps(got, want)
        compared += n
        differ += int((u > 0).sum())
        worst = max(worst, int(u.max()))
    mon.check(state)
    return {"reference": f"compile_model(path={ref.path!r})", "env_steps_compared": compared,
            "rewards_differ": differ, "max_ulps": worst}


def machine() -> dict:
    import jaxlib

    return {"platform": platform.platform(), "processor": platform.processor() or platform.machine(),
            "cpus": os.cpu_count(), "load_avg_1min": os.getloadavg()[0], "python": platform.python_version(),
            "jax": jax.__version__, "jaxlib": jaxlib.__version__,
            "jax_devices": [f"{d.platform}:{d.device_kind}" for d in jax.devices()],
            "accelerator": None}


def measure(quick: bool) -> dict:
    """Times (ns per env-step) of the JAX monitor and the C kernel at N = 1,024 and 65,536,
    equivalence results and the machine, as one dict (``"device": "cpu"``: no accelerator
    was lent to the session that wrote this)."""
    model = movemo.load_model(ROOT / "models" / "torcs.yaml")
    min_calls, min_seconds = (5, 0.3) if quick else (20, 2.0)
    res: dict = {"device": "cpu", "model": "models/torcs.yaml",
                 "command": "python benchmarks/monitor_jax.py" + (" --quick" if quick else ""),
                 "jax": {}, "c": {}, "jax_over_c": {}, "compile_seconds": {}}
    for n in N_VALUES:
        steps = driving_signals(model, n, 16, seed=n)
        t0 = time.perf_counter()
        jax_call = _jax_runner(model, steps)
        jax_call(0)
        res["compile_seconds"][f"n{n}"] = round(time.perf_counter() - t0, 2)
        tj = _timed(jax_call, len(steps), min_calls, min_seconds)
        res["jax"][f"ns_per_env_step_n{n}"] = round(tj / n * 1e9, 1)
        try:
            tc = _timed(_c_runner(model, steps), len(steps), min_calls, min_seconds)
        except Exception as e:  # noqa: BLE001 - recorded: no C kernel on this machine
            res["c"][f"ns_per_env_step_n{n}"] = None
            res["c"]["error"] = str(e)
            continue
        res["c"][f"ns_per_env_step_n{n}"] = round(tc / n * 1e9, 1)
        res["jax_over_c"][f"n{n}"] = round(tj / tc, 2)
    res["equivalence"] = {"torcs_rewards_vs_c": equivalence(model, 1024, 4 if quick else 16),
                          "transcendental_vs_libm": transcendental_ulps(2000 if quick else 50000)}
    res["machine"] = machine()
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short timings (a smoke run)")
    args = ap.parse_args(argv)
    print(json.dumps(measure(args.quick), indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
