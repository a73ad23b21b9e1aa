"""The BRF-vs-URM report: markdown, verification side by side, budget of the full sweep.

Everything here works from what the sweep cached (run results, verification JSON);
:mod:`brf_vs_urm` (the script) calls it. Kept apart so that the script reads as the
sweep: configurations, cache, Ray.
"""

from __future__ import annotations

import hashlib
import json
import math
import subprocess
import sys
import tempfile
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]

#: The paper's Table I (TORCS, DDPG, 100 iterations, 20 laps).
PAPER = {0: {"brf": {"hours": 3.4, "episodes": 302.8, "center": 60.9, "stuck": 5.3},
             "urm": {"hours": 2.1, "episodes": 146.2, "center": 83.6, "stuck": 4.6}},
         1: {"brf": {"hours": 13.1, "episodes": 1312.7, "center": 47.3, "stuck": 29.7},
             "urm": {"hours": 12.0, "episodes": 925.7, "center": 61.4, "stuck": 37.2}}}

#: (label, metric, paper key, digits) of the per-cell table
ROWS = [("Time (h)", "hours_to_criterion", "hours", 3),
        ("Episodes (#)", "episodes_to_criterion", "episodes", 1),
        ("Env steps", "steps_to_criterion", None, 0),
        ("Episodes, speed variant (#)", "speed_episodes_to_criterion", None, 1),
        ("Center (%)", "center_pct", "center", 1),
        ("Stuck (%)", "stuck_pct", "stuck", 1),
        ("Crash episodes", "crashes", None, 1),
        ("Crashes per lap", "crashes_per_lap", None, 3),
        ("Off-road events per lap", "off_road_per_lap", None, 3),
        ("Mean speed (km/h)", "mean_speed", None, 1),
        ("Final eval return, URM", "final_urm_return", None, 1),
        ("Final eval return, BRF", "final_brf_return", None, 0)]

#: fewer runs per arm than this: no verdict (a bootstrap CI of one or two runs is no CI)
MIN_RUNS_FOR_VERDICT = 3

#: metrics of the verdict and the comparison table
HEADLINE = ("steps_to_criterion", "episodes_to_criterion", "speed_episodes_to_criterion",
            "center_pct", "stuck_pct", "crashes_per_lap", "off_road_per_lap")

#: (label, model, properties) of the verification table; the BRF is also asked the
#: queries of properties/torcs.q that it can express (names only signals and reward)
VERIFY_JOBS = (("URM", "models/torcs.yaml", "properties/torcs.q"),
               ("URM", "models/torcs.yaml", "properties/torcs_liveness.q"),
               ("BRF", "models/brf.yaml", "properties/brf.q"),
               ("BRF", "models/brf.yaml", "properties/torcs.q"))


# ------------------------------------------------------------------ verification
def _brf_expressible(props_path: Path, brf_model: Path, urm_model: Path) -> str:
    """The queries of ``props_path`` (URM file) that parse against the BRF model, as a .q text."""
    import movemo
    from movemo.errors import MovemoError

    urm = movemo.load_model(urm_model)
    brf = movemo.load_model(brf_model)
    kept = []
    for p in movemo.load_properties(props_path, urm):
        text = f"// {p.description}\n{p.text}\n" if p.description else f"{p.text}\n"
        with tempfile.NamedTemporaryFile("w", suffix=".q", delete=False) as f:
            f.write(text)
        try:
            movemo.load_properties(f.name, brf)
            kept.append(text)
        except MovemoError:
            pass
        finally:
            Path(f.name).unlink()
    return "\n".join(kept)


def _code_digest() -> bytes:
    """The verifier's and the language's sources: another version answers again."""
    h = hashlib.sha256()
    for f in sorted((ROOT / "movemo").glob("*/*.py")):
        if f.parent.name in ("verify", "lang", "uppaal") or f.name == "step.py":
            h.update(f.read_bytes())
    for f in sorted((ROOT / "movemo").glob("*.py")):
        h.update(f.read_bytes())
    return h.digest()


def _verify(model: Path, props_text: str, cache: Path, timeout: int) -> dict:
    """``movemo verify MODEL PROPS --json`` (this tree's code), cached by inputs and code."""
    key = hashlib.sha256(model.read_bytes() + b"\0" + props_text.encode() + _code_digest()).hexdigest()[:16]
    out = cache / f"{key}.json"
    if out.exists():
        return json.loads(out.read_text())
    cache.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile("w", suffix=".q", delete=False, dir=cache) as f:
        f.write(props_text)
    try:
        proc = subprocess.run([sys.executable, "-m", "movemo", "verify", str(model), f.name, "--json",
                               "--jobs", "1", "--timeout", str(timeout)],
                              capture_output=True, text=True, cwd=ROOT, check=False)
    finally:
        Path(f.name).unlink()
    if proc.returncode not in (0, 1, 3):
        raise RuntimeError(f"movemo verify {model} failed (exit {proc.returncode}): {proc.stderr[-2000:]}")
    data = json.loads(proc.stdout)
    record = {"exit": proc.returncode, "results": [
        {k: r.get(k) for k in ("query", "line", "verdict", "engine", "reason", "description", "seconds")}
        for r in data["results"]]}
    out.write_text(json.dumps(record, indent=1))
    return record


def verification_table(cache_dir: Path, timeout: int = 30) -> dict:
    """Which designer properties hold for the URM and for the BRF, side by side.

    Rows pair the queries by their description (``properties/torcs_liveness.q`` and
    ``properties/brf.q`` ask the same questions with the same comments); a row's
    missing side was not asked (the query names automata the other model lacks).
    """
    cache = cache_dir / "verify"
    answers: dict[str, list[dict]] = {"URM": [], "BRF": []}
    for label, model, props in VERIFY_JOBS:
        if label == "BRF" and props == "properties/torcs.q":
            text = _brf_expressible(ROOT / props, ROOT / model, ROOT / "models/torcs.yaml")
        else:
            text = (ROOT / props).read_text()
        if not text.strip():
            continue
        for r in _verify(ROOT / model, text, cache, timeout)["results"]:
            answers[label].append({**r, "file": props})
    return {"rows": pair_by_description(answers["URM"], answers["BRF"]),
            "jobs": [list(j) for j in VERIFY_JOBS],
            "note": ("verdicts of `movemo verify --json` (this tree's code) on the committed models; "
                     "BRF on properties/torcs.q: only the queries it can express (signals and reward).")}


def pair_by_description(urm: list[dict], brf: list[dict]) -> list[dict]:
    """Rows ``{question, urm, brf}``: the same description on one row, else the same query.

    (The liveness files describe each question alike for both models; bounds such as
    ``sup: reward`` are worded differently but are the same query.)
    """
    def question(r: dict) -> str:
        return (r.get("description") or r["query"]).strip()

    rows = [{"question": question(r), "urm": r, "brf": None} for r in urm]
    left = list(brf)
    for same in (lambda a, b: question(a) == question(b), lambda a, b: a["query"] == b["query"]):
        for row in rows:
            if row["brf"] is None:
                match = next((b for b in left if same(row["urm"], b)), None)
                if match is not None:
                    row["brf"] = match
                    left.remove(match)
    return rows + [{"question": question(b), "urm": None, "brf": b} for b in left]


def _answer(r: dict | None) -> str:
    if r is None:
        return "not asked"
    text = f"{r['verdict']}: `{r['query']}`".replace("|", "\\|")
    return text + (f" ({r['reason']})" if r.get("reason") and r["verdict"] == "unknown" else "")


def verification_markdown(table: dict | None) -> list[str]:
    if not table:
        return ["## Verification side by side", "", "Not computed by this command (`--no-verify`).", ""]
    lines = ["## Verification side by side", "", table["note"], "",
             "| question | URM (models/torcs.yaml) | BRF (models/brf.yaml) |", "|---|---|---|"]
    for row in table["rows"]:
        lines.append(f"| {row['question']} | {_answer(row['urm'])} | {_answer(row['brf'])} |".replace("\n", " "))
    counts = []
    for side in ("urm", "brf"):
        verdicts = [r[side]["verdict"] for r in table["rows"] if r[side]]
        counts.append(f"{side.upper()}: {len(verdicts)} asked, "
                      + ", ".join(f"{verdicts.count(v)} {v}" for v in sorted(set(verdicts))))
    lines += ["", "; ".join(counts) + (". Whether a verdict is good news depends on the question: "
                                       "`reachable` on a farming question (positive reward for ever "
                                       "off the road) is a flaw of the reward."), ""]
    return lines


# ------------------------------------------------------------------ budget
def learning_rate(result: Mapping[str, Any], clock: str = "cpu_s") -> float | None:
    """Env steps per second of ``clock`` once learning runs (updates and evaluations included).

    From the evaluations after ``learning_starts``: the random-action steps before it
    need no update and would flatter the rate. ``cpu_s`` (the run's CPU time, recorded
    by newer runs) is what a plan needs on a shared machine; ``wall_s`` depends on the
    load while the run ran.
    """
    start = result["config"]["learning_starts"]
    evals = [e for e in result["evals"] if e["step"] >= start and clock in e]
    if len(evals) < 2 or evals[-1][clock] <= evals[0][clock]:
        return None
    return (evals[-1]["step"] - evals[0]["step"]) / (evals[-1][clock] - evals[0][clock])


def measured_rates(results: Iterable[Mapping[str, Any]]) -> dict[str, dict]:
    """Per ``algo/env/opponents``: learning-phase steps per CPU second of each run, their
    mean, and the same per wall-clock second (which the machine's load sets)."""
    out: dict[str, dict] = {}
    for r in results:
        c = r["config"]
        rate = learning_rate(r)
        if rate is None:
            continue
        cell = out.setdefault(f"{c['algo']}/{c.get('env', 'racetrack')}/{c['opponents']}",
                              {"runs": [], "wall_runs": []})
        cell["runs"].append(round(rate, 2))
        wall = learning_rate(r, "wall_s")
        if wall is not None:
            cell["wall_runs"].append(round(wall, 2))
    for cell in out.values():
        cell["mean"] = sum(cell["runs"]) / len(cell["runs"])
    return out


def _rate_for(rates: Mapping[str, dict], algo: str, env: str, opponents: int) -> float | None:
    """The measured rate of the cell, else of the same algorithm and task, else algorithm."""
    for match in (lambda k: k == f"{algo}/{env}/{opponents}",
                  lambda k: k.startswith(f"{algo}/{env}/"),
                  lambda k: k.startswith(f"{algo}/")):
        found = [v["mean"] for k, v in rates.items() if match(k)]
        if found:
            return min(found)  # the slowest: an estimate should not flatter the plan
    return None


def sweep_estimate(rates: Mapping[str, dict], configs: Iterable[Any], workers: int = 2,
                   part_hours: float = 8.0) -> dict:
    """CPU time of a sweep if every run uses its whole budget (an upper bound), and parts.

    A run that meets its criteria early stops early, so the real time is lower; the
    committed 60-run sweep used 438k of its 900k budgeted steps.
    """
    cpu_s, unknown = 0.0, 0
    per_cell: dict[str, dict] = {}
    pairs: dict[tuple, float] = {}
    for c in configs:
        rate = _rate_for(rates, c.algo, c.env, c.opponents)
        if rate is None:
            unknown += 1
            continue
        cpu_s += c.steps / rate
        pair = (c.seed, c.env, c.opponents, c.algo)
        pairs[pair] = pairs.get(pair, 0.0) + c.steps / rate
        key = f"{c.env}/opponents={c.opponents}/{c.algo}"
        cell = per_cell.setdefault(key, {"runs": 0, "cpu_h": 0.0, "steps_per_run": c.steps,
                                         "steps_per_s": round(rate, 1)})
        cell["runs"] += 1
        cell["cpu_h"] += c.steps / rate / 3600.0
    configs = list(configs)
    wall_h = cpu_s / 3600.0 / workers
    # parts hold equally many pairs (brf_vs_urm.part_of): size them by the dearest pair
    per_part = max(1, math.floor(part_hours * 3600.0 * workers / max(pairs.values(), default=1.0)))
    n_parts = max(1, math.ceil(len(pairs) / per_part))
    return {"runs": len(configs), "runs_without_rate": unknown,
            "cpu_hours_upper_bound": cpu_s / 3600.0,
            "wall_hours_upper_bound": wall_h, "workers": workers,
            "parts": n_parts, "part_hours": part_hours,
            "part_command": f"nice -n 10 python benchmarks/brf_vs_urm.py --part K/{n_parts}",
            "cells": {k: {**v, "cpu_h": round(v["cpu_h"], 2)} for k, v in sorted(per_cell.items())}}


def budget_markdown(report: dict) -> list[str]:
    b = report.get("budget")
    if not b:
        return []
    lines = ["## Budget", "",
             ("Learning-phase env steps per CPU second of each run (evaluations included, after "
              "`learning_starts`, measured on this machine by the runs of this report), and per "
              "wall-clock second, which the machine's load at the time sets:"), "",
             "| algo / task / opponents | steps per CPU s | mean | steps per wall s |", "|---|---|---|---|"]
    for k, v in sorted(b["rates"].items()):
        lines.append(f"| {k} | {', '.join(f'{x:.1f}' for x in v['runs'])} | {v['mean']:.1f} | "
                     f"{', '.join(f'{x:.1f}' for x in v.get('wall_runs', []))} |")
    est = b["full_sweep"]
    lines += ["", (f"**Full sweep estimate** ({est['runs']} runs, every run at its whole budget, an "
                   f"upper bound; runs stop early at their criteria): {est['cpu_hours_upper_bound']:.0f} "
                   f"CPU hours, {est['wall_hours_upper_bound']:.0f} h wall on {est['workers']} workers "
                   f"with the machine to itself; {est['runs_without_rate']} runs had no measured rate."),
              "", "| cell | runs | steps per run | steps/s used | CPU h |", "|---|---|---|---|---|"]
    for k, v in est["cells"].items():
        lines.append(f"| {k} | {v['runs']} | {v['steps_per_run']:,} | {v['steps_per_s']} | {v['cpu_h']} |")
    if est["cells"]:
        big = max(est["cells"], key=lambda k: est["cells"][k]["cpu_h"])
        share = 100.0 * est["cells"][big]["cpu_h"] / max(est["cpu_hours_upper_bound"], 1e-9)
        lines += ["", (f"The dearest cell is {big} ({share:.0f} % of the CPU time): its seeds come from the "
                       "power analysis of the first sweep, where one run of that algorithm collapsed; redo "
                       "the analysis (`benchmarks/brf_vs_urm_power.py --pilot` on a partial report) once "
                       "the first parts are in. Cells the pilot did not measure (no opponents) use the rate "
                       "of the same algorithm and task with one opponent, and the rates are those of the "
                       "first learning steps: evaluations grow longer as agents learn (up to the cap of "
                       "3000-5000 env steps, a few seconds, every 1000 training steps), so add up to ~20 %.")]
    lines += ["", (f"Plan: {est['parts']} parts of at most ~{est['part_hours']:g} h wall each, run one at "
                   f"a time with `{est['part_command']}` (K = 1..{est['parts']}); every finished run is "
                   "cached and an interrupted one resumes from its checkpoint, so a part may be stopped "
                   "and run again. Parts go seed by seed over all cells (both arms of a seed in the same "
                   "part), so after the first parts every cell has its first seeds. "
                   "`--report-only` writes the report of what is cached so far."),
              "", ("Budgets were set before any curve was seen. Whether they are long enough must be read "
                   "from the learning-curve plot of the first parts: the IQM curve of each cell should be "
                   "flat over the last fifth of the budget and the cell's censoring at most 20 %; where "
                   "not, raise that cell's budget before running the remaining parts."), ""]
    return lines


# ------------------------------------------------------------------ markdown
def _iqm(v: dict | None, digits: int) -> str:
    if v is None:
        return "-"
    return f"{v['iqm']:.{digits}f} [{v['ci_low']:.{digits}f}, {v['ci_high']:.{digits}f}]"


def _too_few(comp: dict) -> str | None:
    runs = comp.get("runs")
    if runs and min(runs.values()) < MIN_RUNS_FOR_VERDICT:
        return f"too few runs for a verdict ({runs['urm']} URM, {runs['brf']} BRF)"
    return None


def verdict(v: dict | None, comp: dict | None = None) -> str:
    """'URM better' / 'BRF better' where the 95 % CI of P(URM better) excludes 0.5."""
    few = _too_few(comp) if comp else None
    if few:
        return few
    if v is None:
        return "not recorded"
    word = ("URM better" if v["ci_low"] > 0.5 else
            "BRF better" if v["ci_high"] < 0.5 else "no clear difference")
    return f"{word} (P(URM better) = {v['p']:.2f} [{v['ci_low']:.2f}, {v['ci_high']:.2f}])"


def paired_verdict(v: dict | None, higher_is_better: bool, comp: dict | None = None) -> str:
    """The paired comparison: URM/BRF ratio or URM - BRF difference, CI against no effect."""
    few = _too_few(comp) if comp else None
    if few:
        return few
    if v is None:
        return "no pairs"
    null = 1.0 if v["kind"] == "ratio" else 0.0
    urm_up = v["ci_low"] > null
    urm_down = v["ci_high"] < null
    word = ("no clear difference" if not (urm_up or urm_down) else
            "URM better" if urm_up == higher_is_better else "BRF better")
    name = "URM/BRF" if v["kind"] == "ratio" else "URM - BRF"
    return (f"{word} ({name} = {v['iqm']:.3g} [{v['ci_low']:.3g}, {v['ci_high']:.3g}], "
            f"URM wins {v['p_urm_better']:.2f} of {v['pairs']} pairs)")


def _sweep_line(report: dict) -> str:
    sw = report["sweep"]
    text = (f"Sweep: {sw['runs']} runs ({sw.get('ran', 0)} trained by this command, "
            f"{sw.get('cached', 0)} from the cache), {sw['runs_env_steps_sum']:,} env steps, "
            f"{sw['runs_wall_s_sum'] / 3600:.2f} h of run time, {sw['wall_s'] / 3600:.2f} h wall")
    if sw.get("runs_cpu_s_sum"):
        text += f", {sw['runs_cpu_s_sum'] / 3600:.2f} h of CPU time in the runs that recorded it"
    load = report.get("load_average")
    if load and load.get("start") and load.get("end"):
        text += (f"; load average (1/5/15 min) {'/'.join(map(str, load['start']))} at the "
                 f"start, {'/'.join(map(str, load['end']))} at the end")
    return text + "."


def _banner(report: dict) -> list[str]:
    mode = report["mode"]
    lines = []
    if mode == "pilot":
        lines += [("**This is the PILOT, not the full sweep**: a few short runs to measure the "
                   "machine's steps/s and to exercise every part of the report. Its comparisons "
                   "have one seed per cell and a budget far too short to learn: they mean nothing "
                   "about the rewards."), ""]
    elif mode != "full":
        lines += [(f"**This is a {mode.upper()} sweep, not the full run.** "
                   "Numbers are what these runs gave."), ""]
    if report["sweep"].get("missing"):
        lines += [(f"**{report['sweep']['missing']} of the sweep's runs are missing** "
                   "(not finished when this report was written)."), ""]
    return lines


def _cell_table(cells: dict, env: str, algo: str, opponents: list) -> list[str]:
    lines = [f"### {env}, {algo.upper()}", "", "| | " + " | ".join(
        f"{r.upper()} opp={o} (ours) | {r.upper()} opp={o} (paper)" for o in opponents for r in ("brf", "urm"))
        + " |", "|---|" + "---|---|" * 2 * len(opponents)]
    for label, metric, paper_key, digits in ROWS:
        row = [label]
        for o in opponents:
            for r in ("brf", "urm"):
                c = cells.get((r, env, o, algo))
                row.append(_iqm(c.get(metric) if c else None, digits))
                p = PAPER.get(o, {}).get(r, {}).get(paper_key) if paper_key and env == "racetrack" else None
                row.append("" if p is None else f"{p}")
        lines.append("| " + " | ".join(row) + " |")
    for label, key, digits in (("Lap time at the criterion (s)", "lap_time_s", 1),
                               ("Mean speed at the criterion (km/h)", "mean_speed", 1)):
        row = [label]
        for o in opponents:
            for r in ("brf", "urm"):
                c = cells.get((r, env, o, algo))
                v = c["at_criterion"].get(key) if c and c.get("at_criterion") else None
                row += [("-" if v is None else f"{_iqm(v, digits)} (n={v['n']})"), ""]
        lines.append("| " + " | ".join(row) + " |")
    row = ["Reached (fraction of seeds)"]
    for o in opponents:
        for r in ("brf", "urm"):
            c = cells.get((r, env, o, algo))
            row += ["-" if c is None else f"{c['reached_fraction']:.2f}", "1.0" if env == "racetrack" else ""]
    lines.append("| " + " | ".join(row) + " |")
    row = ["Censored: criterion / speed variant (runs)"]
    for o in opponents:
        for r in ("brf", "urm"):
            c = cells.get((r, env, o, algo))
            row += [_censored(c), ""]
    lines += ["| " + " | ".join(row) + " |", ""]
    return lines


def _censored(cell: dict | None) -> str:
    if cell is None:
        return "-"
    cen = cell["censored"]
    speed = "-" if cen["speed_criterion"] is None else cen["speed_criterion"]
    return f"{cen['criterion']} / {speed} of {cell['n_runs']}"


def _location_table(cells: dict, env: str, opponents: list, algos: list) -> list[str]:
    cols = [(o, a, r) for o in opponents for a in algos for r in ("brf", "urm") if cells.get((r, env, o, a))]
    shares = {col: cells[(col[2], env, col[0], col[1])].get("location_pct") for col in cols}
    if not cols or all(v is None for v in shares.values()):
        return []
    names = sorted({(a, loc) for v in shares.values() if v for a, locs in v.items() for loc in locs})
    lines = [f"### {env}: % of training steps in each model location (mean over seeds)", "",
             "| location | " + " | ".join(f"{a.upper()} opp={o} {r.upper()}" for o, a, r in cols) + " |",
             "|---|" + "---|" * len(cols)]
    for aut, loc in names:
        vals = [("-" if shares[c] is None else f"{shares[c].get(aut, {}).get(loc, 0.0):.1f}") for c in cols]
        lines.append(f"| {aut}.{loc} | " + " | ".join(vals) + " |")
    return lines + [""]


def _comparison_lines(report: dict) -> list[str]:
    from movemo.train.aggregate import METRICS

    lines = ["## URM against BRF, unpaired and paired", "",
             ("Unpaired: P(a URM run beats a BRF run), rliable `probability_of_improvement` with its "
              "95 % stratified-bootstrap CI (0.5 = no difference). Paired: the two arms' runs matched "
              "by seed; IQM over the pairs of URM/BRF (counts to the criterion, on logs) or URM - BRF "
              "(others) with its 95 % bootstrap CI (rliable), and the share of pairs URM wins. Counts "
              "of unreached runs are censored at the budget in both."), "",
             "| task | opp. | algo | pairing | metric | unpaired | paired |", "|---|---|---|---|---|---|---|"]
    for comp in report["aggregate"]["comparisons"]:
        for m in HEADLINE:
            lines.append(f"| {comp.get('env', 'racetrack')} | {comp['opponents']} | {comp['algo']} | "
                         f"{comp.get('pairing', 'seed number only')} | {m} | "
                         f"{verdict(comp['probability_urm_better'].get(m), comp)} | "
                         f"{paired_verdict((comp.get('paired') or {}).get(m), METRICS[m], comp)} |")
    return lines + [""]


def _verdict_lines(report: dict) -> list[str]:
    """The short verdict: per comparison, what both analyses agree on."""
    from movemo.train.aggregate import METRICS

    lines = ["## Verdict (generated from the CIs)", ""]
    for comp in report["aggregate"]["comparisons"]:
        where = f"{comp.get('env', 'racetrack')}, {comp['algo'].upper()}, opponents={comp['opponents']}"
        if _too_few(comp):
            lines.append(f"- {where}: {_too_few(comp)}")
            continue
        for m in ("steps_to_criterion", "episodes_to_criterion", "center_pct", "stuck_pct"):
            lines.append(f"- {where}, {m}: {verdict(comp['probability_urm_better'][m])}")
        agreed = []
        for m in HEADLINE:
            u = verdict(comp["probability_urm_better"].get(m)).split(" (")[0]
            p = paired_verdict((comp.get("paired") or {}).get(m), METRICS[m]).split(" (")[0]
            if u == p and u in ("URM better", "BRF better"):
                agreed.append(f"{m}: {u}")
        lines.append(f"- {where}: unpaired and paired agree on "
                     + ("; ".join(agreed) if agreed else "no clear difference in any headline metric"))
    return lines + [""]


def _pooled_lines(report: dict) -> list[str]:
    pooled = report["aggregate"].get("pooled", [])
    if not pooled:
        return []
    headline = ("steps_to_criterion", "episodes_to_criterion", "center_pct", "stuck_pct")
    lines = ["## Pooled over algorithms (generated from the CIs)", "",
             ("P(URM better) with the cells below as tasks (rliable: mean over tasks "
              "of the per-task probability, stratified bootstrap)."), "",
             "| over | reached URM / BRF | " + " | ".join(headline) + " |",
             "|---|---|" + "---|" * len(headline)]
    for g in pooled:
        n = len(g["tasks"]) * g["runs_per_task"]
        row = [g["over"], f"{g['reached']['urm']}/{n} vs {g['reached']['brf']}/{n}"]
        row += [verdict(g["probability_urm_better"][m]) for m in headline]
        lines.append("| " + " | ".join(row) + " |")
    return lines + [""]


def _design_line(report: dict) -> str:
    seeds = report.get("seeds_per_cell") or {}
    budgets = report.get("budgets")
    text = "Seeds per cell (each arm): " + (", ".join(f"{k} {v}" for k, v in seeds.items()) or "-")
    if isinstance(budgets, dict):
        text += "; env-step budget per run: " + ", ".join(f"{k} {v:,}" for k, v in budgets.items())
    elif budgets is not None:
        text += f"; env-step budget per run: {budgets:,}"
    return text + "."


def write_markdown(path: Path, report: dict) -> None:
    agg = report["aggregate"]
    cells = {(c["reward"], c.get("env", "racetrack"), c["opponents"], c["algo"]): c for c in agg["cells"]}
    settings = report["settings"]
    envs = settings.get("envs", ["racetrack"])
    lines = [f"# BRF vs URM ({report['mode']} mode)", "", *_banner(report),
             f"Command: `{report['command']}`", "",
             f"Machine: {report['machine']}; versions: "
             + ", ".join(f"{k} {v}" for k, v in report["versions"].items()), "",
             _sweep_line(report), "",
             (f"Criterion: an evaluation episode completes {settings['laps']:g} "
              "laps without leaving the road or crashing (paper: 20 laps in TORCS). "
              f"Speed variant: the same with a mean speed of at least {settings.get('min_speed', 0):g} km/h "
              "in that episode (a run goes on until both are met). "
              "Runs that did not reach it are censored at the budget (steps, episodes "
              "and hours are then lower bounds); see `reached` and `censored` per cell. "
              f"Pairing: {report.get('pairing', 'by seed number only')}."), "",
             _design_line(report),
             "",
             ("Values: IQM over seeds [95 % stratified-bootstrap CI] (rliable). "
              "Per lap: events divided by the laps of training driving (at least 1). "
              "Paper: mean of 100 iterations in TORCS, racetrack only."), ""]
    for env in envs:
        lines += [f"## {env}", ""]
        for algo in settings["algos"]:
            lines += _cell_table(cells, env, algo, settings["opponents"])
        lines += _location_table(cells, env, settings["opponents"], settings["algos"])
    lines += _pooled_lines(report)
    lines += _verdict_lines(report)
    lines += _comparison_lines(report)
    lines += verification_markdown(report.get("verification"))
    lines += budget_markdown(report)
    lines += ["## P(URM better than BRF), every metric", "",
              ("Probability that a URM run beats a BRF run (rliable "
               "`probability_of_improvement`, 0.5 = no difference), 95 % CI."), "",
              "| task | algo | opponents | metric | P | CI |", "|---|---|---|---|---|---|"]
    for comp in agg["comparisons"]:
        for m, v in comp["probability_urm_better"].items():
            if v is not None:
                lines.append(f"| {comp.get('env', 'racetrack')} | {comp['algo']} | {comp['opponents']} | {m} | "
                             f"{v['p']:.2f} | [{v['ci_low']:.2f}, {v['ci_high']:.2f}] |")
    lines += ["", f"Throughput: {json.dumps(report['throughput'])}", "",
              "Plots: " + ", ".join(f"`{p}`" for p in report["plots"].values()), "",
              ("Hours are each run's wall time (evaluation episodes included) while "
               "the sweep's runs shared the machine: compare steps and episodes, not "
               "hours, across cells (TD3 and SAC make fewer steps/s than DDPG)."),
              "Mean speed is reported, not a goal: 'better' there means faster.", ""]
    path.write_text("\n".join(lines))
