"""``movemo replay TRACE --model MODEL -o DIR``: replay a counterexample or witness.

Exit status: 0 the trace's violation/witness reproduces in float64 (the monitor's
arithmetic); 1 it does not (not reproduced, or only over the reals: the float gap);
2 bad input (``file:line:col: message``), or the model is undefined at a step of the
trace (a reachable division by zero: a model error, as for ``movemo verify``; the
defined steps are replayed and written first, the located error goes to stderr).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from movemo.cli import fail_on_input_errors


def print_report(facts: dict, out=None) -> None:
    """A short human summary of ``replay.json``'s facts (rich tables)."""
    from rich.console import Console
    from rich.table import Table

    console = Console(file=out or sys.stdout, highlight=False, soft_wrap=True)
    s = facts["summary"]
    what = facts["replay"].get("hit_meaning") or ("violation" if s["kind"] == "A[]" else "witness")
    console.print(f"[bold]{facts['model']}[/bold]: {s['query']}")
    if s.get("model_error"):
        query = s.get("error_in") == "query"
        console.print(f"[red]the {'query' if query else 'model'} is undefined at step "
                      f"{s['error_step']}[/red] "
                      + (f"(the model is defined there; the {s['steps']} step(s) before it replayed)" if query
                         else f"({s['steps']} defined step(s) replayed)"))
    t = Table(title=f"{what} over {s['steps']} steps", title_justify="left", box=None)
    for col in ("execution", f"{what} at step", "note"):
        t.add_column(col)
    t.add_row("reals (exact)", _k(s["exact_hit"]), "reference semantics, rationals")
    t.add_row("float64", _k(s["float_hit"]), "reference semantics, the monitor's arithmetic")
    t.add_row("monitor", _k(s["monitor_hit"]), s["monitor_kind"])
    sim = s["sim"]
    if "skipped" in sim:
        t.add_row("simulator", "-", f"skipped: {sim['skipped']}")
    else:
        match = "all signals matched" if sim["all_signals_matched"] else (
            f"{len(sim['unmatched'])} signal(s) not matched"
            + (f", {len(sim['not_simulated'])} not simulated (from the trace)"
               if sim.get("not_simulated") else ""))
        t.add_row("simulator", _k(sim["hit_step"]),
                  f"monitor on highway-env's signals; {match}; locations "
                  f"{'match' if sim['locations_match'] else 'DIFFER'}, rewards "
                  f"{'match' if sim['rewards_match'] else 'DIFFER'}")
    console.print(t)
    style = "green" if s["reproduced"] else "red"
    console.print(f"[{style}]{s['status']}[/{style}]: {s['message']}")
    _print_lasso(console, s.get("lasso"), facts["files"])
    from movemo.replay.float_diff import print_table

    print_table(console, facts["replay"].get("float_diff"))
    if s.get("region"):
        console.print(f"region (the last step's signals, the rest as in the trace): {s['region']['text']}")
    if s["monitor_disagreements"]:
        console.print(f"[red]{s['monitor_disagreements']} disagreement(s) with the trace[/red]:")
        for d in facts["replay"]["disagreements"][:10]:
            console.print(f"  {d}")
    if "skipped" not in sim:
        shown = (f"still shows the {what} (step {sim['hit_step']})" if sim["shows_hit"]
                 else f"does NOT show the {what}")
        console.print(f"simulator: the monitor on highway-env's signals {shown}")
        sim_dis = facts["sim"]["replay"]["disagreements"]
        for d in sim_dis[:6]:
            console.print(f"  simulator vs trace, {d}")
        if len(sim_dis) > 6:
            console.print(f"  ... {len(sim_dis) - 6} more in replay.json")
        _print_sim(console, facts["sim"])
    console.print("files: " + ", ".join(facts["files"].values()))


def _print_lasso(console, lasso: dict | None, files: dict) -> None:
    """The loop of a lasso: where it is, whether it closes, its reward, the monitor's rounds."""
    if not lasso:
        return
    k, n = lasso["loop_start"], lasso["loop_start"] + lasso["loop_length"] - 1
    if not lasso["closes"]:
        console.print(f"[red]lasso: steps {k}..{n} do NOT loop[/red]: {lasso['problem']}")
        return
    mon = ("repeats it" if lasso["monitor_repeats"] else f"does NOT repeat it ({lasso['monitor_difference']})")
    paid = (f"combined reward over the loop {lasso['loop_reward']:.6g}" if lasso["loop_reward"] is not None else
            f"the reward does not repeat with it ({lasso['reward_problem']})")
    console.print(f"lasso: steps {k}..{n} repeat for ever (checked exactly); {paid}; "
                  f"the monitor {mon} over {lasso['monitor_rounds']} more round(s)"
                  + (f"; plot and GIF show it unrolled ({files['unrolled']})" if "unrolled" in files else ""))


def _print_sim(console, sim: dict) -> None:
    from rich.table import Table

    mapping = (sim.get("mapping") or {}).get("signals", {})
    used = {q.split("[")[0] for q in mapping.values()}
    tol = Table(title="simulator tolerances (|achieved - target|)", title_justify="left", box=None)
    for col in ("quantity", "model signal", "tolerance", "how"):
        tol.add_column(col)
    for name, v in sim["tolerances"].items():
        if name in used:
            mine = [k for k, q in mapping.items() if q.split("[")[0] == name]
            tol.add_row(name, _keys(mine), f"{v:g}", sim["tolerance_notes"].get(name, ""))
    console.print(tol)
    if sim.get("not_simulated"):
        console.print("not simulated (replayed from the trace): " + _keys(sim["not_simulated"]))
    if sim["unmatched_summary"]:
        um = Table(title="signals the track could not show", title_justify="left", box=None)
        for col in ("signal", "steps", "max residual", "tolerance"):
            um.add_column(col)
        for name, u in sim["unmatched_summary"].items():
            um.add_row(name, ", ".join(map(str, u["steps"][:8])) + (" ..." if len(u["steps"]) > 8 else ""),
                       f"{u['max_residual']:.4g}", f"{u['tolerance']:g}")
        console.print(um)
    for note in sim.get("notes", []):
        console.print(f"note: {note}")


def _keys(keys: list[str], limit: int = 6) -> str:
    """``track[0..18]``-style short form of flat signal keys."""
    names: dict[str, int] = {}
    for k in keys:
        base = k.split("[")[0]
        names[base] = names.get(base, 0) + 1
    parts = [n if c == 1 and n in keys else f"{n}[{c} elements]" for n, c in names.items()]
    return ", ".join(parts[:limit]) + (f" (+{len(parts) - limit} more)" if len(parts) > limit else "")


def _k(v) -> str:
    return "-" if v is None else str(v)


@click.command()
@click.argument("trace", type=click.Path(dir_okay=False))
@click.option("--model", "model_path", required=True, type=click.Path(dir_okay=False),
              help="The model file to replay on.")
@click.option("-o", "--out", "out_dir", type=click.Path(file_okay=False), default=None,
              help="Folder for replay.json, plot.png, replay.gif, strip.png (default replay-<trace>).")
@click.option("--query", default=None, help="Judge this query instead of the trace's own.")
@click.option("--no-sim", is_flag=True, help="Do not drive highway-env (no GIF, no strip).")
@click.option("--no-render", is_flag=True, help="Drive highway-env but render no frames.")
@click.option("--seed", default=0, show_default=True, help="Env reset seed.")
@click.option("--sim-signal", "sim_signals", multiple=True, metavar="NAME=QUANTITY",
              help="Model signal NAME is the simulator's QUANTITY (trackPos, track[9], ...; "
                   "none: not simulated); wins over the model's `simulator: signals:`.")
@click.option("--save-case", "case_name", default=None,
              help="Also save the trace as a regression case tests/cases/NAME.json.")
@click.option("--cases-dir", default="tests/cases", show_default=True, type=click.Path(file_okay=False))
@click.option("--description", default=None, help="What the saved case's bug is (default: the replay's message).")
@click.option("--json", "as_json", is_flag=True, help="Print replay.json's summary as JSON.")
@fail_on_input_errors
def replay(trace, model_path, out_dir, query, no_sim, no_render, seed, sim_signals, case_name,
           cases_dir, description, as_json):
    """Replay TRACE (SPEC 5 JSON) through the semantics, the monitor and highway-env."""
    from movemo.lang.loader import load_model
    from movemo.replay.run import replay_to_dir
    from movemo.replay.traces import load_trace
    from movemo.sim.mapping import parse_declarations, signal_map

    model = load_model(model_path)
    smap = signal_map(model, parse_declarations(sim_signals))  # bad declarations: exit 2
    doc = load_trace(trace, model)
    out_dir = out_dir or f"replay-{Path(trace).stem}"
    report = replay_to_dir(doc, model, out_dir, query=query, sim=not no_sim,
                           render=not no_render, seed=seed, trace_file=trace, smap=smap)
    facts = report.facts
    if case_name:
        from movemo.replay.cases import save_case

        path = save_case(case_name, doc.to_json(), model_path, report.replay.query, cases_dir,
                         description=description or report.replay.message)
        facts["case"] = str(path)
    if as_json:
        click.echo(json.dumps({"summary": facts["summary"], "files": facts["files"],
                               **({"case": facts["case"]} if "case" in facts else {})}, indent=1))
    else:
        print_report(facts)
        if "case" in facts:
            click.echo(f"saved case {facts['case']}")
    if report.replay.model_error:
        click.echo(report.replay.model_error, err=True)
        sys.exit(2)
    sys.exit(0 if report.reproduced else 1)
