"""One generated model through the pipeline and the oracles, classified (issue 11, items 2, 3).

:func:`run_case` loads the model's YAML like a user's file (``movemo check``),
verifies its queries through the library (:func:`movemo.verify.verify_properties`,
with the sanity checks), checks every verdict with :mod:`movemo.fuzz.oracles`,
compares the monitor paths and the UPPAAL round trip with the float64 reference,
replays every trace, and optionally runs ``movemo verify --json`` as a subprocess
(exit status, JSON, no traceback, the same verdicts). The :class:`CaseOutcome` is
plain data; :meth:`CaseOutcome.problems` lists what is wrong, each with an area
(``verify``, ``replay``, ``lang``, ``monitor``, ``uppaal``) and a signature that
groups instances of one bug.

:func:`run_case_isolated` runs a case in a forked child with a hard time limit (a
hang or a dead process is a problem too). :func:`shrink` greedily simplifies a
:class:`~movemo.fuzz.generator.ModelSpec` while a predicate (usually "shows the same
problem signature") still holds.
"""

from __future__ import annotations

import contextlib
import json
import multiprocessing as mp
import os
import re
import subprocess
import sys
import time
import traceback
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from movemo.fuzz.generator import BOOL, INT, AutomatonSpec, EdgeSpec, G, LocationSpec, ModelSpec, leaf

__all__ = ["FuzzOptions", "QueryOutcome", "CaseOutcome", "Problem", "run_case", "run_case_isolated",
           "shrink", "write_case", "preload"]

LOCATED = re.compile(r"^.+:\d+:\d+: \S")


@dataclass(frozen=True)
class FuzzOptions:
    """What a case runs, and how hard the oracles try."""

    depth: int = 10                  # BMC depth given to verify, and the oracle's longest run
    timeout: float = 3.0             # verify's per-query limit [s]
    verify: bool = True              # run the verifier at all (off: only the other oracles)
    sanity: bool = True              # verify with the built-in sanity checks
    search_runs: int = 60            # oracle (a): runs per proved/unreachable query
    search_steps: int = 3000         # and at most this many steps in all
    float_search: bool = True        # the float64 gap search on proved/unreachable queries
    monitor_runs: int = 3            # oracle (c): runs of monitor_depth steps
    monitor_depth: int = 12
    monitor_paths: tuple[str, ...] = ("scalar", "vector")
    uppaal: bool = True              # oracle (d)
    replay: bool = True              # oracle (e): movemo.replay.replay_trace on every trace
    replay_files: bool = False       # ... and replay_to_dir without the simulator
    replay_sim: bool = False         # ... and with the simulator (slow)
    cli: bool = False                # also `movemo verify --json` as a subprocess
    workdir: str = "/tmp/movemo-fuzz"
    case_timeout: float = 180.0      # run_case_isolated's hard limit [s]


@dataclass(frozen=True)
class QueryOutcome:
    text: str
    kind: str
    verdict: str
    reason: str
    engine: str
    seconds: float
    unsound: str = ""                 # a run of the exact semantics refuting the verdict
    float_gap: bool = False           # proved over the reals, refuted in float64
    cheap_unknown: bool = False       # unknown, but the simulation found the answer
    trace_problems: tuple[str, ...] = ()
    replay_problems: tuple[str, ...] = ()
    model_error: tuple = ()           # (error, step, signals): the search reached a division by zero


@dataclass(frozen=True)
class Problem:
    """Something wrong: ``kind`` (crash, unsound, trace, replay, monitor, uppaal, cli,
    missed-model-error, unlocated-error, hang), ``area`` and a grouping ``signature``."""

    kind: str
    area: str
    signature: str
    detail: str


@dataclass(frozen=True)
class CaseOutcome:
    """Everything one case found (plain data: crosses process boundaries)."""

    seed: object
    status: str                               # ok | rejected | crash | hang
    stage: str = ""                           # the stage that ended it (crash, rejection)
    message: str = ""                         # rejection message or traceback
    queries: tuple[QueryOutcome, ...] = ()
    sanity_errors: tuple[str, ...] = ()
    missed_model_error: str = ""              # a reachable division by zero no check reported
    broken_claim: str = ""                    # a sanity check's proved range/bound that a run breaks
    error_traces: tuple[str, ...] = ()        # sanity model-error runs that do not reach the error
    monitor: tuple[str, ...] = ()
    uppaal: str = "skipped"
    uppaal_details: tuple[str, ...] = ()
    cli: tuple[tuple[str, object], ...] = ()
    cli_problems: tuple[str, ...] = ()
    seconds: float = 0.0
    stage_seconds: tuple[tuple[str, float], ...] = ()

    def problems(self) -> list[Problem]:
        out = []
        if self.status == "crash":
            out.append(Problem("crash", _AREA.get(self.stage, self.stage), _crash_signature(self.stage, self.message),
                               self.message))
        if self.status == "hang":
            out.append(Problem("hang", "verify", f"hang:{self.stage}", self.message))
        if self.status == "rejected" and not LOCATED.match(self.message):
            out.append(Problem("unlocated-error", "lang", "unlocated-error", self.message))
        for q in self.queries:
            if q.unsound:
                out.append(Problem("unsound", "verify", f"unsound:{q.kind}:{q.verdict}", f"{q.text}: {q.unsound}"))
            if q.trace_problems:
                out.append(Problem("trace", "verify", f"trace:{_first_words(q.trace_problems[0])}",
                                   f"{q.text}: {q.trace_problems}"))
            if q.replay_problems:
                out.append(Problem("replay", "replay", f"replay:{_first_words(q.replay_problems[0])}",
                                   f"{q.text}: {q.replay_problems}"))
        for t in self.error_traces:
            out.append(Problem("trace", "verify", f"trace:sanity:{_first_words(t.split(': ')[-1], 3)}", t))
        if self.broken_claim:
            out.append(Problem("unsound", "verify", f"unsound:sanity:{_first_words(self.broken_claim, 2)}",
                               self.broken_claim))
        if self.missed_model_error:
            out.append(Problem("missed-model-error", "verify", "missed-model-error", self.missed_model_error))
        if self.monitor:
            out.append(Problem("monitor", "monitor", f"monitor:{_first_words(self.monitor[0], 3)}",
                               "; ".join(self.monitor[:4])))
        if self.uppaal in ("mismatch", "import-error"):
            first = self.uppaal_details[0]
            what = _first_words(first.split(": ", 1)[1], 1) if self.uppaal == "mismatch" and ": " in first \
                else _first_words(first.split(": ", 1)[-1], 4)
            out.append(Problem("uppaal", "uppaal", f"uppaal:{self.uppaal}:{what}",
                               "; ".join(self.uppaal_details[:4])))
        for p in self.cli_problems:
            out.append(Problem("cli", "verify", f"cli:{_first_words(p, 3)}", p))
        return out


_AREA = {"load": "lang", "properties": "lang", "verify": "verify", "search": "fuzz", "trace": "verify",
         "monitor": "monitor", "uppaal": "uppaal", "replay": "replay", "cli": "verify", "generate": "fuzz"}


def _first_words(text: str, n: int = 2) -> str:
    words = re.sub(r"(?<![A-Za-z_])-?\d[\d.]*(?:[eE][-+]?\d+)?", "#",
                   re.sub(r"'[^']*'|\"[^\"]*\"", "'…'", text)).split()
    return " ".join(words[:n])


def _crash_signature(stage: str, tb: str) -> str:
    """stage, exception type and the innermost movemo frame of a traceback."""
    frames = re.findall(r'File "([^"]*movemo/[^"]*)", line \d+, in (\w+)', tb)
    exc = [l for l in tb.strip().splitlines() if re.match(r"^[A-Za-z_.]+(Error|Exception|Warning)\b", l)]
    last = exc[-1].split(":")[0] if exc else tb.strip().splitlines()[-1][:40] if tb.strip() else "?"
    where = f"{Path(frames[-1][0]).name}:{frames[-1][1]}" if frames else "?"
    # the message's first words, where they are words (InternalError says what went wrong)
    words = _first_words(exc[-1].split(":", 1)[1], 4) if exc and ":" in exc[-1] else ""
    words = words if last.endswith("InternalError") else ""
    return f"crash:{stage}:{last.rsplit('.', 1)[-1]}:{where}" + (f":{words}" if words else "")


# ---------------------------------------------------------------- one case
class _Stage(Exception):
    def __init__(self, stage: str, tb: str):
        super().__init__(stage)
        self.stage, self.tb = stage, tb


def write_case(spec: ModelSpec, directory: str | Path) -> tuple[Path, Path]:
    """Write the model and its properties (``model.yaml``, ``model.q``) to ``directory``."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    (d / "model.yaml").write_text(spec.yaml(), encoding="utf-8")
    (d / "model.q").write_text(spec.properties(), encoding="utf-8")
    return d / "model.yaml", d / "model.q"


def run_case(spec: ModelSpec, options: FuzzOptions = FuzzOptions(), tag: str | None = None) -> CaseOutcome:
    """Load, verify and check one generated model; never raises (crashes are outcomes)."""
    from movemo.errors import MovemoError
    from movemo.lang.loader import loads_model
    from movemo.lang.properties import loads_properties

    t0 = time.monotonic()
    times: dict[str, float] = {}
    tag = tag or f"seed{spec.seed}"
    model_file = f"{options.workdir}/{tag}/model.yaml"

    def timed(stage, fn, *a, **kw):
        t = time.monotonic()
        _note_stage(stage)
        try:
            return fn(*a, **kw)
        except _Stage:
            raise
        except MovemoError:
            if stage in ("load", "properties", "verify"):
                raise   # bad input, or a located model error: the caller decides
            raise _Stage(stage, traceback.format_exc()) from None  # an oracle refusing a valid model
        except BaseException:  # noqa: BLE001 - every escaping exception is a finding
            raise _Stage(stage, traceback.format_exc()) from None
        finally:
            times[stage] = times.get(stage, 0.0) + time.monotonic() - t

    base = dict(seed=spec.seed)
    try:
        try:
            model = timed("load", loads_model, spec.yaml(), model_file)
            props = timed("properties", loads_properties, spec.properties(), model, model_file[:-5] + ".q")
        except MovemoError as e:
            return CaseOutcome(status="rejected", stage="load", message=str(e),
                               seconds=time.monotonic() - t0, stage_seconds=tuple(times.items()), **base)
        try:
            return _checked_case(spec, model, props, options, tag, timed, t0, times)
        except _Stage:
            raise
        except MovemoError as e:   # a located error where none belongs (after loading)
            raise _Stage("verify", f"MovemoError escaped: {e}\n{traceback.format_exc()}") from None
        except BaseException:  # noqa: BLE001 - the harness' own bug: still an outcome
            raise _Stage("harness", traceback.format_exc()) from None
    except _Stage as s:
        return CaseOutcome(status="crash", stage=s.stage, message=s.tb, seconds=time.monotonic() - t0,
                           stage_seconds=tuple(times.items()), **base)


def _checked_case(spec, model, props, options: FuzzOptions, tag, timed, t0, times) -> CaseOutcome:
    from movemo.errors import MovemoError
    from movemo.fuzz import oracles
    from movemo.verify import VerifyOptions, verify_properties

    vopts = VerifyOptions(depth=options.depth, timeout=options.timeout, jobs=1)
    findings: list = []
    try:
        results = timed("verify", verify_properties, model, props, vopts, sanity=options.sanity,
                        sanity_out=findings) if options.verify else None
    except MovemoError as e:
        # a located model error found while verifying (e.g. a reachable division by zero)
        if not LOCATED.match(str(e)):
            raise _Stage("verify", f"MovemoError without a location: {e}") from None
        results = None
        findings = []
    errors = tuple(f"{f.kind}: {f.message}" for f in findings if f.severity == "error")
    error_traces = tuple(_sanity_error_traces(model, findings, timed))
    queries = []
    for p, r in zip(props, results or ()):
        queries.append(_check_query(model, p, r, options, tag, timed))
    missed, claim = "", ""
    if results is not None and options.sanity:
        missed = _missed_model_error(model, findings, queries, options, tag, timed)
        broken = timed("search", oracles.refute_claims, model, oracles.sanity_claims(model, findings),
                       options.depth, max(4, options.search_runs // 2), seed=_seed(tag + ":claims"),
                       max_steps=options.search_steps // 2)
        if broken is not None:
            claim = f"{broken[0]}: broken at step {broken[1].hit} over the reals, signals {broken[1].to_json()}"
    runs = timed("search", oracles.random_runs, model, options.monitor_runs, options.monitor_depth,
                 seed=_seed(tag)) if (options.monitor_paths or options.uppaal) else []
    mon = tuple(timed("monitor", oracles.monitor_mismatches, model, runs, options.monitor_paths)) \
        if options.monitor_paths else ()
    up, up_details = ("skipped", [])
    if options.uppaal:
        up, up_details = timed("uppaal", oracles.uppaal_mismatches, model, props, runs)
    cli, cli_problems = ((), ())
    if options.cli:
        cli, cli_problems = timed("cli", _cli_check, spec, options, tag, results, model, props)
    return CaseOutcome(seed=spec.seed, status="ok", queries=tuple(queries), sanity_errors=errors,
                       missed_model_error=missed, broken_claim=claim, error_traces=error_traces, monitor=mon,
                       uppaal=up, uppaal_details=tuple(up_details),
                       cli=cli, cli_problems=cli_problems, seconds=time.monotonic() - t0,
                       stage_seconds=tuple(times.items()))


def _sanity_error_traces(model, findings, timed):
    """Problems of the runs the sanity checks give with a division-by-zero error."""
    from movemo.fuzz import oracles

    for f in findings:
        data = dict(getattr(f, "data", ()) or ())
        if f.severity == "error" and f.kind == "division-by-zero" and data.get("trace"):
            for b in timed("trace", oracles.check_error_trace, model, data["trace"]):
                yield f"sanity {f.message}: {b}"


#: the depth up to which the sanity checks search for a reachable division by zero
SANITY_DEPTH = 10


def _missed_model_error(model, findings, queries, options: FuzzOptions, tag, timed) -> str:
    """A division by zero (or sqrt of a negative number) the exact semantics reaches but
    the sanity checks did not report: as an error, or at all (a claim that it cannot
    happen), or only as a warning although it is reached within their search depth."""
    from movemo.fuzz import oracles

    res = timed("search", oracles.search, model, _TRUE_BODY(model), "A[]", options.depth, 10,
                seed=_seed(tag), max_steps=400)
    found = None
    if res.model_error is not None:
        found = (res.model_error[0], res.model_error[1].hit, res.model_error[1].to_json())
    for q in queries:
        if q.model_error and (found is None or q.model_error[1] < found[1]):
            found = q.model_error
    if found is None:
        return ""
    div = [f for f in findings if f.kind in ("division-by-zero", "exp-overflow") or "division" in f.kind
           or "sqrt" in f.kind]
    if any(f.severity == "error" for f in div):
        return ""
    what, k, signals = found
    if not div:
        return (f"the reference semantics raises {what} at step {k} (signals {signals}); the sanity checks "
                f"report nothing about it")
    if k <= SANITY_DEPTH:
        return (f"the reference semantics raises {what} at step {k} (signals {signals}); the sanity checks "
                f"only warn: {div[0].message}")
    return ""


def _seed(text: str) -> int:
    return zlib.crc32(text.encode())


def _TRUE_BODY(model):
    from movemo.lang.expr import BoolLit

    return BoolLit(True, ty=BOOL)


def _check_query(model, prop, r, options: FuzzOptions, tag, timed) -> QueryOutcome:
    from movemo.fuzz import oracles

    v = r.verdict.value
    out = dict(text=prop.text, kind=prop.kind, verdict=v, reason=r.reason or "", engine=r.engine,
               seconds=r.seconds)
    rj = timed("verify", r.to_json)    # the JSON of SPEC 6 (what --json prints) must be writable
    seed = _seed(f"{tag}:{prop.text}")
    if prop.kind in ("sup", "inf"):
        return QueryOutcome(**out, **_check_bound(model, prop, r, options, seed, timed))
    if prop.kind not in ("A[]", "E<>"):   # liveness: the lasso of a violated / reachable answer
        if v in ("violated", "reachable") and "trace" in rj:
            out["trace_problems"] = tuple(timed("trace", oracles.check_lasso_json, model, prop, rj))
        return QueryOutcome(**out)
    if v in ("proved", "unreachable", "unknown") and not rj.get("model_error"):
        if (v == "proved") != (prop.kind == "A[]") and v != "unknown":
            out["trace_problems"] = (f"verdict {v} for a {prop.kind} query",)
        budget = options.search_steps if v != "unknown" else options.search_steps // 3
        res = timed("search", oracles.search, model, prop.body, prop.kind, options.depth, options.search_runs,
                    seed=seed, max_steps=budget)
        if res.model_error is not None:
            out["model_error"] = (res.model_error[0], res.model_error[1].hit, res.model_error[1].to_json())
        if res.hit is not None:
            if v == "unknown":
                out["cheap_unknown"] = True
            else:
                out["unsound"] = (f"{'counterexample' if prop.kind == 'A[]' else 'witness'} at step "
                                  f"{res.hit.hit} over the reals: signals {res.hit.to_json()}")
        elif v != "unknown" and options.float_search:
            fres = timed("search", oracles.search, model, prop.body, prop.kind, options.depth,
                         options.search_runs, seed=seed, exact=False, max_steps=budget)
            out["float_gap"] = fres.hit is not None
    if "error_trace" in rj:
        bad = timed("trace", oracles.check_error_trace, model, rj["error_trace"], prop.body)
        out["trace_problems"] = tuple(f"model-error trace: {b}" for b in bad)
    if v in ("violated", "reachable"):
        out["trace_problems"] = tuple(timed("trace", oracles.check_trace_json, model, prop, rj))
        if options.replay and "trace" in rj:
            d = f"{options.workdir}/{tag}/replay-line{prop.line}" if options.replay_files or options.replay_sim \
                else None
            out["replay_problems"] = tuple(timed("replay", oracles.replay_problems, model, rj["trace"], d,
                                                 options.replay_sim))
    return QueryOutcome(**out)


def _check_bound(model, prop, r, options: FuzzOptions, seed: int, timed) -> dict:
    """``sup``/``inf``: no run goes beyond the value; an attained value has a trace reaching it."""
    from movemo.fuzz import oracles

    if r.verdict.value == "unreachable":  # φ holds at no reachable step: a run reaching it refutes that
        res = timed("search", oracles.search, model, prop.body, "E<>", options.depth, options.search_runs,
                    seed=seed, max_steps=options.search_steps)
        if res.hit is not None:
            return {"unsound": f"{prop.kind}{{φ}} unreachable, but φ holds at step {res.hit.hit}: "
                               f"signals {res.hit.to_json()}"}
        return {}
    bracket = getattr(r, "bracket", None)
    if r.verdict.value == "proved" and bracket is not None:
        return _check_bracket(model, prop, r, bracket, options, seed, timed)
    pump = getattr(r, "unbounded", None)
    if r.verdict.value == "proved" and pump is not None:  # sup = +inf: no bound a run could refute
        if r.trace is None:
            return {"trace_problems": ("sup/inf unbounded without a trace",)}
        return {"trace_problems": tuple(timed("trace", oracles.check_unbounded_trace, model, prop,
                                              r.trace.to_json(), pump.to_json()))}
    if r.verdict.value != "proved" or r.value is None:
        return {}
    out: dict[str, Any] = {}
    claim = oracles.bound_claim(prop, r.value, bool(r.attained))
    res = timed("search", oracles.search, model, claim, "A[]", options.depth, options.search_runs,
                seed=seed, max_steps=options.search_steps)
    if res.hit is not None:
        out["unsound"] = (f"{prop.kind} = {float(r.value)!r} ({'attained' if r.attained else 'not attained'}), "
                          f"but a run goes beyond it at step {res.hit.hit}: signals {res.hit.to_json()}")
    if r.attained:
        if r.trace is None:
            out["trace_problems"] = ("attained without a trace",)
        else:
            bad = timed("trace", oracles.check_bound_trace, model, prop, r.value, r.trace.to_json())
            out["trace_problems"] = tuple(bad)
    return out


def _check_bracket(model, prop, r, bracket, options: FuzzOptions, seed: int, timed) -> dict:
    """``sup in [lo, hi]`` (an answer, counted ``proved``): narrow and ordered, no run goes
    beyond the proved end (sup: ``hi``; inf: ``lo``; a run that does is unsound), and the
    trace (required) reaches the other end. Neither end is claimed to be the value."""
    from movemo.fuzz import oracles

    lo, hi = bracket
    problems = oracles.bracket_problems(prop, lo, hi)
    out: dict[str, Any] = {}
    proved = hi if prop.kind == "sup" else lo
    res = timed("search", oracles.search, model, oracles.bound_claim(prop, proved, True), "A[]", options.depth,
                options.search_runs, seed=seed, max_steps=options.search_steps)
    if res.hit is not None:
        out["unsound"] = (f"{prop.kind} in [{float(lo)!r}, {float(hi)!r}], but a run goes beyond "
                          f"{float(proved)!r} at step {res.hit.hit}: signals {res.hit.to_json()}")
    if r.trace is None:
        problems.append("bracket without a trace")
    else:
        problems += timed("trace", oracles.check_bracket_trace, model, prop, lo, hi, r.trace.to_json())
    if problems:
        out["trace_problems"] = tuple(problems)
    return out


# ---------------------------------------------------------------- the command line
def expected_exit(doc: dict) -> int:
    """The exit status SPEC 6 gives ``movemo verify --json``'s document: 2 for a sanity
    error or a query's model error (a division by zero it ran into), else 1 for a failed
    query, 3 for an unknown one, 0."""
    results = doc.get("results", [])
    if any(f.get("severity") == "error" for f in doc.get("sanity", [])) or any(r.get("model_error") for r in results):
        return 2
    verdicts = [r["verdict"] for r in results]
    return 1 if any(v in ("violated", "unreachable") for v in verdicts) else 3 if "unknown" in verdicts else 0


def _cli_check(spec: ModelSpec, options: FuzzOptions, tag: str, results, model, props) -> tuple[tuple, tuple]:
    """``movemo verify --json`` in a subprocess: exit status, JSON, no traceback, no
    verdict that contradicts the library's, and every trace in the JSON replays."""
    from movemo.fuzz.oracles import check_trace_json

    m, q = write_case(spec, f"{options.workdir}/{tag}")
    cmd = [sys.executable, "-m", "movemo", "verify", str(m), str(q), "--json", "--jobs", "1",
           "--timeout", str(options.timeout), "--depth", str(options.depth)]
    if not options.sanity:
        cmd.append("--no-sanity")
    limit = 60 + 3 * options.timeout * (len(spec.queries) + 2)
    # the command must run this very movemo (a frozen copy's, not an installed one)
    root = str(Path(__file__).resolve().parents[2])
    path = os.pathsep.join(p for p in (root, os.environ.get("PYTHONPATH", "")) if p)
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=limit, check=False,
                           env={**os.environ, "PYTHONHASHSEED": "0", "PYTHONPATH": path})
    except subprocess.TimeoutExpired:
        return (("rc", None),), (f"movemo verify did not finish in {limit:.0f} s",)
    problems = []
    if "Traceback" in p.stderr or "Traceback" in p.stdout:
        last = p.stderr.strip().splitlines()[-1] if p.stderr.strip() else ""
        problems.append(f"traceback (exit {p.returncode}): {last}")
    if p.returncode not in (0, 1, 2, 3):
        problems.append(f"exit status {p.returncode}")
    doc = None
    if p.returncode in (0, 1, 3) or (p.returncode == 2 and p.stdout.strip().startswith("{")):
        try:
            doc = json.loads(p.stdout)
        except json.JSONDecodeError as e:
            problems.append(f"exit {p.returncode} but stdout is not JSON: {e}")
    elif p.returncode == 2 and not any(LOCATED.match(l) for l in p.stderr.splitlines()):
        problems.append(f"exit 2 without a file:line:col message: {p.stderr.strip()[:200]}")
    if doc is not None:
        verdicts = [r["verdict"] for r in doc.get("results", [])]
        want = expected_exit(doc)
        if want != p.returncode:
            problems.append(f"exit status {p.returncode}, but the JSON says {want}")
        if results is not None:
            for lib, got in zip(results, verdicts):
                a = lib.verdict.value
                if {a, got} in ({"proved", "violated"}, {"reachable", "unreachable"}):
                    problems.append(f"the library says {a}, the command {got} ({lib.query})")
        for prop, rj in zip(props, doc.get("results", [])):
            if rj.get("verdict") in ("violated", "reachable") and prop.kind in ("A[]", "E<>"):
                bad = check_trace_json(model, prop, rj)
                if bad:
                    problems.append(f"trace in the JSON does not replay ({prop.text}): {bad[:2]}")
    return (("rc", p.returncode), ("seconds", None)), tuple(problems)


# ---------------------------------------------------------------- isolation
#: what a case imports lazily: loaded once in the parent, every forked case inherits it
#: (without it each case paid the imports again: z3, numpy, the monitor, UPPAAL, replay,
#: and sympy through the region repair; about 2 s a case on the CI corpus, most of its time).
#: The simulator and the plots (``replay_files``/``replay_sim``, a sample of long runs) are
#: left out: they import highway-env and matplotlib, seconds that a CI run never needs.
PRELOAD = ("numpy", "z3", "movemo.lang.properties", "movemo.fuzz.oracles", "movemo.monitor", "movemo.replay",
           "movemo.uppaal.exporter", "movemo.uppaal.importer", "movemo.verify", "movemo.verify.sanity",
           "movemo.verify.region", "movemo.verify.float_error", "movemo.verify.witness", "movemo.verify.liveness",
           "movemo.verify.bounds", "movemo.verify.compose", "movemo.verify.simulate")


def preload() -> None:
    """Import :data:`PRELOAD` (idempotent), so that forked cases start at once."""
    import importlib

    for name in PRELOAD:
        importlib.import_module(name)


#: in a case process of :func:`run_case_isolated`: shared memory that holds the stage it is in
_STAGE_BOARD: dict[str, Any] = {"board": None}
_STAGE_BYTES = 64


def _note_stage(stage: str) -> None:
    """Tell the parent which stage runs now (a hang is then reported with its stage)."""
    board = _STAGE_BOARD["board"]
    if board is not None:
        board.value = stage.encode("ascii", "replace")[:_STAGE_BYTES - 1]


def _child(conn, spec, options, tag, board=None):
    _STAGE_BOARD["board"] = board
    try:
        conn.send(run_case(spec, options, tag))
    except BaseException:  # noqa: BLE001 - any crash of the case is the finding: report it to the parent
        conn.send(CaseOutcome(seed=spec.seed, status="crash", stage="harness", message=traceback.format_exc()))


def run_case_isolated(spec: ModelSpec, options: FuzzOptions = FuzzOptions(), tag: str | None = None
                      ) -> CaseOutcome:
    """:func:`run_case` in a forked child killed after ``options.case_timeout`` seconds.

    A case that runs past it is a ``hang`` whose stage is the one it was in then
    (``verify``, ``search``, ``uppaal``, ...: signature ``hang:<stage>``), so that a
    hang is found where it is, not only that there is one."""
    preload()
    ctx = mp.get_context("fork")
    a, b = ctx.Pipe(duplex=False)
    board = ctx.Array("c", _STAGE_BYTES, lock=False)
    p = ctx.Process(target=_child, args=(b, spec, options, tag, board))
    t0 = time.monotonic()
    p.start()
    b.close()
    out = None
    try:
        if a.poll(options.case_timeout):
            try:
                out = a.recv()
            except EOFError:
                out = None
        if out is None:
            where = board.value.decode("ascii", "replace")
            stage = (where or "timeout") if p.is_alive() else f"exit {p.exitcode}"
            out = CaseOutcome(seed=spec.seed, status="hang", stage=stage,
                              message=f"the case process {'ran past' if p.is_alive() else 'died before'} "
                                      f"{options.case_timeout:g} s" + (f" (in stage {where})" if where else ""),
                              seconds=time.monotonic() - t0)
    finally:
        if p.is_alive():
            if p.pid is not None:
                _kill_tree(p.pid)
            p.kill()
        p.join()
        a.close()
    return out


def _kill_tree(pid: int) -> None:
    """Kill the children of a case process (verify workers), found through /proc.

    Only below a case process of ours: never init's tree, nor this process' own."""
    if pid <= 1 or pid == os.getpid():
        return
    try:
        for d in os.listdir("/proc"):
            if d.isdigit():
                try:
                    with open(f"/proc/{d}/stat") as f:
                        ppid = int(f.read().rsplit(")", 1)[1].split()[1])
                except (OSError, ValueError, IndexError):
                    continue
                if ppid == pid:
                    _kill_tree(int(d))
                    with contextlib.suppress(OSError):
                        os.kill(int(d), 9)
    except OSError:
        pass


# ---------------------------------------------------------------- shrinking
def _simpler(e: G) -> Iterator[G]:
    """Smaller expressions of the same type: a literal, then each child of that type."""
    lit = {BOOL: ("true", "false"), INT: ("0", "1")}.get(e.ty, ("0", "1"))
    for t in lit:
        if e.text() != t:
            yield leaf(e.ty, t)
    for k in e.kids:
        if k.ty == e.ty or (e.ty != BOOL and k.ty != BOOL and e.ty != INT):
            yield k
    for i, k in enumerate(e.kids):
        for s in _simpler(k):
            if s.size() < k.size():
                yield G(e.ty, e.form, e.kids[:i] + (s,) + e.kids[i + 1:])
                break


def _without(t: tuple, i: int) -> tuple:
    return t[:i] + t[i + 1:]


def _candidates(s: ModelSpec) -> Iterator[ModelSpec]:
    """One-step simplifications, the biggest cuts first."""
    for i in range(len(s.queries)):
        if len(s.queries) > 1:
            yield replace(s, queries=_without(s.queries, i))
    for i in range(len(s.automata)):
        if len(s.automata) > 1:
            yield replace(s, automata=_without(s.automata, i))
    for i, a in enumerate(s.automata):
        for j in range(len(a.edges)):
            yield _set_auto(s, i, replace(a, edges=_without(a.edges, j)))
        for j, l in enumerate(a.locations):
            if len(a.locations) > 1 and l.name != a.initial:
                yield _set_auto(s, i, replace(a, locations=_without(a.locations, j)))
    if s.reward[0] != "sum":
        yield replace(s, reward=("sum",))
    for i in range(len(s.assume)):
        yield replace(s, assume=_without(s.assume, i))
    for name, t in (("functions", s.functions), ("constants", s.constants), ("variables", s.variables),
                    ("clocks", s.clocks), ("signals", s.signals)):
        for i in range(len(t)):
            if name != "signals" or len(t) > 1:
                yield replace(s, **{name: _without(t, i)})  # type: ignore[arg-type]  # the field named by name
    if s.dt is not None:
        yield replace(s, dt=None)
    for i, a in enumerate(s.automata):
        for j, e in enumerate(a.edges):
            for u in range(len(e.do)):
                yield _set_edge(s, i, j, replace(e, do=_without(e.do, u)))
            if e.when is not None:
                yield _set_edge(s, i, j, replace(e, when=None))
        for j, l in enumerate(a.locations):
            if l.invariant is not None:
                yield _set_loc(s, i, j, replace(l, invariant=None))
    yield from _expression_edits(s)


def _set_auto(s: ModelSpec, i: int, a: AutomatonSpec) -> ModelSpec:
    return replace(s, automata=s.automata[:i] + (a,) + s.automata[i + 1:])


def _set_edge(s: ModelSpec, i: int, j: int, e: EdgeSpec) -> ModelSpec:
    a = s.automata[i]
    return _set_auto(s, i, replace(a, edges=a.edges[:j] + (e,) + a.edges[j + 1:]))


def _set_loc(s: ModelSpec, i: int, j: int, l: LocationSpec) -> ModelSpec:
    a = s.automata[i]
    return _set_auto(s, i, replace(a, locations=a.locations[:j] + (l,) + a.locations[j + 1:]))


def _expression_edits(s: ModelSpec) -> Iterator[ModelSpec]:
    for i, q in enumerate(s.queries):
        for e in _simpler(q.body):
            yield replace(s, queries=s.queries[:i] + (replace(q, body=e),) + s.queries[i + 1:])
        for e in _simpler(q.target) if q.target is not None else ():
            yield replace(s, queries=s.queries[:i] + (replace(q, target=e),) + s.queries[i + 1:])
    for i, a in enumerate(s.automata):
        for j, l in enumerate(a.locations):
            for attr in ("reward", "invariant"):
                g = getattr(l, attr)
                if g is not None:
                    for e in _simpler(g):
                        yield _set_loc(s, i, j, replace(l, **{attr: e}))  # type: ignore[arg-type]  # named field
        for j, ed in enumerate(a.edges):
            if ed.when is not None:
                for e in _simpler(ed.when):
                    yield _set_edge(s, i, j, replace(ed, when=e))
            for u, (t, x) in enumerate(ed.do):
                for e in _simpler(x):
                    yield _set_edge(s, i, j, replace(ed, do=ed.do[:u] + ((t, e),) + ed.do[u + 1:]))
    if s.reward[0] == "expr":
        for e in _simpler(s.reward[1]):
            yield replace(s, reward=("expr", e))
    for i, (h, b) in enumerate(s.functions):
        for e in _simpler(b):
            yield replace(s, functions=s.functions[:i] + ((h, e),) + s.functions[i + 1:])
    for i, g in enumerate(s.assume):
        for e in _simpler(g):
            yield replace(s, assume=s.assume[:i] + (e,) + s.assume[i + 1:])


def shrink(spec: ModelSpec, still_fails: Callable[[ModelSpec], bool], budget_s: float = 120.0,
           max_tries: int = 400) -> ModelSpec:
    """The smallest spec found (greedy, first improvement) for which ``still_fails`` holds."""
    t_end = time.monotonic() + budget_s
    tries = 0
    best = spec
    improved = True
    while improved and time.monotonic() < t_end and tries < max_tries:
        improved = False
        for cand in _candidates(best):
            if time.monotonic() >= t_end or tries >= max_tries:
                break
            if cand.size() >= best.size() and cand.yaml() == best.yaml() and cand.properties() == best.properties():
                continue
            tries += 1
            if still_fails(cand):
                best = cand
                improved = True
                break
    return best
