"""Aggregate runs across seeds with rliable: IQM, stratified-bootstrap CIs, P(improvement).

Runs that did not reach the criterion are **censored at the budget**: their
``steps_to_criterion`` is the step budget they used, ``episodes_to_criterion`` the
episodes they finished and ``hours_to_criterion`` their wall time. These are lower
bounds, so a cell with unreached runs looks *better* than it is on these three
metrics; every cell therefore also reports ``reached_fraction`` and ``censored``
(runs that did not reach the criterion, and its speed variant).

Cells are (reward, task, opponents, algorithm). Beside rliable's unpaired
probability of improvement, each comparison has a *paired* one: the runs of the two
arms matched by seed (a paired sweep also gives them the same opponent placements,
``RunConfig.paired``), the IQM of the per-seed differences URM - BRF (of the logs,
i.e. a ratio, for the counts to the criterion) with a 95 % stratified-bootstrap CI,
and the share of pairs that URM wins. Metrics that earlier runs did not record
(per-lap events, the speed variant, the time in each location) are ``None`` in a
cell where some run lacks them.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["METRICS", "RATIO_METRICS", "AT_CRITERION", "run_metric", "metric_values",
           "speed_reached", "iqm_interval", "improvement_probability", "paired_difference",
           "aggregate_runs", "import_rliable"]

#: metric -> True if higher is better (the direction of "URM improves on BRF").
METRICS = {
    "episodes_to_criterion": False,
    "steps_to_criterion": False,
    "hours_to_criterion": False,
    "center_pct": True,
    "stuck_pct": False,
    "crashes": False,
    "off_road_episodes": False,
    "mean_speed": True,
    "final_urm_return": True,
    "final_brf_return": True,
    "off_road_per_lap": False,
    "crashes_per_lap": False,
    "speed_episodes_to_criterion": False,
    "speed_steps_to_criterion": False,
}

#: metrics compared on logs in the paired comparison (their claim is a ratio)
RATIO_METRICS = ("episodes_to_criterion", "steps_to_criterion", "hours_to_criterion",
                 "speed_episodes_to_criterion", "speed_steps_to_criterion")

#: what a driver sees at the criterion: over the runs that reached it only
AT_CRITERION = {"lap_time_s": False, "mean_speed": True}


def import_rliable():
    """``(rliable.library, rliable.metrics)``, made to work with arch >= 8.

    rliable 1.2.0 passes ``random_state=`` to arch's bootstraps, which arch 8
    renamed ``seed=`` (arch 7, which rliable pins, does not import under
    pandas 3). The shim translates the keyword and changes nothing else.
    """
    import arch
    import rliable.library as rly
    import rliable.metrics as rmetrics

    if int(arch.__version__.split(".")[0]) >= 8 and not getattr(rly, "_movemo_shim", False):
        for cls in (rly.StratifiedBootstrap, rly.StratifiedIndependentBootstrap):
            cls.__init__ = _seed_keyword(cls.__init__, cls.__mro__[1])
        rly._movemo_shim = True
    return rly, rmetrics


def _seed_keyword(init, base):
    def __init__(self, *args, random_state=None, **kwargs):
        real_base_init = base.__init__

        def base_init(inner_self, *a, random_state=None, **kw):
            real_base_init(inner_self, *a, seed=random_state, **kw)

        base.__init__ = base_init
        try:
            init(self, *args, random_state=random_state, **kwargs)
        finally:
            base.__init__ = real_base_init

    return __init__


def run_metric(result: Mapping[str, Any], name: str) -> float:
    """One run's value of a metric, censored at the budget if not reached.

    Raises:
        KeyError: the run did not record the metric (a run of an older movemo).
    """
    censored = {"steps_to_criterion": result["steps_done"],
                "episodes_to_criterion": result["episodes"],
                "hours_to_criterion": result["wall_s"] / 3600.0}
    if name in censored:
        return float(result[name] if result["reached"] else censored[name])
    if name.startswith("speed_"):
        return _speed_metric(result, name[len("speed_"):])
    if name.startswith("final_"):
        return float(result["final_eval"][name[len("final_"):]])
    return float(result[name])


def _speed_metric(result: Mapping[str, Any], name: str) -> float:
    """The speed variant of the criterion (censored at the run's end if not met)."""
    sc = result["speed_criterion"]
    if sc["reached"]:
        return float({"steps_to_criterion": sc["step"], "episodes_to_criterion": sc["episodes"]}[name])
    end = result.get("stats_at_end", result)
    return float({"steps_to_criterion": result["steps_done"],
                  "episodes_to_criterion": end["episodes"]}[name])


def metric_values(runs: Sequence[Mapping[str, Any]], name: str) -> list[float] | None:
    """Every run's value of ``name``, or None if some run did not record it."""
    try:
        return [run_metric(r, name) for r in runs]
    except KeyError:
        return None


def speed_reached(result: Mapping[str, Any]) -> bool | None:
    """Whether the speed variant was met (None: the run did not record it)."""
    sc = result.get("speed_criterion")
    return None if sc is None else bool(sc["reached"])


def iqm_interval(values: Sequence[float], reps: int = 2000, seed: int = 0) -> dict:
    """IQM of one cell's runs with its 95 % stratified-bootstrap CI."""
    rly, rmetrics = import_rliable()
    scores = np.asarray(values, dtype=float).reshape(-1, 1)
    np.random.seed(seed)  # rliable draws bootstrap indices from numpy's global RNG
    point, interval = rly.get_interval_estimates(
        {"x": scores}, lambda x: np.array([rmetrics.aggregate_iqm(x)]), reps=reps,
        random_state=np.random.RandomState(seed))
    return {"iqm": float(point["x"][0]), "ci_low": float(interval["x"][0, 0]),
            "ci_high": float(interval["x"][1, 0])}


def improvement_probability(x: ArrayLike, y: ArrayLike, higher_is_better: bool,
                            reps: int = 2000, seed: int = 0) -> dict:
    """P(a run of X is better than a run of Y) with its 95 % bootstrap CI.

    ``x`` and ``y`` are 1-D (runs of one task) or 2-D ``(runs, tasks)``: then the
    probability is rliable's average over tasks and the bootstrap is stratified
    (runs are resampled within each task).
    """
    rly, rmetrics = import_rliable()
    sign = 1.0 if higher_is_better else -1.0
    xs, ys = (sign * np.asarray(v, dtype=float) for v in (x, y))
    xs, ys = (v.reshape(-1, 1) if v.ndim == 1 else v for v in (xs, ys))
    if xs.shape[1] != ys.shape[1]:
        raise ValueError(f"X has {xs.shape[1]} tasks, Y has {ys.shape[1]}")
    np.random.seed(seed)
    point, interval = rly.get_interval_estimates(
        {"p": (xs, ys)}, lambda a, b: np.array([rmetrics.probability_of_improvement(a, b)]),
        reps=reps, random_state=np.random.RandomState(seed))
    return {"p": float(np.ravel(point["p"])[0]), "ci_low": float(interval["p"][0, 0]),
            "ci_high": float(interval["p"][1, 0])}


def _cell_key(result: Mapping[str, Any]) -> tuple:
    c = result["config"]
    return c["reward"], c.get("env", "racetrack"), c["opponents"], c["algo"]


def paired_difference(urm: Mapping[int, float], brf: Mapping[int, float], higher_is_better: bool,
                      ratio: bool, reps: int = 2000, seed: int = 0) -> dict | None:
    """URM - BRF over the seeds both arms ran: IQM with its 95 % CI, and wins.

    ``ratio``: the differences are of the logs and are reported back as ratios
    URM / BRF (``iqm``, ``ci_low``, ``ci_high``). ``p_urm_better`` is the share of
    pairs URM wins (ties count one half). None with fewer than two pairs.
    """
    seeds = sorted(set(urm) & set(brf))
    if len(seeds) < 2:
        return None
    if ratio and any(v <= 0 for s in seeds for v in (urm[s], brf[s])):
        return None  # no ratio of a zero count
    diffs = np.array([(math.log(urm[s]) - math.log(brf[s])) if ratio else urm[s] - brf[s]
                      for s in seeds], dtype=float)
    out = iqm_interval(diffs.tolist(), reps=reps, seed=seed)
    if ratio:
        out = {k: math.exp(v) for k, v in out.items()}
    signed = diffs if higher_is_better else -diffs
    wins = float(np.mean((signed > 0) + 0.5 * (signed == 0)))
    return {"pairs": len(seeds), "kind": "ratio" if ratio else "difference", **out,
            "p_urm_better": wins}


def aggregate_runs(results: Iterable[Mapping[str, Any]], reps: int = 2000) -> dict:
    """Cells (reward x opponents x algo) and URM-vs-BRF comparisons.

    Returns:
        ``{"cells": [...], "comparisons": [...], "pooled": [...]}``: each cell has
        ``reward``, ``env``, ``opponents``, ``algo``, ``seeds``, ``n_runs``,
        ``reached_fraction``, ``censored`` and ``{iqm, ci_low, ci_high}`` (or None)
        per metric of :data:`METRICS`, ``at_criterion`` (lap time and speed of the
        reaching evaluation, over the runs that reached it) and ``location_pct``
        (mean share of the training steps in each location); each comparison
        (env, opponents, algo) has per metric ``P(URM better than BRF)`` with its CI
        (unpaired) and the paired comparison (:func:`paired_difference`).
    """
    by_cell: dict[tuple, list] = defaultdict(list)
    for r in results:
        by_cell[_cell_key(r)].append(r)
    cells = [_cell(key, sorted(runs, key=lambda r: r["config"]["seed"]), reps)
             for key, runs in sorted(by_cell.items())]
    comparisons = []
    for (reward, env, opponents, algo), urm_runs in sorted(by_cell.items()):
        brf_runs = by_cell.get(("brf", env, opponents, algo))
        if reward != "urm" or not brf_runs:
            continue
        comparisons.append(_comparison(env, opponents, algo, urm_runs, brf_runs, reps))
    return {"cells": cells, "comparisons": comparisons, "pooled": _pooled(by_cell, reps)}


def _comparison(env: str, opponents: int, algo: str, urm_runs: list, brf_runs: list,
                reps: int) -> dict:
    unpaired: dict[str, dict | None] = {}
    paired: dict[str, dict | None] = {}
    for m, higher in METRICS.items():
        u, b = metric_values(urm_runs, m), metric_values(brf_runs, m)
        if u is None or b is None:
            unpaired[m] = paired[m] = None
            continue
        unpaired[m] = improvement_probability(u, b, higher, reps=reps)
        paired[m] = paired_difference(
            {r["config"]["seed"]: v for r, v in zip(urm_runs, u)},
            {r["config"]["seed"]: v for r, v in zip(brf_runs, b)}, higher, m in RATIO_METRICS, reps=reps)
    placement = all(r["config"].get("paired", False) for r in urm_runs + brf_runs)
    return {"env": env, "opponents": opponents, "algo": algo,
            "runs": {"urm": len(urm_runs), "brf": len(brf_runs)},
            "paired_placement": placement,
            "pairing": ("seed and opponent placement" if placement else "seed number only"),
            "probability_urm_better": unpaired, "paired": paired}


def _pooled(by_cell: dict, reps: int) -> list[dict]:
    """P(URM better) over several (opponents, algo) cells taken as tasks (rliable).

    One entry per opponent setting (the algorithms as tasks) and one over all cells.
    A cell joins only if both arms have the same number of runs as the others.
    """
    ordered = {k: sorted(v, key=lambda r: r["config"]["seed"]) for k, v in by_cell.items()}
    pairs = sorted((env, opp, algo) for (reward, env, opp, algo) in by_cell
                   if reward == "urm" and ("brf", env, opp, algo) in by_cell)
    envs = sorted({e for e, _, _ in pairs})
    groups = []
    for env, o in sorted({(e, o) for e, o, _ in pairs}):
        name = f"opponents={o}" if len(envs) == 1 else f"{env}, opponents={o}"
        groups.append((name, [p for p in pairs if p[:2] == (env, o)]))
    groups.append(("all", pairs))
    out = []
    for name, tasks in groups:
        arms = {arm: [ordered[(arm, *t)] for t in tasks] for arm in ("urm", "brf")}
        sizes = {len(runs) for cells in arms.values() for runs in cells}
        if len(tasks) < 2 or len(sizes) != 1:
            continue
        # (runs, tasks) matrices of each metric, runs in seed order within a task
        scores = {arm: {m: _matrix(cells, m) for m in METRICS} for arm, cells in arms.items()}
        out.append({"over": name, "tasks": [{"env": e, "opponents": o, "algo": a} for e, o, a in tasks],
                    "runs_per_task": sizes.pop(),
                    "reached": {arm: int(sum(r["reached"] for runs in cells for r in runs))
                                for arm, cells in arms.items()},
                    "probability_urm_better": {
                        m: _pooled_probability(scores["urm"][m], scores["brf"][m], higher, reps)
                        for m, higher in METRICS.items()}})
    return out


def _pooled_probability(urm: np.ndarray | None, brf: np.ndarray | None, higher: bool,
                        reps: int) -> dict | None:
    return None if urm is None or brf is None else improvement_probability(urm, brf, higher, reps=reps)


def _matrix(cells: list[list], metric: str) -> np.ndarray | None:
    cols = [metric_values(runs, metric) for runs in cells]
    return None if any(c is None for c in cols) else np.array(cols).T


def _cell(key: tuple, runs: list, reps: int) -> dict:
    reward, env, opponents, algo = key
    speed = [speed_reached(r) for r in runs]
    cell: dict[str, Any] = {
        "reward": reward, "env": env, "opponents": opponents, "algo": algo,
        "seeds": [r["config"]["seed"] for r in runs], "n_runs": len(runs),
        "reached_fraction": float(np.mean([r["reached"] for r in runs])),
        "censored": {"criterion": sum(not r["reached"] for r in runs),
                     "speed_criterion": None if None in speed else sum(not s for s in speed)},
        "min_speed": sorted({float(r.get("speed_criterion", {}).get("min_speed", 0.0)) for r in runs}),
        "steps_per_s_mean": float(np.mean([r["steps_per_s"] for r in runs]))}
    for m in METRICS:
        values = metric_values(runs, m)
        cell[m] = None if values is None else iqm_interval(values, reps=reps)
    cell["at_criterion"] = _at_criterion_cell(runs, reps)
    cell["location_pct"] = _location_shares(runs)
    return cell


def _at_criterion_cell(runs: list, reps: int) -> dict:
    """Lap time and speed of the reaching evaluation, over the runs that reached it."""
    out: dict[str, Any] = {}
    for m in AT_CRITERION:
        vals = [r["at_criterion"][m] for r in runs
                if r.get("at_criterion") and r["at_criterion"].get(m) is not None]
        out[m] = None if not vals else {"n": len(vals), **iqm_interval(vals, reps=reps)}
    return out


def _location_shares(runs: list) -> dict | None:
    """Mean over the runs of the % of training steps in each location (None: not recorded)."""
    if not runs or any("location_pct" not in r for r in runs):
        return None
    names = sorted({(a, loc) for r in runs for a, locs in r["location_pct"].items() for loc in locs})
    out: dict[str, dict[str, float]] = {}
    for a, loc in names:
        out.setdefault(a, {})[loc] = float(np.mean([r["location_pct"].get(a, {}).get(loc, 0.0)
                                                    for r in runs]))
    return out
