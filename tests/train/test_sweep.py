"""The BRF-vs-URM sweep: configs, cache, aggregation, report; Ray end to end."""

import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
TINY = ["--steps", "120", "--eval-every", "60", "--learning-starts", "30", "--reps", "50",
        "--throughput-seconds", "0.2"]


def load_bench():
    spec = importlib.util.spec_from_file_location("brf_vs_urm", ROOT / "benchmarks/brf_vs_urm.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def bench():
    return load_bench()


@pytest.fixture(scope="module")
def filled_cache(bench, tmp_path_factory):
    """The quick sweep's runs, trained in this process (no Ray) into a cache."""
    cache = tmp_path_factory.mktemp("cache")
    args = bench.parse_args(["--quick", "--cache-dir", str(cache), *TINY])
    configs = bench.sweep_configs(args.algos, args.opponents, args.seeds, args.steps,
                                  args.eval_every, args.laps, args.learning_starts)
    for c, key, snap in bench.snapshot_models(configs, cache):
        bench.run_one(c.to_json(), key, snap, str(cache), str(ROOT))
    return cache, configs


def test_sweep_configs_cover_the_grid(bench):
    configs = bench.sweep_configs(["ddpg", "td3"], [0, 1], 5, 1000, 100, 3.0, 10)
    assert len(configs) == 2 * 2 * 2 * 5
    assert len({bench.config_hash(c) for c in configs}) == len(configs)
    assert sum(c.record_signals for c in configs) == 1


def test_full_mode_refuses_changed_settings(bench):
    with pytest.raises(SystemExit):
        bench.parse_args(["--steps", "10"])
    assert bench.parse_args(["--mode", "reduced", "--steps", "10"]).steps == 10


def test_cached_runs_are_skipped_and_the_report_is_complete(bench, filled_cache, tmp_path):
    cache, configs = filled_cache
    out = tmp_path / "out"
    report = bench.main(["--quick", "--cache-dir", str(cache), "--out-dir", str(out), *TINY])
    assert report["sweep"]["ran"] == 0 and report["sweep"]["cached"] == len(configs)
    data = json.loads((out / "brf_vs_urm.json").read_text())
    assert data["mode"] == "quick" and "--quick" in data["command"]
    assert {(c["reward"], c["opponents"], c["algo"]) for c in data["cells"]} == \
        {("urm", 0, "ddpg"), ("brf", 0, "ddpg")}
    for cell in data["cells"]:
        assert cell["seeds"] == [0, 1]
        for m in ("episodes_to_criterion", "steps_to_criterion", "hours_to_criterion",
                  "center_pct", "stuck_pct"):
            assert set(cell[m]) == {"iqm", "ci_low", "ci_high"}
            assert cell[m]["ci_low"] <= cell[m]["iqm"] <= cell[m]["ci_high"]
        assert cell["reached_fraction"] == 0.0  # 120 steps teach nothing
        assert cell["steps_to_criterion"]["iqm"] == 120  # censored at the budget
    md = (out / "brf_vs_urm.md").read_text()
    assert "QUICK" in md and "| Center (%) |" in md and "83.6" in md  # paper beside ours
    assert (out / "brf_vs_urm_learning_curves.png").stat().st_size > 1000
    assert (out / "brf_vs_urm_signals.png").stat().st_size > 1000


def test_quick_sweep_on_ray_end_to_end_and_resume(bench, tmp_path):
    args = ["--quick", "--cache-dir", str(tmp_path / "c"), "--out-dir", str(tmp_path / "o"),
            *TINY]
    first = bench.main(args)
    assert first["sweep"]["ran"] == 4 and first["sweep"]["cached"] == 0
    second = bench.main(args)
    assert second["sweep"]["ran"] == 0 and second["sweep"]["cached"] == 4
    assert [r["steps_done"] for r in second["runs"]] == [r["steps_done"] for r in first["runs"]]


def test_report_only_counts_missing_runs(bench, filled_cache, tmp_path):
    cache, _configs = filled_cache
    out = tmp_path / "partial"
    report = bench.main(["--quick", "--cache-dir", str(cache), "--out-dir", str(out),
                         "--report-only", *TINY, "--seeds", "3"])
    assert report["sweep"] == {**report["sweep"], "ran": 0, "cached": 4, "missing": 2}
    assert "2 of the sweep's runs are missing" in (out / "brf_vs_urm.md").read_text()


def test_runs_use_a_snapshot_of_the_model_taken_at_the_start(bench, tmp_path):
    model = tmp_path / "m.yaml"
    model.write_text((ROOT / "models/torcs.yaml").read_text())
    config = bench.RunConfig(model=str(model), steps=10)
    (_c, key, snap), = bench.snapshot_models([config], tmp_path / "cache")
    model.write_text(model.read_text() + "\n# edited while the sweep runs\n")
    (_, key2, snap2), = bench.snapshot_models([config], tmp_path / "cache")
    assert key2 != key and snap2 != snap
    assert "edited" not in Path(snap).read_text() and "edited" in Path(snap2).read_text()


def test_report_pools_algorithms_as_tasks(bench, filled_cache, tmp_path):
    from movemo.train.aggregate import aggregate_runs

    cache, _ = filled_cache
    report = bench.main(["--quick", "--cache-dir", str(cache), "--out-dir", str(tmp_path), *TINY])
    md = (tmp_path / "brf_vs_urm.md").read_text()
    assert "Sweep: 4 runs (0 trained by this command, 4 from the cache)" in md
    assert "## Pooled" not in md  # one algorithm: nothing to pool
    if report["load_average"]["start"] is not None:
        assert "load average" in md
    # the same runs under a second algorithm name: two tasks to pool
    twin = [{**r, "config": {**r["config"], "algo": "td3"}} for r in report["runs"]]
    report["aggregate"] = aggregate_runs(report["runs"] + twin, reps=20)
    bench.write_markdown(tmp_path / "pooled.md", report)
    md = (tmp_path / "pooled.md").read_text()
    assert "## Pooled over algorithms" in md
    row = next(ln for ln in md.splitlines() if ln.startswith("| opponents=0 |"))
    assert "0/4 vs 0/4" in row and row.count("P(URM better)") == 4


def test_part_trains_only_its_pairs_and_reports_everything_cached(bench, filled_cache, tmp_path, monkeypatch):
    cache, _ = filled_cache
    real, trained = bench.run_sweep, []

    def fake_run_sweep(configs, cache_dir, address, num_cpus, log=print, report_only=False, nice=0):
        if not report_only:
            trained.extend(configs)
            return [], {"cached": 0, "ran": len(configs), "missing": 0}
        return real(configs, cache_dir, address, num_cpus, log=log, report_only=True)

    monkeypatch.setattr(bench, "run_sweep", fake_run_sweep)
    report = bench.main(["--quick", "--cache-dir", str(cache), "--out-dir", str(tmp_path), *TINY,
                         "--seeds", "3", "--part", "2/2"])
    assert sorted((c.reward, c.seed) for c in trained) == [("brf", 2), ("urm", 2)]  # seed 2, both arms
    assert report["sweep"]["cached"] == 4 and report["sweep"]["missing"] == 2
    assert report["sweep"]["part"] == "2/2"
