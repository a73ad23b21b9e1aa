"""An IVT certificate on a signal with a wide range (movemo.verify.ivt.ABS_WIDTH).

Fuzz seed 11000032: ``assume exp(clamp(s2, -20, 5)) == s1 + 1e-9`` with ``s2`` fixed at
2 and ``s1`` in [-1e9, 1e9] holds only at the irrational ``s1 = e^2 - 1e-9``, so every
run is irrational. The segment was bisected to 2^-40 of the range (1.8e-3), wider than
a ball may be (2^-20), and the certificate was refused: ``unknown``. It now stops at
2^-40 of the magnitude too.
"""

from __future__ import annotations

from movemo.lang.loader import loads_model
from movemo.lang.properties import loads_properties
from movemo.verify import verify_properties
from movemo.verify.results import Verdict, VerifyOptions

MODEL = """movemo: 1
name: wide
signals:
  s1: [-1e9, 1e9]
  s2: [2, 2]
assume:
  - "(exp(clamp(s2, -20, 5)) == (s1 + 1e-9))"
clocks: [c0]
automata:
  A0:
    initial: l0
    locations:
      l0: {reward: "c0"}
"""


def test_an_environment_met_only_at_an_irrational_point_of_a_wide_range_is_certified():
    model = loads_model(MODEL, "wide.yaml")
    props = loads_properties("A[] c0 < -0.1\nE<> s1 > 7.389\nE<> s1 > 7.39\n", model, "q.q")
    res = verify_properties(model, props, VerifyOptions(depth=3, timeout=20.0, jobs=1))
    assert [r.verdict for r in res[:2]] == [Verdict.VIOLATED, Verdict.REACHABLE], [r.reason for r in res]
    assert all(r.trace is not None and r.trace.exists is not None for r in res[:2])
    # s1 is e^2 - 1e-9 = 7.38905... on every run: never above 7.39
    assert res[2].verdict != Verdict.REACHABLE, res[2]
