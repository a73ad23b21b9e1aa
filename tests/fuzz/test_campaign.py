"""The campaign's bookkeeping: the JSON's keys, every unknown listed, the preloaded imports."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from movemo.fuzz.campaign import Tally, summary, unknown_rows
from movemo.fuzz.harness import CaseOutcome, QueryOutcome

ROOT = Path(__file__).resolve().parents[2]

#: the keys of benchmarks/results/fuzz.json that summary() writes (the file's readers rely on them)
SUMMARY_KEYS = {
    "models", "accepted", "rejected_by_check", "rejection_rate", "rejection_reasons", "queries", "verdicts",
    "verdicts_by_kind", "crashes", "hangs", "crash_rate", "unsound_verdicts", "proved_or_unreachable_checked",
    "traces_checked", "traces_not_replaying", "replays", "replay_failures", "monitor_models",
    "monitor_mismatches", "uppaal", "uppaal_mismatches", "cli_runs", "cli_problems", "unknown_rate",
    "unknown_reasons", "unknown_examples", "model_error_queries", "unknown_with_cheap_answer", "float64_gap",
    "models_with_sanity_errors", "missed_model_errors", "unsound_sanity_claims", "seconds_per_model",
    "seconds_per_query", "problems"}

QUERIES = (QueryOutcome("A[] x < 1", "A[]", "unknown", "timeout (2 s)", "bmc", 2.0, cheap_unknown=True),
           QueryOutcome("sup: reward", "sup", "unknown", "model error: m.yaml:3:4: division by zero", "-", 0.1),
           QueryOutcome("E<> x > 3", "E<>", "reachable", "", "bmc", 0.2, replay_problems=("differs",)),
           QueryOutcome("A[] x < 2", "A[]", "proved", "", "k-induction", 0.1, unsound="counterexample at step 2",
                        float_gap=True))


def _tally() -> Tally:
    t = Tally()
    t.add(CaseOutcome(seed=7, status="ok", queries=QUERIES, monitor=("bits differ",), uppaal="ok", seconds=1.0))
    t.add(CaseOutcome(seed=8, status="rejected", message="m.yaml:1:2: bad range", seconds=0.1))
    t.add(CaseOutcome(seed=9, status="crash", stage="verify", message="Traceback\nKeyError: 'x'", seconds=0.3))
    return t


def test_summary_keeps_its_keys_and_counts():
    s = summary(_tally())
    assert set(s) == SUMMARY_KEYS
    assert (s["models"], s["accepted"], s["rejected_by_check"], s["crashes"], s["queries"]) == (3, 2, 1, 1, 4)
    assert s["verdicts"] == {"unknown": 1, "model error": 1, "reachable": 1, "proved": 1}
    assert (s["unsound_verdicts"], s["float64_gap"], s["proved_or_unreachable_checked"]) == (1, 1, 1)
    assert (s["traces_checked"], s["replays"], s["replay_failures"], s["traces_not_replaying"]) == (1, 1, 1, 0)
    assert (s["monitor_models"], s["monitor_mismatches"], s["model_error_queries"]) == (1, 1, 1)
    assert s["unknown_with_cheap_answer"] == 1 and s["unknown_rate"] == 0.25
    assert s["unknown_examples"] == {"timeout (# s)": [[7, "A[] x < 1"]]}
    assert s["uppaal"] == {"ok": 1} and s["cli_runs"] == 0
    assert {p["kind"] for p in s["problems"].values()} >= {"unsound", "replay", "monitor", "crash"}


def test_unknown_rows_list_every_unknown_but_model_errors():
    o = CaseOutcome(seed=7, status="ok", queries=QUERIES + (QUERIES[0],))
    rows = unknown_rows(o)
    assert [(r["seed"], r["query"], r["reason"]) for r in rows] == [(7, "A[] x < 1", "timeout (2 s)")] * 2
    assert rows[0]["class"] == "timeout (# s)" and rows[0]["cheap_answer"] is True
    json.dumps(rows)   # one JSON line each in unknowns.jsonl
    assert unknown_rows(CaseOutcome(seed=1, status="crash")) == []


def test_preload_imports_what_a_case_loads():
    """A case run after preload() imports no module of movemo (nor z3, numpy, sympy) of its own:
    a forked case inherits them instead of importing them again."""
    code = """
import sys
from dataclasses import replace
from movemo.fuzz.campaign import CI_CONFIG_SMALL, CI_SEED, ci_case_options
from movemo.fuzz.generator import generate_model
from movemo.fuzz.harness import preload, run_case
preload()
before = set(sys.modules)
i = 2   # UPPAAL's round trip runs on this one, the monitor's scalar path on all
opts = replace(ci_case_options(i), replay=True, sanity=True, monitor_paths=("scalar", "vector"), timeout=5.0)
o = run_case(generate_model(CI_SEED * 1_000_000 + i, CI_CONFIG_SMALL), opts, tag="preload-test")
assert o.status == "ok" and o.uppaal != "skipped", (o.status, o.uppaal, o.message[-500:])
new = sorted(m for m in set(sys.modules) - before if m.split(".")[0] in ("movemo", "z3", "numpy", "sympy"))
print(new)
"""
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120,
                       check=False)
    assert p.returncode == 0, p.stderr[-2000:]
    assert p.stdout.strip().splitlines()[-1] == "[]", p.stdout
