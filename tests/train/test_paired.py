"""Paired arms, the harder tracks, the speed variant of the criterion, driver metrics."""

import json

import numpy as np
import pytest

import movemo
from movemo.train.metrics import TrainingStats
from movemo.train.run import RunConfig, make_env, train_run

TINY = dict(steps=200, eval_every=100, learning_starts=50, laps=1.0)


def test_later_fields_at_their_defaults_keep_the_old_json():
    # earlier sweeps' cache keys and checkpoints compare this JSON
    old_keys = {"reward", "model", "algo", "env", "opponents", "steps", "seed", "n_envs",
                "eval_every", "laps", "eval_max_steps", "brf_units", "learning_starts", "net",
                "record_signals", "env_config"}
    assert set(RunConfig().to_json()) == old_keys
    assert RunConfig(paired=True, min_speed=40.0).to_json() == {
        **RunConfig().to_json(), "paired": True, "min_speed": 40.0}


@pytest.mark.parametrize("bad", [dict(env="racetrack-v1"), dict(min_speed=-1.0)])
def test_config_refuses_unknown_tracks_and_negative_speeds(bad):
    with pytest.raises(ValueError):
        RunConfig(**bad)


def starts(config, n, lengths):
    """Ego and opponent placement of n training episodes of make_env(config)."""
    env = make_env(config, movemo.load_model(config.model), seed=config.seed, training=True)
    out = []
    for k in range(n):
        env.reset()
        out.append(tuple(round(float(c), 9) for v in env.unwrapped.road.vehicles for c in v.position))
        for _ in range(lengths[k]):
            env.step(np.array([0.5, 1.0], dtype=np.float32))
    return out


@pytest.mark.parametrize("env", ["racetrack", "racetrack-large"])
def test_paired_arms_meet_the_same_placements(env):
    urm = RunConfig(reward="urm", env=env, opponents=2, seed=3, paired=True)
    brf = RunConfig(reward="brf", env=env, opponents=2, seed=3, paired=True)
    a, b = starts(urm, 3, [5, 30, 2]), starts(brf, 3, [25, 1, 9])
    assert a == b and len(set(a)) == 3


def test_paired_run_on_the_large_track_reports_the_driver_metrics(tmp_path):
    config = RunConfig(reward="brf", env="racetrack-large", opponents=1, paired=True,
                       min_speed=30.0, **TINY)
    r = train_run(config, outdir=tmp_path / "run")
    assert r["config"]["env"] == "racetrack-large" and r["config"]["paired"] is True
    assert r["laps_driven"] >= 0.0 and r["off_road_per_lap"] >= 0.0 and r["crashes_per_lap"] >= 0.0
    assert r["off_road_per_lap"] == r["off_road_episodes"] / max(r["laps_driven"], 1.0)
    shares = r["location_pct"]
    assert set(shares) >= {"TrackPos", "Speed", "Stuck"}
    for automaton, pct in shares.items():
        assert sum(pct.values()) == pytest.approx(100.0), automaton
    assert shares["TrackPos"].get("CenterRoad", 0.0) == pytest.approx(r["center_pct"])
    assert r["speed_criterion"]["min_speed"] == 30.0 and r["speed_criterion"]["reached"] is False
    assert r["at_criterion"] is None  # 200 steps teach nothing
    assert r["cpu_s"] > 0 and [e["cpu_s"] > 0 for e in r["evals"]] == [True, True]
    state = json.loads((tmp_path / "run" / "checkpoint" / "state.json").read_text())
    assert state["episode_counters"] == [max(r["episodes"], 0)]  # the running episode is replayed
    # resume: the paired env continues its episode sequence
    longer = RunConfig(**{**config.to_json(), "steps": 300, "net": tuple(config.net), "env_config": ()})
    r2 = train_run(longer, outdir=tmp_path / "run")
    assert r2["steps_done"] == 300 and r2["episodes"] >= r["episodes"]


def test_criterion_statistics_are_frozen_when_the_plain_criterion_is_met():
    # the speed variant may keep a run going; Table I's numbers stay those of the criterion
    from movemo.train.run import _at_criterion

    record = {"step": 900, "episodes": 12, "wall_s": 36.0, "mean_speed": 54.0, "laps": 10.0,
              "steps": 1250}
    out = _at_criterion(record)
    assert out == {"step": 900, "episodes": 12, "hours": 0.01, "mean_speed": 54.0,
                   "lap_time_s": 25.0}
    assert _at_criterion({**record, "laps": 0.0})["lap_time_s"] is None
    assert _at_criterion(None) is None


def test_stats_count_laps_and_every_location():
    s = TrainingStats()
    s.record_step({"speedX": 1.0}, {"TrackPos": "CenterRoad", "Stuck": "Moving"})
    s.record_step({"speedX": 1.0}, {"TrackPos": "LimitRoad", "Stuck": "Moving"})
    s.record_episode(0.0, 0.0, crashed=True, off_road=False, laps=2.5)
    s.record_episode(0.0, 0.0, crashed=False, off_road=True, laps=-0.3)  # backwards: no lap
    out = s.summary()
    assert out["laps_driven"] == 2.5
    assert out["crashes_per_lap"] == pytest.approx(1 / 2.5) and out["off_road_per_lap"] == pytest.approx(1 / 2.5)
    assert out["location_pct"] == {"Stuck": {"Moving": 100.0},
                                   "TrackPos": {"CenterRoad": 50.0, "LimitRoad": 50.0}}
    old = {k: v for k, v in s.to_json().items() if k not in ("laps_driven", "location_steps")}
    assert TrainingStats.from_json(old).laps_driven == 0.0  # an older checkpoint loads
