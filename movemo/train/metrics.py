"""Table-I statistics of a training run, accumulated step by step.

Both arms are measured by the same instrument: the reward model's monitor runs on
every training step (passive beside BRF runs), so ``center_pct`` is the share of
training steps in which automaton ``TrackPos`` was in ``CenterRoad`` and
``stuck_pct`` the share in which ``Stuck`` was in ``Stuck``, for URM and BRF alike;
``location_pct`` is the same share for every location of every automaton.

Per lap of training driving (``laps_driven``: the laps of each finished training
episode, backward progress counting as none): off-road events (an episode ends
when the car leaves the road, so these are the off-road episodes) and crash
episodes, divided by ``max(laps_driven, 1)`` so that a run that never drove a lap
reports its event count rather than infinity.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

__all__ = ["TrainingStats", "CENTER", "STUCK"]

#: (automaton, location) pairs the paper reports.
CENTER = ("TrackPos", "CenterRoad")
STUCK = ("Stuck", "Stuck")


@dataclass
class TrainingStats:
    """Running totals over training steps and episodes (JSON round-trips for checkpoints).

    Attributes:
        steps: env steps seen.
        episodes: training episodes finished.
        center_steps, stuck_steps: steps in CENTER / STUCK.
        located_steps: steps for which the monitor reported locations.
        speed_sum: sum of speedX [km/h].
        crashes: episodes in which the car collided (highway-env ``crashed``).
        off_road: episodes that ended off the road (|trackPos| > 1).
        episode_urm, episode_brf: per-episode returns under both rewards.
        episode_end_step: env step at which each episode ended.
        laps_driven: laps of the finished episodes, each at least 0.
        location_steps: ``{automaton: {location: steps}}``.
    """

    steps: int = 0
    episodes: int = 0
    center_steps: int = 0
    stuck_steps: int = 0
    located_steps: int = 0
    speed_sum: float = 0.0
    crashes: int = 0
    off_road: int = 0
    episode_urm: list = field(default_factory=list)
    episode_brf: list = field(default_factory=list)
    episode_end_step: list = field(default_factory=list)
    laps_driven: float = 0.0
    location_steps: dict = field(default_factory=dict)

    def record_step(self, signals: Mapping[str, Any], locations: Mapping[str, str]) -> None:
        self.steps += 1
        self.speed_sum += float(signals["speedX"])
        if locations:
            self.located_steps += 1
            self.center_steps += locations.get(CENTER[0]) == CENTER[1]
            self.stuck_steps += locations.get(STUCK[0]) == STUCK[1]
            for automaton, location in locations.items():
                counts = self.location_steps.setdefault(automaton, {})
                counts[location] = counts.get(location, 0) + 1

    def record_episode(self, urm_return: float, brf_return: float, crashed: bool,
                       off_road: bool, laps: float = 0.0) -> None:
        self.episodes += 1
        self.laps_driven += max(float(laps), 0.0)
        self.crashes += bool(crashed)
        self.off_road += bool(off_road)
        self.episode_urm.append(float(urm_return))
        self.episode_brf.append(float(brf_return))
        self.episode_end_step.append(self.steps)

    def summary(self) -> dict[str, Any]:
        n = max(self.located_steps, 1)
        return {"center_pct": 100.0 * self.center_steps / n,
                "stuck_pct": 100.0 * self.stuck_steps / n,
                "mean_speed": self.speed_sum / max(self.steps, 1),
                "crashes": self.crashes, "off_road_episodes": self.off_road,
                "episodes": self.episodes, "steps": self.steps,
                "laps_driven": self.laps_driven,
                "off_road_per_lap": self.off_road / max(self.laps_driven, 1.0),
                "crashes_per_lap": self.crashes / max(self.laps_driven, 1.0),
                "location_pct": {a: {loc: 100.0 * k / n for loc, k in sorted(counts.items())}
                                 for a, counts in sorted(self.location_steps.items())}}

    def to_json(self) -> dict:
        return asdict(self)

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> TrainingStats:
        """The statistics of a checkpoint (one of an older movemo lacks the newer fields)."""
        return cls(**data)
