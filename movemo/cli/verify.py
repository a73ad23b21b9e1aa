"""``movemo verify MODEL PROPS``: prove or refute every query; exit status per SPEC 6.

Exit status: 0 every query satisfied (proved / reachable); 1 at least one violated /
unreachable; 3 none of those but at least one unknown; 2 bad input (the model or the
property file is wrong, or a sanity check found an error in the model, e.g. a
division by zero in a reachable step); 130 / 143 interrupted by SIGINT / SIGTERM
(the queries answered so far are printed, the others are ``unknown (interrupted)``).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import click

from movemo.cli import fail_on_input_errors

_STYLE = {"proved": "green", "reachable": "green", "violated": "bold red", "unreachable": "bold red",
          "unknown": "yellow"}


def exit_code(results, findings=()) -> int:
    """SPEC 6 exit status of a list of QueryResult (and sanity findings); with
    ``--semantics both`` a query counts with both its verdicts (the worse decides)."""
    results = [x for r in results for x in (r, getattr(r, "reals", None)) if x is not None]
    if any(f.severity == "error" for f in findings):
        return 2
    if any(getattr(r, "model_error", None) for r in results):  # a query ran into a division by zero
        return 2
    if any(r.verdict.failed for r in results):
        return 1
    if any(r.verdict.value == "unknown" for r in results):
        return 3
    return 0


def to_json(model, results, findings=None) -> dict:
    out = {"model": model.name, "results": [r.to_json() for r in results]}
    if findings is not None:
        out["sanity"] = [f.to_json() for f in findings]
    return out


def _fmt(v, full: bool = False) -> str:
    """A value for the table: 6 digits, or with ``full`` (float64 traces, whose values
    are float64 numbers) the shortest decimal that is exactly that float64."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, tuple):
        return "[" + ", ".join(_fmt(x, full) for x in v) + "]"
    try:
        f = float(v)
    except OverflowError:  # an exact value beyond float64 (exp(1000) over the reals)
        return f"{'-' if v < 0 else ''}2**{abs(int(v)).bit_length() - 1}"
    return repr(f) if full else f"{f:.6g}"


def print_trace(console, trace, title: str, full: bool = False) -> None:
    """A per-step table: one row per signal / location / variable / clock / reward."""
    from rich.table import Table
    from rich.text import Text

    console.print(title, soft_wrap=True)
    t = Table(box=None, pad_edge=False, show_edge=False)
    t.add_column("", style="dim")
    t.add_column("name")
    for s in trace.steps:
        t.add_column(f"k={s.k}", justify="right")
    parts = [("signal", "signals"), ("location", "locations"), ("variable", "variables"), ("clock", "clocks"),
             ("reward", "rewards")]
    for label, attr in parts:
        names = [n for n, _ in trace.steps[0].pairs(attr)]
        for n in names:
            row: list[str] = []
            for s in trace.steps:
                v = dict(s.pairs(attr)).get(n)
                row.append(str(v) if attr == "locations" else ("" if v is None else _fmt(v, full)))
            # Text cells: names and numbers are not console markup, so skip parsing them as markup
            t.add_row(Text(label), Text(n), *(Text(x) for x in row))
    console.print(t)


def print_results(model, results, findings, seconds: float, out=None) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console(file=out or sys.stdout, highlight=False, width=max(100, Console().width))
    tab = Table(title=f"{model.name}: {len(results)} queries", title_justify="left")
    tab.add_column("line", justify="right")
    tab.add_column("query", overflow="fold")
    tab.add_column("verdict")
    tab.add_column("engine")
    tab.add_column("time [s]", justify="right")
    for r in results:
        verdict = r.verdict.value + (f" ({r.reason})" if r.reason else "")
        reals = getattr(r, "reals", None)
        if reals is not None:  # --semantics both: the float64 verdict, the reals one beside it
            verdict = f"float64: {verdict} | reals: {reals.verdict.value}" + (" [differs]" if r.differs else "")
        if getattr(r, "value", None) is not None:  # sup / inf (SPEC 4)
            verdict += f": {_fmt(r.value)}" + ("" if r.attained else " (not attained)")
        if getattr(r, "region", None):
            verdict += " " + r.region.removeprefix("violated ")
        tab.add_row(str(r.line), r.query, f"[{_STYLE[r.verdict.value]}]{verdict}[/]", r.engine, f"{r.seconds:.3f}")
    console.print(tab)
    counts: dict[str, int] = {}
    for r in results:
        counts[r.verdict.value] = counts.get(r.verdict.value, 0) + 1
    semantics = {getattr(r, "semantics", "reals") for r in results}
    both = any(getattr(r, "reals", None) is not None for r in results)
    label = "both semantics (verdicts: float64)" if both else "/".join(sorted(semantics)) or "reals"
    differ = sum(1 for r in results if getattr(r, "differs", False))
    console.print(", ".join(f"{n} {v}" for v, n in counts.items()) + f" in {seconds:.2f} s ({label})"
                  + (f"; {differ} differ between reals and float64" if both else ""))
    for r in results:
        if r.trace is not None:
            kind = "counterexample" if r.verdict.value == "violated" else "witness"
            loop = getattr(r.trace, "loop_start", None)
            if loop is not None:
                kind = f"lasso {kind} (steps {loop}..{len(r.trace.steps)} repeat for ever)"
            full = getattr(r, "semantics", "reals") == "float64"
            print_trace(console, r.trace, f"\n{kind} for line {r.line}: {r.query}" + (" (float64)" if full else ""),
                        full)
            if getattr(r, "region", None):
                console.print(f"region (the last step's signals, the rest as above): {r.region}", soft_wrap=True)
            if getattr(r.trace, "exists", None) is not None:
                console.print(f"the {'violation' if r.verdict.value == 'violated' else 'witness'} is "
                              f"{r.trace.exists.text()}", soft_wrap=True)
    if findings:
        console.print("\nsanity checks:")
        for f in findings:
            style = {"error": "bold red", "warning": "yellow"}.get(f.severity, "dim")
            console.print(f"[{style}]{f.severity}[/]: {f.message}", soft_wrap=True)


def _report(model, results, findings, sanity: bool, as_json: bool, seconds: float) -> None:
    if as_json:
        click.echo(json.dumps(to_json(model, results, findings if sanity else None), indent=2))
    else:
        print_results(model, results, findings, seconds)


def _replay(model, results, directory: str) -> None:
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    paths = []
    for r in results:
        if r.trace is not None:
            p = d / f"line{r.line}.json"
            doc = r.trace.to_json()
            if getattr(r, "region", None):  # the replay plot draws it
                doc["region"] = r.region
            p.write_text(json.dumps(doc, indent=1), encoding="utf-8")
            paths.append(p)
    from movemo.replay import replay_traces

    replay_traces(model, paths, d)


@click.command()
@click.argument("model", type=click.Path(dir_okay=False))
@click.argument("props", type=click.Path(dir_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Print the results as JSON (SPEC section 6).")
@click.option("--depth", default=30, show_default=True, type=click.IntRange(1), help="BMC depth bound [steps].")
@click.option("--timeout", default=30.0, show_default=True, type=click.FloatRange(min=0.001),
              help="Per-query time limit [s] (the query's worker is killed).")
@click.option("--deadline", default=None, type=click.FloatRange(min=0.001),
              help="Overall time limit [s] once the files are read (lemmas, sanity checks, queries).")
@click.option("--jobs", default=2, show_default=True, type=click.IntRange(1), help="Worker processes.")
@click.option("--engine", default="auto", show_default=True,
              type=click.Choice(["auto", "bmc", "kind", "pdr", "grid"]), help="Which engines to use.")
@click.option("--step", "grid_step", default=None, type=float, help="Grid step (with --engine grid).")
@click.option("--seed", default=0, show_default=True, type=int, help="Z3 random seed.")
@click.option("--semantics", default="reals", show_default=True, type=click.Choice(["reals", "float64", "both"]),
              help="Decide the queries over the reals, for the float64 monitor, or both (docs/verify.md).")
@click.option("--no-sanity", is_flag=True, help="Skip the built-in sanity checks.")
@click.option("--replay", "replay_dir", default=None, type=click.Path(file_okay=False),
              help="Write the traces to DIR and replay them (movemo.replay).")
@fail_on_input_errors
def verify(model, props, as_json, depth, timeout, deadline, jobs, engine, grid_step, seed, semantics, no_sanity,
           replay_dir):
    """Prove or refute every query of PROPS on MODEL with Z3."""
    from movemo import load_model, load_properties
    from movemo.verify import VerifyOptions, verify_properties
    from movemo.verify.runner import Interrupted

    t0 = time.monotonic()
    m = load_model(model)
    ps = load_properties(props, m)
    opts = VerifyOptions(depth=depth, timeout=timeout, deadline=deadline, jobs=jobs, engine=engine, seed=seed,
                         grid_step=grid_step, semantics=semantics)
    findings: list = []
    sanity = not no_sanity and engine != "grid"
    try:
        results = verify_properties(m, ps, opts, sanity=sanity, sanity_out=findings)
    except Interrupted as e:  # Ctrl-C / SIGTERM: what was answered, then exit 130 / 143 (movemo.cli.main)
        _report(m, e.results, findings, sanity, as_json, time.monotonic() - t0)
        raise
    _report(m, results, findings, sanity, as_json, time.monotonic() - t0)
    if replay_dir:
        _replay(m, results, replay_dir)
    sys.exit(exit_code(results, findings))
