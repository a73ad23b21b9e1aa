"""Replay counterexamples and witnesses: through the monitor and in highway-env.

- :func:`replay_trace`: the trace through the reference semantics (reals and
  float64) and the compiled monitor, step by step;
- :func:`float_diff`: where the reals and float64 differ on a trace's inputs
  (locations, guards, rewards), in every replay's result;
- :func:`replay_to_dir`: that, plus driving ``racetrack-v1`` to the trace, a GIF, a
  PNG strip, a Fig.-4-style plot and ``replay.json``;
- :func:`replay_failed` (query results) and :func:`replay_traces` (trace files,
  what ``movemo verify --replay DIR`` calls): every violated/reachable query;
- :mod:`movemo.replay.cases`: counterexamples saved as regression cases
  (``movemo.testing.assert_case_fixed``);
- :mod:`movemo.replay.falsify`: closed-loop search for violations in the simulator.

highway-env, matplotlib and imageio are imported only when used.
"""

from movemo.replay.float_diff import FloatDiff, float_diff
from movemo.replay.replay import ReplayResult, Status, StepReplay, replay_trace
from movemo.replay.run import ReplayReport, replay_failed, replay_to_dir, replay_traces
from movemo.replay.traces import TraceDoc, as_trace_doc, load_trace, loads_trace

__all__ = ["replay_trace", "float_diff", "FloatDiff", "replay_to_dir", "replay_failed", "replay_traces",
           "ReplayResult", "ReplayReport", "StepReplay", "Status", "TraceDoc", "load_trace", "loads_trace",
           "as_trace_doc"]
