"""Replay a trace into a folder: ``replay.json``, the plot, the GIF and the PNG strip.

This is what ``movemo replay`` and ``movemo verify --replay DIR`` call. The JSON
holds every fact the files show (per-step trace vs monitor vs simulator values,
residuals, unmatched signals, whether the violation reproduces), so that tests and
tools read it instead of the pictures.
"""

from __future__ import annotations

import json
import math
import warnings
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from movemo.lang.model import Model
from movemo.replay.replay import ReplayResult, replay_trace, slug, unroll_lasso
from movemo.replay.traces import TraceDoc, as_trace_doc

__all__ = ["ReplayReport", "replay_to_dir", "replay_failed", "replay_traces", "simulate"]

REPLAY_FORMAT = 1


@dataclass(frozen=True)
class ReplayReport:
    """The outcome of :func:`replay_to_dir`: the facts and the files written."""

    out_dir: Path
    replay: ReplayResult
    sim: dict | None                 # the simulator part of replay.json (None: not run)
    files: dict[str, str] = field(default_factory=dict)
    facts: dict = field(default_factory=dict)

    @property
    def reproduced(self) -> bool:
        return self.replay.reproduced


def _clean(v: Any) -> Any:
    """JSON-safe (NaN/inf become strings; numpy scalars become floats)."""
    if isinstance(v, dict):
        return {str(k): _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    if isinstance(v, bool) or v is None or isinstance(v, (str, int)):
        return v
    try:
        f = float(v)
    except (TypeError, ValueError):
        return str(v)
    return f if math.isfinite(f) else str(f)


def simulate(doc: TraceDoc, model: Model, query: str | None = None, render: bool = True,
             seed: int = 0, smap: Any = None, hit: int | None = None) -> tuple[dict, Any]:
    """Drive the racetrack to ``doc`` and rerun the monitor on its signals.

    The simulator produces the model signals its :class:`~movemo.sim.mapping.SignalMap`
    covers (``smap``, default :func:`~movemo.sim.mapping.signal_map` of the model);
    the others keep the trace's values and are listed as ``not_simulated``. ``hit``
    (the replay's first hit step) centres the window of frames kept for the GIF.

    Returns:
        (the ``sim`` section of replay.json, the :class:`~movemo.replay.sim.SimReplay`)
        or ``({"skipped": reason, ...}, None)`` where nothing can be driven: no model
        signal is a simulator quantity, or highway-env is not installed.
    """
    from movemo.sim.mapping import signal_map

    smap = smap if smap is not None else signal_map(model)
    if not model.signals:
        return {"skipped": f"model {model.name} has no signals: nothing for the simulator to show",
                "mapping": smap.to_json(), "not_simulated": []}, None
    if smap.empty:
        return {"skipped": (f"none of model {model.name}'s signals is a quantity the racetrack "
                            "simulator produces (trackPos, angle, speedX, damage, track, opp*, "
                            "steer, accel, brake); declare which is which under `simulator: "
                            "signals:` in the model (docs/replay.md) or with --sim-signal "
                            "NAME=QUANTITY"),
                "mapping": smap.to_json(), "not_simulated": list(smap.not_simulated)}, None
    try:
        import highway_env  # noqa: F401

        from movemo.replay.sim import MAX_FRAMES, MAX_SIM_STEPS, drive_to_trace, sim_trace_steps
    except ImportError as e:  # pragma: no cover - highway-env is an optional dependency
        return {"skipped": f"highway-env not installed: {e}", "mapping": smap.to_json(),
                "not_simulated": list(smap.not_simulated)}, None
    if len(doc.steps) > MAX_SIM_STEPS:
        return {"skipped": (f"the trace has {len(doc.steps):,} steps; the simulator drives at "
                            f"most {MAX_SIM_STEPS:,} (docs/replay.md)"),
                "mapping": smap.to_json(), "not_simulated": list(smap.not_simulated)}, None
    sim = drive_to_trace(doc, model, render=render, seed=seed, smap=smap,
                         frame_start=max(0, (hit or 1) - 1 - MAX_FRAMES // 2))
    sim_doc = TraceDoc(doc.model, doc.query, sim_trace_steps(doc, sim, model),
                       source=doc.source + " (simulator)")
    with warnings.catch_warnings(record=True) as caught:
        # The monitor warns when the simulator's values leave the model's ranges (a
        # trackPos of 5 for a model declaring [-2, 2]): facts of this replay, so they
        # go to the notes, not to stderr as Python warnings.
        warnings.simplefilter("always")
        on_sim = replay_trace(sim_doc, model, query, compare_float=False)  # the trace's own comparison is the one
    section = sim.to_json()
    section["notes"] += list(dict.fromkeys(f"monitor on the simulator's signals: {w.message}"
                                           for w in caught))[:12]
    section["replay"] = on_sim.to_json()
    section["shows_hit"] = on_sim.monitor_hit is not None
    section["locations_match"] = not any("location" in d for d in on_sim.disagreements)
    section["rewards_match"] = not any("reward" in d for d in on_sim.disagreements)
    section["all_signals_matched"] = not sim.unmatched and not sim.not_simulated
    return section, sim


def replay_to_dir(doc: TraceDoc | Any, model: Model, out_dir: str | Path,
                  query: str | None = None, sim: bool = True, render: bool = True,
                  seed: int = 0, trace_file: str | None = None, smap: Any = None,
                  region: str | None = None) -> ReplayReport:
    """Replay ``doc`` and write ``replay.json``, ``plot.png``, ``replay.gif``, ``strip.png``.

    Args:
        doc: a :class:`TraceDoc`, the verifier's ``Trace`` or a SPEC 5 dict.
        model: the model to replay on.
        out_dir: folder for the files (created).
        query: judge this query instead of the trace's.
        sim: also drive highway-env (skipped, with the reason, for models whose
            signals the racetrack adapter does not provide).
        render: write the GIF and the strip (needs ``sim``).
        seed: env reset seed.
        trace_file: where the trace came from (recorded in the JSON).
        smap: which model signal is which simulator quantity (default: the model's
            :func:`~movemo.sim.mapping.signal_map`).
        region: a violated ``A[]``'s region text (``QueryResult.region``), drawn on the
            plot; default: the trace document's own ``"region"``, if any.

    A lasso (``loop_start``) is checked as such (:func:`~movemo.replay.replay.replay_trace`);
    when its loop closes, the plot, the GIF and ``unrolled.json`` show the prefix and a
    few rounds of the loop (:func:`~movemo.replay.replay.shown_rounds`: at least 3, about
    12 steps of a short loop), re-run through the exact semantics, with the rounds marked. A loop
    that does not close is shown as the trace is, flagged.

    The plot and ``replay.json`` are written in every case; the GIF and the strip
    whenever the simulator could place anything (at least one model signal is a
    simulator quantity).
    """
    from movemo.replay.plot import draw_plot, plot_data

    if not isinstance(doc, TraceDoc):
        doc = as_trace_doc(doc, model)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    result = replay_trace(doc, model, query)
    # a lasso whose loop closes is shown as a few rounds of it (plot, GIF); the facts are the lasso's
    shown, shown_doc = result, doc
    if result.lasso is not None and result.lasso["closes"]:
        shown_doc = unroll_lasso(doc, model)
        shown = replay_trace(shown_doc, model, query)
    hit = shown.monitor_hit or shown.exact_hit
    sim_section: dict[str, Any] = {"skipped": "--no-sim"}
    sim_run = None
    if sim:
        sim_section, sim_run = simulate(shown_doc, model, query, render, seed, smap, hit)
    files: dict[str, str] = {}
    (out / "trace.json").write_text(json.dumps(doc.to_json(), indent=1))
    files["trace"] = str(out / "trace.json")
    if shown_doc is not doc:
        (out / "unrolled.json").write_text(json.dumps(shown_doc.to_json(), indent=1))
        files["unrolled"] = str(out / "unrolled.json")
    data = plot_data(model, shown.to_json(), sim_section if sim_run is not None else None,
                     lasso=result.lasso, region=_region_of(doc, region))
    files["plot"] = str(draw_plot(data, out / "plot.png",
                                  title=f"{model.name}: {result.query}" + _lasso_title(result.lasso, data.get("loop"))))
    if sim_run is not None and sim_run.frames:
        from movemo.replay.render import write_gif, write_strip

        hit = sim_section["replay"].get("monitor_hit") or shown.exact_hit
        first = sim_run.frame_start
        marked = [hit - 1 - first] if hit and 0 <= hit - 1 - first < len(sim_run.frames) else []
        simulated = [k for k, _ in sim_run.signal_map.pairs]
        captions = _captions(sim_section["replay"], model, simulated, data.get("loop"))
        captions = captions[first:first + len(sim_run.frames)]
        files["gif"] = str(write_gif(sim_run.frames, out / "replay.gif", float(model.dt), marked,
                                     captions=captions))
        files["strip"] = str(write_strip(sim_run.frames, out / "strip.png", marked))
    facts = _facts(model, doc, result, sim_section, data, files, trace_file)
    (out / "replay.json").write_text(json.dumps(_clean(facts), indent=1))
    files["json"] = str(out / "replay.json")
    facts["files"] = dict(files)
    return ReplayReport(out, result, sim_section if sim_run is not None else None, files, facts)


def _flat_value(signals: dict, key: str) -> float:
    if "[" in key and key not in signals:
        name, index = key[:-1].split("[")
        return float(signals[name][int(index)])
    return float(signals[key])


def _captions(sim_replay: dict, model: Model, simulated: list[str], loop: dict | None = None
              ) -> list[list[str]]:
    """Per frame: step, time, a few signals, the locations of the automata the query
    names, the monitor's combined reward and a hit mark (for a lasso: which round of
    the loop the frame is in)."""
    import re

    what = sim_replay["hit_meaning"].upper()
    query = sim_replay.get("query", "")
    named = [a.name for a in model.automata if re.search(rf"\b{re.escape(a.name)}\.", query)]
    keys: list[str] = [n for n in ("trackPos", "speedX", "angle", "damage") if n in simulated]
    keys += [n for n in simulated if n not in keys][:4 - len(keys)]
    out = []
    for s in sim_replay["steps"]:
        sig = s["signals"]
        shown = [f"{n}={_flat_value(sig, n):.6g}" for n in keys]
        mon = s["monitor"]
        lines = [f"k={s['k']}  t={s['k'] * float(model.dt):.1f} s  " + "  ".join(shown[:2]),
                 "  ".join(shown[2:]) + f"  reward={mon['rewards']['reward']:.3f}"
                 + (f"  {what}" if mon["hit"] else "")]
        if named:
            lines.append("  ".join(f"{a}.{mon['locations'][a]}" for a in named[:3]))
        if loop is not None:
            lines.append(_loop_caption(loop, s["k"]))
        out.append(lines)
    return out


def _loop_caption(loop: dict, k: int) -> str:
    start, length = loop["loop_start"], loop["loop_length"]
    if k < start:
        return "prefix"
    r, j = divmod(k - start, length)
    return f"loop round {r + 1}, step {j + 1}/{length}"


def _lasso_title(lasso: dict | None, loop: dict | None) -> str:
    if lasso is None:
        return ""
    k, n = lasso["loop_start"], lasso["loop_start"] + lasso["loop_length"] - 1
    if not lasso["closes"]:
        return f"\nlasso: steps {k}..{n} claimed to repeat, but the loop does NOT close: {lasso['problem']}"
    paid = "" if lasso["loop_reward"] is None else f"; loop reward {lasso['loop_reward']:.6g}"
    return f"\nlasso: steps {k}..{n} repeat for ever (shown: {len(loop['rounds']) if loop else 1} rounds){paid}"


def _region_of(doc: TraceDoc, region: Any) -> str | None:
    """The violating region to draw: given (the verifier's result), else the trace file's."""
    if region is None:
        region = doc.region
    if region is not None and not isinstance(region, str):
        from movemo.errors import TraceError

        raise TraceError(f"{doc.source}: \"region\" must be a string (the verifier's region text), "
                         f"got {type(region).__name__}")
    return region


def _facts(model, doc, result, sim_section, data, files, trace_file) -> dict:
    summary = {
        "query": result.query, "kind": result.kind, "status": result.status,
        "reproduced": result.reproduced, "message": result.message,
        "exact_hit": result.exact_hit, "float_hit": result.float_hit,
        "monitor_hit": result.monitor_hit, "monitor_kind": result.monitor_kind,
        "monitor_disagreements": len(result.disagreements), "steps": len(result.steps),
        "model_error": result.model_error, "error_step": result.error_step,
        "error_in": result.error_in,
        "lasso": result.lasso, "region": data.get("region"),
        "float_diff": _float_diff_summary(result),
    }
    if "skipped" in sim_section:
        summary["sim"] = {k: sim_section[k] for k in ("skipped", "not_simulated")
                          if k in sim_section}
    else:
        summary["sim"] = {
            "shows_hit": sim_section["shows_hit"],
            "hit_step": sim_section["replay"]["monitor_hit"],
            "all_signals_matched": sim_section["all_signals_matched"],
            "locations_match": sim_section["locations_match"],
            "rewards_match": sim_section["rewards_match"],
            "unmatched": sim_section["unmatched_summary"],
            "not_simulated": sim_section["not_simulated"],
            "mapping": sim_section["mapping"]["signals"],
        }
    return {"movemo_replay": REPLAY_FORMAT, "model": model.name, "model_file": model.source,
            "trace_file": trace_file or doc.source, "summary": summary,
            "replay": result.to_json(), "sim": sim_section, "plot": data,
            "files": {k: Path(v).name for k, v in files.items()}}


def _float_diff_summary(result: ReplayResult) -> dict | None:
    """Where the reals and float64 differ on the trace (:mod:`movemo.replay.float_diff`), in
    short: the steps are in ``replay.float_diff``."""
    fd = result.float_diff
    if fd is None:
        return None
    return {"none": fd.none, "checked": fd.checked, "differing": fd.differing, "first": fd.first,
            "steps": [s.k for s in fd.steps], "message": fd.message()}


def _verdict_text(r: Any) -> str:
    v = getattr(r, "verdict", None)
    return str(getattr(v, "value", v))


def replay_failed(results: Iterable[Any], model: Model, out_dir: str | Path,
                  sim: bool = True, render: bool = True) -> list[ReplayReport]:
    """Replay every ``violated`` / ``reachable`` query's trace into ``out_dir/<n>-<slug>/``.

    ``n`` is the query's position in ``results`` (1-based), ``slug`` a file-name form
    of its text. Results without a trace are skipped. Used by ``movemo verify --replay``.
    """
    reports = []
    for n, r in enumerate(results, 1):
        trace = getattr(r, "trace", None)
        if trace is None or _verdict_text(r) not in ("violated", "reachable"):
            continue
        query = getattr(r, "query", None)
        folder = Path(out_dir) / f"{n}-{slug(query or 'query')}"
        reports.append(replay_to_dir(as_trace_doc(trace, model), model, folder, query=query,
                                     sim=sim, render=render, region=getattr(r, "region", None)))
    return reports


def replay_traces(model: Model, paths: Iterable[str | Path], directory: str | Path,
                  sim: bool = True, render: bool = True, echo: bool = True) -> list[ReplayReport]:
    """Replay trace files into ``directory/<file stem>-<slug>/`` (``movemo verify --replay``).

    The verify command writes each trace as ``DIR/line<N>.json`` and calls this.
    With ``echo``, one summary line per trace goes to stderr (the command prints
    nothing else about the replay).
    """
    import sys

    from movemo.replay.traces import load_trace

    reports = []
    for path in paths:
        path = Path(path)
        doc = load_trace(path, model)
        folder = Path(directory) / f"{path.stem}-{slug(doc.query or 'query')}"
        rep = replay_to_dir(doc, model, folder, sim=sim, render=render, trace_file=str(path))
        reports.append(rep)
        if echo:
            s = rep.facts["summary"]
            sim_text = (f"simulator: skipped ({s['sim']['skipped']})" if "skipped" in s["sim"] else
                        f"simulator: {'shows it' if s['sim']['shows_hit'] else 'does NOT show it'}, "
                        f"{len(s['sim']['unmatched'])} signal(s) unmatched")
            print(f"replay {folder}: {s['status']} ({s['message']}); {sim_text}", file=sys.stderr)
    return reports
