"""Benchmark: the compiled monitor against a hand-written if/else monitor and an interpreter.

All three step the TORCS reward model (models/torcs.yaml) on the same signals, in
this process: ``compiled`` (movemo.monitor.compile_model, path chosen by N: the
generated C kernel where a C compiler is present; ``compiled_path`` records it),
``python_ifelse`` (benchmarks/baselines.py: TorcsIfElse, one object per env, a Python
loop) and ``interpreter`` (benchmarks/interp.py: TreeInterpreter, a lean generic tree-walking
interpreter, one per env; the readable reference movemo.semantics.Interpreter is
timed too, under ``details``). Signals: a random walk per env inside the declared ranges
(locations persist for a while and change, as when driving), 16 precomputed steps
used in turn.

``n1_ratio`` times compiled and python_ifelse at N = 1 in alternating rounds and
records the median of the per-round ratios (the issue-15 target: <= 1.0);
``n65536_floor`` times the C kernel at N = 65,536 against a numpy sum over the same
signal arrays (the floor of reading them); ``kernel_breakdown`` splits the C path's
time at N = 1,024 and 65,536 into its pieces (the kernel with prepared arrays with and
without its check and statistics, the ``Monitor.step`` call around it, and two floor
kernels: a C sum of every signal row and libm ``cos`` of one signal per env, the one
transcendental call of the TORCS model); ``jax`` is benchmarks/monitor_jax.py's
result where that file exists and jax imports.

    python benchmarks/monitor.py [--quick] [--no-jax] [--out benchmarks/results/monitor.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from collections.abc import Sequence
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import movemo  # noqa: E402
from benchmarks.baselines import TorcsIfElse  # noqa: E402  (the baselines are not in the package)
from benchmarks.interp import TreeInterpreter  # noqa: E402
from movemo.monitor import SCALAR_MAX_ENVS, compile_model  # noqa: E402
from movemo.monitor.runtime import SCALAR_MAX_ENVS_NO_C  # noqa: E402
from movemo.semantics import Interpreter  # noqa: E402

N_VALUES = (1, 1024, 65536)


def driving_signals(model, n_envs: int, n_steps: int, seed: int = 0) -> np.ndarray:
    """(steps, envs, signals): per-env random walks clipped to the declared ranges."""
    rng = np.random.default_rng(seed)
    els = model.signal_elements
    lo = np.array([float(e.lo) for e in els])
    hi = np.array([float(e.hi) for e in els])
    x = rng.uniform(lo, hi, size=(n_envs, len(els)))
    keys = [e.key for e in els]
    if "trackPos" in keys:
        x[:, keys.index("trackPos")] = rng.uniform(-1.2, 1.2, n_envs)   # mostly on the road
    if "speedX" in keys:
        x[:, keys.index("speedX")] = rng.uniform(-10, 150, n_envs)      # km/h
    out = np.empty((n_steps, n_envs, len(els)))
    for k in range(n_steps):
        x += rng.normal(0, 0.03, x.shape) * (hi - lo)
        np.clip(x, lo, hi, out=x)
        out[k] = x
    # damage constant per env: the steps are used in a cycle, and `damage >= prev(damage)`
    # must hold across its wrap-around (a violation would time the reporting path)
    if "damage" in keys:
        out[:, :, keys.index("damage")] = rng.uniform(0, 100, n_envs)
    return out


def timed(step, steps: np.ndarray | Sequence[np.ndarray], min_calls: int, min_seconds: float) -> float:
    """Median seconds per call of ``step(signals)`` over rounds cycling through ``steps``."""
    step(steps[0])
    step(steps[1])
    times: list[float] = []
    k, start = 0, time.perf_counter()
    while len(times) < min_calls or time.perf_counter() - start < min_seconds:
        t0 = time.perf_counter()
        step(steps[k % len(steps)])
        times.append(time.perf_counter() - t0)
        k += 1
        if len(times) >= 20 * min_calls and time.perf_counter() - start > min_seconds:
            break
    return float(np.median(times))


def compiled_step(model, n, path="auto"):
    return compile_model(model, n_envs=n, path=path).step


def ifelse_step(model, n):
    monitors = [TorcsIfElse() for _ in range(n)]

    def step(S):
        return np.array([m.step(row) for m, row in zip(monitors, S.tolist())])
    return step


def interpreter_step(model, n):
    """The generic baseline: a lean tree-walking interpreter per env."""
    refs = [TreeInterpreter(model) for _ in range(n)]

    def step(S):
        return np.array([r.step(row) for r, row in zip(refs, S.tolist())])
    return step


def reference_step(model, n):
    """movemo.semantics.Interpreter per env (the readable reference; recorded in details)."""
    refs = [Interpreter(model) for _ in range(n)]
    keys = [e.key for e in model.signal_elements]

    def step(S):
        return np.array([r.step(dict(zip(keys, row))).rewards["reward"] for r, row in zip(refs, S.tolist())])
    return step


def measure(model, quick: bool, n_values=N_VALUES, budget: float | None = None) -> dict:
    budget = (0.3 if quick else 2.0) if budget is None else budget
    results: dict = {"compiled": {}, "python_ifelse": {}, "interpreter": {}, "details": {},
                     "compiled_path": {}}
    for n in n_values:
        steps = driving_signals(model, n, 16, seed=n)
        # per-env loops: their cost per env-step does not depend on N; large N is
        # measured on a subset of envs (recorded) to keep the run short.
        sub = {"python_ifelse": n if not quick else min(n, 4096),
               "interpreter": min(n, 1024 if quick else 4096)}
        auto = compile_model(model, n_envs=n)
        results["compiled_path"][f"n{n}"] = auto.path
        fns = {"compiled": (auto.step, n),
               "python_ifelse": (ifelse_step(model, sub["python_ifelse"]), sub["python_ifelse"]),
               "interpreter": (interpreter_step(model, sub["interpreter"]), sub["interpreter"])}
        m_ref = min(n, 256)
        s = timed(reference_step(model, m_ref), steps[:, :m_ref], 3, budget / 2)
        results["details"][f"reference_interpreter_n{n}_ns_per_env_step"] = s / m_ref * 1e9
        results["details"][f"reference_interpreter_n{n}_envs_measured"] = m_ref
        for name, (fn, m) in fns.items():
            s = timed(fn, steps[:, :m], 3, budget)
            key = {1: "us_per_call_n1", 1024: "ns_per_env_step_n1024",
                   65536: "ns_per_env_step_n65536"}.get(n, f"ns_per_env_step_n{n}")
            results[name][key] = s * 1e6 if n == 1 else s / m * 1e9
            results["details"][f"{name}_n{n}_envs_measured"] = m
        for path in ("scalar", "vector", "c"):
            if path == "scalar" and n > 4096:
                continue
            s = timed(compiled_step(model, n, path), steps, 3, budget / 2)
            results["details"][f"compiled_{path}_n{n}_ns_per_env_step"] = s / n * 1e9
        if n > 1:
            bare = compile_model(model, n_envs=n, path="c", stats=False)
            if bare.path == "c":  # the memory traffic of the episode statistics
                s = timed(bare.step, steps, 3, budget / 2)
                results["details"][f"compiled_c_no_stats_n{n}_ns_per_env_step"] = s / n * 1e9
                # one signal array over and over (in cache where it fits): the memory share
                s = timed(compile_model(model, n_envs=n, path="c").step, steps[[0, 0]], 3, budget / 2)
                results["details"][f"compiled_c_one_input_array_n{n}_ns_per_env_step"] = s / n * 1e9
            fsteps = [np.asfortranarray(x) for x in steps]  # columns contiguous
            s = timed(compiled_step(model, n, "vector"), fsteps, 3, budget / 2)
            results["details"][f"compiled_vector_fortran_input_n{n}_ns_per_env_step"] = s / n * 1e9
        print(f"N={n}: " + ", ".join(f"{k}={results[k].get(key, float('nan')):.3g}"
                                      for k in ("compiled", "python_ifelse", "interpreter")), flush=True)
    results["details"]["scalar_max_envs"] = SCALAR_MAX_ENVS
    results["details"]["scalar_max_envs_without_c"] = SCALAR_MAX_ENVS_NO_C
    results["crossover"] = crossover(model, budget / 2)
    return results


def interleaved(fns: dict, steps: np.ndarray, rounds: int, calls: int, clock=time.perf_counter) -> dict:
    """Seconds per call of each function, in rounds that alternate between them.

    On a shared machine the load changes from second to second; a ratio of two
    timings taken in the same round is steadier than a ratio of two medians taken
    minutes apart. Returns the median per function and the median of the per-round
    ratios of every function to the first one.
    """
    per: dict[str, list[float]] = {k: [] for k in fns}
    for f in fns.values():
        f(steps[0])
    for _ in range(rounds):
        for name, f in fns.items():
            t0 = clock()
            for k in range(calls):
                f(steps[k % len(steps)])
            per[name].append((clock() - t0) / calls)
    first = next(iter(fns))
    out: dict = {"rounds": rounds, "calls_per_round": calls,
                 "median_s_per_call": {k: float(np.median(v)) for k, v in per.items()}}
    out["median_ratio_to_" + first] = {k: float(np.median(np.array(v) / np.array(per[first])))
                                       for k, v in per.items() if k != first}
    return out


def n1_ratio(model, quick: bool) -> dict:
    """The issue-15 target at N = 1: compiled / python_ifelse, rounds in one process."""
    steps = driving_signals(model, 1, 16, seed=1)
    fns = {"python_ifelse": ifelse_step(model, 1), "compiled": compile_model(model, n_envs=1).step,
           "compiled_no_stats": compile_model(model, n_envs=1, stats=False).step}
    res = interleaved(fns, steps, rounds=5 if quick else 31, calls=200 if quick else 2000)
    res["load_average"] = _loadavg()
    return res


def large_n_floor(model, n: int, quick: bool) -> dict:
    """ns per env-step at N = ``n`` of the C kernel, with and without checks and
    statistics, against the floor of reading the signals at all (a numpy sum over
    the same arrays, which streams them from memory at the machine's bandwidth)."""
    steps = driving_signals(model, n, 16, seed=n)
    fns = {"read_signals_numpy_sum": lambda S: S.sum()}
    for name, stats in (("compiled_c", True), ("compiled_c_no_stats", False)):
        mon = compile_model(model, n_envs=n, path="c", stats=stats)
        if mon.path != "c":
            return {"reason": "no C compiler"}
        fns[name] = mon.step
    res = interleaved(fns, steps, rounds=3 if quick else 15, calls=4 if quick else 16)
    res["ns_per_env_step"] = {k: v / n * 1e9 for k, v in res.pop("median_s_per_call").items()}
    res["load_average"] = _loadavg()
    return res


#: the floor kernels of :func:`kernel_breakdown` (``mv_run``'s signature; ``%s`` the
#: per-env expression over the row ``s`` of ``%d`` signals)
_FLOOR_KERNEL = """#include <math.h>
long mv_run(long i0, long n, const double *S, void **ctx, long flags, long *err, double *out) {
    (void)ctx; (void)flags; (void)err;
    for (long i = i0; i < n; i++) { const double *s = S + i * %d; out[i] = %s; }
    return 0;
}
"""


#: the floor of the state a step with statistics must move besides the signals: each
#: env's row of per-automaton rewards written and its row of reward sums read and
#: written (``%d`` signals, ``%d`` = automata + 1 elements per row; ``ctx`` the kernel's
#: table, ``R`` and ``sums`` its entries 6 and 9: the monitor's own arrays, overwritten)
_ROWS_FLOOR_KERNEL = """long mv_run(long i0, long n, const double *S, void **ctx, long flags, long *err, double *out) {
    double *R = ctx[6], *sums = ctx[9];
    (void)flags; (void)err;
    for (long i = i0; i < n; i++) {
        const double *s = S + i * %d;
        double a = 0.0;
        for (int j = 0; j < %d; j++) a += s[j];
        for (int j = 0; j < %d; j++) { R[i * %d + j] = a; sums[i * %d + j] += a; }
        out[i] = a;
    }
    return 0;
}
"""


def kernel_breakdown(model, n: int, quick: bool) -> dict:
    """Where the C path's time goes at N = ``n``, per env-step (thread CPU time, so
    the waits for a core on this shared machine do not count; alternating rounds).

    ``kernel_*``: the generated kernel called directly (ctypes, prepared arrays, no
    ``Monitor.step`` around it) with its check and statistics switched by its flags;
    ``monitor_step``: the full call (the Python side: the argument test, the output
    array, the error test); ``c_sum_of_rows``: a C loop summing every signal of each
    row (reading the signals from memory, nothing else); ``c_cos_one_signal``: libm
    ``cos`` of one signal per env (the TORCS model calls it once per env-step, for
    its Speed reward); ``c_rows_rewards_sums``: the row sum, and each env's row of
    rewards written and of reward sums updated (the memory every step with statistics
    moves besides the signals, change counters aside). Differences are medians of
    per-round differences.
    """
    from movemo.monitor.ccode import load_kernel

    steps = driving_signals(model, n, 16, seed=n)
    mon = compile_model(model, n_envs=n, path="c")
    if mon.path != "c":
        return {"reason": "no C compiler"}
    b, out = mon._backend, np.empty(n)
    ns = len(model.signal_elements)
    col = next((j for j, e in enumerate(model.signal_elements) if e.key == "angle"), 0)

    def raw(run, flags):
        return lambda S: run(0, n, S.ctypes.data, b._ctx_addr, flags, b._err_addr, out.ctypes.data)

    row_sum = f"({{double a = 0.0; for (int j = 0; j < {ns}; j++) a += s[j]; a;}})"  # a GNU C statement expression
    fns = {"kernel_check_stats": raw(b.kernel.run, 3), "kernel_check": raw(b.kernel.run, 1),
           "kernel_stats": raw(b.kernel.run, 2), "kernel_step_only": raw(b.kernel.run, 0),
           "monitor_step": mon.step, "numpy_sum": lambda S: S.sum()}
    for name, expr in (("c_sum_of_rows", row_sum), ("c_read_one_signal", f"s[{col}]"),
                       ("c_cos_one_signal", f"cos(s[{col}])")):
        fns[name] = raw(load_kernel(_FLOOR_KERNEL % (ns, expr)).run, 0)
    w = len(model.automata) + 1
    fns["c_rows_rewards_sums"] = raw(load_kernel(_ROWS_FLOOR_KERNEL % (ns, ns, w, w, w)).run, 0)
    calls = max(4, (2**16 if quick else 2**19) // n)
    per: dict[str, list[float]] = {k: [] for k in fns}
    for f in fns.values():
        f(steps[0])
    for _ in range(3 if quick else 11):
        for name, f in fns.items():
            t0 = time.thread_time()
            for k in range(calls):
                f(steps[k % len(steps)])
            per[name].append((time.thread_time() - t0) / calls / n * 1e9)
    a = {k: np.array(v) for k, v in per.items()}

    def diff(x, y):
        return float(np.median(a[x] - a[y]))
    return {"clock": "thread CPU time", "rounds": len(a["numpy_sum"]), "calls_per_round": calls,
            "ns_per_env_step": {k: float(np.median(v)) for k, v in a.items()},
            "pieces_ns_per_env_step": {
                "python_side (monitor_step - kernel_check_stats)": diff("monitor_step", "kernel_check_stats"),
                "check (kernel_check_stats - kernel_stats)": diff("kernel_check_stats", "kernel_stats"),
                "statistics (kernel_check_stats - kernel_check)": diff("kernel_check_stats", "kernel_check"),
                "step_only": float(np.median(a["kernel_step_only"])),
                "cos (c_cos_one_signal - c_read_one_signal)": diff("c_cos_one_signal", "c_read_one_signal"),
                "reward rows and sums (c_rows_rewards_sums - c_sum_of_rows)":
                    diff("c_rows_rewards_sums", "c_sum_of_rows")},
            "load_average": _loadavg()}


def kernel_against(model, source: str, quick: bool, sizes: Sequence[int] = (1024, 65536)) -> dict:
    """The current C kernel against another kernel source of the same model (say, the
    ``c_source`` of an earlier movemo, saved to a file), in alternating rounds on the
    same prepared state, checks and statistics on (thread CPU time): the median of the
    per-round ratios current / other at each N of ``sizes``. Both kernels step the same
    state arrays, so they must share its layout (the ``ctx`` table of ``c_source``).
    """
    from movemo.monitor.ccode import load_kernel

    other, res = load_kernel(source), {}
    for n in sizes:
        steps = driving_signals(model, n, 16, seed=n)
        mon = compile_model(model, n_envs=n, path="c")
        if mon.path != "c":
            return {"reason": "no C compiler"}
        b, out = mon._backend, np.empty(n)
        kernels = {"current": b.kernel.run, "other": other.run}
        calls = max(4, (2**16 if quick else 2**17) // n)
        per: dict[str, list[float]] = {k: [] for k in kernels}
        for r in range(9 if quick else 31):
            for name in (kernels if r % 2 else reversed(list(kernels))):
                run = kernels[name]
                t0 = time.thread_time()
                for k in range(calls):
                    S = steps[k % len(steps)]
                    run(0, n, S.ctypes.data, b._ctx_addr, 3, b._err_addr, out.ctypes.data)
                per[name].append((time.thread_time() - t0) / calls / n * 1e9)
        a = {k: np.array(v) for k, v in per.items()}
        res[f"n{n}"] = {"ns_per_env_step": {k: float(np.median(v)) for k, v in a.items()},
                        "median_ratio_current_to_other": float(np.median(a["current"] / a["other"])),
                        "rounds": len(a["current"]), "calls_per_round": calls}
    res["load_average"] = _loadavg()
    return res


def jax_results(quick: bool) -> dict:
    """benchmarks/monitor_jax.py's ``measure`` (the JAX backend), where it and jax exist."""
    if not (ROOT / "benchmarks" / "monitor_jax.py").exists():
        return {"reason": "benchmarks/monitor_jax.py not present"}
    try:
        import importlib.util
        spec = importlib.util.spec_from_file_location("bench_monitor_jax", ROOT / "benchmarks" / "monitor_jax.py")
        assert spec is not None and spec.loader is not None
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod.measure(quick)
    except ImportError as e:
        return {"reason": f"jax not available: {e}"}
    except Exception as e:  # noqa: BLE001 - record why, do not fail the monitor benchmark
        return {"reason": f"{type(e).__name__}: {e}"}


def crossover(model, budget: float, n_values=(1, 2, 4, 8, 16, 48)) -> dict:
    """us per call of the scalar, C and numpy paths at small N (sets the thresholds)."""
    out: dict = {}
    for n in n_values:
        steps = driving_signals(model, n, 16, seed=100 + n)
        row = {}
        for path in ("scalar", "c", "vector"):
            mon = compile_model(model, n_envs=n, path=path)
            row[path] = timed(mon.step, steps, 3, budget) * 1e6 if mon.path == path else None
        out[f"n{n}_us_per_call"] = row
    return out


def signals_fraction(quick: bool):
    try:
        from movemo.sim.timing import signals_fraction_of_env_step
    except ImportError as e:
        return None, f"movemo.sim.timing not available: {e}"
    try:
        r = signals_fraction_of_env_step(n_steps=50 if quick else 200)
    except Exception as e:  # noqa: BLE001 - record why, do not fail the monitor benchmark
        return None, f"{type(e).__name__}: {e}"
    return r["fraction"], r


def _loadavg():
    """1, 5 and 15 minute load averages (the machine is shared: numbers are noisy)."""
    try:
        return list(__import__("os").getloadavg())
    except OSError:
        return None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="short timings, subsets of envs for the baselines")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "monitor.json"))
    ap.add_argument("--model", default=str(ROOT / "models" / "torcs.yaml"))
    ap.add_argument("--no-jax", action="store_true", help="skip benchmarks/monitor_jax.py")
    ap.add_argument("--against", metavar="FILE",
                    help="also time the current C kernel against this kernel source of the model "
                         "(alternating rounds; kernel_against in the JSON)")
    args = ap.parse_args(argv)
    model = movemo.load_model(args.model)
    load_start = _loadavg()
    res = measure(model, args.quick)
    res["n1_ratio"] = n1_ratio(model, args.quick)
    res["n65536_floor"] = large_n_floor(model, 65536, args.quick)
    res["kernel_breakdown"] = {f"n{n}": kernel_breakdown(model, n, args.quick) for n in (1024, 65536)}
    if args.against:
        res["kernel_against"] = {"file": args.against,
                                 **kernel_against(model, Path(args.against).read_text(), args.quick)}
    if not args.no_jax:
        res["jax"] = jax_results(args.quick)
    frac, detail = signals_fraction(args.quick)
    res["signals_fraction_of_env_step"] = frac
    res["signals_fraction_detail"] = detail if isinstance(detail, dict) else {"reason": detail}
    for name in ("compiled", "python_ifelse", "interpreter"):
        if name != "compiled":
            res[f"speedup_vs_{name}"] = {k: res[name][k] / res["compiled"][k] for k in res["compiled"]}
    res.update({
        "command": " ".join([Path(sys.executable).name, *sys.argv]),
        "mode": "quick" if args.quick else "full",
        "model": str(Path(args.model).relative_to(ROOT)) if Path(args.model).is_relative_to(ROOT) else args.model,
        "machine": {"platform": platform.platform(), "processor": platform.processor() or platform.machine(),
                    "cpus": __import__("os").cpu_count()},
        "versions": {"python": platform.python_version(), "numpy": np.__version__, "movemo": movemo.__version__},
        "timestamp": datetime.now(UTC).isoformat(timespec="seconds"),
        "load_average_start": load_start,
        "load_average_end": _loadavg(),
        "targets": {"us_per_call_n1": 10, "ns_per_env_step_n1024": 100, "ns_per_env_step_n65536": 50},
    })
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=2) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
