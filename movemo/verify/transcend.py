"""Sound over-approximations of ``cos sin tanh sqrt exp`` for Z3 (SPEC 4.3).

Z3's native transcendental support is unusable on these models (NOTES.md), so every
occurrence ``f(a)`` becomes a fresh real ``y`` constrained by facts that hold for
EVERY real ``a`` (:func:`lemmas`). More behaviours than the real functions allow is
sound for proofs (``unsat`` stays ``unsat``); a counterexample found through them is
replayed with the real functions before it is believed.

Why each fact holds (all are tested against mpmath in tests/verify/test_transcend.py):

- cos: ``|cos a| <= 1``; the Taylor series of cos alternates with decreasing terms
  bounded by the next term's magnitude for all real a, which gives for all a:
  ``1 - a²/2 <= cos a``, ``cos a <= 1 - a²/2 + a⁴/24`` and
  ``cos a >= 1 - a²/2 + a⁴/24 - a⁶/720``. Sign: ``cos a > 0`` for ``|a| < π/2``,
  ``cos a < 0`` for ``π/2 < |a| < 3π/2``; π is replaced by rational bounds
  ``PI_LO < π < PI_HI`` on the safe side of each comparison.
- sin: ``|sin a| <= 1``, ``|sin a| <= |a|``; for ``a >= 0``: ``a - a³/6 <= sin a``
  and ``sin a <= a - a³/6 + a⁵/120`` (mirrored for ``a <= 0``, sin is odd);
  ``sin a > 0`` on ``(0, π)``, ``< 0`` on ``(-π, 0)``, ``sin 0 = 0``.
- tanh: ``-1 < tanh a < 1``, same sign as a, ``|tanh a| <= |a|``; for ``a >= 0``
  ``tanh a >= a - a³/3`` (odd mirror); monotone (pairwise lemma).
- exp: ``exp a > 0``, ``exp a >= 1 + a`` (convexity), ``a <= 0 => exp a <= 1`` and,
  for every a, ``exp a * (1 - a) <= 1`` (from ``exp(-a) >= 1 - a``; for ``a >= 1`` the
  left side is <= 0); monotone (pairwise). The Padé ratios bound it on both sides of 0
  (without them ``exp(0.4)`` could be 4 and ``exp(-1)`` 1e-9 until a pin moved there):
  ``h(a) = ln(2 + a) - ln(2 - a) - a`` has ``h' = a²/(4 - a²) >= 0`` on (-2, 2), so
  ``exp a * (2 - a) <= 2 + a`` for ``a >= 0`` (for ``a >= 2`` the left side is <= 0)
  and ``>=`` for ``a <= 0`` (for ``a <= -2`` the right side is <= 0);
  ``g(a) = ln(12 + 6a + a²) - ln(12 - 6a + a²) - a`` (both quadratics > 0) has
  ``g' = -a⁴/(a⁴ - 12a² + 144) <= 0``, so ``exp a * (12 - 6a + a²) >= 12 + 6a + a²``
  for ``a >= 0`` and ``<=`` for ``a <= 0``.
- sqrt: for ``a >= 0``: ``y >= 0`` and ``y² = a`` (exact); for ``a < 0`` the model
  is wrong (the sanity check reports it) and y is left free.
"""

from __future__ import annotations

from fractions import Fraction

import z3

__all__ = ["PI_LO", "PI_HI", "lemmas", "monotone", "MONOTONE", "linear_lemmas", "local_bound", "exp_near", "PERIODIC",
           "periodic_values"]

PI_LO = Fraction(314159265358979, 10 ** 14)       # < pi
PI_HI = Fraction(314159265358980, 10 ** 14)       # > pi
MONOTONE = ("tanh", "exp", "sqrt")


def _q(v: Fraction) -> z3.ArithRef:
    return z3.RealVal(f"{v.numerator}/{v.denominator}")


def _cos(a, y):
    a2 = a * a
    a4 = a2 * a2
    half_lo, half_hi = _q(PI_LO / 2), _q(PI_HI / 2)
    three_half_lo = _q(3 * PI_LO / 2)
    return [
        y >= -1, y <= 1,
        y >= 1 - a2 / 2,
        y <= 1 - a2 / 2 + a4 / 24,
        y >= 1 - a2 / 2 + a4 / 24 - a4 * a2 / 720,
        z3.Implies(z3.And(a > -half_lo, a < half_lo), y > 0),
        z3.Implies(z3.Or(z3.And(a > half_hi, a < three_half_lo), z3.And(a < -half_hi, a > -three_half_lo)), y < 0),
        z3.Implies(a == 0, y == 1),
    ]


def _sin(a, y):
    a3 = a * a * a
    a5 = a3 * a * a
    pi_lo = _q(PI_LO)
    return [
        y >= -1, y <= 1,
        z3.Implies(a >= 0, z3.And(y <= a, y >= a - a3 / 6, y <= a - a3 / 6 + a5 / 120)),
        z3.Implies(a <= 0, z3.And(y >= a, y <= a - a3 / 6, y >= a - a3 / 6 + a5 / 120)),
        z3.Implies(z3.And(a > 0, a < pi_lo), y > 0),
        z3.Implies(z3.And(a < 0, a > -pi_lo), y < 0),
        z3.Implies(a == 0, y == 0),
    ]


def _tanh(a, y):
    a3 = a * a * a
    return [
        y > -1, y < 1,
        z3.Implies(a >= 0, z3.And(y >= 0, y <= a, y >= a - a3 / 3)),
        z3.Implies(a <= 0, z3.And(y <= 0, y >= a, y <= a - a3 / 3)),
        z3.Implies(a == 0, y == 0),
    ]


def _exp(a, y):
    a2 = a * a
    return [
        y > 0,
        y >= 1 + a,
        z3.Implies(a <= 0, y <= 1),
        z3.Implies(a >= 0, y >= 1),
        y * (1 - a) <= 1,
        z3.Implies(a >= 0, y * (2 - a) <= 2 + a),
        z3.Implies(a <= 0, y * (2 - a) >= 2 + a),
        z3.Implies(a >= 0, y * (12 - 6 * a + a2) >= 12 + 6 * a + a2),
        z3.Implies(a <= 0, y * (12 - 6 * a + a2) <= 12 + 6 * a + a2),
        z3.Implies(a == 0, y == 1),
    ]


def _sqrt(a, y):
    return [z3.Implies(a >= 0, z3.And(y >= 0, y * y == a))]


_LEMMAS = {"cos": _cos, "sin": _sin, "tanh": _tanh, "exp": _exp, "sqrt": _sqrt}


def lemmas(fn: str, a: z3.ArithRef, y: z3.ArithRef) -> list[z3.BoolRef]:
    """Facts about ``y = fn(a)`` valid for every real ``a``."""
    return _LEMMAS[fn](a, y)


def linear_lemmas(fn: str, a: z3.ArithRef, y: z3.ArithRef) -> list[z3.BoolRef]:
    """The subset of :func:`lemmas` that stays linear (for Spacer)."""
    pi = {"cos": [y >= -1, y <= 1, z3.Implies(a == 0, y == 1),
                  z3.Implies(z3.And(a > -_q(PI_LO / 2), a < _q(PI_LO / 2)), y > 0)],
          "sin": [y >= -1, y <= 1, z3.Implies(a >= 0, y <= a), z3.Implies(a <= 0, y >= a)],
          "tanh": [y > -1, y < 1, z3.Implies(a >= 0, z3.And(y >= 0, y <= a)),
                   z3.Implies(a <= 0, z3.And(y <= 0, y >= a))],
          "exp": [y > 0, y >= 1 + a, z3.Implies(a <= 0, y <= 1), z3.Implies(a >= 0, y >= 1)],
          "sqrt": [z3.Implies(a >= 0, y >= 0)]}
    return pi[fn]


def _mp(fn: str, a0: Fraction):
    import mpmath

    if fn == "exp" and a0 < -EXP_PIN_MAX:
        # exp(a0) < 1e-434: 0, within the eps (>= 1e-40) every caller adds; its 55-digit
        # text ("...e-43429448190" at -1e11) would be a Fraction of billions of digits
        return Fraction(0), Fraction(0)
    with mpmath.workdps(60):
        x = mpmath.mpf(a0.numerator) / a0.denominator
        f0 = getattr(mpmath, fn)(x)
        d = {"cos": lambda: -mpmath.sin(x), "sin": lambda: mpmath.cos(x),
             "tanh": lambda: 1 - mpmath.tanh(x) ** 2}.get(fn, lambda: mpmath.mpf(0))()
        return Fraction(mpmath.nstr(f0, 55)), Fraction(mpmath.nstr(d, 55))


#: the largest argument at which exp gets a point fact (exp(1000) has 435 digits)
EXP_PIN_MAX = Fraction(1000)


def local_bound(fn: str, a, y, a0: Fraction) -> z3.BoolRef:
    """A fact about ``y = fn(a)`` that is tight near ``a0`` and valid for every ``a``.

    cos, sin, tanh have ``|f''| <= 1`` everywhere, so by Taylor's theorem
    ``|f(a) - f(a0) - f'(a0)(a - a0)| <= (a - a0)²/2``; ``eps`` covers the 55-digit
    rounding of ``f(a0)`` and ``f'(a0)``. exp: the point ``a = a0`` and the tangent there
    (:func:`exp_near`); sqrt: only the point.
    """
    if fn == "exp" and a0 > EXP_PIN_MAX:
        # exp(a0) has thousands of digits (and overflows float64 long before: a model
        # error the sanity checks report); no point fact, the all-argument lemmas stay
        return z3.BoolVal(True)
    f0, f1 = _mp(fn, a0)
    eps = max(Fraction(1), abs(f0), abs(f1)) * Fraction(1, 10 ** 40)
    if fn in ("cos", "sin", "tanh"):
        d = a - _q(a0)
        lin = _q(f0) + _q(f1) * d
        rem = d * d / 2 + _q(eps) * (1 + z3.If(d >= 0, d, -d))
        return z3.And(y >= lin - rem, y <= lin + rem)
    point = z3.Implies(a == _q(a0), z3.And(y >= _q(f0 - eps), y <= _q(f0 + eps)))
    if fn == "exp":
        return z3.And(point, *exp_near(a, y, a0))
    return point


def exp_near(a, y, a0: Fraction) -> list[z3.BoolRef]:
    """exp is convex: above its tangent at ``a0`` everywhere, ``exp a >= exp(a0) (1 + a -
    a0)`` (where ``1 + a - a0 < 0`` the right side is <= 0 < exp a), with ``exp(a0)``
    rounded down, relatively, so that it stays positive (none below exp(-1000)). Linear
    in ``a`` and ``y``: where the point fact alone lets the solver step a hair off
    ``a0`` to a value of ``y`` far below ``exp a``, this keeps ``y`` up. Beside it,
    :func:`lemmas`' ``exp d (1 - d) <= 1`` and the first Padé bound at ``d = a - a0``
    (``exp a = exp(a0) exp d``), times ``exp(a0)`` rounded the safe way: tight to second
    order around ``a0`` and above exp everywhere. (Chords above exp near ``a0`` were
    tried too: on the long run's models they only moved a spurious point one step
    deeper at three times the cost.)"""
    f0 = _mp("exp", a0)[0]
    low = f0 - f0 / 10 ** 40  # below exp(a0) (55 digits) and still > 0: the slope must be >= 0
    if low <= 0:
        return []
    high, d = f0 + f0 / 10 ** 40, a - _q(a0)
    # the all-argument lemmas moved to a0 (exp a = exp(a0) exp(d)): above the solver's
    # point too, so that it cannot step aside to a y far above exp a (exp(-16) is 1e-7,
    # where 1 / (1 - a) allows 0.06). ``low (2 + d)`` is <= exp(a0) (2 + d) where
    # 2 + d >= 0 and negative (below the positive left side) where not.
    return [y >= _q(low) * (1 + d),
            y * (1 - d) <= _q(high),
            z3.Implies(d >= 0, y * (2 - d) <= _q(high) * (2 + d)),
            z3.Implies(d <= 0, y * (2 - d) >= _q(low) * (2 + d))]


#: functions with extremes at multiples of pi: :func:`periodic_values` bounds them on an interval
PERIODIC = ("cos", "sin")

#: wider argument intervals get no :func:`periodic_values` (many periods: [-1, 1] anyway)
PERIODIC_SPAN = Fraction(64)


def periodic_values(fn: str, lo: Fraction, hi: Fraction) -> list[Fraction] | None:
    """Values that bound ``fn`` (cos or sin) over ``[lo, hi]``: those at the ends (55
    digits) and +-1 for each extreme that may lie inside. cos has its extremes at
    ``k pi`` (value ``(-1)^k``), sin at ``(k + 1/2) pi`` (value ``(-1)^k``); with
    ``PI_LO < pi < PI_HI`` an extreme counts as inside where ``[c PI_LO, c PI_HI]``
    (``c`` the multiple of pi) meets the interval: a superset, so the hull is sound.
    None for an interval wider than :data:`PERIODIC_SPAN`."""
    if hi - lo > PERIODIC_SPAN:
        return None
    out = [_mp(fn, lo)[0], _mp(fn, hi)[0]]
    shift = Fraction(0) if fn == "cos" else Fraction(1, 2)
    k0 = int(lo / PI_HI) - 2 if lo >= 0 else int(lo / PI_LO) - 2
    k1 = int(hi / PI_LO) + 2 if hi >= 0 else int(hi / PI_HI) + 2
    for k in range(k0, k1 + 1):
        c = k + shift
        a, b = sorted((c * PI_LO, c * PI_HI))
        if a <= hi and b >= lo:
            out.append(Fraction(1) if k % 2 == 0 else Fraction(-1))
    return sorted(out)


def constant_bound(fn: str, y, a0: Fraction) -> z3.BoolRef | None:
    """``fn(a0)`` for a constant rational argument, to 40 digits, rounded outward.

    The general lemmas are loose far from 0 (``cos(7)`` only gets ``[-1, 1]`` and a
    Taylor bound), so a reward such as ``1 / abs(0.3 + cos(7))`` could not be bounded;
    a constant argument costs one mpmath evaluation. None where the function has no
    (or a huge) value.
    """
    if (fn == "sqrt" and a0 < 0) or (fn == "exp" and a0 > 1000):
        return None
    f0, _ = _mp(fn, a0)
    eps = max(Fraction(1), abs(f0)) * Fraction(1, 10 ** 40)
    return z3.And(y >= _q(f0 - eps), y <= _q(f0 + eps))


def monotone(a1, y1, a2, y2) -> z3.BoolRef:
    """``a1 <= a2 => y1 <= y2`` for a monotone non-decreasing function."""
    return z3.And(z3.Implies(a1 <= a2, y1 <= y2), z3.Implies(a2 <= a1, y2 <= y1))
