"""The model of issue 12, shared by the float64 tests (verify, sanity checks, replay).

``A[] Lane.Inside imply Lane.reward > 0`` is proved over the reals, yet at
``tp = BELOW`` the float64 semantics (and so the monitor) stays in ``Inside`` with
reward ``0.0``. The guards are parameters, so a test can move the boundary.
"""

from __future__ import annotations

from movemo.lang.loader import loads_model
from movemo.lang.model import Model

_TEMPLATE = """movemo: 1
name: lane
constants: {inv: 1 / 0.45}
signals: {tp: [-1, 1]}
automata:
  Lane:
    initial: Inside
    locations:
      Inside: {reward: 1 - abs(tp) * inv}
      Edge: {reward: -1}
    edges:
      - {from: Inside, to: Edge, when: "GUARD_OUT"}
      - {from: Edge, to: Inside, when: "GUARD_IN"}
"""
BELOW = 0.44999999999999996  # the float64 just below 0.45
QUERY = "A[] Lane.Inside imply Lane.reward > 0"


def lane_text(out: str = "abs(tp) >= 0.45", back: str = "abs(tp) < 0.45") -> str:
    """The lane model's YAML with these two guards."""
    return _TEMPLATE.replace("GUARD_OUT", out).replace("GUARD_IN", back)


def lane(out: str = "abs(tp) >= 0.45", back: str = "abs(tp) < 0.45") -> Model:
    return loads_model(lane_text(out, back), "lane.yaml")
