"""One training run: env + reward + SB3 agent + criterion, with checkpoints.

:func:`train_run` trains one agent on highway-env's racetrack, observed through
TORCS signals, with either the reward model (``reward="urm"``: the monitor issues
the reward) or the benchmark reward function (``reward="brf"``: the monitor runs
passively beside it). Every ``eval_every`` env steps it runs one deterministic
evaluation episode and stops as soon as one completes ``laps`` laps without leaving
the road or crashing (:mod:`movemo.train.criterion`); otherwise it stops at
``steps``. Checkpoints (model, replay buffer, statistics, step counter) are written
at every evaluation; a run started again with the same ``outdir`` resumes.

A checkpoint is written so that a kill at any moment leaves a loadable one: every
file goes to a temporary name, is fsynced and renamed (:func:`atomic_write`); the
agent and replay-buffer files carry the step in their names and ``state.json``,
renamed last, names them with their SHA-256, so it never points at a half-written
or newer file. ``state.json`` also holds the SHA-256 of the reward-model file (a
changed model is refused on resume unless ``allow_model_change``) and the states of
the random generators (Python, numpy, torch, the agent's action space), restored
after SB3 has reseeded them on load, so the resumed run continues the random streams.

Resume is not bit-identical to an uninterrupted run: highway-env's state cannot be
saved, so training continues in a fresh episode (the envs are seeded from the seed
and the step, so it is not the first part's first episode again); SB3 restarts its
noise and learning-rate schedules per ``learn()`` call.
"""

from __future__ import annotations

import base64
import contextlib
import hashlib
import json
import os
import random
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from movemo.errors import MovemoError, SourcePos
from movemo.train.brf import BRF_UNITS
from movemo.train.criterion import CriterionDetector, run_evaluation_episode
from movemo.train.metrics import TrainingStats

__all__ = ["RunConfig", "ALGOS", "REWARDS", "train_run", "make_env", "make_agent",
           "DEFAULT_MODEL", "algo_hyperparameters", "CheckpointError", "atomic_write",
           "file_sha256", "resume_seed"]

ALGOS = ("ddpg", "td3", "sac")
REWARDS = ("urm", "brf")
DEFAULT_MODEL = "models/torcs.yaml"
#: the tasks: movemo.sim.envs.TRACKS's keys (kept here so that this module stays light)
ENVS = ("racetrack", "racetrack-large", "racetrack-oval")
#: [s] one env step: highway-env's racetracks run the policy at 5 Hz
STEP_S = 0.2
#: fields added after the first sweeps, left out of ``to_json`` at their defaults so
#: that earlier runs keep their cache keys and their checkpoints resume
_LATER_FIELDS = {"paired": False, "min_speed": 0.0}


class CheckpointError(MovemoError, ValueError):
    """A checkpoint cannot be resumed: damaged, of another configuration or model."""


#: what to do about a damaged checkpoint (part of its error messages)
START_AGAIN = "; --no-resume (resume=False) starts the run again"


@dataclass(frozen=True)
class RunConfig:
    """Everything that defines a run (its hash keys the benchmark's cache).

    Attributes:
        reward: ``"urm"`` (reward model via the monitor) or ``"brf"``.
        model: reward-model YAML; monitored passively for BRF runs too.
        algo: ``"ddpg"`` (the paper's), ``"td3"`` or ``"sac"``.
        env: a track of :data:`ENVS` (highway-env racetrack-v1, -large-v1, -oval-v1).
        opponents: highway-env ``other_vehicles`` (0 = alone).
        steps: env-step budget (all envs together).
        seed: seeds the agent, the envs and the evaluation episodes.
        n_envs: parallel envs in one process (DummyVecEnv).
        eval_every: env steps between evaluation episodes.
        laps: laps an evaluation episode must complete for the criterion.
        eval_max_steps: cap on an evaluation episode [steps of 0.2 s].
        brf_units: ``"kmh"`` (speedX as the signal, like gym_torcs) or ``"ms"``.
        learning_starts: random-action steps before the first update.
        net: hidden layer sizes of actor and critic.
        record_signals: keep trackPos, speedX, damage of env 0 for every step.
        env_config: extra highway-env config entries.
        paired: training episode ``k`` starts from a placement that depends on the
            seed and ``k`` only (:class:`movemo.sim.envs.PairedEpisodes`), so the
            URM and BRF runs of one seed meet the same opponent placements.
        min_speed: [km/h] the speed variant of the criterion also asks the
            evaluation episode's mean speed to be at least this; a run stops when
            both criteria are met (0: the plain criterion only, as before).
    """

    reward: str = "urm"
    model: str = DEFAULT_MODEL
    algo: str = "ddpg"
    env: str = "racetrack"
    opponents: int = 0
    steps: int = 20_000
    seed: int = 0
    n_envs: int = 1
    eval_every: int = 500
    laps: float = 10.0
    eval_max_steps: int = 3_000
    brf_units: str = "kmh"
    learning_starts: int = 1_000
    net: tuple = (256, 256)
    record_signals: bool = False
    env_config: tuple = ()
    paired: bool = False
    min_speed: float = 0.0

    def __post_init__(self) -> None:
        checks = [(self.reward in REWARDS, f"reward must be one of {REWARDS}"),
                  (self.algo in ALGOS, f"algo must be one of {ALGOS}"),
                  (self.env in ENVS, f"env must be one of {ENVS}"),
                  (self.min_speed >= 0, "min_speed must be >= 0"),
                  (self.opponents >= 0, "opponents must be >= 0"),
                  (self.steps > 0 and self.n_envs >= 1 and self.eval_every > 0,
                   "steps, n_envs and eval_every must be positive"),
                  (self.laps > 0, "laps must be > 0"),
                  (self.brf_units in BRF_UNITS, f"brf_units must be one of {sorted(BRF_UNITS)}")]
        for ok, message in checks:
            if not ok:
                raise ValueError(f"{message}: {self}")

    def to_json(self) -> dict:
        d = asdict(self)
        d["net"] = list(self.net)
        d["env_config"] = [list(kv) for kv in self.env_config]
        for name, default in _LATER_FIELDS.items():
            if d[name] == default:
                del d[name]
        return d


# ---------------------------------------------------------------- construction
def make_env(config: RunConfig, model: Any, seed: int | None, training: bool = True,
             env_index: int = 0):
    """racetrack -> TORCS signals -> monitor (active for URM) -> BRF (active for BRF).

    Whatever the arm, every step's info carries both rewards: ``info["movemo"]``
    (the monitor) and ``info["brf"]``. Evaluation envs keep the env's reward
    (both passive): evaluation reads the two rewards from ``info``. A paired run's
    training envs seed each episode from the run's seed (``PairedEpisodes``).
    """
    from movemo.sim.envs import PairedEpisodes, make_racetrack_env
    from movemo.train.brf import BRFWrapper
    from movemo.train.monitoring import monitor_wrapper

    env: Any = make_racetrack_env(opponents=config.opponents, seed=seed, track=config.env,
                                  config=dict(config.env_config) or None)
    if training and config.paired:
        env = PairedEpisodes(env, config.seed, env_index)
    if not training:
        # highway-env truncates racetrack episodes after 300 s (1500 steps); K laps
        # at a modest speed need longer: eval_max_steps is the evaluation's own cap.
        road_env: Any = env.unwrapped  # highway-env's AbstractEnv (untyped): its config dict
        hz = road_env.config["policy_frequency"]
        road_env.config["duration"] = config.eval_max_steps / hz + 1.0
    urm_active = training and config.reward == "urm"
    brf_active = training and config.reward == "brf"
    monitored = monitor_wrapper(env, model, passive=not urm_active)
    both = BRFWrapper(monitored, units=config.brf_units, passive=not brf_active)
    return _scaled_observation(both)


def _scaled_observation(env):
    """Map the signal vector affinely from its declared bounds to [-1, 1].

    The raw signals span [0, 200] m (range finders) to [-100, 300] km/h; SB3's
    MLPs do not normalise Box observations, and a fixed affine map (unlike
    VecNormalize) has no state to checkpoint. The rewards still read the
    unscaled ``info["signals"]``.
    """
    import gymnasium as gym

    lo = env.observation_space.low.astype(np.float64)
    hi = env.observation_space.high.astype(np.float64)
    scale, shift = 2.0 / (hi - lo), -1.0 - 2.0 * lo / (hi - lo)
    space = gym.spaces.Box(-1.0, 1.0, shape=lo.shape, dtype=np.float32)
    return gym.wrappers.TransformObservation(
        env, lambda obs: (obs * scale + shift).astype(np.float32), space)


def algo_hyperparameters(config: RunConfig, n_actions: int = 2) -> dict:
    """SB3 keyword arguments: identical for both reward arms (no per-arm tuning).

    SB3 defaults except: a (256, 256) network (SB3's DDPG/TD3 default (400, 300)
    was 1.5x slower per update here), Gaussian exploration noise 0.2 for DDPG and
    TD3 (SB3 has none by default; TORCS DDPG used Ornstein-Uhlenbeck), 1000
    random steps first and a replay buffer of the whole budget.
    """
    from stable_baselines3.common.noise import NormalActionNoise

    kw = {"learning_starts": config.learning_starts, "batch_size": 256,
          "buffer_size": max(config.steps, 10_000), "gamma": 0.99,
          "policy_kwargs": {"net_arch": list(config.net)}}
    if config.algo in ("ddpg", "td3"):
        kw["action_noise"] = NormalActionNoise(np.zeros(n_actions), 0.2 * np.ones(n_actions))
    return kw


def make_agent(config: RunConfig, vec_env: Any):
    """A fresh SB3 agent (MlpPolicy, CPU) with :func:`algo_hyperparameters`."""
    return _agent_class(config.algo)("MlpPolicy", vec_env, seed=config.seed, device="cpu",
                                     verbose=0, **algo_hyperparameters(config))


def _agent_class(algo: str):
    from stable_baselines3 import DDPG, SAC, TD3

    return {"ddpg": DDPG, "td3": TD3, "sac": SAC}[algo]


# ---------------------------------------------------------------- the callback
def _make_callback_class():
    from stable_baselines3.common.callbacks import BaseCallback

    from movemo.train.monitoring import step_locations, step_reward

    class CriterionCallback(BaseCallback):
        """Accumulates Table-I statistics, evaluates, checkpoints, stops at the criterion."""

        def __init__(self, run: _Run) -> None:
            super().__init__()
            self.run = run

        def _on_training_start(self) -> None:
            n = self.training_env.num_envs
            self.ep_urm, self.ep_brf = np.zeros(n), np.zeros(n)
            self.ep_crash = np.zeros(n, dtype=bool)
            self.run.progress_start(self.num_timesteps)

        def _on_step(self) -> bool:
            run = self.run
            for i, (info, done) in enumerate(zip(self.locals["infos"], self.locals["dones"])):
                sig = info["signals"]
                run.stats.record_step(sig, step_locations(info))
                self.ep_urm[i] += step_reward(info)
                self.ep_brf[i] += float(info["brf"])
                self.ep_crash[i] |= bool(info.get("crashed", False))
                if i == 0 and run.trace is not None:
                    run.trace.append((float(sig["trackPos"]), float(sig["speedX"]),
                                      float(sig["damage"])))
                if done:
                    off = abs(float(sig["trackPos"])) > 1.0
                    run.stats.record_episode(self.ep_urm[i], self.ep_brf[i],
                                             self.ep_crash[i], off, float(info.get("laps", 0.0)))
                    self.ep_urm[i] = self.ep_brf[i] = 0.0
                    self.ep_crash[i] = False
            run.progress_update(self.num_timesteps)
            if self.num_timesteps >= run.next_eval:
                return not run.evaluate_and_checkpoint(self.model, self.num_timesteps,
                                                       self.training_env)
            return True

    return CriterionCallback


# ---------------------------------------------------------------- the run
class _Run:
    """Mutable state of one run between checkpoints."""

    def __init__(self, config: RunConfig, outdir: Path | None, progress: bool) -> None:
        import movemo

        self.config = config
        self.outdir = outdir
        self.model_rm = movemo.load_model(config.model)
        self.model_sha256 = file_sha256(Path(config.model))  # what a resume compares
        self.model_changes: list[dict] = []
        self.stats = TrainingStats()
        self.evals: list[dict] = []
        self.reached_at: dict | None = None
        self.speed_reached_at: dict | None = None  # the speed variant (min_speed)
        self.stats_at_criterion: dict | None = None  # Table-I statistics when reached
        self.elapsed = 0.0
        self.cpu_elapsed = 0.0  # [s] CPU time of the earlier parts of a resumed run
        self.next_eval = config.eval_every
        self.trace: list | None = [] if config.record_signals else None
        self.eval_env = make_env(config, self.model_rm, seed=None, training=False)
        self.detector = CriterionDetector(config.laps)
        self._t0 = time.perf_counter()
        self._cpu0 = time.process_time()
        self._progress = _Progress(config) if progress else None

    # -- time and progress
    def wall(self) -> float:
        return self.elapsed + time.perf_counter() - self._t0

    def cpu(self) -> float:
        """CPU time of this process for the run: on a shared machine, the rate to plan with."""
        return self.cpu_elapsed + time.process_time() - self._cpu0

    def progress_start(self, step: int) -> None:
        if self._progress:
            self._progress.start(step)

    def progress_update(self, step: int) -> None:
        if self._progress:
            self._progress.update(step, self)

    def progress_stop(self) -> None:
        if self._progress:
            self._progress.stop()

    # -- evaluation
    def evaluate(self, agent: Any, step: int, keep_trace: bool = False):
        def act(obs):
            return agent.predict(obs, deterministic=True)[0]

        from movemo.sim.signals import lap_progress

        ep = run_evaluation_episode(self.eval_env, act, self.detector, lap_progress,
                                    self.config.eval_max_steps,
                                    seed=self.config.seed + 100_000 + len(self.evals),
                                    keep_trace=keep_trace)
        record = {"step": step, "episodes": self.stats.episodes, "wall_s": self.wall(),
                  "cpu_s": self.cpu(), **ep.to_json()}
        self.evals.append(record)
        return record

    def evaluate_and_checkpoint(self, agent: Any, step: int, vec_env: Any = None) -> bool:
        """Evaluate; checkpoint; True if the criteria are reached (stop training)."""
        while self.next_eval <= step:
            self.next_eval += self.config.eval_every
        record = self.evaluate(agent, step)
        if record["reached"] and self.reached_at is None:
            self.reached_at = record
            self.stats_at_criterion = self.stats.summary()
        if (record["reached"] and self.speed_reached_at is None
                and record["mean_speed"] >= self.config.min_speed):
            self.speed_reached_at = record
        self.save_checkpoint(agent, step, vec_env)
        return self.done()

    def done(self) -> bool:
        """Both criteria met (they are one when ``min_speed`` is 0)."""
        return self.reached_at is not None and self.speed_reached_at is not None

    # -- checkpoints
    def checkpoint_dir(self) -> Path | None:
        return None if self.outdir is None else self.outdir / "checkpoint"

    def save_checkpoint(self, agent: Any, step: int, vec_env: Any = None) -> None:
        """Write the checkpoint of ``step``; the previous one stays valid until the end.

        The agent and the replay buffer go to new files named by the step, then
        ``state.json`` (naming them, with their SHA-256) replaces the old state: the
        commit. Only then are the previous checkpoint's files removed.
        """
        d = self.checkpoint_dir()
        if d is None:
            return
        d.mkdir(parents=True, exist_ok=True)
        names = {"model": f"model-{step:09d}.zip", "replay_buffer": f"replay_buffer-{step:09d}.pkl"}
        files = {"model": {"name": names["model"], "sha256": atomic_write(d / names["model"], agent.save)},
                 "replay_buffer": {"name": names["replay_buffer"],
                                   "sha256": atomic_write(d / names["replay_buffer"],
                                                          agent.save_replay_buffer)}}
        state = {"format": CHECKPOINT_FORMAT, "config": self.config.to_json(), "step": step,
                 "elapsed": self.wall(), "cpu_elapsed": self.cpu(), "next_eval": self.next_eval,
                 "stats": self.stats.to_json(),
                 "evals": self.evals, "reached_at": self.reached_at, "trace": self.trace,
                 "files": files, "model_sha256": self.model_sha256,
                 "model_changes": self.model_changes, "rng": _rng_state(agent),
                 "speed_reached_at": self.speed_reached_at,
                 "stats_at_criterion": self.stats_at_criterion,
                 "episode_counters": _episode_counters(vec_env, self.config)}
        atomic_write(d / "state.json", lambda f: f.write(json.dumps(state).encode()))
        _remove_stale(d, keep={"state.json", *names.values()})

    def load_checkpoint(self, vec_env: Any, allow_model_change: bool = False):
        """The agent from the checkpoint (or None), restoring this run's state.

        Everything is checked before use: ``state.json`` parses and has its fields,
        the configuration is this run's (but for the step budget), the reward model's
        SHA-256 is the one trained with (unless ``allow_model_change``), the agent
        and replay-buffer files are there with the recorded SHA-256 and load.

        Raises:
            CheckpointError: (``file:line:col: message``) the checkpoint cannot be resumed.
        """
        d = self.checkpoint_dir()
        if d is None or not (d / "state.json").exists():
            return None
        state = _read_state(d / "state.json")
        if _without_budget(state["config"]) != _without_budget(self.config.to_json()):
            raise CheckpointError(f"checkpoint belongs to another configuration: "
                                  f"{state['config']} != {self.config.to_json()}",
                                  SourcePos(str(d / "state.json")))
        self._check_model(state, d / "state.json", allow_model_change)
        model_file, buffer_file = _checked_files(d, state)
        agent_cls = _agent_class(self.config.algo)
        try:
            agent = agent_cls.load(model_file, env=vec_env, device="cpu")
        except Exception as e:  # noqa: BLE001 - whatever SB3 raises on a bad file
            raise CheckpointError(f"cannot load the agent: {type(e).__name__}: {e}{START_AGAIN}",
                                  SourcePos(str(model_file))) from None
        try:
            agent.load_replay_buffer(buffer_file)
        except Exception as e:  # noqa: BLE001 - whatever SB3 raises on a bad file
            raise CheckpointError(f"cannot load the replay buffer: {type(e).__name__}: {e}{START_AGAIN}",
                                  SourcePos(str(buffer_file))) from None
        try:
            stats = TrainingStats.from_json(state["stats"])
            trace = None if self.trace is None else [tuple(t) for t in state.get("trace") or []]
        except (TypeError, ValueError) as e:
            raise CheckpointError(f"damaged checkpoint state: {e}{START_AGAIN}",
                                  SourcePos(str(d / "state.json"))) from None
        self.stats, self.trace = stats, trace
        self.evals, self.reached_at = state["evals"], state.get("reached_at")
        self.stats_at_criterion = state.get("stats_at_criterion")
        # a checkpoint of an older movemo (no speed variant): the two criteria were one
        self.speed_reached_at = state.get("speed_reached_at", self.reached_at)
        self.elapsed, self.next_eval = state["elapsed"], state["next_eval"]
        self.cpu_elapsed = float(state.get("cpu_elapsed", 0.0))
        # SB3's load reseeded every generator and the envs with the run's seed: the
        # first part's streams would start over. Continue them instead; the envs
        # (whose state is lost) start a fresh episode from a seed of their own.
        vec_env.seed(resume_seed(self.config.seed, int(state["step"])))
        if self.config.paired and state.get("episode_counters"):
            # paired envs continue their episode sequence (the lost episode starts again)
            for i, k in enumerate(state["episode_counters"]):
                vec_env.env_method("set_wrapper_attr", "episode", int(k), indices=[i])
        if state.get("rng") is not None:
            try:
                _restore_rng(state["rng"], agent)
            except (TypeError, ValueError, KeyError, IndexError, RuntimeError) as e:
                raise CheckpointError(f"damaged random-generator state: {e}{START_AGAIN}",
                                      SourcePos(str(d / "state.json"))) from None
        return agent

    def _check_model(self, state: dict, where: Path, allow_change: bool) -> None:
        self.model_changes = list(state.get("model_changes") or [])
        saved = state.get("model_sha256")
        if saved is None or saved == self.model_sha256:
            return  # (a checkpoint of an older movemo records no hash: nothing to compare)
        if not allow_change:
            raise CheckpointError(
                f"the reward model {self.config.model} changed since the checkpoint (sha256 "
                f"{saved[:12]}... then, {self.model_sha256[:12]}... now): resuming would mix the "
                "statistics of two models; pass --allow-model-change (allow_model_change=True) "
                "to resume anyway, or --no-resume to start again", SourcePos(str(where)))
        self.model_changes.append({"step": state["step"], "from": saved, "to": self.model_sha256})


#: version of the checkpoint layout written by :meth:`_Run.save_checkpoint`
CHECKPOINT_FORMAT = 2

#: the fields of ``state.json`` and their JSON types
_STATE_FIELDS: dict[str, type | tuple[type, ...]] = {
    "config": dict, "step": int, "elapsed": (int, float), "next_eval": int, "stats": dict, "evals": list}


def _read_state(path: Path) -> dict:
    pos = SourcePos(str(path))
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise CheckpointError(f"cannot read the checkpoint state: {e}{START_AGAIN}", pos) from None
    try:
        state = json.loads(text)
    except json.JSONDecodeError as e:
        raise CheckpointError(f"damaged checkpoint state (not JSON: {e.msg}){START_AGAIN}",
                              SourcePos(str(path), e.lineno, e.colno)) from None
    if not isinstance(state, dict):
        raise CheckpointError(f"damaged checkpoint state (not a JSON object){START_AGAIN}", pos)
    for key, kind in _STATE_FIELDS.items():
        if not isinstance(state.get(key), kind) or isinstance(state.get(key), bool):
            raise CheckpointError(f"damaged checkpoint state: {key!r} missing or of the wrong type{START_AGAIN}",
                                  pos)
    return state


def _checked_files(d: Path, state: dict) -> tuple[Path, Path]:
    """The agent and replay-buffer files of ``state``, present and with their SHA-256."""
    files = state.get("files")
    if files is None:  # a checkpoint of an older movemo: fixed names, no hashes
        out = (d / "model.zip", d / "replay_buffer.pkl")
        for p in out:
            if not p.is_file():
                raise CheckpointError(f"checkpoint file missing{START_AGAIN}", SourcePos(str(p)))
        return out
    found: list[Path] = []
    for key in ("model", "replay_buffer"):
        entry = files.get(key) if isinstance(files, dict) else None
        if not isinstance(entry, dict):
            entry = {}  # no entry: refused below, as a missing name
        name = entry.get("name")
        if not isinstance(name, str) or Path(name).name != name or name in ("", ".", ".."):
            raise CheckpointError(f"damaged checkpoint state: bad file entry {key!r}{START_AGAIN}",
                                  SourcePos(str(d / "state.json")))
        p = d / name
        if not p.is_file():
            raise CheckpointError(f"checkpoint file missing{START_AGAIN}", SourcePos(str(p)))
        if file_sha256(p) != entry.get("sha256"):
            raise CheckpointError("checkpoint file damaged (its SHA-256 is not the one recorded "
                                  f"in state.json){START_AGAIN}", SourcePos(str(p)))
        found.append(p)
    return found[0], found[1]


def _remove_stale(d: Path, keep: set[str]) -> None:
    """Remove the files of earlier checkpoints and temporaries of killed writes."""
    for p in d.iterdir():
        stale = (p.name.startswith((".tmp-", "model-", "replay_buffer-"))
                 or p.name in ("model.zip", "replay_buffer.pkl", "state.json.tmp"))
        if stale and p.name not in keep and p.is_file():
            with contextlib.suppress(OSError):
                p.unlink()


def atomic_write(path: Path, write: Callable[[Any], Any]) -> str:
    """``write(f)`` into a temporary file beside ``path``, fsync, rename over ``path``.

    A reader (or a kill at any moment) sees the old file or the complete new one,
    never a part. Returns the SHA-256 of what was written.
    """
    path = Path(path)
    tmp = path.with_name(f".tmp-{os.getpid()}-{path.name}")
    try:
        with open(tmp, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        digest = file_sha256(tmp)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    _fsync_dir(path.parent)
    return digest


def _fsync_dir(d: Path) -> None:
    try:  # the rename itself reaches the disk (POSIX; not possible everywhere)
        fd = os.open(d, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def resume_seed(seed: int, step: int) -> int:
    """The envs' seed when a run resumes at ``step``: not the first part's, reproducible."""
    return int(np.random.SeedSequence([seed, step]).generate_state(1)[0] >> 1)


def _rng_state(agent: Any) -> dict:
    """The generators that drive the agent's exploration and updates, as JSON."""
    import torch

    legacy = np.random.get_state(legacy=True)
    assert isinstance(legacy, tuple)  # the global generator is MT19937: the tuple form
    name, keys, pos, has_gauss, cached = legacy
    version, internal, gauss = random.getstate()
    return {"python": [version, list(internal), gauss],
            "numpy": [name, keys.tolist(), int(pos), int(has_gauss), float(cached)],
            "torch": base64.b64encode(torch.get_rng_state().numpy().tobytes()).decode("ascii"),
            "action_space": agent.action_space.np_random.bit_generator.state}


def _restore_rng(rng: dict, agent: Any) -> None:
    import torch

    version, internal, gauss = rng["python"]
    random.setstate((int(version), tuple(int(x) for x in internal), gauss))
    name, keys, pos, has_gauss, cached = rng["numpy"]
    np.random.set_state((str(name), np.array(keys, dtype=np.uint32), int(pos), int(has_gauss),
                         float(cached)))
    raw = bytearray(base64.b64decode(rng["torch"], validate=True))
    torch.set_rng_state(torch.frombuffer(raw, dtype=torch.uint8).clone())
    agent.action_space.np_random.bit_generator.state = rng["action_space"]


def _episode_counters(vec_env: Any, config: RunConfig) -> list[int] | None:
    """Each paired training env's next episode index; the lost episode is replayed."""
    if vec_env is None or not config.paired:
        return None
    return [max(int(k) - 1, 0) for k in vec_env.env_method("get_wrapper_attr", "episode")]


def _without_budget(config: dict) -> dict:
    # A run may be resumed with a larger (or smaller) step budget.
    return {k: v for k, v in config.items() if k != "steps"}


class _Progress:
    """A rich progress bar with the last evaluation's laps (SB3's needs tqdm)."""

    def __init__(self, config: RunConfig) -> None:
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self.bar = Progress(TextColumn("{task.description}"), BarColumn(),
                            MofNCompleteColumn(), TimeElapsedColumn(), TimeRemainingColumn(),
                            TextColumn("{task.fields[info]}"))
        self.total = config.steps
        self.name = f"{config.reward}/{config.algo}/seed {config.seed}"

    def start(self, step: int) -> None:
        self.bar.start()
        self.task = self.bar.add_task(self.name, total=self.total, completed=step, info="")

    def update(self, step: int, run: _Run) -> None:
        last = run.evals[-1] if run.evals else None
        info = "" if last is None else f"eval@{last['step']}: {last['laps']:.2f} laps"
        self.bar.update(self.task, completed=step, info=info)

    def stop(self) -> None:
        self.bar.stop()


# ---------------------------------------------------------------- entry point
def train_run(config: RunConfig, outdir: str | Path | None = None,
              progress: bool = False, resume: bool = True, allow_model_change: bool = False) -> dict:
    """Train one agent until the criterion or the budget; return the run's result.

    Args:
        config: the run.
        outdir: where checkpoints, ``result.json`` and ``agent.zip`` go (None: nowhere).
        progress: show a progress bar.
        resume: continue from ``outdir/checkpoint`` if it exists.
        allow_model_change: resume even if the reward-model file changed since the
            checkpoint (recorded in ``model_changes`` of the result).

    Raises:
        CheckpointError: the checkpoint is damaged, of another configuration, or of
            another version of the model file.

    Returns:
        A JSON-able dict: ``config``, ``reached``, ``steps_to_criterion``,
        ``episodes_to_criterion``, ``hours_to_criterion`` (None if not reached),
        the Table-I statistics of the training steps (``center_pct``,
        ``stuck_pct``, ``crashes``, ``mean_speed``, ...), ``final_eval`` (returns
        under both rewards), ``evals`` (the learning curve), versions.
    """
    import torch
    from stable_baselines3.common.vec_env import DummyVecEnv

    torch.set_num_threads(1)  # 2 threads made SB3 updates ~50x slower here (NOTES)
    outdir = None if outdir is None else Path(outdir)
    run = _Run(config, outdir, progress)
    vec_env = DummyVecEnv([_env_factory(config, run.model_rm, config.seed + i, i)
                           for i in range(config.n_envs)])
    vec_env.seed(config.seed)
    agent = run.load_checkpoint(vec_env, allow_model_change) if resume else None
    if agent is None:
        agent = make_agent(config, vec_env)
    run._t0, run._cpu0 = time.perf_counter(), time.process_time()
    done = agent.num_timesteps
    if not run.done() and done < config.steps:
        callback = _make_callback_class()(run)
        try:
            agent.learn(config.steps - done, callback=callback, reset_num_timesteps=done == 0)
        finally:
            run.progress_stop()
    final = run.evals[-1] if run.evals and run.evals[-1]["step"] == agent.num_timesteps \
        else run.evaluate(agent, agent.num_timesteps)
    result = _result(run, agent.num_timesteps, final)
    if outdir is not None:
        outdir.mkdir(parents=True, exist_ok=True)
        atomic_write(outdir / "agent.zip", agent.save)
        atomic_write(outdir / "result.json", lambda f: f.write(json.dumps(result, indent=1).encode()))
        if run.trace is not None:
            signals = np.asarray(run.trace, dtype=np.float32)
            atomic_write(outdir / "signals.npz", lambda f: np.savez_compressed(f, signals=signals))
    vec_env.close()
    return result


def _env_factory(config: RunConfig, model: Any, seed: int, env_index: int):
    return lambda: make_env(config, model, seed=seed, training=True, env_index=env_index)


def _at_criterion(record: dict | None) -> dict | None:
    """What a driver sees of the evaluation episode that met a criterion."""
    if record is None:
        return None
    laps = float(record["laps"])
    return {"step": record["step"], "episodes": record["episodes"],
            "hours": record["wall_s"] / 3600.0, "mean_speed": record["mean_speed"],
            "lap_time_s": record["steps"] * STEP_S / laps if laps > 0 else None}


def _result(run: _Run, steps_done: int, final: dict) -> dict:
    reached = run.reached_at
    stats = run.stats.summary()
    return {
        "config": run.config.to_json(),
        "reached": reached is not None,
        "steps_to_criterion": None if reached is None else reached["step"],
        "episodes_to_criterion": None if reached is None else reached["episodes"],
        "hours_to_criterion": None if reached is None else reached["wall_s"] / 3600.0,
        "steps_done": steps_done,
        "wall_s": run.wall(),
        "cpu_s": run.cpu(),
        "steps_per_s": run.stats.steps / max(run.wall(), 1e-9),
        **stats,
        # Table I's statistics cover the training up to the (plain) criterion; a run
        # that went on for the speed variant also reports them at its end (above).
        **(run.stats_at_criterion or {}),
        "stats_at_end": stats,
        "at_criterion": _at_criterion(reached),
        "speed_criterion": {"min_speed": run.config.min_speed,
                            "reached": run.speed_reached_at is not None,
                            **(_at_criterion(run.speed_reached_at) or {})},
        "final_eval": {"urm_return": final["urm_return"], "brf_return": final["brf_return"],
                       "laps": final["laps"], "reached": final["reached"],
                       "steps": final["steps"], "step": final["step"]},
        "evals": run.evals,
        "episode_returns": {"urm": run.stats.episode_urm, "brf": run.stats.episode_brf,
                            "end_step": run.stats.episode_end_step},
        "model_sha256": run.model_sha256,
        "model_changes": run.model_changes,
        "monitor": _monitor_kind(),
        "versions": _versions(),
    }


def _monitor_kind() -> str:
    return "compiled (movemo.monitor.gym.MonitorWrapper)"


def _versions() -> dict:
    import platform

    import gymnasium
    import highway_env
    import stable_baselines3
    import torch

    import movemo

    return {"movemo": movemo.__version__, "stable_baselines3": stable_baselines3.__version__,
            "torch": torch.__version__, "gymnasium": gymnasium.__version__,
            "highway_env": getattr(highway_env, "__version__", "?"),
            "python": platform.python_version(), "machine": platform.machine(),
            "processor": platform.processor() or platform.machine()}
