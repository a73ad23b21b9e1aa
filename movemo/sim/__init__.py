"""Simulation adapters: TORCS signals from highway-env, placement for replay.

Importing this package does not import highway-env or gymnasium: ``signals``
imports highway-env lazily, ``envs`` and ``placement`` need gymnasium and
highway-env and are imported on first use of their names.
"""

from __future__ import annotations

from movemo.sim.signals import (
    SIGNAL_NAMES,
    TORCS_SIGNALS,
    TRACK_ANGLES_DEG,
    VECTOR_SIZE,
    TorcsSignals,
    lap_progress,
    road_geometry,
    signals_to_vector,
    vector_to_signals,
)

__all__ = [
    "SIGNAL_NAMES", "TORCS_SIGNALS", "TRACK_ANGLES_DEG", "VECTOR_SIZE",
    "TorcsSignals", "lap_progress", "road_geometry", "signals_to_vector",
    "vector_to_signals",
    "TorcsSignalObservation", "PairedEpisodes", "TRACKS", "make_racetrack_env", "make_highway_env",
    "place_ego", "place_opponents", "match_signals", "MatchResult",
]

_LAZY = {
    "TorcsSignalObservation": "movemo.sim.envs",
    "PairedEpisodes": "movemo.sim.envs",
    "TRACKS": "movemo.sim.envs",
    "make_racetrack_env": "movemo.sim.envs",
    "make_highway_env": "movemo.sim.envs",
    "place_ego": "movemo.sim.placement",
    "place_opponents": "movemo.sim.placement",
    "match_signals": "movemo.sim.placement",
    "MatchResult": "movemo.sim.placement",
}


def __getattr__(name: str):
    # Lazy so that `movemo verify` (which may read TORCS_SIGNALS) starts without
    # gymnasium and highway-env.
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'movemo.sim' has no attribute {name!r}")
