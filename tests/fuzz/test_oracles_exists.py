"""The bound oracles read a trace whose last step is certified by the intermediate value
theorem (SPEC 5's ``"exists"``): fuzz seed 11000010's ``inf: A0.reward`` is 0, reached
only where ``5 == s0 ** 4 * 3.1`` keeps A0 in ``l0`` (``s0 = (5 / 3.1) ** (1/4)``,
irrational). The verifier's trace records the midpoint of the certified interval, where
A0 has left ``l0``; the oracle replayed that point and reported the trace as not reaching
the value."""

from __future__ import annotations

import copy
from fractions import Fraction

from movemo.fuzz import oracles
from movemo.lang.loader import loads_model
from movemo.lang.properties import loads_properties
from movemo.verify import verify_properties
from movemo.verify.results import Verdict, VerifyOptions

MODEL = """movemo: 1
name: fuzz
signals:
  s0: [-3, 3]
variables:
  r0: {type: real, init: 0.1}
automata:
  A0:
    initial: l0
    locations:
      l0: {}
      l1: {reward: "1"}
    edges:
      - {from: l0, to: l1, when: "(clamp(abs((-10)), 0, 5) != (((s0) ** 4) * (3 + r0)))"}
"""


def test_a_bound_reached_at_an_irrational_point_passes_its_oracle_and_a_wrong_one_does_not():
    model = loads_model(MODEL, "m.yaml")
    (prop,) = loads_properties("inf: A0.reward\n", model, "q.q")
    (r,) = verify_properties(model, (prop,), VerifyOptions(depth=5, timeout=20.0, jobs=1))
    j = r.to_json()
    assert r.verdict == Verdict.PROVED and j["value_exact"] == "0" and j["attained"], j
    assert "exists" in j["trace"], j["trace"]
    assert oracles.check_bound_trace(model, prop, Fraction(0), j["trace"]) == []
    assert oracles.check_bracket_trace(model, prop, Fraction(-1), Fraction(0), j["trace"]) == []
    # a value below what the run reaches is refused; so is a certificate moved off the root
    assert oracles.check_bound_trace(model, prop, Fraction(-1, 10 ** 6), j["trace"])
    moved = copy.deepcopy(j["trace"])
    lo, hi = Fraction(moved["exists"]["lo"]), Fraction(moved["exists"]["hi"])
    moved["exists"]["lo"], moved["exists"]["hi"] = str(lo + 1), str(hi + 1)
    assert oracles.check_bound_trace(model, prop, Fraction(0), moved)
