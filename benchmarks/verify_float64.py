"""Benchmark part of ``benchmarks/verify.py --only float64``: the verifier in float64 (issue 12).

Updates the ``float64`` key of ``benchmarks/results/verify.json`` (the rest is kept):

- ``torcs``: every query of properties/torcs.q decided over the reals and in float64,
  in the same run, one after the other, on the library path without the sanity checks
  (:func:`movemo.verify.verify_properties`, default options otherwise): both verdicts
  per query, the queries whose verdicts differ, and the wall time of the whole file in
  each semantics (``float64_over_reals``: the issue's target is at most 2);
- ``planted_bug``: models/torcs_planted_bug.yaml in both semantics (the queries its
  bug violates over the reals, and their float64 verdicts);
- ``mutants``: a small spread-out sample of the mutants of :mod:`movemo.verify.mutate`;
  per mutant the queries whose cone contains the mutated element, in both semantics;
  the share of mutants with at least one query whose verdict differs.
"""

from __future__ import annotations

import statistics
import time
from collections import Counter
from pathlib import Path

from movemo import load_model, load_properties
from movemo.verify import VerifyOptions, verify_properties
from movemo.verify.cone import value_cone
from movemo.verify.mutate import mutants as all_mutants
from movemo.verify.mutate import select

ROOT = Path(__file__).resolve().parents[1]
MODEL = ROOT / "models" / "torcs.yaml"
PROPS = ROOT / "properties" / "torcs.q"
PLANTED = ROOT / "models" / "torcs_planted_bug.yaml"


def _both(model, props, timeout: float) -> tuple[list, list, float, float]:
    """Reals then float64 on the same queries: (reals results, float64 results, seconds each)."""
    t0 = time.perf_counter()
    reals = verify_properties(model, props, VerifyOptions(timeout=timeout, semantics="reals"))
    t1 = time.perf_counter()
    f64 = verify_properties(model, props, VerifyOptions(timeout=timeout, semantics="float64"))
    return reals, f64, t1 - t0, time.perf_counter() - t1


def _rows(props, reals, f64) -> list[dict]:
    return [{"line": p.line, "query": p.text, "reals": r.verdict.value, "float64": f.verdict.value,
             "float64_engine": f.engine, "float64_seconds": round(f.seconds, 3),
             "float64_reason": f.reason, "differs": r.verdict != f.verdict}
            for p, r, f in zip(props, reals, f64)]


def bench_torcs(timeout: float, rounds: int = 3) -> dict:
    """``rounds`` alternated runs of each semantics (the machine's load varies by 2x from minute
    to minute): the ratio of the medians, and every run's seconds."""
    model = load_model(MODEL)
    props = load_properties(PROPS, model)
    runs = [_both(model, props, timeout) for _ in range(rounds)]
    reals, f64 = runs[-1][0], runs[-1][1]
    t_reals, t_f64 = statistics.median(r[2] for r in runs), statistics.median(r[3] for r in runs)
    rows = _rows(props, reals, f64)
    return {"queries": len(rows), "reals_seconds": t_reals, "float64_seconds": t_f64,
            "rounds": {"reals": [round(r[2], 3) for r in runs], "float64": [round(r[3], 3) for r in runs]},
            "float64_over_reals": t_f64 / t_reals if t_reals > 0 else None,
            "reals_verdicts": dict(Counter(r["reals"] for r in rows)),
            "float64_verdicts": dict(Counter(r["float64"] for r in rows)),
            "differ": [r for r in rows if r["differs"]], "rows": rows}


def bench_planted(timeout: float) -> dict:
    model = load_model(PLANTED)
    props = load_properties(PROPS, model)
    reals, f64, t_reals, t_f64 = _both(model, props, timeout)
    rows = [r for r in _rows(props, reals, f64) if r["reals"] == "violated" or r["float64"] == "violated"]
    return {"reals_seconds": t_reals, "float64_seconds": t_f64, "violated": rows,
            "reals_violated": sum(r["reals"] == "violated" for r in rows),
            "float64_violated": sum(r["float64"] == "violated" for r in rows)}


def bench_mutants(n: int, timeout: float) -> dict:
    model = load_model(MODEL)
    props = load_properties(PROPS, model)
    cones = [value_cone(model, [p.body]) for p in props]
    chosen = select(all_mutants(model), n, {"threshold": 3})
    rows = []
    for m in chosen:
        aff = [p for p, c in zip(props, cones) if (c.total if m.automaton == "" else m.automaton in c.automata)]
        reals, f64, t_reals, t_f64 = _both(m.model, aff, timeout)
        diff = [{"line": p.line, "reals": r.verdict.value, "float64": f.verdict.value, "reason": f.reason}
                for p, r, f in zip(aff, reals, f64) if r.verdict != f.verdict]
        rows.append({"id": m.id, "kind": m.kind, "description": m.description, "affected": len(aff),
                     "reals_seconds": round(t_reals, 2), "float64_seconds": round(t_f64, 2), "differ": diff})
    differing = sum(1 for r in rows if r["differ"])
    return {"sample": len(rows), "timeout": timeout, "differing_mutants": differing,
            "share_differing": differing / len(rows) if rows else None, "rows": rows}


def bench_cli() -> dict:
    """``movemo verify models/torcs.yaml properties/torcs.q --semantics S`` (sanity checks
    included, as a user runs it) as subprocesses, reals and float64 alternated."""
    import subprocess
    import sys

    out: dict = {"reals": [], "float64": [], "exit": {}}
    for _ in range(3):
        for sem in ("reals", "float64"):
            t0 = time.perf_counter()
            proc = subprocess.run([sys.executable, "-m", "movemo", "verify", str(MODEL), str(PROPS), "--json",
                                   "--semantics", sem], cwd=ROOT, capture_output=True, text=True, check=False)
            out[sem].append(time.perf_counter() - t0)
            out["exit"][sem] = proc.returncode
    out["float64_over_reals"] = min(out["float64"]) / min(out["reals"])
    out["float64_over_reals_median"] = statistics.median(out["float64"]) / statistics.median(out["reals"])
    return out


def bench_float64(quick: bool = False) -> dict:
    timeout = 10.0 if quick else 30.0
    out = {"what": "reals then float64 in the same run, verify_properties without the sanity checks; "
                   f"per-query timeout {timeout:g} s; cli: the command with its sanity checks, 3 alternated runs each"}
    out["torcs"] = bench_torcs(timeout, 1 if quick else 3)
    out["cli"] = None if quick else bench_cli()
    out["planted_bug"] = bench_planted(timeout)
    out["mutants"] = bench_mutants(2 if quick else 20, 10.0)
    return out
