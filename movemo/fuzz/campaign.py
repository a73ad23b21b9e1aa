"""Many cases in a row: the seeded runner behind ``benchmarks/fuzz.py`` and ``tests/fuzz``.

:func:`run_campaign` generates models from ``seed`` (model ``i`` from
``seed * 1_000_000 + i``), runs each through :func:`~movemo.fuzz.harness.run_case_isolated`
(or in-process), varies the expensive oracles by model index (the C path, the CLI,
``movemo replay`` with files and with the simulator are sampled), and folds the
outcomes into :class:`Tally`. :func:`summary` turns a tally into the JSON of
``benchmarks/results/fuzz.json``; new problem signatures are shrunk and written
as model files.
"""

from __future__ import annotations

import re
import statistics
import time
from collections import Counter
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path

from movemo.fuzz.generator import CI_CONFIG, GenConfig, ModelSpec, generate_model
from movemo.fuzz.harness import CaseOutcome, FuzzOptions, QueryOutcome, run_case, run_case_isolated, shrink, write_case

__all__ = ["Tally", "Sampling", "run_campaign", "summary", "unknown_rows", "is_model_error", "case_options",
           "shrink_problem", "slug", "CI_SEED",
           "CI_MODELS", "CI_CONFIG_SMALL", "CI_OPTIONS", "CI_SAMPLING", "ci_case_options"]


@dataclass(frozen=True)
class Sampling:
    """Every how many models the expensive oracles run (0: never)."""

    c_path: int = 5
    cli: int = 10
    replay_files: int = 10
    replay_sim: int = 50
    sanity: int = 1


def case_options(base: FuzzOptions, i: int, sampling: Sampling) -> FuzzOptions:
    """The options of model ``i``: the sampled oracles switched on where ``i`` hits."""
    def every(n: int) -> bool:
        return n > 0 and i % n == 0

    paths = base.monitor_paths + (("c",) if every(sampling.c_path) and "c" not in base.monitor_paths else ())
    return replace(base, monitor_paths=paths, cli=base.cli or every(sampling.cli),
                   replay_files=base.replay_files or every(sampling.replay_files),
                   replay_sim=base.replay_sim or every(sampling.replay_sim),
                   sanity=base.sanity and every(sampling.sanity))


@dataclass
class Tally:
    """Counts over many cases (see :func:`summary`).

    ``n`` holds the plain counts, one Counter rather than a field each: ``models``,
    ``rejected``, ``crashes``, ``hangs``, ``queries``, ``unknown_model_error`` (queries
    answered with a model error, SPEC 6 exit 2: not unknowns), ``unsound``,
    ``traces_checked``/``traces_bad``, ``replays``/``replays_bad``,
    ``monitor_models``/``monitor_bad``, ``cli_runs``/``cli_bad``, ``float_gap``,
    ``proved_checked``, ``cheap_unknown``, ``missed_model_errors``, ``broken_claims``,
    ``sanity_error_models``. The other fields count by class."""

    n: Counter = field(default_factory=Counter)
    rejections: Counter = field(default_factory=Counter)
    verdicts: Counter = field(default_factory=Counter)
    kinds: Counter = field(default_factory=Counter)      # "kind verdict" -> count
    unknown_reasons: Counter = field(default_factory=Counter)
    unknown_examples: dict = field(default_factory=dict)   # reason class -> [(seed, query)], a few
    uppaal: Counter = field(default_factory=Counter)
    model_seconds: list = field(default_factory=list)
    query_seconds: list = field(default_factory=list)
    problems: dict = field(default_factory=dict)   # signature -> {count, area, kind, seeds, detail}

    def add(self, o: CaseOutcome) -> list:
        """Fold one outcome in; returns the problems whose signature is new."""
        n = self.n
        n["models"] += 1
        self.model_seconds.append(o.seconds)
        if o.status == "rejected":
            n["rejected"] += 1
            self.rejections[_norm(o.message.split(": ", 1)[-1])] += 1
        n["crashes"] += o.status == "crash"
        n["hangs"] += o.status == "hang"
        if o.status == "ok":
            self._add_checks(o)
        for q in o.queries:
            self._add_query(o.seed, q)
        new = []
        for p in o.problems():
            entry = self.problems.get(p.signature)
            if entry is None:
                entry = self.problems[p.signature] = {"kind": p.kind, "area": p.area, "count": 0, "seeds": [],
                                                      "detail": p.detail[-1500:]}
                new.append(p)
            entry["count"] += 1
            if len(entry["seeds"]) < 10:
                entry["seeds"].append(o.seed)
        return new

    def _add_checks(self, o: CaseOutcome) -> None:
        """The model-wide oracles of an accepted model."""
        n = self.n
        n["monitor_models"] += 1
        n["monitor_bad"] += bool(o.monitor)
        self.uppaal[o.uppaal] += 1
        n["sanity_error_models"] += bool(o.sanity_errors)
        n["missed_model_errors"] += bool(o.missed_model_error)
        n["broken_claims"] += bool(o.broken_claim)
        if o.cli:
            n["cli_runs"] += 1
            n["cli_bad"] += bool(o.cli_problems)

    def _add_query(self, seed, q: QueryOutcome) -> None:
        n = self.n
        n["queries"] += 1
        # a query that reaches a model error is answered (SPEC 6: exit 2, with the run):
        # its own class, not an unknown
        model_error = is_model_error(q)
        self.verdicts["model error" if model_error else q.verdict] += 1
        self.query_seconds.append(q.seconds)
        if q.verdict == "unknown" and not model_error:
            self.unknown_reasons[_norm(q.reason)] += 1
            examples = self.unknown_examples.setdefault(_norm(q.reason), [])
            if len(examples) < 3:
                examples.append([seed, q.text])
        n["unknown_model_error"] += model_error
        n["unsound"] += bool(q.unsound)
        if q.verdict in ("violated", "reachable"):
            n["traces_checked"] += 1
            n["traces_bad"] += bool(q.trace_problems)
            n["replays"] += 1
            n["replays_bad"] += bool(q.replay_problems)
        self.kinds[f"{q.kind} {q.verdict}"] += 1
        if q.verdict in ("proved", "unreachable") and q.kind in ("A[]", "E<>"):
            n["proved_checked"] += 1
            n["float_gap"] += q.float_gap
        n["cheap_unknown"] += q.cheap_unknown


def is_model_error(q: QueryOutcome) -> bool:
    """A query answered with a model error (SPEC 6: exit 2, with the run): not an unknown."""
    return q.verdict == "unknown" and q.reason.startswith("model error")


def unknown_rows(o: CaseOutcome) -> list[dict]:
    """One row per ``unknown`` verdict of a case (model errors excepted): the seed that
    regenerates the model, the query and the reason, for ``unknowns.jsonl``."""
    return [{"seed": o.seed, "query": q.text, "kind": q.kind, "reason": q.reason, "class": _norm(q.reason),
             "seconds": round(q.seconds, 3), "cheap_answer": q.cheap_unknown}
            for q in o.queries if q.verdict == "unknown" and not is_model_error(q)]


def _norm(text: str) -> str:
    """A reason with its numbers and names blanked, for counting classes."""
    t = re.sub(r"'[^']*'|\"[^\"]*\"", "'…'", text or "")
    t = re.sub(r"\b[A-Za-z]\d+\b", "N", t)
    return re.sub(r"-?\d+(\.\d+)?(e-?\d+)?", "#", t)[:90]


def _pct(xs: list, q: float) -> float | None:
    if not xs:
        return None
    xs = sorted(xs)
    return round(xs[min(len(xs) - 1, int(q * len(xs)))], 4)


def summary(t: Tally) -> dict:
    """The counts of ``benchmarks/results/fuzz.json``."""
    n = t.n
    accepted = n["models"] - n["rejected"]
    unknown = t.verdicts.get("unknown", 0)
    return {
        "models": n["models"], "accepted": accepted, "rejected_by_check": n["rejected"],
        "rejection_rate": round(n["rejected"] / n["models"], 4) if n["models"] else None,
        "rejection_reasons": dict(t.rejections.most_common(12)),
        "queries": n["queries"], "verdicts": dict(t.verdicts), "verdicts_by_kind": dict(t.kinds),
        "crashes": n["crashes"], "hangs": n["hangs"],
        "crash_rate": round(n["crashes"] / accepted, 4) if accepted else None,
        "unsound_verdicts": n["unsound"], "proved_or_unreachable_checked": n["proved_checked"],
        "traces_checked": n["traces_checked"], "traces_not_replaying": n["traces_bad"],
        "replays": n["replays"], "replay_failures": n["replays_bad"],
        "monitor_models": n["monitor_models"], "monitor_mismatches": n["monitor_bad"],
        "uppaal": dict(t.uppaal), "uppaal_mismatches": t.uppaal.get("mismatch", 0) + t.uppaal.get("import-error", 0),
        "cli_runs": n["cli_runs"], "cli_problems": n["cli_bad"],
        "unknown_rate": round(unknown / n["queries"], 4) if n["queries"] else None,
        "unknown_reasons": dict(t.unknown_reasons.most_common(12)),
        "unknown_examples": {r: t.unknown_examples[r] for r, _n in t.unknown_reasons.most_common(12)},
        "model_error_queries": n["unknown_model_error"],
        "unknown_with_cheap_answer": n["cheap_unknown"],
        "float64_gap": n["float_gap"],
        "models_with_sanity_errors": n["sanity_error_models"],
        "missed_model_errors": n["missed_model_errors"],
        "unsound_sanity_claims": n["broken_claims"],
        "seconds_per_model": {"median": _pct(t.model_seconds, 0.5), "p90": _pct(t.model_seconds, 0.9),
                              "max": _pct(t.model_seconds, 1.0),
                              "mean": round(statistics.fmean(t.model_seconds), 4) if t.model_seconds else None},
        "seconds_per_query": {"median": _pct(t.query_seconds, 0.5), "p90": _pct(t.query_seconds, 0.9),
                              "max": _pct(t.query_seconds, 1.0)},
        "problems": t.problems,
    }


def shrink_problem(spec: ModelSpec, signature: str, options: FuzzOptions, out_dir: str | Path,
                   budget_s: float = 120.0, isolated: bool = True) -> Path:
    """Shrink ``spec`` while it shows ``signature``; write the result to ``out_dir``."""
    runner = run_case_isolated if isolated else run_case
    opts = replace(options, cli=options.cli and signature.startswith("cli"))

    def still(cand: ModelSpec) -> bool:
        o = runner(replace(cand, seed=spec.seed), opts, tag=f"shrink-{slug(signature)}")
        return any(p.signature == signature for p in o.problems())

    small = shrink(spec, still, budget_s=budget_s)
    d = Path(out_dir) / slug(signature)
    write_case(small, d)
    return d


def slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "-", text).strip("-")[:80] or "problem"


def run_campaign(seed: int, n_models: int | None = None, minutes: float | None = None,
                 options: FuzzOptions | None = None, config: GenConfig = CI_CONFIG,
                 sampling: Sampling = Sampling(), isolated: bool = True, jobs: int = 1,
                 on_new: Callable | None = None, on_case: Callable | None = None) -> Tally:
    """Run models ``0 ..`` from ``seed`` until ``n_models`` are done or ``minutes`` pass.

    ``on_new(spec, problem, options)`` is called for each problem with a new signature
    (to shrink and report it); ``on_case(i, outcome)`` after every case.
    """
    options = options if options is not None else FuzzOptions()
    tally = Tally()
    t_end = None if minutes is None else time.monotonic() + 60 * minutes
    runner = run_case_isolated if isolated else run_case

    def one(i: int):
        spec = generate_model(seed * 1_000_000 + i, config)
        opts = case_options(options, i, sampling)
        return i, spec, opts, runner(spec, opts, tag=f"s{seed}-{i}")

    def more(i: int) -> bool:
        return (n_models is None or i < n_models) and (t_end is None or time.monotonic() < t_end)

    if jobs <= 1:
        i = 0
        while more(i):
            _, spec, opts, outcome = one(i)
            _fold(tally, i, spec, opts, outcome, on_new, on_case)
            i += 1
        return tally
    with ThreadPoolExecutor(jobs) as pool:
        i = 0
        futures: list[Future] = []
        while more(i) or futures:
            while more(i) and len(futures) < jobs:
                futures.append(pool.submit(one, i))
                i += 1
            j, spec, opts, outcome = futures.pop(0).result()
            _fold(tally, j, spec, opts, outcome, on_new, on_case)
    return tally


def _fold(tally: Tally, i: int, spec: ModelSpec, opts: FuzzOptions, outcome: CaseOutcome, on_new, on_case):
    for p in tally.add(outcome):
        if on_new is not None:
            on_new(spec, p, opts)
    if on_case is not None:
        on_case(i, outcome)


#: The CI-sized run of ``tests/fuzz`` (small models, cheap oracles, the expensive
#: ones sampled): at least 200 models in well under a minute on two idle cores.
CI_SEED = 11
CI_MODELS = 200
CI_CONFIG_SMALL = GenConfig(max_automata=2, max_locations=3, max_edges=4, max_depth=2, max_queries=2)
CI_OPTIONS = FuzzOptions(depth=4, timeout=2.0, search_runs=8, search_steps=150, float_search=False,
                         monitor_runs=2, monitor_depth=6, monitor_paths=("scalar",), uppaal=False,
                         replay=False)
CI_SAMPLING = Sampling(c_path=0, cli=0, replay_files=0, replay_sim=0, sanity=4)


def ci_case_options(i: int) -> FuzzOptions:
    """Model ``i`` of the CI run: the sampled oracles (vector path, UPPAAL, replay) by index.

    UPPAAL's round trip (about 0.2 s a model, the dearest oracle after verify) runs on
    every eighth model: 25 of the 200."""
    o = case_options(CI_OPTIONS, i, CI_SAMPLING)
    return replace(o, monitor_paths=o.monitor_paths + (("vector",) if i % 3 == 1 else ()),
                   uppaal=i % 8 == 2, replay=i % 5 == 3, float_search=i % 6 == 5)
