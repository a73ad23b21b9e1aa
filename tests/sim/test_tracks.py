"""The racetracks of the benchmark: signals and laps checked against highway-env's own lanes.

A scripted driver follows the centre line of its highway-env lane (highway-env's lane
API: ``local_coordinates``, ``heading_at``; none of movemo's road model) for about two
laps. At every step away from segment junctions, the adapter's ``|trackPos|`` must be
where highway-env's lane coordinates put the car across the road (``|2u/W - 1|``,
``u`` its distance from the outer edge of lane 0, ``W`` the road width), its ``angle``
the car's heading minus the lane's, and its laps must turn over where highway-env's
lane graph re-enters node ``a``, once per lap.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from movemo.sim.envs import TRACKS, PairedEpisodes, make_racetrack_env
from movemo.sim.road import road_geometry, wrap_angle
from movemo.sim.signals import lap_progress

SPEED = 12.0  # [m/s] the scripted driver's target speed
DT = 0.2      # [s] one env step (policy_frequency 5)


def lane_following_action(road_env) -> np.ndarray:
    """[steer, throttle] that tracks the centre line of the ego's current lane."""
    v = road_env.vehicle
    lane = road_env.road.network.get_lane(v.lane_index)
    s, lat = lane.local_coordinates(v.position)
    lookahead = max(2.0 * v.speed * DT, 3.0)
    target = lane.heading_at(s + lookahead) - math.atan(0.8 * lat / lookahead)
    error = wrap_angle(target - v.heading)  # highway-env frame: > 0 turns right on screen
    steer = float(np.clip(-2.0 * error / (math.pi / 4), -1.0, 1.0))  # TORCS: > 0 turns left
    throttle = float(np.clip(0.5 * (SPEED - v.speed), -1.0, 1.0))
    return np.array([steer, throttle], dtype=np.float32)


def lane_pose(road_env) -> dict | None:
    """|trackPos| and angle from highway-env's lanes alone; None near a junction."""
    v = road_env.vehicle
    frm, to, i = v.lane_index
    lanes = road_env.road.network.graph[frm][to]
    lane = lanes[i]
    s, lat = lane.local_coordinates(v.position)
    if not 5.0 < s < lane.length - 5.0:  # junctions do not meet exactly
        return None
    width = lane.width_at(s)
    if len(lanes) > 1:  # lateral spacing of the lanes, signed in lane 0's frame
        spacing = lanes[0].local_coordinates(lanes[1].position(s, 0.0))[1]
    else:
        spacing = width
    own = lanes[0].local_coordinates(lane.position(s, 0.0))[1]  # this lane's centre
    u = width / 2 + (own + lat) * math.copysign(1.0, spacing)  # from lane 0's outer edge
    road_width = (len(lanes) - 1) * abs(spacing) + width
    return {"abs_track_pos": abs(2.0 * u / road_width - 1.0),
            "angle": wrap_angle(v.heading - lane.heading_at(s))}


@pytest.mark.parametrize("track", sorted(TRACKS))
def test_scripted_driver_signals_and_laps_match_the_lanes(track):
    env = make_racetrack_env(track=track, seed=1, config={"duration": 1000})
    road_env = env.unwrapped
    geom = road_geometry(road_env.road)
    n_steps = int(2.1 * geom.length / (SPEED * DT))  # about two laps
    crossings, checked, max_tp = [], 0, 0.0
    prev_from = road_env.vehicle.lane_index[0]
    for _ in range(n_steps):
        _, _, terminated, truncated, info = env.step(lane_following_action(road_env))
        assert not terminated and not truncated, "the scripted driver left the road"
        sig = info["signals"]
        max_tp = max(max_tp, abs(sig["trackPos"]))
        assert info["laps"] == lap_progress(env)
        frm = road_env.vehicle.lane_index[0]
        if frm == "a" and prev_from != "a":
            crossings.append(lap_progress(env))
        prev_from = frm
        pose = lane_pose(road_env)
        if pose is not None:
            assert abs(sig["trackPos"]) == pytest.approx(pose["abs_track_pos"], abs=0.01)
            assert sig["angle"] == pytest.approx(pose["angle"], abs=1e-6)
            assert sig["track"].min() > 0.0 and sig["damage"] == 0.0
            checked += 1
    assert checked > 0.7 * n_steps
    assert max_tp < 1.0  # never off the road
    # laps turn over where highway-env's graph re-enters segment a->b, once per lap
    assert len(crossings) == 2
    assert 0.5 < crossings[0] < 1.0  # it starts 20-50 m down a->b: less than a lap to go
    assert crossings[1] - crossings[0] == pytest.approx(1.0, abs=0.01)


@pytest.mark.parametrize("track", sorted(TRACKS))
def test_opponent_scenario_on_every_track(track):
    env = make_racetrack_env(track=track, opponents=1, seed=0)
    _, info = env.reset(seed=0)
    road_env = env.unwrapped
    others = [v for v in road_env.road.vehicles if v is not road_env.vehicle]
    assert len(others) >= 1  # the lead car on the first curve
    nearest = min(float(np.linalg.norm(v.position - road_env.vehicle.position)) for v in others)
    sig = info["signals"]
    assert min(sig["oppAhead"], sig["oppBehind"], sig["oppLeft"], sig["oppRight"]) == \
        pytest.approx(min(nearest, 200.0))


def test_unknown_track_is_refused():
    with pytest.raises(ValueError, match="track must be one of"):
        make_racetrack_env(track="nuerburgring")


def placements(env, n_episodes: int, steps_per_episode) -> list[tuple]:
    """Ego and opponent positions at each reset, driving ``steps_per_episode(k)`` steps."""
    out = []
    for k in range(n_episodes):
        env.reset()
        road = env.unwrapped.road
        out.append(tuple(round(float(c), 9) for v in road.vehicles for c in (*v.position, v.speed)))
        for _ in range(steps_per_episode(k)):
            env.step(np.array([0.3 * (-1) ** k, 0.5], dtype=np.float32))
    return out


@pytest.mark.parametrize("track", ["racetrack", "racetrack-large"])
def test_paired_episodes_share_placement_whatever_the_episode_lengths(track):
    def paired(seed):
        return PairedEpisodes(make_racetrack_env(track=track, opponents=3), seed=seed)

    a = placements(paired(7), 4, lambda k: 3 + 5 * k)
    b = placements(paired(7), 4, lambda k: 40 - 7 * k)
    assert a == b
    assert len(set(a)) == 4  # each episode its own placement
    assert placements(paired(8), 4, lambda k: 3) != a  # another seed, other placements
