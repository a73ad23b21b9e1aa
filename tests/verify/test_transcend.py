"""Every transcendental lemma holds at many points, checked with mpmath at 80 digits.

One unguarded bound once made a false property come out proved (NOTES.md): each
lemma is evaluated at a grid, random points and the edges (0, ±π/2, ±π, ±3π/2, the
rational π bounds themselves, huge and tiny arguments), with ``y`` the true value.
"""

import random
from fractions import Fraction

import mpmath
import pytest
import z3
from hypothesis import given, settings
from hypothesis import strategies as st

from movemo.verify import transcend
from movemo.verify.encode import q

mpmath.mp.dps = 250


def _points():
    pi = Fraction(mpmath.nstr(mpmath.pi, 70))
    edges = [Fraction(0), Fraction(1, 10 ** 12), transcend.PI_LO, transcend.PI_HI, transcend.PI_LO / 2,
             transcend.PI_HI / 2, 3 * transcend.PI_LO / 2, 3 * transcend.PI_HI / 2, pi, pi / 2, 3 * pi / 2,
             2 * pi, Fraction(3), Fraction(31416, 10000), Fraction(50), Fraction(10 ** 4)]
    rng = random.Random(7)
    pts = edges + [Fraction(i, 4) for i in range(41)] + [Fraction(rng.uniform(0, 20)) for _ in range(40)]
    return sorted(set(pts + [-p for p in pts]))


POINTS = _points()


def _true_value(fn, a: Fraction):
    x = mpmath.mpf(a.numerator) / a.denominator
    return getattr(mpmath, fn)(x)


def _holds(fact, a_sym, y_sym, a: Fraction, lo: Fraction, hi: Fraction) -> bool:
    """``fact`` holds for a and y (lo == hi: the true value to 240 digits)."""
    if lo == hi:
        return z3.is_true(z3.simplify(z3.substitute(fact, (a_sym, q(a)), (y_sym, q(lo)))))
    s = z3.Solver()
    s.add(a_sym == q(a), y_sym >= q(lo), y_sym <= q(hi), z3.Not(fact))
    return s.check() == z3.unsat


def _bracket(v) -> tuple[Fraction, Fraction]:
    """The true value rounded to 240 digits (a point: an interval around a value that
    touches a bound, such as cos(2π) = 1 - 1e-140, would stick out of it)."""
    c = Fraction(mpmath.nstr(v, 240))
    return c, c


@pytest.mark.parametrize("fn", ["cos", "sin", "tanh", "exp"])
def test_lemmas_hold_for_the_true_function(fn):
    a, y = z3.Real("a"), z3.Real("y")
    facts = transcend.lemmas(fn, a, y) + transcend.linear_lemmas(fn, a, y)
    # beyond these the true value rounds to a bound (tanh 300 = 1 - 1e-260) at 240 digits
    limit = {"exp": 200, "tanh": 100}.get(fn)
    for p in [p for p in POINTS if limit is None or abs(p) <= limit]:
        lo, hi = _bracket(_true_value(fn, p))
        for f in facts:
            assert _holds(f, a, y, p, lo, hi), (fn, float(p), f)


def test_sqrt_lemmas():
    """y*y == a is exact, so test at squares of rationals (sqrt exact) and negatives."""
    a, y = z3.Real("a"), z3.Real("y")
    facts = transcend.lemmas("sqrt", a, y) + transcend.linear_lemmas("sqrt", a, y)
    for r in [p for p in POINTS if p >= 0]:
        for f in facts:
            assert _holds(f, a, y, r * r, r, r), (float(r), f)
    for p in [p for p in POINTS if p < 0]:  # undefined: the lemmas must leave y free
        for f in facts:
            assert _holds(f, a, y, p, Fraction(-7, 3), Fraction(-7, 3))


@pytest.mark.parametrize("fn", ["cos", "sin", "tanh"])
def test_local_bounds_hold_everywhere(fn):
    a, y = z3.Real("a"), z3.Real("y")
    for a0 in (Fraction(0), Fraction(-3), Fraction(1, 3), Fraction(157, 100), Fraction(-2718, 1000)):
        fact = transcend.local_bound(fn, a, y, a0)
        for p in POINTS[::3]:
            lo, hi = _bracket(_true_value(fn, p))
            assert _holds(fact, a, y, p, lo, hi), (fn, float(a0), float(p))


def test_monotone_lemma():
    a1, y1, a2, y2 = z3.Reals("a1 y1 a2 y2")
    fact = transcend.monotone(a1, y1, a2, y2)
    for fn in ("tanh", "exp"):
        for p1, p2 in [(Fraction(-1), Fraction(2)), (Fraction(1, 2), Fraction(1, 3)), (Fraction(0), Fraction(0))]:
            v1, v2 = (Fraction(mpmath.nstr(_true_value(fn, p), 70)) for p in (p1, p2))
            s = z3.Solver()
            s.add(a1 == q(p1), a2 == q(p2), y1 == q(v1), y2 == q(v2), z3.Not(fact))
            assert s.check() == z3.unsat


def test_a_wrong_lemma_is_caught():
    """The checker itself can fail: cos a <= 1 - a²/2 is false away from 0."""
    a, y = z3.Real("a"), z3.Real("y")
    wrong = y <= 1 - a * a / 2
    lo, hi = _bracket(_true_value("cos", Fraction(1)))
    assert not _holds(wrong, a, y, Fraction(1), lo, hi)


def test_exp_local_bound_holds_everywhere():
    """The point fact and the moved lemmas of exp_near (tangent, ``exp d (1 - d) <= 1``,
    Padé on both sides of ``a0``) hold at every grid point, for arguments far from a0."""
    a, y = z3.Real("a"), z3.Real("y")
    for a0 in (Fraction(0), Fraction(-16), Fraction(1, 3), Fraction(157, 100), Fraction(-2718, 1000), Fraction(40)):
        fact = transcend.local_bound("exp", a, y, a0)
        for p in [p for p in POINTS[::2] if abs(p) <= 200] + [a0]:
            lo, hi = _bracket(_true_value("exp", p))
            assert _holds(fact, a, y, p, lo, hi), (float(a0), float(p))


_ARG = st.fractions(min_value=-60, max_value=60, max_denominator=10 ** 6)


@settings(max_examples=150, deadline=None, derandomize=True)
@given(a0=_ARG, a=_ARG)
def test_exp_bounds_hold_at_random_points(a0, a):
    """Every all-argument exp lemma and every local fact at a0, at a random a (and at
    a hair from a0: where the moved bounds are tightest)."""
    av, yv = z3.Real("a"), z3.Real("y")
    facts = transcend.lemmas("exp", av, yv) + [transcend.local_bound("exp", av, yv, a0)]
    for p in (a, a0 + Fraction(1, 10 ** 9), a0 - Fraction(1, 10 ** 9)):
        lo, hi = _bracket(_true_value("exp", p))
        for f in facts:
            assert _holds(f, av, yv, p, lo, hi), (float(a0), float(p), f)


def test_exp_pade_bounds_are_tight():
    """The Padé lemmas leave exp(0.4) and exp(-1) little room (the old ones allowed
    exp(0.4) = 4 and exp(-1) = 1e-9): the tests above would pass lemmas too weak to help."""
    a, y = z3.Real("a"), z3.Real("y")
    cases = ((Fraction(2, 5), Fraction(149, 100), Fraction(15, 10)),
             (Fraction(-1), Fraction(33, 100), Fraction(37, 100)))
    for p, lo, hi in cases:
        s = z3.Solver()
        s.add(transcend.lemmas("exp", a, y) + [a == q(p)])
        s.add(z3.Or(y < q(lo), y > q(hi)))
        assert s.check() == z3.unsat, float(p)


def test_exp_near_cuts_off_a_far_value():
    """Beside a0 = -16 (exp = 1.1e-7) y cannot stay at 0.004 where the lemmas allow 0.06."""
    a, y = z3.Real("a"), z3.Real("y")
    s = z3.Solver()
    s.add(transcend.lemmas("exp", a, y) + [transcend.local_bound("exp", a, y, Fraction(-16))])
    s.add(a >= q(Fraction(-1602, 100)), a <= q(Fraction(-1598, 100)), y >= q(Fraction(1, 10 ** 6)))
    assert s.check() == z3.unsat
