"""The same function of the same exact argument is the same real (movemo/balls.py).

A model that reads ``sin(s0)`` through a function and again through a reward compares
the two: ``A0.reward == f0`` is true over the reals. The two 60-digit balls have equal
centers and radii, so a comparison by error bounds alone can never decide it; every
query of such a model ended ``unknown (not decided over the reals)`` (fuzz seed
10000112: 4 unknowns from one model). A ball of a function of an exact argument now
names that real, and two balls naming the same real compare equal.
"""

from __future__ import annotations

from fractions import Fraction

import pytest

from movemo.balls import Ball, CheckedExactOps, Undecided
from movemo.lang.loader import loads_model
from movemo.lang.properties import loads_properties
from movemo.verify import verify_properties, witness
from movemo.verify.results import Verdict, VerifyOptions

MODEL = """movemo: 1
name: same
signals: {s0: [1, 3]}
functions:
  f0: "sin(s0)"
automata:
  A0:
    initial: l0
    locations:
      l0: {reward: "f0"}
  A1:
    initial: l0
    locations:
      l0: {reward: "ite(A0.reward == f0, 1, 0)"}
      l1: {reward: "-1"}
    edges:
      - {from: l0, to: l1, when: "exp(s0) > exp(s0)"}
reward: sum
"""


def test_balls_of_the_same_real_compare_equal():
    a, b = CheckedExactOps.fn("sin", Fraction(2)), CheckedExactOps.fn("sin", Fraction(2))
    assert isinstance(a, Ball) and a is not b
    assert a == b and a <= b and a >= b and not (a < b) and not (a > b)
    assert (a != b) is False
    # another real, however close, is still compared by the error bounds
    with pytest.raises(Undecided):
        _ = a == a + 0
    assert CheckedExactOps.fn("sin", Fraction(2)) != CheckedExactOps.fn("sin", Fraction(201, 100))
    # a function of a ball (an argument with an error bound) names no real
    c = CheckedExactOps.fn("sin", CheckedExactOps.fn("exp", Fraction(1, 3)))
    d = CheckedExactOps.fn("sin", CheckedExactOps.fn("exp", Fraction(1, 3)))
    with pytest.raises(Undecided):
        _ = c == d


def test_a_replay_decides_a_comparison_of_the_same_real():
    m = loads_model(MODEL, "same.yaml")
    (p,) = loads_properties("E<> A1.reward == 1\n", m, "p.q")
    r = witness.replay(m, p.body, p.kind, [{"s0": Fraction(2)}])
    assert r.ok and not r.undecided, r.reason


def test_verify_answers_queries_that_compare_the_same_real():
    m = loads_model(MODEL, "same.yaml")
    props = loads_properties("E<> A1.reward == 1\nA[] reward < 1.5\nA[] A1.l0\n", m, "p.q")
    res = verify_properties(m, props, VerifyOptions(depth=3, timeout=10.0, jobs=1))
    assert [r.verdict for r in res] == [Verdict.REACHABLE, Verdict.VIOLATED, Verdict.PROVED], \
        [r.reason for r in res]
