"""A huge value computed through exp is compared by its relative error (movemo.balls.MAX_RADIUS).

``exp(exp(clamp(sqrt(1e6), -20, 5)))`` is exp(exp(5)) = 2.9e64; its 60-digit error bound
is about 1.4e13, far above the absolute 2^-20 a ball could have, so every replay of the
model was undecided at step 1 and each of its queries ended ``unknown (spurious
counterexample ... not decided over the reals)`` (fuzz seed 12000203: 4 queries). The
value is decided against every constant a model writes: the bound is now relative.
"""

from __future__ import annotations

from fractions import Fraction

import pytest

from movemo.balls import Ball, CheckedExactOps, Undecided
from movemo.lang.loader import loads_model
from movemo.lang.properties import loads_properties
from movemo.verify import verify_properties
from movemo.verify.results import Verdict, VerifyOptions

MODEL = """movemo: 1
name: huge
signals: {s1: [-1, 1]}
automata:
  A0:
    initial: l0
    locations:
      l0: {reward: "(min(cos(s1)) + exp(exp(clamp(sqrt(1e6), -20, 5))))"}
"""


def test_a_huge_ball_is_decided_against_small_constants_and_refused_as_an_argument():
    big = CheckedExactOps.fn("exp", CheckedExactOps.fn("exp", Fraction(5)))
    assert isinstance(big, Ball) and big.radius > 1
    assert big > 10 ** 60 and big < 10 ** 65 and big != Fraction(9, 20)
    with pytest.raises(Undecided):   # cos of it is not known to one digit
        CheckedExactOps.fn("cos", big)


def test_queries_of_a_model_with_a_huge_exp_are_answered():
    model = loads_model(MODEL, "huge.yaml")
    props = loads_properties("A[] reward < 1e60\nE<> s1 > 0.5\nE<> reward < 100\n", model, "q.q")
    res = verify_properties(model, props, VerifyOptions(depth=3, timeout=20.0, jobs=1))
    assert [r.verdict for r in res] == [Verdict.VIOLATED, Verdict.REACHABLE, Verdict.UNREACHABLE], \
        [r.reason for r in res]


def test_exp_tanh_sqrt_of_a_wide_ball_enclose_the_values_at_its_ends():
    import mpmath
    from hypothesis import given, settings
    from hypothesis import strategies as st

    @settings(max_examples=120, deadline=None)
    @given(name=st.sampled_from(["exp", "tanh", "sqrt"]),
           c=st.fractions(min_value=-3000, max_value=3000, max_denominator=97),
           r=st.fractions(min_value=1, max_value=400, max_denominator=13),
           t=st.fractions(min_value=-1, max_value=1, max_denominator=50))
    def check(name, c, r, t):
        if name == "sqrt":
            c = abs(c) + r + Fraction(1, 3)   # (the ball must lie above 0)
        try:
            b = CheckedExactOps.fn(name, Ball(c, r))
        except Undecided:
            return
        x = c + t * r                          # a point of the ball
        with mpmath.workdps(120):
            real = getattr(mpmath, name)(mpmath.mpf(x.numerator) / x.denominator)
            cen, rad = Fraction(b.numerator, b.denominator), getattr(b, "radius", Fraction(0))
            lo = mpmath.mpf((cen - rad).numerator) / (cen - rad).denominator
            hi = mpmath.mpf((cen + rad).numerator) / (cen + rad).denominator
            slack = mpmath.mpf(10) ** -100 * max(1, abs(real))
            assert lo - slack <= real <= hi + slack, (name, c, r, t)

    check()
