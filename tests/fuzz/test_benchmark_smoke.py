"""benchmarks/fuzz.py runs with a tiny budget and writes every figure the issue asks for."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

KEYS = ("models", "queries", "rejection_rate", "verdicts", "crashes", "unsound_verdicts", "traces_not_replaying",
        "monitor_mismatches", "uppaal_mismatches", "replay_failures", "unknown_rate", "unknown_reasons",
        "seconds_per_model", "seconds_per_query", "float64_gap", "command", "machine", "versions", "git",
        "problems")


def test_fuzz_benchmark_smoke(tmp_path):
    spec = importlib.util.spec_from_file_location("fuzz_bench", ROOT / "benchmarks" / "fuzz.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = tmp_path / "fuzz.json"
    assert mod.main(["--quick", "--models", "3", "--minutes", "3", "--seed", "5", "--no-shrink",
                     "--out", str(out), "--findings", str(tmp_path / "findings")]) == 0
    doc = json.loads(out.read_text())
    assert [k for k in KEYS if k not in doc] == []
    assert doc["models"] == 3 and doc["machine"]["nproc"] >= 1
    # the load while it ran (a shared machine makes the wall-clock limits tighter)
    load = doc["machine"]["load_1min"]
    assert load["n"] >= 1 and load["min"] <= load["median"] <= load["max"]
    assert set(doc["seconds_per_model"]) >= {"median", "p90", "max"}
    assert sum(doc["verdicts"].values()) == doc["queries"]
    la = doc["load_average"]
    assert set(la) == {"start", "end", "max"} and la["max"] >= max(la["start"], la["end"])
    # every unknown verdict has its line in the findings directory (the JSON keeps a few per class)
    rows = [json.loads(l) for l in (tmp_path / "findings" / "unknowns.jsonl").read_text().splitlines()]
    assert len(rows) == doc["verdicts"].get("unknown", 0)
    assert all({"seed", "query", "reason"} <= set(r) for r in rows)
