"""The full BRF-vs-URM sweep's design, parts, budget estimate and report, without training."""

import importlib.util
import json
import sys
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

ROOT = Path(__file__).resolve().parents[2]


def load(name):
    sys.path.insert(0, str(ROOT / "benchmarks"))
    spec = importlib.util.spec_from_file_location(name, ROOT / "benchmarks" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def bench():
    return load("brf_vs_urm")


@pytest.fixture(scope="module")
def rep():
    return load("brf_vs_urm_report")


def test_full_sweep_uses_the_power_analysis_and_pairs_the_arms(bench):
    configs = bench.full_sweep_configs()
    power = json.loads((ROOT / "benchmarks/results/brf_vs_urm_power.json").read_text())
    seeds = bench._seeds_per_cell(configs)
    assert {k.split("/")[0] for k in seeds} == {"racetrack", "racetrack-large"}
    for key, n in seeds.items():
        _env, opp, algo = key.split("/")
        asked = power["seeds_per_cell_paired"].get(key) or power["seeds_per_cell_paired"][f"racetrack/{opp}/{algo}"]
        assert n >= max(10, asked), key
    assert all(c.paired and c.min_speed == bench.MIN_SPEED for c in configs)
    assert {(c.env, c.eval_max_steps) for c in configs} == {("racetrack", 3000), ("racetrack-large", 5000)}
    assert {(c.env, c.opponents, c.steps) for c in configs} == {(e, o, s) for (e, o), s in bench.BUDGETS.items()}
    urm = {(c.env, c.opponents, c.algo, c.seed) for c in configs if c.reward == "urm"}
    brf = {(c.env, c.opponents, c.algo, c.seed) for c in configs if c.reward == "brf"}
    assert urm == brf  # every seed in both arms
    assert len({bench.config_hash(c) for c in configs}) == len(configs)


def test_the_first_sweep_keeps_its_cache_keys(bench):
    # the racetrack-only, unpaired design of the committed 60 runs: same JSON as then
    c = bench.sweep_configs(["ddpg"], [0], 1, 15_000, 500, 10.0, 1_000)[0]
    assert "paired" not in c.to_json() and "min_speed" not in c.to_json()


@settings(max_examples=30, deadline=None)
@given(n_cells=st.integers(1, 4), seeds=st.integers(1, 7), n=st.integers(1, 9))
def test_parts_split_the_pairs_in_seed_order(bench, n_cells, seeds, n):
    algos = ["ddpg", "td3", "sac", "ddpg"][:n_cells]
    configs = bench.sweep_configs(sorted(set(algos)), [0, 1][: 1 + (n_cells > 3)], seeds, 100, 50, 1.0, 10)
    parts = [bench.part_of(configs, (k, n)) for k in range(1, n + 1)]
    flat = [c for p in parts for c in p]
    assert sorted(map(bench.config_hash, flat)) == sorted(map(bench.config_hash, configs))  # a partition
    for p in parts:
        pairs = {(c.seed, c.algo, c.opponents) for c in p}
        assert all(sum(c.reward == r for c in p if (c.seed, c.algo, c.opponents) == pair) == 1
                   for pair in pairs for r in ("urm", "brf"))  # both arms of a pair together
    last = [max((c.seed for c in p), default=None) for p in parts]
    first = [min((c.seed for c in p), default=None) for p in parts]
    for a, b in zip(last, first[1:]):
        assert a is None or b is None or a <= b  # seed order across parts


def test_part_argument_is_checked(bench):
    assert bench.parse_args(["--part", "2/5"]).part == (2, 5)
    for bad in ("0/5", "6/5", "x"):
        with pytest.raises(SystemExit):
            bench.parse_args(["--part", bad])


def test_pilot_and_partial_reports_never_overwrite_the_committed_one(bench):
    assert bench.output_prefix("pilot", 0) == "brf_vs_urm_pilot"
    assert bench.output_prefix("full", 3) == "brf_vs_urm_partial"
    assert bench.output_prefix("full", 0) == "brf_vs_urm"
    args = bench.parse_args(["--mode", "pilot"])
    assert args.nice == 10 and args.num_cpus == 1 and args.paired and args.min_speed == bench.MIN_SPEED


def fake_result(reward, seed, env="racetrack", algo="ddpg", opp=1, reached=True, episodes=100,
                rate=40.0):
    evals = [{"step": 400, "wall_s": 10.0, "cpu_s": 10.0, "laps": 0.1, "mean_speed": 20.0},
             {"step": 1200, "wall_s": 20.0 + 800 / rate, "cpu_s": 10.0 + 800 / rate, "laps": 10.0,
              "mean_speed": 50.0}]
    return {"config": {"reward": reward, "env": env, "algo": algo, "opponents": opp, "seed": seed,
                       "learning_starts": 400, "steps": 1200, "paired": True, "laps": 10.0},
            "reached": reached, "steps_to_criterion": 1200 if reached else None,
            "episodes_to_criterion": episodes if reached else None,
            "hours_to_criterion": 0.01 if reached else None, "steps_done": 1200, "episodes": episodes,
            "wall_s": 36.0, "steps_per_s": 33.0, "center_pct": 60.0 + seed, "stuck_pct": 1.0,
            "crashes": 2, "off_road_episodes": 3, "mean_speed": 40.0, "laps_driven": 4.0,
            "off_road_per_lap": 0.75, "crashes_per_lap": 0.5,
            "location_pct": {"TrackPos": {"CenterRoad": 60.0 + seed, "LimitRoad": 40.0 - seed}},
            "at_criterion": {"step": 1200, "episodes": episodes, "hours": 0.01, "mean_speed": 50.0,
                             "lap_time_s": 30.0} if reached else None,
            "speed_criterion": {"min_speed": 40.0, "reached": reached, "step": 1200, "episodes": episodes},
            "final_eval": {"urm_return": 1.0, "brf_return": 2.0}, "evals": evals}


def test_budget_estimate_from_measured_rates(bench, rep):
    results = [fake_result("urm", 0, rate=40.0), fake_result("brf", 0, rate=20.0),
               fake_result("urm", 0, algo="sac", rate=10.0)]
    rates = rep.measured_rates(results)
    assert rates["ddpg/racetrack/1"]["runs"] == [40.0, 20.0] and rates["ddpg/racetrack/1"]["mean"] == 30.0
    # per wall-clock second: the same steps over 10 s more (the load), not what a plan uses
    assert rates["ddpg/racetrack/1"]["wall_runs"] == [round(800 / 30, 2), round(800 / 50, 2)]
    configs = bench.sweep_configs(["ddpg", "sac"], [0, 1], 2, 3000, 1000, 10.0, 100, envs=("racetrack",))
    est = rep.sweep_estimate(rates, configs, workers=2, part_hours=0.1)
    # every run at its budget: ddpg 8 runs x 3000 / 30, sac 8 x 3000 / 10 (opp 0 falls back to opp 1)
    assert est["cpu_hours_upper_bound"] == pytest.approx((8 * 100 + 8 * 300) / 3600)
    # parts hold equally many pairs: a SAC pair (600 CPU s) fills a part of 0.1 h on 2 workers
    assert est["parts"] == 8 and est["runs_without_rate"] == 0


def test_one_or_two_runs_per_arm_get_no_verdict(rep):
    v = {"p": 1.0, "ci_low": 1.0, "ci_high": 1.0}
    assert rep.verdict(v, {"runs": {"urm": 1, "brf": 1}}).startswith("too few runs")
    assert rep.verdict(v, {"runs": {"urm": 3, "brf": 3}}).startswith("URM better")
    paired = {"kind": "ratio", "iqm": 0.5, "ci_low": 0.4, "ci_high": 0.6, "p_urm_better": 1.0, "pairs": 3}
    assert rep.paired_verdict(paired, False).startswith("URM better")  # fewer episodes
    assert rep.paired_verdict(paired, True).startswith("BRF better")
    assert rep.paired_verdict({**paired, "ci_high": 1.2}, False).startswith("no clear difference")


def test_paired_report_from_fabricated_runs(bench, rep, tmp_path):
    from movemo.train.aggregate import aggregate_runs

    runs = [fake_result("urm", s, episodes=100 + s) for s in range(4)]
    runs += [fake_result("brf", s, episodes=200 + 2 * s, reached=s > 0) for s in range(4)]
    agg = aggregate_runs(runs, reps=50)
    comp = agg["comparisons"][0]
    assert comp["pairing"] == "seed and opponent placement"
    paired = comp["paired"]["episodes_to_criterion"]
    assert paired["kind"] == "ratio" and paired["iqm"] == pytest.approx(0.5, abs=0.01)
    assert paired["p_urm_better"] == 1.0 and paired["pairs"] == 4
    cell = {c["reward"]: c for c in agg["cells"]}
    assert cell["brf"]["censored"] == {"criterion": 1, "speed_criterion": 1}
    assert cell["urm"]["at_criterion"]["lap_time_s"]["n"] == 4
    assert cell["urm"]["location_pct"]["TrackPos"]["CenterRoad"] == pytest.approx(61.5)
    report = {"mode": "pilot", "command": "x", "machine": "m", "versions": {}, "throughput": {},
              "plots": {}, "settings": {**bench.PILOT, "envs": ["racetrack"], "opponents": [1], "algos": ["ddpg"]},
              "sweep": {"runs": 8, "ran": 0, "cached": 8, "missing": 0, "wall_s": 1.0, "runs_wall_s_sum": 1.0,
                        "runs_env_steps_sum": 9600, "runs_cpu_s_sum": 7200.0},
              "aggregate": agg, "budget": {"rates": rep.measured_rates(runs),
                                           "full_sweep": rep.sweep_estimate(rep.measured_rates(runs), [])},
              "verification": {"note": "n", "rows": rep.pair_by_description(
                  [{"query": "A[] x", "verdict": "proved", "description": "same"},
                   {"query": "E[] y", "verdict": "reachable", "description": "urm only"}],
                  [{"query": "A[] z", "verdict": "violated", "description": "same"}])}}
    rep.write_markdown(tmp_path / "r.md", report)
    md = (tmp_path / "r.md").read_text()
    assert "PILOT, not the full sweep" in md and "2.00 h of CPU time" in md
    assert "| Crashes per lap |" in md and "| Off-road events per lap |" in md
    assert "Lap time at the criterion (s) | " in md and "(n=4)" in md
    assert "| Censored: criterion / speed variant (runs) | 1 / 1 of 4 |" in md
    assert "TrackPos.CenterRoad" in md
    assert "URM/BRF = 0.5" in md and "URM wins 1.00 of 4 pairs" in md
    assert "| same | proved: `A[] x` | violated: `A[] z` |" in md
    assert "| urm only | reachable: `E[] y` | not asked |" in md
    assert "## Budget" in md and "upper bound" in md


def test_old_runs_without_the_new_metrics_still_aggregate():
    from movemo.train.aggregate import aggregate_runs

    old = []
    for reward in ("urm", "brf"):
        for s in range(3):
            r = fake_result(reward, s)
            for k in ("laps_driven", "off_road_per_lap", "crashes_per_lap", "location_pct",
                      "at_criterion", "speed_criterion"):
                del r[k]
            r["config"] = {k: v for k, v in r["config"].items() if k not in ("env", "paired")}
            old.append(r)
    agg = aggregate_runs(old, reps=20)
    cell = agg["cells"][0]
    assert cell["env"] == "racetrack" and cell["crashes_per_lap"] is None and cell["location_pct"] is None
    assert cell["censored"]["speed_criterion"] is None and cell["center_pct"] is not None
    assert agg["comparisons"][0]["pairing"] == "seed number only"
    assert agg["comparisons"][0]["paired"]["off_road_per_lap"] is None


def test_reduced_mode_rebuilds_the_first_sweeps_configurations(bench):
    # docs/training.md gives this command for the committed 60 runs: same JSON, same cache keys
    args = bench.parse_args(["--mode", "reduced", "--envs", "racetrack", "--seeds", "5", "--steps", "15000",
                             "--eval-every", "500", "--no-paired", "--min-speed", "0"])
    ours = sorted(json.dumps(c.to_json(), sort_keys=True) for c in bench.configs_of(args))
    committed = json.loads((ROOT / "benchmarks/results/brf_vs_urm.json").read_text())["runs"]
    assert ours == sorted(json.dumps(r["config"], sort_keys=True) for r in committed)
