"""Differential fuzzing of the whole pipeline on generated models (issue 11).

    python benchmarks/fuzz.py --minutes N --seed S [--quick] [--jobs J] [--out benchmarks/results/fuzz.json]

Model ``i`` is generated from ``S * 1_000_000 + i`` (:mod:`movemo.fuzz.generator`,
the long-run sizes unless ``--quick``), checked like a user's file, verified through
the library with the sanity checks, and every verdict is checked by the oracles of
:mod:`movemo.fuzz.oracles` (exact-semantics search against ``proved`` /
``unreachable``, traces replayed from their JSON, the monitor paths bit for bit,
the UPPAAL round trip, ``movemo replay``); a sample also runs ``movemo verify --json``
as a subprocess. Each case runs in a forked child with a hard time limit. The first
model showing a new problem signature is shrunk (greedily) and written to
``--findings DIR/<signature>/model.yaml`` with its ``model.q``.

The JSON holds the counts (models, rejection rate by ``movemo check``, verdicts,
crashes, unsound verdicts, traces that do not replay, replay failures,
monitor/reference and UPPAAL round-trip mismatches, unknown rate with reasons, the
float64 gap, seconds per model and per query), the problems by signature, the
command, the machine (nproc, the load average at the start, the end and sampled every 30 s
between: a shared machine makes wall-clock limits tighter; ``load_average`` has the
1-minute load at the start, the end and the largest sample), versions and the git commit.
Every ``unknown`` verdict (seed, query, kind, reason, its class) is written, as the run
goes, to ``--findings DIR/unknowns.jsonl``, one JSON object a line (the JSON keeps only a
few examples per class).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from dataclasses import asdict
from datetime import UTC, datetime
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from movemo.fuzz.campaign import Sampling, run_campaign, shrink_problem, slug, summary, unknown_rows  # noqa: E402
from movemo.fuzz.generator import CI_CONFIG, LONG_CONFIG  # noqa: E402
from movemo.fuzz.harness import FuzzOptions, preload, write_case  # noqa: E402


def _git() -> dict:
    def run(*a):
        try:
            return subprocess.run(["git", *a], cwd=ROOT, capture_output=True, text=True, timeout=20,
                                  check=False).stdout.strip()
        except (OSError, subprocess.SubprocessError):
            return ""
    commit = run("rev-parse", "HEAD")
    head = ROOT / "snapshot.head"   # a run from a copy of a working tree (the tree may change meanwhile)
    if not commit and head.exists():
        return {"commit": head.read_text().strip(), "dirty": True, "copy_of_working_tree": True}
    return {"commit": commit, "dirty": bool(run("status", "--porcelain", "--untracked-files=no"))}


def _versions() -> dict:
    from importlib.metadata import PackageNotFoundError, version

    out: dict[str, str | None] = {"python": platform.python_version()}
    for p in ("movemo", "z3-solver", "numpy", "hypothesis", "mpmath", "highway-env"):
        try:
            out[p] = version(p)
        except PackageNotFoundError:
            out[p] = None
    return out


def _machine() -> dict:
    return {"nproc": os.cpu_count(), "loadavg": list(os.getloadavg()), "platform": platform.platform(),
            "processor": platform.processor() or platform.machine()}


class _LoadSampler:
    """The 1-minute load average every ``period`` seconds while the run goes on: the
    machine may be shared, and a query's time limit is wall-clock time."""

    def __init__(self, period: float = 30.0):
        import threading

        self.samples: list[float] = []
        self._stop = threading.Event()
        self._period = period
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while True:
            self.samples.append(round(os.getloadavg()[0], 2))
            if self._stop.wait(self._period):
                return

    def stop(self) -> dict:
        self._stop.set()
        self._thread.join(timeout=5)
        self.samples.append(round(os.getloadavg()[0], 2))   # the end, after the last case
        xs = sorted(self.samples)
        if not xs:
            return {}
        return {"period_s": self._period, "n": len(xs), "min": xs[0], "median": xs[len(xs) // 2],
                "mean": round(sum(xs) / len(xs), 2), "max": xs[-1]}

    def load_average(self) -> dict:
        """The 1-minute load average at the start, at the end and the largest sample (after :meth:`stop`)."""
        if not self.samples:
            return {}
        return {"start": self.samples[0], "end": self.samples[-1], "max": max(self.samples)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--minutes", type=float, default=5.0, help="wall-clock budget [min]")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--models", type=int, default=None, help="stop after this many models")
    ap.add_argument("--quick", action="store_true", help="small models, cheap oracles (a smoke run)")
    ap.add_argument("--jobs", type=int, default=1, help="cases run at the same time")
    ap.add_argument("--timeout", type=float, default=None, help="verify's per-query limit [s]")
    ap.add_argument("--depth", type=int, default=None, help="BMC depth and the oracle's longest run")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "fuzz.json"))
    ap.add_argument("--findings", default="/tmp/movemo-fuzz/findings", help="where shrunk models go")
    ap.add_argument("--no-shrink", action="store_true")
    ap.add_argument("--shrink-seconds", type=float, default=120.0)
    ap.add_argument("--note", default="", help="a remark stored in the JSON (e.g. who else used the machine)")
    args = ap.parse_args(argv)

    if args.quick:
        config = CI_CONFIG
        options = FuzzOptions(depth=args.depth or 6, timeout=args.timeout or 2.0, search_runs=30,
                              search_steps=1000, case_timeout=60.0)
        sampling = Sampling(c_path=10, cli=10, replay_files=20, replay_sim=0)
    else:
        config = LONG_CONFIG
        # a long run may share the machine: 20 s of wall clock per query (the command's
        # default is 30 s) keeps a verdict from depending on the load as a tighter limit would
        # (at a load of 8 on 2 cores, 5 s of wall clock are little more than 1 s of CPU)
        options = FuzzOptions(depth=args.depth or 15, timeout=args.timeout or 20.0, search_runs=80,
                              search_steps=4000, case_timeout=600.0)
        sampling = Sampling(c_path=5, cli=10, replay_files=10, replay_sim=50)
    preload()
    machine_before = _machine()
    load = _LoadSampler()
    t0 = time.monotonic()
    started = datetime.now(UTC).isoformat(timespec="seconds")
    findings: list[dict] = []
    # shrinking counts against the run's minutes: at most a fifth of them in all
    shrink_left = [0.2 * 60 * args.minutes]

    def on_new(spec, problem, opts):
        entry = {"signature": problem.signature, "kind": problem.kind, "area": problem.area, "seed": spec.seed}
        write_case(spec, Path(args.findings) / "original" / slug(problem.signature))
        left = shrink_left[0]
        if not args.no_shrink and left > 10 and problem.kind != "hang":
            t = time.monotonic()
            try:
                d = shrink_problem(spec, problem.signature, opts, args.findings,
                                   budget_s=min(args.shrink_seconds, left))
                entry["shrunk"] = str(d)
            except Exception as e:  # noqa: BLE001 - the shrinker must not end the run
                entry["shrink_error"] = f"{type(e).__name__}: {e}"
            shrink_left[0] -= time.monotonic() - t
        findings.append(entry)
        print(f"new problem {problem.signature} (seed {spec.seed}) -> {entry.get('shrunk', '-')}", file=sys.stderr,
              flush=True)

    # every unknown verdict (seed, query, reason), one JSON line each, written as the run goes:
    # the JSON keeps a few examples per class, the next triage wants them all
    Path(args.findings).mkdir(parents=True, exist_ok=True)
    unknowns = (Path(args.findings) / "unknowns.jsonl").open("w", encoding="utf-8")

    def on_case(i, o):
        for row in unknown_rows(o):
            unknowns.write(json.dumps(row, default=str) + "\n")
        unknowns.flush()
        if i % 25 == 0:
            print(f"[{time.monotonic() - t0:7.0f} s] model {i}: {o.status}", file=sys.stderr, flush=True)

    with unknowns:
        tally = run_campaign(args.seed, n_models=args.models, minutes=args.minutes, options=options, config=config,
                             sampling=sampling, jobs=args.jobs, on_new=on_new, on_case=on_case)
    load_1min = load.stop()
    out = {
        "benchmark": "fuzz",
        "command": " ".join([Path(sys.executable).name, *sys.argv]),
        "started": started,
        "wall_seconds": round(time.monotonic() - t0, 1),
        "seed": args.seed, "minutes": args.minutes, "quick": args.quick, "jobs": args.jobs,
        "generator": asdict(config), "options": asdict(options), "sampling": asdict(sampling),
        "machine": {**machine_before, "loadavg_end": list(os.getloadavg()), "load_1min": load_1min,
                    **({"note": args.note} if args.note else {})},
        "load_average": load.load_average(),
        "unknowns_file": str(Path(args.findings) / "unknowns.jsonl"),
        "versions": _versions(), "git": _git(),
        **summary(tally),
        "findings": findings,
    }
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=1, default=str) + "\n", encoding="utf-8")
    s = out
    print(f"{s['models']} models ({s['rejection_rate']} rejected), {s['queries']} queries {s['verdicts']}; "
          f"crashes {s['crashes']}, hangs {s['hangs']}, unsound {s['unsound_verdicts']}, traces not replaying "
          f"{s['traces_not_replaying']}, replay failures {s['replay_failures']}, monitor mismatches "
          f"{s['monitor_mismatches']}, uppaal {s['uppaal']}, unknown rate {s['unknown_rate']}, float64 gap "
          f"{s['float64_gap']} -> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
