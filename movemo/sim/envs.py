"""highway-env environments that observe TORCS signals and take TORCS-style actions.

``make_racetrack_env`` (primary; one of the racetracks highway-env ships, see
:data:`TRACKS`) and ``make_highway_env`` (a straight road) build highway-env envs
with continuous longitudinal and lateral control and a trivial highway-env
observation (``AttributesObservation`` with no attributes), and wrap them in
:class:`TorcsSignalObservation`. Measured on racetrack-v1 alone with a random
policy (2 loaded cores): OccupancyGrid, racetrack's default, ~85 steps/s;
Kinematics ~200 steps/s; the trivial observation plus the signals ~1600-2200
steps/s. :class:`PairedEpisodes` makes the placement of every training episode a
function of the run's seed (paired arms).
"""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile
from typing import Any

import gymnasium as gym
import numpy as np

from movemo.sim.signals import TorcsSignals, signal_bounds, signals_to_vector

__all__ = ["TorcsSignalObservation", "PairedEpisodes", "make_racetrack_env", "make_highway_env",
           "TRACKS", "TRIVIAL_OBSERVATION", "TORCS_ACTION", "sdl_runtime_dir", "episode_seed"]

#: Racetracks highway-env 1.12 ships, by the name movemo uses: the small 2-lane track
#: (one lap 361 m), the large 3-lane track (581 m: the small one's hairpins with
#: 100 m longer straights, so higher speeds into the same curves) and the 3-lane oval
#: (411 m). Each has highway-env's opponent scenario (``other_vehicles``).
TRACKS = {"racetrack": "racetrack-v1", "racetrack-large": "racetrack-large-v1",
          "racetrack-oval": "racetrack-oval-v1"}

#: A highway-env observation that computes nothing: the wrapper replaces it.
TRIVIAL_OBSERVATION = {"type": "AttributesObservation", "attributes": []}
#: highway-env action config the wrapper expects: [acceleration, steering] in [-1, 1].
TORCS_ACTION = {"type": "ContinuousAction", "longitudinal": True, "lateral": True}


class TorcsSignalObservation(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Observe the flat TORCS signal vector; act with TORCS-style (steer, throttle).

    Observation: ``Box`` (float32, shape (30,)) with the bounds of
    :data:`~movemo.sim.signals.TORCS_SIGNALS`; ``info["signals"]`` holds the same
    values as a dict (``track`` an array of 19).

    Action: ``[steer, throttle]`` in [-1, 1]. ``steer > 0`` turns left (TORCS); it
    becomes highway-env steering ``-steer * pi/4`` (highway-env's positive steering
    turns right on screen). ``throttle`` gives ``accel = max(throttle, 0)`` and
    ``brake = max(-throttle, 0)`` and highway-env acceleration ``5 * throttle``
    m/s^2.

    Termination: the wrapped env's own, and, if ``terminate_off_road``, when the
    car's centre leaves the road (``|trackPos| > 1``, the same road model as the
    signals; see :meth:`TorcsSignals.step` for why not highway-env's ``on_road``).

    ``info["laps"]`` is :func:`~movemo.sim.signals.lap_progress` after the step (an
    episode's last info still has it when a vector env has already reset the env).

    Example:
        >>> env = make_racetrack_env(seed=0)            # doctest: +SKIP
        >>> obs, info = env.reset()                     # doctest: +SKIP
        >>> info["signals"]["trackPos"]                 # doctest: +SKIP
    """

    def __init__(self, env: gym.Env, terminate_off_road: bool = True) -> None:
        # Recorded so that env.spec can rebuild the wrapped env (check_env does).
        gym.utils.RecordConstructorArgs.__init__(
            self, terminate_off_road=terminate_off_road)
        super().__init__(env)
        self.terminate_off_road = bool(terminate_off_road)
        space = env.unwrapped.action_space
        if not (isinstance(space, gym.spaces.Box) and space.shape == (2,)):
            raise ValueError(
                "TorcsSignalObservation needs highway-env's ContinuousAction with "
                f"longitudinal and lateral control (a Box of shape (2,)), got {space}")
        lo, hi = signal_bounds()
        self.observation_space = gym.spaces.Box(
            lo.astype(np.float32), hi.astype(np.float32), dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.torcs_signals = TorcsSignals()
        self._vec = np.empty(self.observation_space.shape, dtype=np.float64)

    def _observe(self, signals: dict[str, Any]) -> np.ndarray:
        return signals_to_vector(signals, out=self._vec).astype(np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        _, info = self.env.reset(seed=seed, options=options)
        signals = self.torcs_signals.reset(self.env.unwrapped)
        info["signals"] = signals
        return self._observe(signals), info

    def step(self, action):
        steer, throttle = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        highway_action = np.array([throttle, -steer], dtype=np.float32)
        _, reward, terminated, truncated, info = self.env.step(highway_action)
        signals = self.torcs_signals.step(
            self.env.unwrapped, steer, max(0.0, throttle), max(0.0, -throttle))
        info["signals"] = signals
        info["laps"] = self.torcs_signals.laps
        if self.terminate_off_road and abs(signals["trackPos"]) > 1.0:
            terminated = True
        return self._observe(signals), reward, terminated, truncated, info


def episode_seed(seed: int, env_index: int, episode: int) -> int:
    """The reset seed of one training episode: a function of the run's seed only."""
    return int(np.random.SeedSequence([seed, env_index, episode]).generate_state(1)[0] >> 1)


class PairedEpisodes(gym.Wrapper):
    """Reset episode ``k`` with :func:`episode_seed` ``(seed, env_index, k)``, whatever came before.

    highway-env draws the ego's lane and position and the opponents' lanes, positions
    and speeds from its generator at reset, so without this the placement of episode
    ``k`` depends on how many draws the earlier episodes made. With it, two runs of the
    same seed (a URM and a BRF run) start their ``k``-th training episodes from the same
    placement however long their episodes were: the arms are paired. A seed passed to
    :meth:`reset` is ignored (vector envs pass one on their first reset). ``episode``
    is the next episode's index; a resumed run sets it to continue the sequence.
    """

    def __init__(self, env: gym.Env, seed: int, env_index: int = 0) -> None:
        super().__init__(env)
        self.seed_base, self.env_index, self.episode = int(seed), int(env_index), 0

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        k = self.episode
        self.episode += 1
        return self.env.reset(seed=episode_seed(self.seed_base, self.env_index, k), options=options)


def sdl_runtime_dir() -> str:
    """``XDG_RUNTIME_DIR`` for SDL, made (once per process) if the machine has none.

    SDL prints "XDG_RUNTIME_DIR is invalid" on headless machines without one, so a
    private folder (``mkdtemp``: mode 0700, unpredictable name) is made in the
    temporary directory and removed when the process exits; only the process that
    made it removes it (a forked worker that runs exit handlers must not).
    """
    current = os.environ.get("XDG_RUNTIME_DIR")
    if current:
        return current
    path = tempfile.mkdtemp(prefix="movemo-sdl-")
    os.environ["XDG_RUNTIME_DIR"] = path
    atexit.register(_remove_sdl_dir, path, os.getpid())
    return path


def _remove_sdl_dir(path: str, owner_pid: int) -> None:
    if os.getpid() != owner_pid:
        return
    if os.environ.get("XDG_RUNTIME_DIR") == path:
        del os.environ["XDG_RUNTIME_DIR"]
    shutil.rmtree(path, ignore_errors=True)


def _make(env_id: str, base: dict, render_mode: str | None, seed: int | None,
          config: dict | None, terminate_off_road: bool) -> TorcsSignalObservation:
    import highway_env  # noqa: F401  (registers the highway-env ids with gymnasium)

    if render_mode is not None:
        sdl_runtime_dir()
    cfg = {"observation": TRIVIAL_OBSERVATION, "action": TORCS_ACTION, **base,
           **(config or {})}
    # highway-env's passive checker rejects the empty Dict space of the trivial
    # observation; the wrapper's own spaces are what agents see and check_env checks.
    env = gym.make(env_id, config=cfg, render_mode=render_mode,
                   disable_env_checker=True)
    env = TorcsSignalObservation(env, terminate_off_road=terminate_off_road)
    if seed is not None:
        env.reset(seed=seed)
        env.action_space.seed(seed)
    return env


def make_racetrack_env(opponents: int = 0, render_mode: str | None = None,
                       seed: int | None = None, config: dict | None = None,
                       terminate_off_road: bool = True, track: str = "racetrack"
                       ) -> TorcsSignalObservation:
    """A highway-env racetrack with continuous control, observed through TORCS signals.

    Args:
        opponents: highway-env's ``other_vehicles``. 0: the ego car alone. N >= 1:
            one IDM car ahead on the first curve plus 0..N-1 more at random places
            (highway-env draws the count per reset and drops cars spawned within
            20 m of another), so N is a maximum, not an exact count.
        render_mode: ``None`` or ``"rgb_array"`` (offscreen) or ``"human"``.
        seed: if given, the env is reset once with it and the action space seeded.
        config: highway-env config entries applied last (e.g. ``{"duration": 60}``).
            highway-env's own ``terminate_off_road`` is off by default: the
            wrapper terminates instead (see ``terminate_off_road``).
        terminate_off_road: end the episode when ``|trackPos| > 1``.
        track: a key of :data:`TRACKS` (default racetrack-v1).
    """
    if opponents < 0:
        raise ValueError(f"opponents must be >= 0, got {opponents}")
    if track not in TRACKS:
        raise ValueError(f"track must be one of {sorted(TRACKS)}, got {track!r}")
    base = {"other_vehicles": int(opponents), "terminate_off_road": False}
    return _make(TRACKS[track], base, render_mode, seed, config, terminate_off_road)


def make_highway_env(opponents: int = 0, render_mode: str | None = None,
                     seed: int | None = None, config: dict | None = None,
                     terminate_off_road: bool = True) -> TorcsSignalObservation:
    """highway-fast-v0 (3 straight lanes, 10 km) observed through TORCS signals.

    Args:
        opponents: highway-env's ``vehicles_count`` (exact: IDM cars ahead of the ego).
        render_mode, seed, config, terminate_off_road: as for
            :func:`make_racetrack_env`.
    """
    if opponents < 0:
        raise ValueError(f"opponents must be >= 0, got {opponents}")
    return _make("highway-fast-v0", {"vehicles_count": int(opponents)}, render_mode,
                 seed, config, terminate_off_road)

