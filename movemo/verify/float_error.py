"""How far the float64 monitor can be from the reals: a sound forward error bound.

The monitor computes every expression in float64; the verifier's default semantics is
the reals. On the same (float64) inputs the two differ by the rounding of each
operation. This module bounds that difference for one expression from ranges of what
it reads: :func:`error_bound` returns the exact value's interval and a bound ``err``
with ``|float64 value - real value| <= err`` for every input in the ranges.

The rounding model (IEEE 754 binary64, round to nearest; Higham, *Accuracy and
Stability of Numerical Algorithms*, 2.2): ``fl(a op b) = (a op b)(1 + d) + e`` with
``|d| <= 2^-53`` and ``|e| <= 2^-1075`` for ``+ - * /``; negation, ``abs``,
``min``/``max`` and comparisons are exact; libm's ``cos sin tanh exp`` are within
:data:`LIBM_ULPS` ulps of the true value (measured against mpmath in
``tests/verify/test_float_error.py``), ``sqrt`` is correctly rounded. Constants carry
the error of their float64 conversion (``float(Fraction(text))``, SPEC section 2).

A comparison ``a < b`` gives the same answer in both semantics wherever
``|a - b| > err(a) + err(b)``: :func:`comparison_band` is that width, the band around
the boundary where the monitor may decide differently. The bounds are first order
in nothing: every product of errors is kept, so they are sound, if not tight.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

from movemo.lang import expr as ex

__all__ = ["Bound", "UNIT_ROUNDOFF", "SUBNORMAL_FLOOR", "LIBM_ULPS", "error_bound", "comparison_band",
           "ulp", "ulps_between"]

UNIT_ROUNDOFF = Fraction(1, 2 ** 53)     # |d| for round to nearest
SUBNORMAL_FLOOR = Fraction(1, 2 ** 1075)  # |e|: half the smallest subnormal
_EPS = Fraction(1, 2 ** 52)              # ulp(y) <= 2^-52 |y| for a normal y
_TINY = Fraction(1, 2 ** 1074)           # the smallest subnormal (ulp in the subnormal range)

#: Largest error of the C library's functions as the monitor calls them, in ulps of the
#: result: glibc's documented maxima for x86_64 are at most these (cos, sin, exp: 1;
#: tanh: 2), sqrt is correctly rounded (IEEE 754). Checked against mpmath by the tests.
LIBM_ULPS: dict[str, Fraction] = {"sqrt": Fraction(1, 2), "cos": Fraction(1), "sin": Fraction(1),
                                  "exp": Fraction(1), "tanh": Fraction(2)}


@dataclass(frozen=True)
class Bound:
    """An exact value in ``[lo, hi]`` whose float64 evaluation is within ``err`` of it.

    ``None`` is unbounded (a side of the interval, or the error).
    """

    lo: Fraction | None
    hi: Fraction | None
    err: Fraction | None

    @property
    def magnitude(self) -> Fraction | None:
        if self.lo is None or self.hi is None:
            return None
        return max(abs(self.lo), abs(self.hi))


def ulp(x: float) -> float:
    """The spacing of float64 numbers at ``x``."""
    return math.ulp(x)


def ulps_between(approx: float, exact: Fraction) -> Fraction:
    """``|approx - exact|`` in ulps of ``exact``'s float64 neighbourhood."""
    return abs(Fraction(approx) - exact) / Fraction(math.ulp(float(exact)))


def _add(a: Fraction | None, b: Fraction | None) -> Fraction | None:
    return None if a is None or b is None else a + b


def _mul(a: Fraction | None, b: Fraction | None) -> Fraction | None:
    if a == 0 or b == 0:
        return Fraction(0)
    return None if a is None or b is None else a * b


def _round(mag: Fraction | None) -> Fraction | None:
    """The rounding error of one operation whose exact result has magnitude <= ``mag``."""
    return None if mag is None else UNIT_ROUNDOFF * mag + SUBNORMAL_FLOOR


def _interval_mul(a: Bound, b: Bound) -> tuple[Fraction | None, Fraction | None]:
    if None in (a.lo, a.hi, b.lo, b.hi):
        return None, None
    assert a.lo is not None and a.hi is not None and b.lo is not None and b.hi is not None
    ps = [a.lo * b.lo, a.lo * b.hi, a.hi * b.lo, a.hi * b.hi]
    return min(ps), max(ps)


def _widen(x: float, up: bool) -> Fraction:
    """A rational on the outer side of the true value that ``x`` (a libm result within a
    few ulps) approximates."""
    f = Fraction(x)
    step = abs(f) * Fraction(1, 2 ** 40) + _TINY
    return f + step if up else f - step


class _Errors(ex.ExprWalker):
    def __init__(self, ranges: dict[str, Bound]):
        self.ranges = ranges

    def walk_Num(self, n: ex.Num) -> Bound:
        v = n.value
        try:
            f = Fraction(float(v))
        except OverflowError:
            return Bound(v, v, None)
        return Bound(v, v, abs(f - v))

    def walk_BoolLit(self, n: ex.BoolLit) -> Bound:
        return Bound(Fraction(int(n.value)), Fraction(int(n.value)), Fraction(0))

    def _read(self, key: str) -> Bound:
        return self.ranges.get(key, Bound(None, None, None))

    def walk_Signal(self, n: ex.Signal) -> Bound:
        b = self._read(n.key)
        # a signal is a float64 input: both semantics read the same number
        return Bound(b.lo, b.hi, Fraction(0) if b.err is None else b.err)

    def walk_Var(self, n: ex.Var) -> Bound:
        return self._read(n.name)

    def walk_Clock(self, n: ex.Clock) -> Bound:
        return self._read(n.name)

    def walk_At(self, n: ex.At) -> Bound:
        return Bound(Fraction(0), Fraction(1), Fraction(0))

    def walk_AutoReward(self, n: ex.AutoReward) -> Bound:
        return self._read(f"{n.automaton}.reward")

    def walk_TotalReward(self, n: ex.TotalReward) -> Bound:
        return self._read("reward")

    def walk_Unary(self, n: ex.Unary) -> Bound:
        a = self.walk(n.arg)
        if n.op == "!":
            return a
        return Bound(None if a.hi is None else -a.hi, None if a.lo is None else -a.lo, a.err)

    def walk_Binary(self, n: ex.Binary) -> Bound:
        a, b = self.walk(n.left), self.walk(n.right)
        op = n.op
        if op in ("&&", "||", "<", "<=", ">", ">=", "==", "!="):
            # booleans carry no numeric error; whether they are decided is comparison_band's
            return Bound(Fraction(0), Fraction(1), Fraction(0))
        if op in ("+", "-"):
            if op == "+":
                lo, hi = _add(a.lo, b.lo), _add(a.hi, b.hi)
            else:
                lo = None if a.lo is None or b.hi is None else a.lo - b.hi
                hi = None if a.hi is None or b.lo is None else a.hi - b.lo
            carried = _add(a.err, b.err)
            exact = Bound(lo, hi, None)
            return Bound(lo, hi, _add(carried, _round(_add(exact.magnitude, carried))))
        if op == "*":
            lo, hi = _interval_mul(a, b)
            carried = _add(_add(_mul(a.magnitude, b.err), _mul(b.magnitude, a.err)), _mul(a.err, b.err))
            mag = Bound(lo, hi, None).magnitude
            return Bound(lo, hi, _add(carried, _round(_add(mag, carried))))
        if op == "/":
            return self._div(a, b)
        raise AssertionError(op)

    def _div(self, a: Bound, b: Bound) -> Bound:
        if None in (b.lo, b.hi, b.err, a.err) or a.magnitude is None:
            return Bound(None, None, None)
        assert b.lo is not None and b.hi is not None and b.err is not None and a.err is not None
        # |b| and the float |b| both at least m > 0, else the error has no bound
        m = min(abs(b.lo), abs(b.hi)) if b.lo * b.hi > 0 else Fraction(0)
        if m - b.err <= 0:
            return Bound(None, None, None)
        inv = Bound(1 / b.hi, 1 / b.lo, None)
        lo, hi = _interval_mul(a, inv)
        amag = a.magnitude
        # a'/b' - a/b = ((a' - a) b + a (b - b')) / (b' b), |b'| >= m - err(b), |b| >= m
        carried = (a.err * m + amag * b.err) / ((m - b.err) * m)
        mag = Bound(lo, hi, None).magnitude
        return Bound(lo, hi, _add(carried, _round(_add(mag, carried))))

    def walk_Pow(self, n: ex.Pow) -> Bound:
        if n.exponent == 0:
            return Bound(Fraction(1), Fraction(1), Fraction(0))
        base = self.walk(n.base)
        acc = base
        for _ in range(n.exponent - 1):  # repeated multiplication, left to right
            lo, hi = _interval_mul(acc, base)
            carried = _add(_add(_mul(acc.magnitude, base.err), _mul(base.magnitude, acc.err)),
                           _mul(acc.err, base.err))
            mag = Bound(lo, hi, None).magnitude
            acc = Bound(lo, hi, _add(carried, _round(_add(mag, carried))))
        return acc

    def walk_Ite(self, n: ex.Ite) -> Bound:
        t, o = self.walk(n.then), self.walk(n.other)
        lo = None if t.lo is None or o.lo is None else min(t.lo, o.lo)
        hi = None if t.hi is None or o.hi is None else max(t.hi, o.hi)
        band = comparison_band(n.cond, self.ranges)
        if band == 0:  # the condition is decided alike in both semantics
            err = None if t.err is None or o.err is None else max(t.err, o.err)
            return Bound(lo, hi, err)
        # the two semantics may take different branches: anything in the hull
        width = None if lo is None or hi is None else hi - lo
        err = None if t.err is None or o.err is None or width is None else width + max(t.err, o.err)
        return Bound(lo, hi, err)

    def walk_Call(self, n: ex.Call) -> Bound:
        args = [self.walk(a) for a in n.args]
        if n.fn == "abs":
            a = args[0]
            if a.lo is None or a.hi is None:
                return Bound(Fraction(0), None, a.err)
            lo = Fraction(0) if a.lo <= 0 <= a.hi else min(abs(a.lo), abs(a.hi))
            return Bound(lo, max(abs(a.lo), abs(a.hi)), a.err)
        if n.fn in ("min", "max"):
            a, b = args
            if n.fn == "min":  # None is -inf on the low side, +inf on the high side
                lo = None if a.lo is None or b.lo is None else min(a.lo, b.lo)
                hi = a.hi if b.hi is None else (b.hi if a.hi is None else min(a.hi, b.hi))
            else:
                hi = None if a.hi is None or b.hi is None else max(a.hi, b.hi)
                lo = a.lo if b.lo is None else (b.lo if a.lo is None else max(a.lo, b.lo))
            err = None if a.err is None or b.err is None else max(a.err, b.err)  # 1-Lipschitz
            return Bound(lo, hi, err)
        return self._libm(n.fn, args[0])

    def _libm(self, fn: str, a: Bound) -> Bound:
        if a.err is None or a.lo is None or a.hi is None:
            if fn in ("cos", "sin"):
                return Bound(Fraction(-1), Fraction(1), None)
            return Bound(None, None, None)
        lo_in, hi_in = a.lo - a.err, a.hi + a.err   # where the float argument may lie
        if fn in ("cos", "sin"):
            lo, hi, carried = Fraction(-1), Fraction(1), a.err          # |f'| <= 1
        elif fn == "tanh":
            lo, hi = _widen(math.tanh(a.lo), False), _widen(math.tanh(a.hi), True)
            carried = a.err
        elif fn == "exp":
            if hi_in > 709:
                return Bound(None, None, None)  # exp overflows float64 near 709.78
            lo, hi = _widen(math.exp(a.lo), False), _widen(math.exp(a.hi), True)
            carried = _widen(math.exp(hi_in), True) * a.err             # |exp'| <= exp(hi_in)
        elif fn == "sqrt":
            if a.lo < 0:
                return Bound(None, None, None)  # a sqrt of a negative number: a model error
            # the float argument may dip below 0 only where the monitor raises the model
            # error; where it computes a value, both arguments are >= 0
            lo_in = max(lo_in, Fraction(0))
            lo, hi = _widen(math.sqrt(a.lo), False), _widen(math.sqrt(a.hi), True)
            lo = max(lo, Fraction(0))
            # |sqrt x - sqrt y| <= sqrt |x - y|, and <= |x - y| / (2 sqrt(min)) away from 0
            root = _widen(math.sqrt(a.err), True)
            carried = root if lo_in == 0 else min(root, a.err / (2 * _widen(math.sqrt(lo_in), False)))
        else:
            raise AssertionError(fn)
        mag = max(abs(lo), abs(hi))
        own = LIBM_ULPS[fn] * (_EPS * (mag + carried) + _TINY)
        return Bound(lo, hi, carried + own)


def error_bound(expr: ex.Expr, ranges: dict[str, Bound]) -> Bound:
    """The exact value's interval and the float64 error of ``expr``.

    ``ranges`` maps what ``expr`` reads (flat signal keys, variable and clock names,
    ``Auto.reward``, ``reward``) to its interval and the error it already carries
    (signals: 0, they are the monitor's inputs). A name left out is unbounded.
    """
    return _Errors(ranges).walk(expr)


def comparison_band(expr: ex.Expr, ranges: dict[str, Bound]) -> Fraction | None:
    """Width of the band around the boundaries of ``expr``'s comparisons outside which
    float64 and the reals decide them alike: the largest ``err(a) + err(b)`` of its
    comparisons ``a op b`` (0 when every comparison is exact; None: unbounded)."""
    worst: Fraction | None = Fraction(0)
    w = _Errors(ranges)
    stack = [expr]
    while stack:
        e = stack.pop()
        if isinstance(e, ex.Binary) and e.op in ("<", "<=", ">", ">=", "==", "!="):
            a, b = w.walk(e.left), w.walk(e.right)
            band = _add(a.err, b.err)
            if band is None or worst is None:
                return None
            worst = max(worst, band)
        elif isinstance(e, ex.Unary) and e.op == "!":
            stack.append(e.arg)
        elif isinstance(e, ex.Binary) and e.op in ("&&", "||"):
            stack.extend((e.left, e.right))
        elif isinstance(e, ex.Ite):
            stack.append(e.cond)
    return worst
