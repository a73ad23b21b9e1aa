"""BRF vs URM: the paper's Table I, re-run on highway-env's racetracks with SB3.

Sweep: reward (URM, BRF) x task (racetrack-v1, racetrack-large-v1) x opponents x
algorithms x seeds, one Ray task per run (``num_cpus=1``, torch single-threaded).
The full sweep pairs the arms (same seed, same opponent placement per training
episode), takes the seeds per cell from the power analysis
(``benchmarks/results/brf_vs_urm_power.json``, at least 10) and also asks the
criterion's speed variant. Finished runs are cached as JSON under ``--cache-dir``
keyed by a hash of their configuration and skipped next time; unfinished runs resume
from their checkpoints, so the sweep runs in parts (``--part K/N``). Aggregation:
rliable IQM with 95 % stratified-bootstrap CIs per cell, probability of improvement
URM > BRF per metric (unpaired) and per-seed differences (paired); beside them the
verification of both rewards (``movemo verify``) and the budget.

    python benchmarks/brf_vs_urm.py --part 1/40     # one part of the full sweep
    python benchmarks/brf_vs_urm.py --report-only   # the report of what is cached
    python benchmarks/brf_vs_urm.py --mode pilot    # steps/s per algorithm and task (~5 min)
    python benchmarks/brf_vs_urm.py --quick         # CI smoke test (~1 min)
    python benchmarks/brf_vs_urm.py --mode reduced --opponents 0 --steps 8000 ...

Outputs: benchmarks/results/brf_vs_urm.json, .md and brf_vs_urm_*.png when the full
sweep is complete, ``brf_vs_urm_partial.*`` while runs are missing,
``brf_vs_urm_pilot.*`` for the pilot; quick mode writes under the cache dir unless
--out-dir is given.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import platform
import shutil
import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import brf_vs_urm_report as report_md  # noqa: E402

from movemo.train.run import RunConfig  # noqa: E402  (light: no torch, no highway-env)

#: Evaluation cap per task [steps of 0.2 s]: 10 laps at >= ~22 km/h on racetrack-v1
#: (361 m a lap), the same speed on the large track (581 m) and the oval (411 m).
EVAL_MAX_STEPS = {"racetrack": 3_000, "racetrack-large": 5_000, "racetrack-oval": 3_500}

#: Env-step budget per run of the full sweep, per task and opponents. Chosen before
#: any curve was seen: without opponents every racetrack run of the first sweep met
#: the criterion within 3k steps; with one, the curves still rose at 15k. Whether
#: these are long enough is read from the first parts' curves (docs/training.md).
BUDGETS = {("racetrack", 0): 15_000, ("racetrack", 1): 50_000,
           ("racetrack-large", 0): 30_000, ("racetrack-large", 1): 50_000}

#: [km/h] the criterion's speed variant: URM SAC agents of the first sweep met the
#: plain criterion at 34 km/h; the model's goals are 60 in curves and 100 on straights.
MIN_SPEED = 40.0

#: The full run: both tasks, both opponent settings, DDPG (the paper's), TD3 and SAC,
#: paired arms; seeds per cell from the power analysis (None), budgets from BUDGETS
#: (None). The 60-run sweep committed before (5 seeds, racetrack only, unpaired,
#: 15k steps) was the pilot of the power analysis.
FULL = {"algos": ["ddpg", "td3", "sac"], "envs": ["racetrack", "racetrack-large"],
        "opponents": [0, 1], "seeds": None, "steps": None, "eval_every": 1_000, "laps": 10.0,
        "learning_starts": 1_000, "min_speed": MIN_SPEED, "paired": True}
#: The CI smoke test: the runs of the first sweep's design (unpaired, no speed variant).
QUICK = {"algos": ["ddpg"], "envs": ["racetrack"], "opponents": [0], "seeds": 2, "steps": 300,
         "eval_every": 150, "laps": 10.0, "learning_starts": 100, "min_speed": 0.0,
         "paired": False}
#: The pilot: one paired seed per algorithm and task with one opponent, short runs
#: (their first 400 steps are random, the next 800 learn): steps/s on this machine.
PILOT = {"algos": ["ddpg", "td3", "sac"], "envs": ["racetrack", "racetrack-large"],
         "opponents": [1], "seeds": 1, "steps": 1_200, "eval_every": 400, "laps": 10.0,
         "learning_starts": 400, "min_speed": MIN_SPEED, "paired": True}
MODES = {"full": FULL, "quick": QUICK, "pilot": PILOT, "reduced": FULL}
PAPER = report_md.PAPER
POWER = ROOT / "benchmarks/results/brf_vs_urm_power.json"
MIN_SEEDS = 10


# ------------------------------------------------------------------ configs
def sweep_configs(algos, opponents, seeds, steps, eval_every, laps, learning_starts,
                  model="models/torcs.yaml", n_envs=1, *, envs=("racetrack",), paired=False,
                  min_speed=0.0) -> list[RunConfig]:
    """All runs of the sweep; URM seed 0 of the first cell keeps its signals (Fig. 4).

    ``seeds`` and ``steps`` are numbers or functions of ``(env, opponents, algo)``
    (the full sweep's seeds per cell and budgets).
    """
    def per_cell(v, env, opp, algo):
        return v(env, opp, algo) if callable(v) else v

    configs = []
    for env in envs:
        for algo in algos:
            for opp in opponents:
                for reward in ("urm", "brf"):
                    for seed in range(per_cell(seeds, env, opp, algo)):
                        configs.append(RunConfig(
                            reward=reward, model=model, algo=algo, env=env, opponents=opp,
                            steps=per_cell(steps, env, opp, algo), seed=seed, n_envs=n_envs,
                            eval_every=eval_every, laps=laps, learning_starts=learning_starts,
                            eval_max_steps=EVAL_MAX_STEPS[env], paired=paired, min_speed=min_speed,
                            record_signals=(reward == "urm" and seed == 0 and opp == opponents[0]
                                            and algo == algos[0] and env == envs[0])))
    return configs


def power_seeds(power_file: Path = POWER):
    """Seeds per cell from the power analysis (paired design), at least MIN_SEEDS.

    A task without a pilot (the large track) takes the number of the same opponents
    and algorithm on racetrack-v1; a cell the analysis found undetectable (null)
    takes the largest number of the analysis.
    """
    table = json.loads(power_file.read_text())["seeds_per_cell_paired"] if power_file.exists() else {}
    known = [n for n in table.values() if n is not None]
    cap = max(known, default=MIN_SEEDS)

    def seeds(env, opp, algo):
        n = table.get(f"{env}/opponents={opp}/{algo}", table.get(f"racetrack/opponents={opp}/{algo}"))
        return max(MIN_SEEDS, cap if n is None else int(n))

    return seeds


def full_budget(env, opp, algo) -> int:
    return BUDGETS[(env, opp)]


def part_of(configs: list[RunConfig], part: tuple[int, int]) -> list[RunConfig]:
    """Part K of N: the seeds taken in order over all cells, both arms together.

    Seed 0 of every cell first, then seed 1, ...: contiguous parts, so after the first
    parts every cell has its first seeds, and a pair is never split between parts.
    """
    k, n = part
    pairs = sorted({(c.seed, c.env, c.opponents, c.algo) for c in configs})
    size = math.ceil(len(pairs) / n)
    chosen = set(pairs[(k - 1) * size:k * size])
    return [c for c in configs if (c.seed, c.env, c.opponents, c.algo) in chosen]


def config_hash(config: RunConfig) -> str:
    """Cache key: the configuration and the reward model's current text."""
    return _key(config, model_digest(config.model))


def _key(config: RunConfig, model_sha256: str) -> str:
    text = json.dumps(config.to_json(), sort_keys=True) + model_sha256
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def model_digest(model: str) -> str:
    return hashlib.sha256((ROOT / model).read_bytes()).hexdigest()


# ------------------------------------------------------------------ running
def snapshot_models(configs, cache_dir: Path) -> list[tuple[RunConfig, str, str]]:
    """(config, cache key, model snapshot path) per run, fixed at the sweep's start.

    Each run trains on a copy of its reward model taken now (``cache_dir/models/
    <sha256>.yaml``), so editing ``models/*.yaml`` while a sweep runs changes
    neither the runs still to come nor their cache keys.
    """
    out, texts = [], {}
    (cache_dir / "models").mkdir(parents=True, exist_ok=True)
    for c in configs:
        if c.model not in texts:
            texts[c.model] = (ROOT / c.model).read_bytes()
        digest = hashlib.sha256(texts[c.model]).hexdigest()
        snap = cache_dir / "models" / f"{digest}.yaml"
        if not snap.exists():
            snap.write_bytes(texts[c.model])
        key = _key(c, digest)
        out.append((c, key, str(snap.resolve())))
    return out


def run_one(config_json: dict, key: str, snapshot: str, cache_dir: str, root: str,
            nice: int = 0) -> dict:
    """Train one run (in a Ray worker) on a model snapshot and cache its result."""
    import torch

    torch.set_num_threads(1)
    os.chdir(root)
    if nice > 0:  # absolute, not cumulative: Ray reuses its worker processes
        os.setpriority(os.PRIO_PROCESS, 0, nice)
    from movemo.train.run import train_run

    config = _config_of({"config": config_json})
    work = Path(cache_dir) / "work" / key
    result = train_run(replace(config, model=snapshot), outdir=work)
    result["config"]["model"] = config.model
    result["model_sha256"] = Path(snapshot).stem
    if config.record_signals and (work / "signals.npz").exists():
        (work / "signals.npz").replace(Path(cache_dir) / f"{key}.npz")
    tmp = Path(cache_dir) / f"{key}.json.tmp"
    tmp.write_text(json.dumps(result))
    tmp.replace(Path(cache_dir) / f"{key}.json")
    # A finished run is never resumed (its budget is part of its key): drop the
    # checkpoint's replay buffer (~10 MB a run), keep agent.zip and result.json.
    shutil.rmtree(work / "checkpoint", ignore_errors=True)
    return result


def run_sweep(configs, cache_dir: Path, address: str | None, num_cpus: int,
              log=print, report_only: bool = False, nice: int = 0) -> tuple[list[tuple], dict]:
    """Run the uncached configs on Ray; return (config, key, result) per run and counts.

    With ``report_only`` nothing is trained: the cached runs are returned and the
    missing ones counted.
    """
    cache_dir.mkdir(parents=True, exist_ok=True)
    runs = snapshot_models(configs, cache_dir)
    results, todo = {}, []
    for c, key, snap in runs:
        f = cache_dir / f"{key}.json"
        if f.exists():
            results[key] = json.loads(f.read_text())
        else:
            todo.append((c, key, snap))
    log(f"{len(configs)} runs: {len(results)} cached, {len(todo)} to run")
    if todo and not report_only:
        import ray

        env_vars = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)}
        if address:
            ray.init(address=address, runtime_env={"env_vars": env_vars})
        else:
            ray.init(num_cpus=num_cpus, include_dashboard=False,
                     runtime_env={"env_vars": env_vars}, log_to_driver=False)
        try:
            task = ray.remote(num_cpus=1, max_retries=0)(run_one)
            pending = {task.remote(c.to_json(), key, snap, str(cache_dir), str(ROOT), nice): (c, key)
                       for c, key, snap in todo}
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1)
                c, key = pending.pop(ready[0])
                r = ray.get(ready[0])
                results[key] = r
                log(f"  done {c.reward}/{c.env}/{c.algo}/opp{c.opponents}/seed{c.seed}: "
                    f"reached={r['reached']} steps={r['steps_done']} "
                    f"{r['steps_per_s']:.1f} steps/s ({len(pending)} left)")
        finally:
            ray.shutdown()
    done = [(c, key, results[key]) for c, key, _ in runs if key in results]
    missing = len(runs) - len(done)
    return done, {"cached": len(runs) - len(todo), "ran": 0 if report_only else len(todo),
                  "missing": missing}


def env_throughput(seconds: float = 5.0, envs=("racetrack",)) -> dict:
    """Raw env steps/s (a constant action, monitor + BRF, no learning) in this process."""
    import numpy as np

    import movemo
    from movemo.train.run import make_env

    model = movemo.load_model(ROOT / "models/torcs.yaml")
    out = {}
    for task, opp in ((t, o) for t in envs for o in (0, 1)):
        env = make_env(RunConfig(env=task, opponents=opp), model, seed=0, training=True)
        env.reset(seed=0)
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            _, _, term, trunc, _ = env.step(np.zeros(2, dtype=np.float32) + [0.0, 0.3])
            n += 1
            if term or trunc:
                env.reset()
        name = f"opponents_{opp}" if task == "racetrack" else f"{task}/opponents_{opp}"
        out[name] = n / (time.perf_counter() - t0)
    return out


# ------------------------------------------------------------------ reporting
write_markdown = report_md.write_markdown  # (the tests and older callers use this name)


def plot_learning_curves(results, path: Path, reps: int) -> None:
    """Evaluation laps vs env steps: IQM over seeds with 95 % bootstrap bands.

    A run that stopped at the criterion keeps its last evaluation afterwards.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from movemo.train.aggregate import import_rliable

    rly, rmetrics = import_rliable()
    groups: dict = {}
    for r in results:
        c = r["config"]
        row = (c.get("env", "racetrack"), c["opponents"])
        groups.setdefault((c["algo"], row), {}).setdefault(c["reward"], []).append(r)
    algos = sorted({a for a, _ in groups})
    rows = sorted({o for _, o in groups})
    # one row per task and opponent setting, one column per algorithm
    fig, axes = plt.subplots(len(rows), len(algos), figsize=(5 * len(algos), 3.5 * len(rows)),
                             squeeze=False)
    for ax in axes.flat:
        ax.set_visible(False)
    for (algo, (env, opp)), arms in sorted(groups.items()):
        ax = axes[rows.index((env, opp))][algos.index(algo)]
        ax.set_visible(True)
        budget = max(r["config"]["steps"] for runs in arms.values() for r in runs)
        grid = np.linspace(0, budget, 41)
        for reward, runs in sorted(arms.items()):
            curves = np.array([_step_curve(r, grid) for r in runs])
            np.random.seed(0)
            point, ci = rly.get_interval_estimates(
                {reward: curves},
                lambda x: np.array([rmetrics.aggregate_iqm(x[:, [j]]) for j in range(x.shape[1])]),
                reps=reps)
            ax.plot(grid, point[reward], label=f"{reward.upper()} ({len(runs)} seeds)")
            ax.fill_between(grid, ci[reward][0], ci[reward][1], alpha=0.25)
        laps = max(r["config"]["laps"] for runs in arms.values() for r in runs)
        ax.axhline(laps, color="gray", ls=":", lw=1, label=f"criterion: {laps:g} laps")
        ax.set(title=f"{env}, {algo.upper()}, opponents={opp}", xlabel="env steps",
               ylabel="laps in evaluation episode")
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _step_curve(result, grid):
    import numpy as np

    steps = [0] + [e["step"] for e in result["evals"]]
    laps = [0.0] + [max(e["laps"], 0.0) for e in result["evals"]]
    idx = np.searchsorted(steps, grid, side="right") - 1
    return np.asarray(laps)[idx]


def plot_signals(npz: Path, result: dict, model_path: Path, path: Path) -> None:
    """Fig. 4: trackPos, speedX, damage of one URM run with the model's goal lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    import movemo

    consts = {n: float(v) for n, v in movemo.load_model(model_path).constants}
    sig = np.load(npz)["signals"]
    steps = np.arange(1, len(sig) + 1)
    fig, axes = plt.subplots(3, 1, figsize=(9, 6), sharex=True)
    goals = [("trackPos", {"axis": 0.0, "+centerLimit": consts["centerLimit"],
                           "-centerLimit": -consts["centerLimit"]}),
             ("speedX [km/h]", {"goalSpeedStraight": consts["goalSpeedStraight"],
                                "goalSpeedCurve": consts["goalSpeedCurve"]}),
             ("damage\n(per episode)", {"no damage": 0.0})]
    for k, (ax, (label, lines)) in enumerate(zip(axes, goals)):
        ax.plot(steps, sig[:, k], lw=0.4, color="tab:blue")
        for name, g in lines.items():
            ax.axhline(g, color="red", lw=1)
            ax.annotate(name, (1.0, g), xycoords=("axes fraction", "data"), fontsize=7,
                        color="red", ha="left", va="center")
        ax.set_ylabel(label)
    if result["reached"]:
        for ax in axes:
            ax.axvline(result["steps_to_criterion"], color="green", lw=1.5)
    c = result["config"]
    axes[0].set_title(f"URM run ({c['algo'].upper()}, opponents={c['opponents']}, seed "
                      f"{c['seed']}): red = model goals, green = criterion reached")
    axes[-1].set_xlabel("training env step")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ------------------------------------------------------------------ main
def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="CI smoke test (mode quick)")
    p.add_argument("--mode", choices=sorted(MODES), default=None)
    p.add_argument("--algos", nargs="+", choices=["ddpg", "td3", "sac"])
    p.add_argument("--envs", nargs="+", choices=sorted(EVAL_MAX_STEPS))
    p.add_argument("--opponents", nargs="+", type=int)
    p.add_argument("--seeds", type=int)
    p.add_argument("--steps", type=int)
    p.add_argument("--eval-every", type=int)
    p.add_argument("--laps", type=float)
    p.add_argument("--learning-starts", type=int)
    p.add_argument("--min-speed", type=float, help="[km/h] the criterion's speed variant")
    p.add_argument("--paired", action=argparse.BooleanOptionalAction, default=None,
                   help="same seed, same opponent placement in both arms")
    p.add_argument("--part", default=None, help="K/N: train only part K of N of the sweep")
    p.add_argument("--nice", type=int, default=None, help="niceness of the training workers")
    p.add_argument("--cache-dir", type=Path, default=ROOT / "benchmarks/.cache/brf_vs_urm")
    p.add_argument("--out-dir", type=Path, default=None)
    p.add_argument("--address", default=None, help="Ray cluster address (default: local Ray)")
    p.add_argument("--num-cpus", type=int, default=None, help="local Ray CPUs (one run each)")
    p.add_argument("--reps", type=int, default=None, help="bootstrap replications")
    p.add_argument("--throughput-seconds", type=float, default=None)
    p.add_argument("--verify", action=argparse.BooleanOptionalAction, default=None,
                   help="verify both reward models for the side-by-side table (default: not in quick mode)")
    p.add_argument("--report-only", action="store_true",
                   help="train nothing: report the cached runs (missing ones are counted)")
    args = p.parse_args(argv)
    args.mode = "quick" if args.quick else (args.mode or "full")
    base = MODES[args.mode]
    if args.mode == "full" and any(getattr(args, k) not in (None, v) for k, v in FULL.items()):
        p.error("--mode full uses the full-run settings; use --mode reduced to change them")
    for k, v in base.items():
        if getattr(args, k) is None:
            setattr(args, k, v)
    if args.mode == "reduced":
        args.seeds = args.seeds or 5
        args.steps = args.steps or 15_000
    if args.part is not None:
        args.part = _part(p, args.part)
    if args.out_dir is None:
        args.out_dir = args.cache_dir / "quick_results" if args.mode == "quick" \
            else ROOT / "benchmarks/results"
    args.reps = args.reps or (200 if args.mode in ("quick", "pilot") else 2000)
    args.num_cpus = args.num_cpus or (1 if args.mode == "pilot" else 2)
    args.nice = args.nice if args.nice is not None else (10 if args.mode == "pilot" else 0)
    args.verify = args.verify if args.verify is not None else args.mode != "quick"
    if args.throughput_seconds is None:
        args.throughput_seconds = 1.0 if args.mode in ("quick", "pilot") else 10.0
    return args


def _part(parser: argparse.ArgumentParser, text: str) -> tuple[int, int]:
    try:
        k, n = (int(x) for x in text.split("/"))
    except ValueError:
        parser.error(f"--part must be K/N, got {text!r}")
    if not 1 <= k <= n:
        parser.error(f"--part K/N needs 1 <= K <= N, got {text}")
    return k, n


def configs_of(args) -> list[RunConfig]:
    seeds = power_seeds() if args.seeds is None else args.seeds
    steps = full_budget if args.steps is None else args.steps
    return sweep_configs(args.algos, args.opponents, seeds, steps, args.eval_every, args.laps,
                         args.learning_starts, envs=args.envs, paired=args.paired,
                         min_speed=args.min_speed)


def full_sweep_configs() -> list[RunConfig]:
    """The full sweep's runs (what the budget estimate is for)."""
    return configs_of(parse_args(["--mode", "full"]))


def output_prefix(mode: str, missing: int) -> str:
    """The pilot and an incomplete full sweep never overwrite the committed report."""
    if mode == "pilot":
        return "brf_vs_urm_pilot"
    return "brf_vs_urm_partial" if mode == "full" and missing else "brf_vs_urm"


def main(argv=None) -> dict:
    args = parse_args(argv)
    from movemo.train.aggregate import aggregate_runs
    from movemo.train.run import _versions

    t0, load_start = time.perf_counter(), _load_average()
    configs = configs_of(args)
    ran, cached_before = 0, None
    if not args.report_only:
        to_train = part_of(configs, args.part) if args.part else configs
        cached_before = run_sweep(configs, args.cache_dir, None, args.num_cpus, report_only=True,
                                  log=lambda _: None)[1]["cached"]
        ran = run_sweep(to_train, args.cache_dir, args.address, args.num_cpus, nice=args.nice)[1]["ran"]
    triples, done = run_sweep(configs, args.cache_dir, None, args.num_cpus, report_only=True)
    done["ran"] = ran
    if cached_before is not None:  # counted before this command trained anything
        done["cached"] = cached_before
    results = [r for _, _, r in triples]
    args.out_dir.mkdir(parents=True, exist_ok=True)
    prefix = output_prefix(args.mode, done["missing"])
    plots = {"learning_curves": args.out_dir / f"{prefix}_learning_curves.png"}
    plot_learning_curves(results, plots["learning_curves"], reps=min(args.reps, 500))
    for c, key, r in triples:
        npz = args.cache_dir / f"{key}.npz"
        if c.record_signals and npz.exists():
            plots["signals"] = args.out_dir / f"{prefix}_signals.png"
            snap = args.cache_dir / "models" / f"{r.get('model_sha256')}.yaml"
            plot_signals(npz, r, snap if snap.exists() else ROOT / c.model, plots["signals"])
    rates = report_md.measured_rates(results)
    report = {
        "mode": args.mode,
        "what": ("pilot: short runs to measure steps/s; its comparisons mean nothing" if args.mode == "pilot"
                 else "the full sweep" if args.mode == "full" and not done["missing"]
                 else f"{args.mode} sweep, {done['missing']} runs missing" if done["missing"]
                 else f"{args.mode} sweep"),
        "command": ("python benchmarks/brf_vs_urm.py " + " ".join(
            a for a in (sys.argv[1:] if argv is None else argv) if a != "--report-only")).rstrip(),
        "settings": {k: getattr(args, k) for k in FULL},
        "seeds_per_cell": _seeds_per_cell(configs),
        "budgets": ({f"{e}/opponents={o}": n for (e, o), n in BUDGETS.items()} if args.steps is None
                    else args.steps),
        "pairing": ("seed and opponent placement (RunConfig.paired: training episode k starts from a "
                    "placement of the seed and k only)" if args.paired else "by seed number only"),
        "censoring": "runs that did not reach the criterion count at their budget "
                     "(steps_done, episodes, wall time): lower bounds; see reached_fraction "
                     "and censored per cell",
        "machine": f"{platform.node()} {platform.machine()} {os.cpu_count()} CPUs "
                   f"({platform.processor() or '?'}); Ray "
                   + (args.address or f"local, num_cpus={args.num_cpus}")
                   + (f"; workers niced to {args.nice}" if args.nice else ""),
        "load_average": {"start": load_start, "end": _load_average()},
        "versions": {**_versions(), "ray": _ray_version(), "rliable": _rliable_version()},
        "throughput": {"env_steps_per_s_no_learning": env_throughput(args.throughput_seconds, args.envs),
                       "training_steps_per_s_mean": _mean([r["steps_per_s"] for r in results])},
        "sweep": {"runs": len(results), **done, "wall_s": time.perf_counter() - t0,
                  "runs_wall_s_sum": sum(r["wall_s"] for r in results),
                  "runs_cpu_s_sum": sum(r.get("cpu_s", 0.0) for r in results),
                  "runs_env_steps_sum": sum(r["steps_done"] for r in results),
                  "part": None if args.part is None else f"{args.part[0]}/{args.part[1]}"},
        "aggregate": aggregate_runs(results, reps=args.reps),
        "runs": [{k: r.get(k) for k in RUN_FIELDS} for r in results],
        "plots": {k: str(v.relative_to(ROOT) if v.is_relative_to(ROOT) else v)
                  for k, v in plots.items()},
        "paper_table_1": PAPER,
        "model_sha256": sorted({r.get("model_sha256", "?") for r in results}),
        "budget": {"rates": rates, "full_sweep": report_md.sweep_estimate(rates, full_sweep_configs())},
        "verification": report_md.verification_table(args.cache_dir) if args.verify else None,
    }
    if args.report_only:
        report["command_note"] = ("report written from the cache by this command with "
                                  "--report-only; the runs were trained by this command")
    report["cells"] = report["aggregate"]["cells"]
    (args.out_dir / f"{prefix}.json").write_text(json.dumps(report, indent=1))
    write_markdown(args.out_dir / f"{prefix}.md", report)
    print(f"wrote {args.out_dir / prefix}.json and .md ({done['ran']} runs trained, "
          f"{done['cached']} cached, {done['missing']} missing)")
    return report


#: what the report keeps of each run
RUN_FIELDS = ("config", "reached", "steps_to_criterion", "episodes_to_criterion", "hours_to_criterion",
              "steps_done", "episodes", "wall_s", "cpu_s", "steps_per_s", "center_pct", "stuck_pct",
              "crashes", "off_road_episodes", "laps_driven", "off_road_per_lap", "crashes_per_lap",
              "mean_speed", "location_pct", "at_criterion", "speed_criterion", "stats_at_end",
              "final_eval", "evals", "monitor")


def _seeds_per_cell(configs) -> dict[str, int]:
    out: dict[str, int] = {}
    for c in configs:
        if c.reward == "urm":
            key = f"{c.env}/opponents={c.opponents}/{c.algo}"
            out[key] = out.get(key, 0) + 1
    return out


def _load_average() -> list[float] | None:
    """1, 5 and 15 min load averages of this machine (None where the OS has none)."""
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except (AttributeError, OSError):
        return None


def _config_of(result: dict) -> RunConfig:
    c = result["config"]
    return RunConfig(**{**c, "net": tuple(c["net"]),
                        "env_config": tuple(map(tuple, c["env_config"]))})


def _mean(xs):
    return sum(xs) / len(xs) if xs else None


def _ray_version():
    import ray

    return ray.__version__


def _rliable_version():
    from importlib.metadata import version

    return version("rliable")


if __name__ == "__main__":
    main()
