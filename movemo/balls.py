"""Rationals with an error bound, for replays that must decide comparisons over the reals.

The exact semantics evaluates ``cos sin tanh sqrt exp`` as 60-digit binary rationals
(:class:`movemo.semantics.ExactOps`). For a rational argument other than 0 the true
value is irrational (Lindemann–Weierstrass), so a comparison that the 60-digit value
decides may be decided the other way by the real one: ``exp(w) * exp(-w) == 1`` is
false at 60 digits for every rational ``w != 0`` and true over the reals. A trace whose
violation rests on such a comparison is not a counterexample over the reals.

A :class:`Ball` is such a value with a rigorous radius: the real value lies in
``[center - radius, center + radius]``. Arithmetic carries the radius (rounded up to a
power of two, so radii stay small rationals); a comparison that the radius cannot
decide raises :class:`Undecided`. A ``Ball`` is a :class:`~fractions.Fraction` (its
center), so a replay that decides every comparison produces exactly the values of the
unchecked one. :class:`CheckedExactOps` makes the transcendental functions return
balls; :func:`movemo.verify.witness.replay` confirms every trace with it.
"""

from __future__ import annotations

import math
from fractions import Fraction

from movemo.semantics import EXP_EXACT_MAX, EXP_EXACT_TINY, ExactOps

__all__ = ["Ball", "Undecided", "CheckedExactOps", "centers"]

#: relative error bound of one mpmath result at 60 digits (about 2^-199): 2^-180 leaves room
RESULT_ERROR = Fraction(1, 2 ** 180)
#: a ball wider than this times its magnitude (at least 1) is not worth carrying on: every
#: comparison near it is undecided. Relative, not absolute: ``exp(exp(5))`` (2.9e64, its
#: 60-digit error bound 1.4e13) is decided against every constant a model writes, and an
#: absolute bound left every replay of such a model undecided at step 1, so each of its
#: queries ended unknown (fuzz seed 12000203: 4 queries). Only a refusal: the enclosures
#: hold for every radius (a function of a ball wider than 1 is refused in
#: :meth:`CheckedExactOps.fn`, where the Lipschitz bounds need it).
MAX_RADIUS = Fraction(1, 2 ** 20)


class Undecided(Exception):
    """A comparison (a sign, a divisor) the 60-digit evaluation cannot decide over the reals."""


def _show(x: Fraction, fmt: str = ".3g") -> str:
    try:
        return format(float(x), fmt)
    except OverflowError:  # beyond float64 (values past 1.8e308 are exact rationals here)
        return f"a number of {len(str(abs(x.numerator) // x.denominator))} digits"


def _up(r: Fraction) -> Fraction:
    """A power of two at least ``r`` (``r > 0``)."""
    n = r.numerator.bit_length() - r.denominator.bit_length() + 1
    return Fraction(2) ** n


def _parts(x) -> tuple[Fraction, Fraction]:
    if isinstance(x, Ball):
        return Fraction(x.numerator, x.denominator), x.radius
    return Fraction(x), Fraction(0)


def _ball(c: Fraction, r: Fraction, key: tuple | None = None):
    if r == 0:
        return c
    if r > MAX_RADIUS * max(Fraction(1), abs(c)):
        raise Undecided(f"the error bound of a value computed through cos, sin, ... grew to {_show(r)}")
    return Ball(c, _up(r), key)


class Ball(Fraction):
    """``center ± radius`` (``radius > 0``); behaves as its center where that is decided.

    ``key`` names the real number exactly where it is known: ``("sin", 2)`` is the ball
    of ``sin(2)`` (a function of an exact argument). Two balls with the same key are the
    same real, so their comparison is decided (equal) however close they are: a model
    that computes ``sin(s0)`` twice (a function and a reward that reads it) compares
    ``A0.reward == f0`` as true, as the reals do (fuzz seed 10000112)."""

    __slots__ = ("key", "radius")
    radius: Fraction
    key: tuple | None

    def __new__(cls, center, radius, key: tuple | None = None):
        self = super().__new__(cls, center)
        self.radius = Fraction(radius)
        self.key = key
        return self

    def __repr__(self) -> str:
        return f"Ball({Fraction(self.numerator, self.denominator)!r}, {self.radius!r})"

    # arithmetic -------------------------------------------------------------------
    def __add__(self, other):
        if not isinstance(other, (int, Fraction)):
            return NotImplemented
        (a, ra), (b, rb) = _parts(self), _parts(other)
        return _ball(a + b, ra + rb)

    __radd__ = __add__

    def __sub__(self, other):
        if not isinstance(other, (int, Fraction)):
            return NotImplemented
        (a, ra), (b, rb) = _parts(self), _parts(other)
        return _ball(a - b, ra + rb)

    def __rsub__(self, other):
        if not isinstance(other, (int, Fraction)):
            return NotImplemented
        (a, ra), (b, rb) = _parts(other), _parts(self)
        return _ball(a - b, ra + rb)

    def __mul__(self, other):
        if not isinstance(other, (int, Fraction)):
            return NotImplemented
        (a, ra), (b, rb) = _parts(self), _parts(other)
        return _ball(a * b, abs(a) * rb + abs(b) * ra + ra * rb)

    __rmul__ = __mul__

    def __truediv__(self, other):
        if not isinstance(other, (int, Fraction)):
            return NotImplemented
        return _divide(_parts(self), _parts(other))

    def __rtruediv__(self, other):
        if not isinstance(other, (int, Fraction)):
            return NotImplemented
        return _divide(_parts(other), _parts(self))

    def __pow__(self, n):
        if not isinstance(n, int) or n < 0:
            return NotImplemented
        acc: Fraction = Fraction(1)
        for _ in range(n):
            acc = acc * self
        return acc

    def __neg__(self):
        return Ball(-Fraction(self.numerator, self.denominator), self.radius)

    def __pos__(self):
        return self

    def __abs__(self):
        return Ball(abs(Fraction(self.numerator, self.denominator)), self.radius)

    # comparisons ------------------------------------------------------------------
    def _sign(self, other) -> int:
        """The sign of ``self - other`` over the reals (0 only for the same named real),
        or :class:`Undecided`."""
        if self.key is not None and isinstance(other, Ball) and other.key == self.key:
            return 0
        (a, ra), (b, rb) = _parts(self), _parts(other)
        d, r = a - b, ra + rb
        if abs(d) <= r:
            raise Undecided(f"{_show(a, '.17g')} against {_show(b, '.17g')} is closer than the error bound "
                            f"{_show(r)} of the 60-digit cos, sin, tanh, sqrt, exp")
        return 1 if d > 0 else -1

    def __lt__(self, other):
        return self._sign(other) < 0 if isinstance(other, (int, Fraction)) else NotImplemented

    def __le__(self, other):
        return self._sign(other) <= 0 if isinstance(other, (int, Fraction)) else NotImplemented

    def __gt__(self, other):
        return self._sign(other) > 0 if isinstance(other, (int, Fraction)) else NotImplemented

    def __ge__(self, other):
        return self._sign(other) >= 0 if isinstance(other, (int, Fraction)) else NotImplemented

    def __eq__(self, other):
        if not isinstance(other, (int, Fraction)):
            return NotImplemented
        return self._sign(other) == 0  # a decided sign is 0 only for the same named real

    def __ne__(self, other):
        if not isinstance(other, (int, Fraction)):
            return NotImplemented
        return not self.__eq__(other)

    def __bool__(self):
        return self._sign(0) != 0

    __hash__ = Fraction.__hash__


def centers(values: dict) -> dict:
    """``values`` with every :class:`Ball` replaced by its center (a plain Fraction):
    for records that outlive the replay (traces print and compare their numbers)."""
    if not any(isinstance(v, Ball) for v in values.values()):
        return values
    return {k: Fraction(v.numerator, v.denominator) if isinstance(v, Ball) else v for k, v in values.items()}


def _divide(x: tuple[Fraction, Fraction], y: tuple[Fraction, Fraction]):
    (a, ra), (b, rb) = x, y
    if rb == 0:
        if b == 0:
            raise ZeroDivisionError("division by zero in the model")
        return _ball(a / b, ra / abs(b))
    if abs(b) <= rb:
        raise Undecided("a divisor computed through cos, sin, ... may be 0 within its error bound")
    c = a / b
    return _ball(c, (ra + abs(c) * rb) / (abs(b) - rb))


def _sqrt_below(x: Fraction) -> Fraction:
    """A positive rational at most ``sqrt(x)`` (``x > 0``), or :class:`Undecided`."""
    s = Fraction(math.isqrt(math.floor(x * 2 ** 400)), 2 ** 200)
    if s == 0:
        raise Undecided("a sqrt argument computed through cos, sin, ... is too close to 0")
    return s


class CheckedExactOps(ExactOps):
    """:class:`~movemo.semantics.ExactOps` whose ``cos sin tanh sqrt exp`` return
    :class:`Ball` values (same centers): comparisons are decided over the reals or
    raise :class:`Undecided`."""

    @staticmethod
    def div(a, b):
        # ExactOps.div converts to Fraction, which would drop a ball's radius
        if not isinstance(a, Ball) and not isinstance(b, Ball):
            return ExactOps.div(a, b)
        if b == 0:  # a ball divisor: decided away from 0, or Undecided
            raise ZeroDivisionError("division by zero in the model")
        return a / b

    @staticmethod
    def _increasing(name: str, c: Fraction, r: Fraction):
        """``exp``, ``tanh`` or ``sqrt`` of ``c ± r`` for a radius past 1 (their Lipschitz
        bounds above need ``r <= 1``): the three increase, so the values on the ball lie
        between those at its ends, each with its 60-digit error. ``tanh(exp(exp(5)))``
        (an argument of 2.9e64 ± 1.4e13) is then 1 within 2^-180 (fuzz seed 12000203).
        The center stays the 60-digit value at ``c``, as the unchecked replay has it."""
        if name == "exp" and c + r > EXP_EXACT_MAX:
            raise Undecided("an exp argument may pass the exact evaluation's range within its error bound")
        y = ExactOps.fn(name, c)
        lo_arg, hi_arg = c - r, c + r
        # (exp below -EXP_EXACT_MAX stands in a value above the true one: 0 bounds it below)
        lo = Fraction(0) if name == "exp" and lo_arg < -EXP_EXACT_MAX else ExactOps.fn(name, lo_arg)
        hi = ExactOps.fn(name, hi_arg)
        lo, hi = lo - abs(lo) * RESULT_ERROR, hi + abs(hi) * RESULT_ERROR
        return _ball(y, max(y - lo, hi - y))

    @classmethod
    def fn(cls, name: str, x):
        c, r = _parts(x)
        if name == "sqrt" and r and c - r <= 0:
            if c + r < 0:
                raise ValueError(f"sqrt of a negative number ({_show(c, '.17g')})")
            raise Undecided("a sqrt argument computed through cos, sin, ... may be negative within its error bound")
        if r > 1:
            if name in ("exp", "tanh", "sqrt"):
                return cls._increasing(name, c, r)
            raise Undecided("an argument's error bound is too large")
        y = ExactOps.fn(name, c)
        exact = r == 0 and (c == 0 or (name == "sqrt" and y * y == c) or (name == "exp" and y == EXP_EXACT_TINY))
        if exact:
            return y
        err = abs(y) * RESULT_ERROR
        if r:
            if name == "exp":      # exp' = exp <= exp(c + r) <= 3 exp(c) for r <= 1
                lip = 3 * abs(y) + RESULT_ERROR
            elif name == "sqrt":   # sqrt' = 1 / (2 sqrt) on [c - r, c + r]
                lip = 1 / (2 * _sqrt_below(c - r))
            else:                  # cos, sin, tanh: |f'| <= 1
                lip = Fraction(1)
            err += lip * r
        return _ball(y, err, None if r else (name, c))
