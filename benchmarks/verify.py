"""Benchmark: the Z3 verifier on TORCS, against the discretised grid on mutants, and scaling.

Three parts, all in this process (the verifier's own worker processes included):

1. ``torcs``: wall time of ``movemo verify models/torcs.yaml properties/torcs.q``'s
   library path: :func:`movemo.verify.verify_properties` with default options and the
   sanity checks run alongside (``sanity=True``, as the CLI does); the median of
   ``torcs_repeats`` runs, and once through the command line (a subprocess).
2. ``mutants``: mutants of models/torcs.yaml (:mod:`movemo.verify.mutate`, a fixed
   spread-out selection). Per mutant, Z3 decides every property whose cone of
   influence contains the mutated element (the other properties read nothing that
   changed: their verdict is the original model's). A mutant *truly violates* a
   property iff some engine produced a trace that replays through the exact reference
   semantics to the violation (the verifier's traces are replayed again here). The
   grid (:mod:`movemo.verify.grid`, unsound) then runs at steps 0.1, 0.01 and 0.001 on
   every affected ``A[]`` property that Z3 did not prove, restricted to the property's
   cone-of-influence signals, with a cap on the points per query; it gets the depth of
   Z3's counterexample (at most ``grid_max_depth``) so that a miss is a matter of
   resolution, not of depth.
   Also ``planted_bug`` (models/torcs_planted_bug.yaml, a bug in the open interval
   1 < trackPos < 1.001) and ``grid_on_original`` (the grid on the shipped model's
   ``A[]`` properties, all proved by Z3: how far the grid gets within its cap).
3. ``scaling``: copies of six TORCS automata (Ahead, Left, Right, Overtake, TrackPos,
   Speed; renamed per copy, signals shared) for 6, 12, 24, 48, 96 automata; per model the
   same per-copy queries on the last copy and a combined-reward query (decided by
   composing per-automaton reward ranges, :mod:`movemo.verify.compose`); each row keeps
   the wall time, the lemma derivation's share of it and the load average.

4. ``torcs_phases`` (also alone: ``--only torcs-phases``, which updates these keys of
   an existing ``--out`` file and leaves the rest): ``movemo check`` and ``movemo
   verify`` on the TORCS files as subprocesses, alternated, the median of 3 each
   (``check_seconds``, ``verify_seconds``, ``verify_over_check``), and where verify's
   time goes: the interpreter, the CLI's imports, loading the files, the library's
   phases (``verify_properties(phases=...)``) and printing the table.

   ``--only scaling`` likewise updates ``scaling``, ``scaling_run`` (command, machine, load) and
   ``compose_verdicts`` (the shipped A[]/E<> queries' verdicts without and with the composition).

   ``--only float64`` updates ``float64``: the queries in both semantics, their times, the
   planted bug and a mutant sample in float64 (``benchmarks/verify_float64.py``).

    python benchmarks/verify.py [--quick] [--only torcs-phases|scaling|float64] [--out benchmarks/results/verify.json]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import platform
import re
import resource
import subprocess
import sys
import tempfile
import time
from collections import Counter
from dataclasses import asdict, dataclass, replace
from datetime import UTC, datetime
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
import z3  # noqa: E402

import movemo  # noqa: E402
from movemo import load_model, load_properties  # noqa: E402
from movemo.lang.build import ModelBuilder  # noqa: E402
from movemo.lang.properties import parse_property  # noqa: E402
from movemo.verify import Verdict, VerifyOptions, verify_properties  # noqa: E402
from movemo.verify.cone import value_cone  # noqa: E402
from movemo.verify.grid import grid_search  # noqa: E402
from movemo.verify.mutate import mutants as all_mutants  # noqa: E402
from movemo.verify.mutate import select  # noqa: E402
from movemo.verify.witness import exact_interpreter  # noqa: E402

MODEL = ROOT / "models" / "torcs.yaml"
PROPS = ROOT / "properties" / "torcs.q"
GRID_STEPS = ("0.1", "0.01", "0.001")
UNIT = ("Ahead", "Left", "Right", "Overtake", "TrackPos", "Speed")   # one scaling copy


@dataclass(frozen=True)
class Config:
    """Sizes of one run (recorded in the JSON)."""

    mode: str
    n_mutants: int                  # mutants studied (a spread-out selection of all of them)
    z3_timeout: float = 30.0        # [s] per query (VerifyOptions.timeout)
    grid_max_points: int = 1_000_000  # grid points per query, all depths together (mutant study)
    cover_max_points: int = 100_000   # grid points per query when gridding the original's properties
    cover_queries: int | None = None  # first N A[] properties only (None: all)
    deep_max_points: int = 5_000_000  # the planted bug's slowest query, grid at the finest step
    cover_depth: int = 2              # grid depth when gridding the original's properties
    cover_max_states: int = 16        # states expanded per depth there
    grid_max_depth: int = 10        # deepest grid search (steps)
    grid_max_states: int = 64       # states expanded per depth
    grid_default_depth: int = 3     # depth when Z3 gave no counterexample
    scaling: tuple[int, ...] = (6, 12, 24, 48, 96)
    cli: bool = True                # also time the `movemo verify` command (subprocess)
    torcs_repeats: int = 3          # torcs_seconds is the median of this many runs
    threshold_weight: int = 3       # threshold mutants picked per round of the selection (others 1)


FULL = Config("full", n_mutants=100)
QUICK = Config("quick", n_mutants=2, z3_timeout=10.0, torcs_repeats=1, grid_max_points=5_000, grid_max_depth=3,
               cover_max_points=2_000, cover_queries=3, deep_max_points=20_000, scaling=(6,), cli=False)


# --------------------------------------------------------------------------- 1. torcs
def bench_torcs(cfg: Config) -> dict:
    model = load_model(MODEL)
    props = load_properties(PROPS, model)
    runs = []
    for _ in range(cfg.torcs_repeats):
        t0 = time.perf_counter()
        findings: list = []
        results = verify_properties(model, props, VerifyOptions(), sanity=True, sanity_out=findings)
        runs.append(time.perf_counter() - t0)
    seconds = float(np.median(runs))
    out = {"seconds": seconds, "runs": runs, "queries": len(results),
           "verdicts": dict(Counter(r.verdict.value for r in results)),
           "engines": dict(Counter(r.engine for r in results)),
           "sanity_findings": dict(Counter(f.severity for f in findings)),
           "slowest": sorted(({"line": r.line, "seconds": round(r.seconds, 4), "verdict": r.verdict.value}
                              for r in results), key=lambda d: -d["seconds"])[:5],
           "cli_seconds": None}
    if cfg.cli:
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "movemo", "verify", str(MODEL), str(PROPS), "--json"],
                              cwd=ROOT, capture_output=True, text=True, check=False)
        out["cli_seconds"] = time.perf_counter() - t0
        out["cli_exit"] = proc.returncode
    return out


def bench_grid_cover(cfg: Config) -> dict:
    """The grid on every A[] property of the original model (all proved by Z3 in part 1).

    It can only answer ``unknown``; what is measured is how far it gets within the cap
    (points, capped queries, time), and that it finds no violation Z3 missed.
    """
    model = load_model(MODEL)
    props = [p for p in load_properties(PROPS, model) if p.is_invariant][: cfg.cover_queries]
    out = {"queries": len(props), "max_points": cfg.cover_max_points, "depth": cfg.cover_depth,
           "max_states": cfg.cover_max_states}
    for step in GRID_STEPS:
        rows = [grid_search(model, p, step, max_points=cfg.cover_max_points, max_depth=cfg.cover_depth,
                            max_states=cfg.cover_max_states) for p in props]
        out[step] = {"seconds": sum(r.result.seconds for r in rows), "points": sum(r.points for r in rows),
                     "capped_queries": sum(r.capped for r in rows),
                     "exhaustive_queries": sum(not r.capped for r in rows),
                     "verdicts": dict(Counter(r.result.verdict.value for r in rows)),
                     "largest_grid_points_per_state": _big(max(r.grid_points for r in rows))}
    return out


def bench_planted_bug(cfg: Config) -> dict:
    """models/torcs_planted_bug.yaml: a 0.001-wide sliver bug, Z3 against the grid."""
    model = load_model(ROOT / "models" / "torcs_planted_bug.yaml")
    props = load_properties(PROPS, model)
    t0 = time.perf_counter()
    results = verify_properties(model, props, VerifyOptions(timeout=cfg.z3_timeout))
    out = {"z3_wall_seconds": time.perf_counter() - t0, "queries": []}
    for p, r in zip(props, results):
        if r.verdict is not Verdict.VIOLATED:
            continue
        q = {"line": p.line, "query": p.text, "z3_seconds": r.seconds, "engine": r.engine,
             "z3_confirmed": confirmed(model, p, r.trace), "grid": {}}
        depth = min(len(r.trace.steps), cfg.grid_max_depth) if r.trace is not None else cfg.grid_default_depth
        for step in GRID_STEPS:
            g = grid_search(model, p, step, max_points=cfg.grid_max_points, max_depth=depth,
                            max_states=cfg.grid_max_states)
            q["grid"][step] = {"verdict": g.result.verdict.value, "seconds": g.result.seconds,
                               "points": g.points, "capped": g.capped}
        out["queries"].append(q)
    out["z3_violated"] = len(out["queries"])
    out["grid_caught"] = {s: sum(q["grid"][s]["verdict"] == "violated" for q in out["queries"]) for s in GRID_STEPS}
    # One query with a large cap: the price of looking harder with the same blind spot.
    deep = [q for q in out["queries"] if q["line"] == max(out["queries"], key=lambda q: q["z3_seconds"])["line"]]
    if deep:
        q = deep[0]
        p = next(p for p in props if p.line == q["line"])
        g = grid_search(model, p, GRID_STEPS[-1], max_points=cfg.deep_max_points, max_depth=1,
                        max_states=cfg.grid_max_states)
        out["deep"] = {"line": q["line"], "query": q["query"], "step": GRID_STEPS[-1],
                       "max_points": cfg.deep_max_points,
                       "points": g.points, "grid_points": _big(g.grid_points), "capped": g.capped,
                       "verdict": g.result.verdict.value, "grid_seconds": g.result.seconds,
                       "z3_seconds": q["z3_seconds"],
                       "grid_over_z3": g.result.seconds / q["z3_seconds"] if q["z3_seconds"] > 0 else None}
    return out


# --------------------------------------------------------------------------- 2. mutants
def confirmed(model, prop, trace) -> bool:
    """The trace replays (exact reference semantics, valid environment) to the violation."""
    if trace is None:
        return False
    it = exact_interpreter(model)
    try:
        for s in trace.steps:
            r = it.step(s.signal_dict())
            if any(v.startswith(("signal ", "assumption")) for v in r.violations):
                return False
        return bool(it.evaluate(prop.body)) != prop.is_invariant
    except (ZeroDivisionError, ValueError):
        return False


def affected(mutant, props, cones) -> list:
    """Properties that read the mutated element (through their cone of influence)."""
    if mutant.automaton == "":
        return [p for p, c in zip(props, cones) if c.total]
    return [p for p, c in zip(props, cones) if mutant.automaton in c.automata]


def study_mutant(mutant, props, cones, cfg: Config) -> dict:
    row = mutant.to_json()
    row["location"] = row["location"].replace(str(ROOT) + os.sep, "")
    aff = affected(mutant, props, cones)
    row["affected"] = len(aff)
    t0 = time.perf_counter()
    try:
        results = verify_properties(mutant.model, aff, VerifyOptions(timeout=cfg.z3_timeout))
    except Exception as e:  # noqa: BLE001  a verifier bug must not end the study: record it
        row.update(error=f"{type(e).__name__}: {str(e).splitlines()[0][:300]}", truly_violating=None,
                   z3_caught=False, z3_seconds=time.perf_counter() - t0, grid={})
        return row
    row["z3_seconds"] = time.perf_counter() - t0
    row["z3_query_seconds"] = sum(r.seconds for r in results)
    row["z3"] = {str(p.line): r.verdict.value for p, r in zip(aff, results)}
    z3_hits, unconfirmed = [], []
    for p, r in zip(aff, results):
        if r.verdict is Verdict.VIOLATED:
            (z3_hits if confirmed(mutant.model, p, r.trace) else unconfirmed).append(p.line)
    row["z3_violated"] = z3_hits
    row["z3_unconfirmed"] = unconfirmed
    row["z3_unknown"] = [p.line for p, r in zip(aff, results) if r.verdict is Verdict.UNKNOWN]
    targets = [(p, r) for p, r in zip(aff, results) if p.is_invariant and r.verdict is not Verdict.PROVED]
    row["grid_queries"] = [p.line for p, _ in targets]
    row["z3_seconds_grid_queries"] = sum(r.seconds for _, r in targets)
    row["queries"] = []
    for p, r in targets:
        depth = min(len(r.trace.steps) if r.trace is not None else cfg.grid_default_depth, cfg.grid_max_depth)
        q = {"line": p.line, "z3": r.verdict.value, "z3_seconds": r.seconds, "z3_confirmed": p.line in z3_hits,
             "depth": depth, "grid": {}}
        for step in GRID_STEPS:
            out = grid_search(mutant.model, p, step, max_points=cfg.grid_max_points, max_depth=depth,
                              max_states=cfg.grid_max_states)
            q["grid"][step] = {"verdict": out.result.verdict.value, "seconds": out.result.seconds,
                               "points": out.points, "grid_points": _big(out.grid_points),
                               "capped": out.capped, "signals": len(out.signals)}
        row["queries"].append(q)
    row["grid"] = {}
    for step in GRID_STEPS:
        qs = [q["grid"][step] for q in row["queries"]]
        hits = [q["line"] for q in row["queries"] if q["grid"][step]["verdict"] == "violated"]
        row["grid"][step] = {"caught": bool(hits), "violated": hits, "seconds": sum(g["seconds"] for g in qs),
                             "points": sum(g["points"] for g in qs), "capped": sum(g["capped"] for g in qs)}
    grid_hits = {line for step in GRID_STEPS for line in row["grid"][step]["violated"]}
    row["violated"] = sorted(set(z3_hits) | grid_hits)
    row["truly_violating"] = bool(row["violated"])
    row["z3_caught"] = bool(z3_hits)
    return row


def _big(n: int) -> int | str:
    return n if n < 2 ** 53 else f"{float(n):.3g}"


def boundary(row: dict) -> bool:
    """A sliver mutant: a threshold moved by a relative 1e-6 or 1e-3, or < swapped for <=."""
    return row["kind"] in ("threshold", "strict")


def summarize_mutants(rows: list[dict], total_generated: int, cfg: Config) -> dict:
    ok = [r for r in rows if "error" not in r]
    viol = [r for r in ok if r["truly_violating"]]
    out = {
        "generated": total_generated, "total": len(rows), "errors": len(rows) - len(ok),
        "violating": len(viol), "z3_caught": sum(r["z3_caught"] for r in viol),
        "z3_seconds": sum(r["z3_seconds"] for r in rows),
        "z3_query_seconds": sum(r.get("z3_query_seconds", 0.0) for r in ok),
        "z3_seconds_grid_queries": sum(r.get("z3_seconds_grid_queries", 0.0) for r in ok),
        "grid_queries": sum(len(r.get("grid_queries", [])) for r in ok),
        "boundary_violating": sum(boundary(r) for r in viol),
        "by_kind": {k: {"total": sum(r["kind"] == k for r in rows),
                        "violating": sum(r["kind"] == k for r in viol)} for k in sorted({r["kind"] for r in rows})},
        "grid": {},
    }
    for step in GRID_STEPS:
        gs = [r["grid"].get(step, {}) for r in ok]
        out["grid"][step] = {
            "grid_caught": sum(bool(r["grid"].get(step, {}).get("caught")) for r in viol),
            "grid_caught_boundary": sum(bool(r["grid"].get(step, {}).get("caught")) for r in viol if boundary(r)),
            "grid_seconds": sum(g.get("seconds", 0.0) for g in gs),
            "points": sum(g.get("points", 0) for g in gs),
            "capped_queries": sum(g.get("capped", 0) for g in gs),
        }
        # also the flat keys (mutants["0.1"]["grid_caught"]) for readers of the spec's layout
        out[step] = {k: out["grid"][step][k] for k in ("grid_caught", "grid_seconds")}
    finest = out["grid"][GRID_STEPS[-1]]["grid_seconds"]
    out["speedup_vs_finest_grid"] = (finest / out["z3_seconds_grid_queries"]
                                     if out["z3_seconds_grid_queries"] > 0 else None)
    out["speed"] = _speed(ok)
    return out


def _speed(rows: list[dict]) -> dict:
    """Z3 against the finest grid on the same queries, split by what the grid achieved."""
    fine = GRID_STEPS[-1]
    qs = [q for r in rows for q in r.get("queries", []) if q["z3_confirmed"]]
    out = {}
    for name, sel in (("all_violated_queries", qs),
                      ("grid_caught", [q for q in qs if q["grid"][fine]["verdict"] == "violated"]),
                      ("grid_missed", [q for q in qs if q["grid"][fine]["verdict"] != "violated"])):
        z = sum(q["z3_seconds"] for q in sel)
        g = sum(q["grid"][fine]["seconds"] for q in sel)
        out[name] = {"queries": len(sel), "z3_seconds": z, "grid_seconds": g,
                     "grid_over_z3": (g / z) if z > 0 else None}
    return out


def bench_mutants(cfg: Config) -> tuple[dict, list[dict]]:
    model = load_model(MODEL)
    props = load_properties(PROPS, model)
    cones = [value_cone(model, [p.body]) for p in props]
    every = all_mutants(model)
    chosen = select(every, cfg.n_mutants, {"threshold": cfg.threshold_weight})
    rows = []
    for i, m in enumerate(chosen, 1):
        rows.append(study_mutant(m, props, cones, cfg))
        r = rows[-1]
        print(f"  [{i}/{len(chosen)}] {m.id} {m.kind:9s} z3 {r.get('z3_violated')} "
              f"grid {[s for s in GRID_STEPS if r.get('grid', {}).get(s, {}).get('caught')]} "
              f"{r['z3_seconds']:.1f}s", file=sys.stderr, flush=True)
    return summarize_mutants(rows, len(every), cfg), rows


# --------------------------------------------------------------------------- 3. scaling
_IDENT = re.compile(r"(?<![.\w])([A-Za-z_]\w*)")


def _rename(text: str, names: dict[str, str]) -> str:
    """Rename identifiers (not the part after a dot: locations, ``.reward``)."""
    return _IDENT.sub(lambda m: names.get(m.group(1), m.group(1)), text)


def scaled_torcs(copies: int):
    """``copies`` renamed copies of :data:`UNIT` over the shared TORCS signals (6 automata each)."""
    base = load_model(MODEL)
    b = ModelBuilder(f"torcs_x{copies}", dt=base.dt)
    for name, v in base.constants:
        b.constant(name, v)
    for s in base.signals:
        b.signal(s.name, s.lo, s.hi, shape=s.shape)
    for text in base.assumption_texts:
        b.assume(text)
    writers = {v.name for a in UNIT for e in base.automaton(a).edges for u in e.updates for v in base.variables
               if u.target == v.name}
    for i in range(1, copies + 1):
        names = {a: f"{a}_{i}" for a in UNIT}
        names.update({v: f"{v}_{i}" for v in writers})
        names.update({f: f"{f}_{i}" for f, _, _ in base.functions})
        for v in base.variables:
            if v.name in writers:
                b.variable(names[v.name], v.type, v.init, range=v.range)
        for f, params, body in base.functions:
            b.function(names[f], params, _rename(body, names))
        for a_name in UNIT:
            a = base.automaton(a_name)
            nb = b.automaton(names[a_name], a.initial)
            for loc in a.locations:
                nb.location(loc.name, reward=_rename(loc.reward_text, names),
                            invariant=None if loc.invariant_text is None else _rename(loc.invariant_text, names))
            for e in a.edges:
                nb.edge(e.source, e.target, when=_rename(e.guard_text, names),
                        do=[_rename(u.text, names) for u in e.updates])
    b.reward_sum()
    return b.build()


def scaling_queries(copies: int) -> list[str]:
    k = copies
    return [f"A[] TrackPos_{k}.CenterRoad imply TrackPos_{k}.reward > 0.2",
            f"A[] Speed_{k}.reward >= -1 && Speed_{k}.reward <= 1",
            f"A[] Ahead_{k}.Close imply Ahead_{k}.reward < 0",
            # per copy: Ahead, Left, Right in [-1, 0], Overtake 0, TrackPos and Speed in [-1, 1]
            f"A[] reward >= {-5 * copies} && reward <= {2 * copies}"]


def bench_scaling(cfg: Config) -> list[dict]:
    rows = []
    for n in cfg.scaling:
        copies = n // len(UNIT)
        model = scaled_torcs(copies)
        props = [parse_property(q, model) for q in scaling_queries(copies)]
        with tempfile.TemporaryDirectory() as cache, _lemma_cache(cache):
            t0 = time.perf_counter()
            phases: dict[str, float] = {}
            results = verify_properties(model, props, VerifyOptions(timeout=cfg.z3_timeout), phases=phases)
            wall = time.perf_counter() - t0
            # again, with the lemmas of the first run in the cache (proved again before use)
            warm: dict[str, float] = {}
            t0 = time.perf_counter()
            again = verify_properties(model, props, VerifyOptions(timeout=cfg.z3_timeout), phases=warm)
            wall_cached = time.perf_counter() - t0
            mono = _monolithic(model, props[-1], cfg) if n <= MONOLITHIC_UP_TO else None
        per_copy, combined = results[:-1], results[-1]
        rows.append({"automata": len(model.automata), "locations": model.n_locations,
                     "seconds": sum(r.seconds for r in per_copy) / len(per_copy),
                     "combined_seconds": combined.seconds, "combined_verdict": combined.verdict.value,
                     "combined_engine": combined.engine,
                     "wall_seconds": wall, "lemma_seconds": phases.get("lemmas"),
                     "houdini_seconds": phases.get("houdini"), "wall_cached_seconds": wall_cached,
                     "lemma_cached_seconds": warm.get("lemmas"),
                     "combined_cached_seconds": again[-1].seconds,
                     "same_verdicts_cached": [r.verdict for r in again] == [r.verdict for r in results],
                     "combined_monolithic_seconds": None if mono is None else mono.seconds,
                     "combined_monolithic_verdict": None if mono is None else mono.verdict.value,
                     "load_average": machine()["load_average"],
                     "queries": [{"query": r.query, "verdict": r.verdict.value, "engine": r.engine,
                                  "seconds": r.seconds, "reason": r.reason} for r in results]})
        print(f"  scaling {n}: {[(r.verdict.value, round(r.seconds, 2)) for r in results]} wall {wall:.1f}s",
              file=sys.stderr, flush=True)
    return rows


MONOLITHIC_UP_TO = 48  # automata: the combined query also without the composition (the baseline), up to this size


def _monolithic(model, prop, cfg: Config):
    """The combined query without :mod:`movemo.verify.compose` (k-induction on the whole model, as before)."""
    from movemo.verify import compose

    compose.ENABLED = False
    try:
        return verify_properties(model, [prop], VerifyOptions(timeout=cfg.z3_timeout))[0]
    finally:
        compose.ENABLED = True


@contextlib.contextmanager
def _lemma_cache(setting: str):
    """``MOVEMO_LEMMA_CACHE`` set to ``setting`` (``0``: off, else a directory) for the block."""
    old = os.environ.get("MOVEMO_LEMMA_CACHE")
    os.environ["MOVEMO_LEMMA_CACHE"] = setting
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("MOVEMO_LEMMA_CACHE", None)
        else:
            os.environ["MOVEMO_LEMMA_CACHE"] = old


SHIPPED_PAIRS = (("fig1.yaml", "fig1.q"), ("torcs.yaml", "torcs.q"), ("torcs_planted_bug.yaml", "torcs.q"),
                 ("torcs.yaml", "torcs_liveness.q"), ("brf.yaml", "brf.q"))


def compose_verdicts(cfg: Config) -> dict:
    """The verdict of every ``A[]`` / ``E<>`` query of the shipped property files (the only kinds
    the composition answers), without and with :mod:`movemo.verify.compose`; ``differ`` must be empty."""
    from movemo.verify import compose

    out: dict = {"what": "A[] and E<> queries of each shipped pair (model, property file), verdicts "
                         "without (before) and with (after) the composition of reward ranges", "pairs": {}}
    differ = []
    for model_file, prop_file in SHIPPED_PAIRS:
        model = load_model(ROOT / "models" / model_file)
        props = [p for p in load_properties(ROOT / "properties" / prop_file, model) if p.kind in ("A[]", "E<>")]
        lists = {}
        for mode in ("before", "after"):
            compose.ENABLED = mode == "after"
            try:
                res = verify_properties(model, props, VerifyOptions(timeout=cfg.z3_timeout))
            finally:
                compose.ENABLED = True
            lists[mode] = [(r.line, r.verdict.value, r.engine) for r in res]
        key = f"{model_file} {prop_file}"
        out["pairs"][key] = {"before": [f"{ln}: {v}" for ln, v, _ in lists["before"]],
                             "after": [f"{ln}: {v} ({e})" for ln, v, e in lists["after"]]}
        differ += [f"{key} line {a[0]}: {a[1]} -> {b[1]}" for a, b in zip(lists["before"], lists["after"])
                   if a[1] != b[1]]
    out["differ"] = differ
    out["composed"] = sum(e == "composition" for pair in out["pairs"].values() for e in
                          [x.rsplit("(", 1)[-1].rstrip(")") for x in pair["after"]])
    return out


# --------------------------------------------------------------------------- main
# --------------------------------------------------------------------------- 4. torcs phases
PHASE_REPEATS = 3
CLI_IMPORTS = "import movemo.cli, movemo.cli.verify, movemo.verify.runner"


def _wall(argv: list[str], env: dict[str, str] | None = None, cpu: list | None = None) -> float:
    """Wall seconds of one subprocess; ``cpu`` gets its CPU seconds (user + system, its worker
    processes included: they are waited for), which a loaded machine changes far less."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, check=False,
                   env=None if env is None else {**os.environ, **env})
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if cpu is not None:
        cpu.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
    return wall


def _median_walls(commands: dict[str, list[str]], repeats: int, envs: dict[str, dict[str, str]] | None = None,
                  cpu: dict[str, list[float]] | None = None) -> dict[str, list[float]]:
    """Each command ``repeats`` times, alternated (so that a change of load hits all alike);
    ``cpu`` gets each run's CPU seconds."""
    runs: dict[str, list[float]] = {k: [] for k in commands}
    for _ in range(repeats):
        for k, argv in commands.items():
            runs[k].append(_wall(argv, (envs or {}).get(k), None if cpu is None else cpu.setdefault(k, [])))
    return runs


def bench_torcs_phases(repeats: int = PHASE_REPEATS) -> dict:
    """``movemo verify`` against ``movemo check`` on TORCS, in one run, and verify's phases."""
    import io

    from movemo.cli.verify import print_results

    cli = [sys.executable, "-m", "movemo"]
    verify = [*cli, "verify", str(MODEL), str(PROPS)]
    with tempfile.TemporaryDirectory() as cache:
        # verify: no lemma cache (every run derives its lemmas); verify_cached: the lemmas of
        # an earlier run on the same model in the cache (proved again before use)
        envs = {"verify": {"MOVEMO_LEMMA_CACHE": "0"}, "verify_cached": {"MOVEMO_LEMMA_CACHE": cache}}
        _wall(verify, envs["verify_cached"])  # fills the cache
        cpu: dict[str, list[float]] = {}
        runs = _median_walls({"check": [*cli, "check", str(MODEL), str(PROPS)], "verify": verify,
                              "verify_cached": verify, "interpreter": [sys.executable, "-c", "pass"],
                              "imports": [sys.executable, "-c", CLI_IMPORTS]}, repeats, envs, cpu)
        with _lemma_cache(cache):
            lib_cached: dict[str, float] = {}
            cached = verify_properties(load_model(MODEL), load_properties(PROPS, load_model(MODEL)), VerifyOptions(),
                                       sanity=True, sanity_out=[], phases=lib_cached)
    med = {k: float(np.median(v)) for k, v in runs.items()}
    phases: dict[str, float] = {"interpreter": med["interpreter"],
                                "cli_imports": max(0.0, med["imports"] - med["interpreter"])}
    t0 = time.perf_counter()
    model = load_model(MODEL)
    props = load_properties(PROPS, model)
    phases["load_files"] = time.perf_counter() - t0
    lib: dict[str, float] = {}
    findings: list = []
    with _lemma_cache("0"):
        results = verify_properties(model, props, VerifyOptions(), sanity=True, sanity_out=findings, phases=lib)
    t0 = time.perf_counter()
    print_results(model, results, findings, lib["total"], out=io.StringIO())
    phases["print"] = time.perf_counter() - t0
    return {"check_seconds": med["check"], "verify_seconds": med["verify"],
            "verify_over_check": med["verify"] / med["check"],
            "verify_cached_seconds": med["verify_cached"],
            "verify_cached_over_check": med["verify_cached"] / med["check"],
            "cpu_seconds": {k: float(np.median(cpu[k])) for k in ("check", "verify", "verify_cached")},
            "verify_cpu_over_check": float(np.median(cpu["verify"]) / np.median(cpu["check"])),
            "torcs_phases": {
                "what": ("seconds; check/verify: `movemo check|verify models/torcs.yaml properties/torcs.q` as "
                         f"subprocesses, alternated, median of {repeats} (verify without the lemma cache, "
                         "verify_cached with the lemmas of an earlier run in it; cpu_runs: their CPU seconds, "
                         "user + system, worker processes included); interpreter: `python -c pass`; "
                         "cli_imports: the CLI's imports beyond it; the rest in this process: load_files, the "
                         "library's phases (library.*: lemmas = lemma_candidates + the child's houdini, with "
                         "lemma_terms alongside in the parent; workers = the tasks, wall; sanity_rewards, "
                         "sanity_structure and queries = each task's own time in its worker, summed over the "
                         "2 workers), print (the table)"),
                "runs": runs, "cpu_runs": cpu, **phases, "library": lib, "library_cached": lib_cached,
                "verdicts": dict(Counter(r.verdict.value for r in results)),
                "same_verdicts_cached": [r.verdict for r in cached] == [r.verdict for r in results],
                "machine": machine(), "timestamp": datetime.now(UTC).isoformat(timespec="seconds")}}


def machine() -> dict:
    return {"cpu_count": os.cpu_count(), "platform": platform.platform(), "processor": platform.processor(),
            "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg") else None}


def run(cfg: Config, command: str) -> dict:
    t0 = time.perf_counter()
    print("torcs ...", file=sys.stderr, flush=True)
    torcs = bench_torcs(cfg)
    print(f"  {torcs['seconds']:.2f}s {torcs['verdicts']}", file=sys.stderr, flush=True)
    print("planted bug ...", file=sys.stderr, flush=True)
    planted = bench_planted_bug(cfg)
    print(f"  z3 violated {planted['z3_violated']}, grid caught {planted['grid_caught']}", file=sys.stderr, flush=True)
    print("grid on the original's properties ...", file=sys.stderr, flush=True)
    cover = bench_grid_cover(cfg)
    print("mutants ...", file=sys.stderr, flush=True)
    mut, rows = bench_mutants(cfg)
    print("scaling ...", file=sys.stderr, flush=True)
    scaling = bench_scaling(cfg)
    phases = {}
    if cfg.cli:  # subprocesses, like torcs' cli_seconds (not in --quick)
        print("torcs phases ...", file=sys.stderr, flush=True)
        phases = bench_torcs_phases()
        print("verdicts with and without the composition ...", file=sys.stderr, flush=True)
        phases["compose_verdicts"] = compose_verdicts(cfg)
    return {
        "benchmark": "verify", "command": command, "mode": cfg.mode, "config": asdict(cfg),
        "timestamp": datetime.now(UTC).isoformat(timespec="seconds"),
        "machine": machine(),
        "versions": {"python": platform.python_version(), "z3": z3.get_version_string(),
                     "numpy": np.__version__, "movemo": movemo.__version__},
        "torcs_seconds": torcs["seconds"], "torcs": torcs, "grid_on_original": cover,
        "planted_bug": planted,
        "mutants": mut, "mutant_rows": rows,
        "scaling": scaling, **phases,
        "total_seconds": time.perf_counter() - t0,
    }


def write_markdown(res: dict, path: Path) -> None:
    m = res["mutants"]
    lines = [f"# verify benchmark ({res['mode']}, {res['timestamp']})", "",
             (f"Machine: {res['machine']['cpu_count']} CPUs, {res['machine']['platform']}; "
              f"z3 {res['versions']['z3']}, Python {res['versions']['python']}."), "",
             (f"- TORCS, all {res['torcs']['queries']} queries + sanity checks: **{res['torcs_seconds']:.2f} s** "
              f"({res['torcs']['verdicts']})"),
             f"- Planted bug (models/torcs_planted_bug.yaml): Z3 reports {res['planted_bug']['z3_violated']} "
             f"violations (confirmed: {sum(q['z3_confirmed'] for q in res['planted_bug']['queries'])}, "
             f"{sum(q['z3_seconds'] for q in res['planted_bug']['queries']):.2f} s); the grid catches "
             f"{res['planted_bug']['grid_caught']} of them per step."
             + ("" if "deep" not in res["planted_bug"] else
                f" With {res['planted_bug']['deep']['points']} points at step 0.001 on line "
                f"{res['planted_bug']['deep']['line']} the grid answers {res['planted_bug']['deep']['verdict']} in "
                f"{res['planted_bug']['deep']['grid_seconds']:.1f} s; Z3 found it in "
                f"{res['planted_bug']['deep']['z3_seconds']:.2f} s."),
             f"- Grid on the original's {res['grid_on_original']['queries']} A[] properties (cap "
             f"{res['grid_on_original']['max_points']} points/query): "
             + "; ".join(f"step {s}: {res['grid_on_original'][s]['exhaustive_queries']} exhaustive, "
                         f"{res['grid_on_original'][s]['capped_queries']} capped, "
                         f"{res['grid_on_original'][s]['seconds']:.1f} s" for s in GRID_STEPS),
             (f"- Mutants: {m['total']} studied of {m['generated']} generated; {m['violating']} truly violate a "
              f"property; Z3 caught **{m['z3_caught']}**."), "",
             "| grid step | caught (of violating) | caught boundary | seconds | points | capped queries |",
             "|---|---|---|---|---|---|"]
    for s in GRID_STEPS:
        g = m["grid"][s]
        lines.append(f"| {s} | {g['grid_caught']} / {m['violating']} | {g['grid_caught_boundary']} / "
                     f"{m['boundary_violating']} | {g['grid_seconds']:.1f} | {g['points']} | {g['capped_queries']} |")
    sp = m["speedup_vs_finest_grid"]
    lines += ["", (f"Z3 on the queries the grid ran: {m['z3_seconds_grid_queries']:.1f} s; grid at "
               f"{GRID_STEPS[-1]} / Z3 time ratio: {f'{sp:.2f}' if sp else 'n/a'}; Z3 on all affected "
               f"queries: {m['z3_seconds']:.1f} s wall."), ""]
    for name, d in m["speed"].items():
        ratio = "n/a" if d["grid_over_z3"] is None else f"{d['grid_over_z3']:.2f}"
        lines.append(f"- {name}: {d['queries']} queries, Z3 {d['z3_seconds']:.2f} s, grid@{GRID_STEPS[-1]} "
                     f"{d['grid_seconds']:.2f} s (grid/Z3 {ratio})")
    lines += ["",
              "| automata | per-copy query [s] | combined query [s] | combined verdict | wall [s] |",
              "|---|---|---|---|---|"]
    for r in res["scaling"]:
        lines.append(f"| {r['automata']} | {r['seconds']:.3f} | {r['combined_seconds']:.3f} | "
                     f"{r['combined_verdict']} ({r.get('combined_engine', '?')}) | {r['wall_seconds']:.1f} |")
    path.write_text("\n".join(lines) + "\n")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="tiny budget (for tests)")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "verify.json")
    ap.add_argument("--mutants", type=int, default=None, help="number of mutants studied")
    ap.add_argument("--max-points", type=int, default=None, help="grid points per query")
    ap.add_argument("--no-markdown", action="store_true", help="do not write the .md summary")
    ap.add_argument("--only", choices=["torcs-phases", "scaling", "float64"], default=None,
                    help="run only this part and update its keys in --out (the rest of the file is kept)")
    args = ap.parse_args(argv)
    cfg = QUICK if args.quick else FULL
    if args.mutants is not None:
        cfg = replace(cfg, n_mutants=args.mutants)
    if args.max_points is not None:
        cfg = replace(cfg, grid_max_points=args.max_points)
    command = " ".join(["python", "benchmarks/verify.py", *(argv if argv is not None else sys.argv[1:])])
    if args.only == "torcs-phases":
        return only_torcs_phases(args.out, command)
    if args.only == "scaling":
        return only_scaling(cfg, args.out, command)
    if args.only == "float64":
        return only_float64(args.quick, args.out, command)
    res = run(cfg, command)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(res, indent=1) + "\n")
    if not args.no_markdown:
        write_markdown(res, args.out.with_suffix(".md"))
    m = res["mutants"]
    print(json.dumps({"torcs_seconds": round(res["torcs_seconds"], 3), "mutants": m["total"],
                      "violating": m["violating"], "z3_caught": m["z3_caught"],
                      "grid_caught": {s: m["grid"][s]["grid_caught"] for s in GRID_STEPS},
                      "scaling": [(r["automata"], round(r["seconds"], 3)) for r in res["scaling"]],
                      "total_seconds": round(res["total_seconds"], 1)}))
    return 0


def only_torcs_phases(out: Path, command: str) -> int:
    """``--only torcs-phases``: these keys of ``out`` replaced, the others kept as they are."""
    part = bench_torcs_phases()
    part["torcs_phases"]["command"] = command
    doc = json.loads(out.read_text()) if out.exists() else {"benchmark": "verify"}
    doc.update(part)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, indent=1) + "\n")
    ph = part["torcs_phases"]
    print(json.dumps({"check_seconds": round(part["check_seconds"], 3),
                      "verify_seconds": round(part["verify_seconds"], 3),
                      "verify_over_check": round(part["verify_over_check"], 2),
                      "verify_cached_over_check": round(part.get("verify_cached_over_check", 0.0), 2),
                      "verify_cpu_over_check": round(part.get("verify_cpu_over_check", 0.0), 2),
                      "phases": {k: round(v, 3) for k, v in ph.items() if isinstance(v, float)},
                      "library": {k: round(v, 3) for k, v in ph["library"].items()}}))
    return 0


def only_float64(quick: bool, out: Path, command: str) -> int:
    """``--only float64``: the ``float64`` key of ``out`` replaced (benchmarks/verify_float64.py)."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from verify_float64 import bench_float64

    part = bench_float64(quick)
    part.update(command=command, machine=machine(), timestamp=datetime.now(UTC).isoformat(timespec="seconds"))
    doc = json.loads(out.read_text()) if out.exists() else {"benchmark": "verify"}
    doc["float64"] = part
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, indent=1) + "\n")
    t = part["torcs"]
    print(json.dumps({"reals_seconds": round(t["reals_seconds"], 2), "float64_seconds": round(t["float64_seconds"], 2),
                      "float64_verdicts": t["float64_verdicts"], "differ": [d["line"] for d in t["differ"]],
                      "mutants_differing": part["mutants"]["share_differing"]}))
    return 0


def only_scaling(cfg: Config, out: Path, command: str) -> int:
    """``--only scaling``: the ``scaling`` key of ``out`` replaced (with ``scaling_run``: the
    command, machine and load of this run), the others kept as they are."""
    rows = bench_scaling(cfg)
    verdicts = compose_verdicts(cfg)
    doc = json.loads(out.read_text()) if out.exists() else {"benchmark": "verify"}
    doc["scaling"] = rows
    doc["compose_verdicts"] = verdicts
    doc["scaling_run"] = {"command": command, "machine": machine(), "z3_timeout": cfg.z3_timeout,
                          "timestamp": datetime.now(UTC).isoformat(timespec="seconds")}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, indent=1) + "\n")
    print(json.dumps({"scaling": [{k: r[k] for k in ("automata", "combined_seconds", "combined_verdict",
                                                     "wall_seconds")} for r in rows],
                      "verdicts_differ": verdicts["differ"], "composed": verdicts["composed"]}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
