"""``verify_properties(phases=...)``: where a run's time goes, without changing the run.

The benchmark (``benchmarks/verify.py --only torcs-phases``) reads these phases; the
checks here are that every phase is there, that the parts fit inside the wholes they
belong to (no time counted twice on one clock), and that asking for them changes no
verdict (on generated models beside the shipped one).
"""

from __future__ import annotations

import importlib.util
import json
import sys
import time
from pathlib import Path

from hypothesis import HealthCheck, given, settings

from movemo.errors import MovemoError
from movemo.fuzz.generator import model_specs
from movemo.lang.loader import load_model, loads_model
from movemo.lang.properties import loads_properties
from movemo.verify import VerifyOptions, verify_properties
from movemo.verify.runner import run_tasks

ROOT = Path(__file__).resolve().parents[2]
BENCH = ROOT / "benchmarks" / "verify.py"
LIBRARY_PHASES = {"lemma_candidates", "lemma_terms", "houdini", "lemmas", "cones", "workers", "worker_start",
                  "sanity_rewards", "sanity_structure", "queries", "total"}


def _nap(task):
    time.sleep(0.05)
    return task


def test_run_tasks_reports_each_task_time_in_its_worker():
    took: dict = {}
    res = run_tasks([0, 1, 2], _nap, lambda t: 60.0, 2, None, lambda t, why: None, seconds=took)
    assert res == {0: 0, 1: 1, 2: 2}
    assert set(took) == {0, 1, 2, "worker_start"}
    assert all(took[t] >= 0.05 for t in (0, 1, 2))  # each slept that long in its worker
    assert took["worker_start"] >= 0.0


def test_phases_of_a_torcs_run_fit_in_its_total():
    m = load_model(ROOT / "models" / "torcs.yaml")
    props = loads_properties("A[] TrackPos.CenterRoad imply TrackPos.reward > 0.2\nE<> Speed.Curve\n", m)
    phases: dict = {}
    res = verify_properties(m, props, VerifyOptions(jobs=2), phases=phases)
    assert [r.verdict.value for r in res] == ["proved", "reachable"]
    assert set(phases) == LIBRARY_PHASES
    assert all(v >= 0.0 for v in phases.values())
    assert phases["sanity_rewards"] == phases["sanity_structure"] == 0.0  # not asked for
    assert phases["queries"] > 0.0
    assert phases["lemma_candidates"] + phases["houdini"] <= phases["lemmas"]
    assert phases["lemmas"] + phases["cones"] + phases["workers"] <= phases["total"]
    assert phases["worker_start"] <= phases["workers"]
    assert phases["queries"] <= 2 * phases["workers"]  # two workers: at most twice the wall time


@settings(max_examples=6, deadline=None, derandomize=True, database=None,
          suppress_health_check=list(HealthCheck))
@given(spec=model_specs())
def test_asking_for_phases_changes_no_verdict(spec):
    try:
        m = loads_model(spec.yaml(), "fuzz.yaml")
        props = loads_properties("".join(q.text() + "\n" for q in spec.queries[:3]), m, "fuzz.q")
    except MovemoError:
        return
    opts = VerifyOptions(depth=4, timeout=20.0, jobs=1)
    plain = verify_properties(m, props, opts)
    phases: dict = {}
    timed = verify_properties(m, props, opts, phases=phases)
    assert [r.verdict for r in timed] == [r.verdict for r in plain]
    # which trace search finds a witness first (BMC or the simulation, which share the
    # query's time in slices) is a matter of timing; every other engine must be the same
    same = {"simulation": "trace search", "bmc": "trace search"}
    assert [same.get(r.engine, r.engine) for r in timed] == [same.get(r.engine, r.engine) for r in plain]
    assert phases["queries"] > 0.0 or not props


def test_only_torcs_phases_replaces_its_keys_and_keeps_the_rest(tmp_path, monkeypatch):
    spec = importlib.util.spec_from_file_location("bench_verify_phases", BENCH)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "bench_verify_phases", mod)
    spec.loader.exec_module(mod)
    fake = {"check_seconds": 1.0, "verify_seconds": 3.0, "verify_over_check": 3.0,
            "torcs_phases": {"load_files": 0.25, "library": {"total": 2.0}}}
    monkeypatch.setattr(mod, "bench_torcs_phases", lambda: json.loads(json.dumps(fake)))
    out = tmp_path / "verify.json"
    out.write_text(json.dumps({"torcs_seconds": 9.0, "verify_seconds": 99.0, "scaling": [1]}))
    assert mod.main(["--only", "torcs-phases", "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["torcs_seconds"] == 9.0 and doc["scaling"] == [1]  # the other parts stay
    assert doc["verify_seconds"] == 3.0 and doc["verify_over_check"] == 3.0
    assert doc["torcs_phases"]["command"].endswith("--only torcs-phases --out " + str(out))


def test_only_scaling_replaces_its_keys_and_keeps_the_rest(tmp_path, monkeypatch):
    spec = importlib.util.spec_from_file_location("bench_verify_scaling", BENCH)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "bench_verify_scaling", mod)
    spec.loader.exec_module(mod)
    row = {"automata": 6, "combined_seconds": 0.1, "combined_verdict": "proved", "wall_seconds": 1.0}
    monkeypatch.setattr(mod, "bench_scaling", lambda cfg: [dict(row)])
    monkeypatch.setattr(mod, "compose_verdicts", lambda cfg: {"differ": [], "composed": 3})
    out = tmp_path / "verify.json"
    out.write_text(json.dumps({"torcs_seconds": 9.0, "torcs_phases": {"x": 1}, "scaling": [1]}))
    assert mod.main(["--only", "scaling", "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["torcs_seconds"] == 9.0 and doc["torcs_phases"] == {"x": 1}  # the other parts stay
    assert doc["scaling"] == [row] and doc["compose_verdicts"]["composed"] == 3
    assert doc["scaling_run"]["command"].endswith("--only scaling --out " + str(out))
    assert doc["scaling_run"]["machine"]["cpu_count"] >= 1


# -- the lemma cache (movemo/verify/lemma_cache.py) ------------------------------------------
def _torcs_props(m):
    return loads_properties("A[] TrackPos.CenterRoad imply TrackPos.reward > 0.2\nE<> Speed.Curve\n"
                            "A[] reward >= -8 && reward <= 2\n", m)


def test_a_cached_lemma_set_gives_the_same_answers(tmp_path, monkeypatch):
    from movemo.verify import lemma_cache
    from movemo.verify.runner import derive_lemmas

    m = load_model(ROOT / "models" / "torcs.yaml")
    monkeypatch.setenv("MOVEMO_LEMMA_CACHE", "0")
    cold = derive_lemmas(m)
    monkeypatch.setenv("MOVEMO_LEMMA_CACHE", str(tmp_path))
    first = derive_lemmas(m)      # computes and stores
    assert list(tmp_path.glob("*.json"))
    assert lemma_cache.load(m, first.candidates) == first.keep == cold.keep
    second = derive_lemmas(m)     # read back, proved again
    assert second.keep == cold.keep
    opts = VerifyOptions(jobs=1)
    a = verify_properties(m, _torcs_props(m), opts)
    b = verify_properties(m, _torcs_props(m), opts)
    assert [(r.verdict, r.engine) for r in a] == [(r.verdict, r.engine) for r in b]


def test_a_wrong_or_corrupt_entry_is_not_used(tmp_path, monkeypatch):
    from movemo.verify import lemma_cache
    from movemo.verify.runner import derive_lemmas

    m = load_model(ROOT / "models" / "torcs.yaml")
    monkeypatch.setenv("MOVEMO_LEMMA_CACHE", str(tmp_path))
    good = derive_lemmas(m)
    cands = good.candidates
    dropped = [i for i in range(len(cands)) if i not in set(good.keep) and cands[i].kind != "grid"]
    assert dropped
    # a grid candidate (never kept by Houdini) in an entry is refused without a solver call
    grid = [i for i, c in enumerate(cands) if c.kind == "grid"]
    assert grid and not lemma_cache.inductive(m, cands, tuple(sorted((*good.keep, grid[0]))), timeout=10)
    # a planted entry with a candidate Houdini dropped: not inductive, so Houdini runs again
    bad = tuple(sorted((*good.keep, dropped[0])))
    assert not lemma_cache.inductive(m, cands, bad, timeout=10)
    assert lemma_cache.inductive(m, cands, good.keep, timeout=10)
    lemma_cache.store(m, cands, bad)
    assert derive_lemmas(m).keep == good.keep
    path = lemma_cache.cache_file(m, [c.text for c in cands])
    assert path is not None
    path.write_text("{not json")
    assert lemma_cache.load(m, cands) is None
    assert derive_lemmas(m).keep == good.keep
    path.write_text(json.dumps({"kept": ["no such candidate"]}))
    assert lemma_cache.load(m, cands) is None
    monkeypatch.setenv("MOVEMO_LEMMA_CACHE", "0")
    assert lemma_cache.cache_file(m, [c.text for c in cands]) is None


def test_the_lemma_cache_keeps_its_newest_entries(tmp_path, monkeypatch):
    from movemo.verify import lemma_cache

    monkeypatch.setenv("MOVEMO_LEMMA_CACHE", str(tmp_path))
    monkeypatch.setattr(lemma_cache, "MAX_ENTRIES", 3)
    m = load_model(ROOT / "models" / "fig1.yaml")

    class C:  # a candidate's text is all the cache reads of it
        def __init__(self, text):
            self.text = text

    for i in range(5):
        lemma_cache.store(m, [C(f"c{i}")], (0,))
        time.sleep(0.01)
    assert len(list(tmp_path.glob("*.json"))) == 3
    assert lemma_cache.load(m, [C("c4")]) == (0,) and lemma_cache.load(m, [C("c0")]) is None
