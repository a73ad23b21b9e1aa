"""The Z3 backend of the step IR (:mod:`movemo.step`), and k-step unrollings (SPEC section 3).

A *state* (:class:`StateVars`) is what the next step depends on: one ``Int`` per
automaton (the location's index in ``Automaton.locations``), the variables (Real, Int
or Bool), the clocks (Real), the previous step's signals (``psig``) and ``started``
(false only in the initial state: at step 1, ``prev(e) == e``). A step
(:meth:`Encoder.step`) takes a pre-state and the step's signal symbols to a
post-state by walking the model's step program (:class:`_Step`, a
:class:`~movemo.step.StepWalker`; expressions through :class:`_ToZ3`, an
:class:`~movemo.lang.expr.ExprWalker`): the program fixes the order of SPEC section 3
(clocks, the first enabled edge per automaton, sequential updates, rewards of the new
locations, the combined reward); the encoder only says what each instruction is in Z3.

Example: fix a concrete signal sequence, unroll, read back (what
``tests/verify/test_encoding_agrees.py`` does)::

    enc = Encoder(model)                   # or Encoder(model, cone) for a slice
    u = enc.unroll(3)                      # initial state + 3 steps
    s = z3.Solver()
    s.add(u.constraints)                   # transition relation (+ transcendental lemmas)
    s.add(enc.fix_inputs(u, [{"x": 25}, {"x": 3}, {"x": 21}]))   # dicts as the Interpreter takes
    assert s.check() == z3.sat
    steps = u.read(s.model())              # list of ReadStep, one per step k = 1..3
    steps[0].locations, steps[0].variables, steps[0].clocks, steps[0].rewards

``u.constraints`` does NOT include the environment (signal ranges and ``assume``):
add ``u.environment`` for that. ``enc.holds(expr, u.steps[i])`` is a Z3 term for a
property body on the post-state of step i+1. Values read back are exact
(:class:`fractions.Fraction`; irrational algebraic values are approximated to 40
digits). With ``linear=True`` nonlinear products, non-constant divisions and the
nonlinear transcendental lemmas are replaced by fresh unconstrained reals (a sound
over-approximation for Spacer).

With ``float64=True`` the encoding is that of the float64 monitor (SPEC section 3's
float mode, :class:`movemo.semantics.FloatOps`), over-approximated: every term denotes
a float64 value. Constants and initial values are their float64 values
(``float(Fraction(text))``), signal ranges are ``[float(lo), float(hi)]`` (the
monitor's own range check), and each ``+ - * /`` (``**`` is repeated ``*``), clock
advance and libm call on non-constant operands is a fresh real ``r`` with
``|r - s| <= u |s| + eta`` around the exact result ``s`` of its (float) operands
(:func:`rounding_bound`: ``u = 2^-53``, or the libm bound of
:data:`movemo.verify.float_error.LIBM_ULPS`, ``eta`` the subnormal floor); one fresh
real per distinct operation and operands, so the same expression on the same values
is the same number, as in the monitor. Comparisons, ``abs``, ``min``/``max``,
negation and ``ite`` are exact on float64 values. Integer arithmetic stays exact
(float64 holds every integer below 2^53). A proof over this relaxation holds for
every run of the float64 monitor (on runs without overflow to inf, which the
sanity checks report where an ``exp`` overflows); a counterexample is a candidate,
confirmed by :mod:`movemo.verify.float64`.
"""

from __future__ import annotations

import itertools
import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import z3

from movemo.errors import SourcePos
from movemo.lang import expr as ex
from movemo.lang.expr import BOOL, INT, At, AutoReward, Binary, BoolLit, Call, Clock, Expr, ExprWalker, Ite, Num, Pow
from movemo.lang.model import Model
from movemo.step import AdvanceClocks, Combined, RewardOf, Rewards, StepWalker, Switch
from movemo.trace import Step
from movemo.verify import transcend
from movemo.verify.cone import Cone, cone_of, total_in_cone
from movemo.verify.implied import implied_ranges

__all__ = ["Encoder", "StateVars", "StepTerms", "Unrolling", "ReadStep", "Division", "value_of",
           "q", "EXP_OVERFLOW", "as_float64", "rounding_bound"]


_Q: dict = {}


def q(v: Fraction) -> z3.ArithRef:
    """An exact Z3 real constant (cached: building one parses a string)."""
    t = _Q.get(v)
    if t is None:
        if len(_Q) > 100_000:
            _Q.clear()
        t = _Q[v] = z3.RealVal(f"{v.numerator}/{v.denominator}")
    return t


#: Z3 hands its rationals to Python as decimal text (``as_long``); models of nonlinear
#: queries can hold rationals of thousands of digits, past Python's default limit of
#: 4,300 digits per int/str conversion. Every input movemo reads is bounded before it is
#: converted (movemo.limits: literals of 60 characters, traces of 1,235 digits), so the
#: larger limit only ever applies to the solver's own numbers.
Z3_INT_DIGITS = 1_000_000
if 0 < sys.get_int_max_str_digits() < Z3_INT_DIGITS:
    sys.set_int_max_str_digits(Z3_INT_DIGITS)


def value_of(v: z3.ExprRef) -> Any:
    """A Z3 model value as Fraction / bool."""
    if z3.is_true(v):
        return True
    if z3.is_false(v):
        return False
    if z3.is_int_value(v):
        return Fraction(v.as_long())
    if z3.is_rational_value(v):
        return Fraction(v.numerator_as_long(), v.denominator_as_long())
    if z3.is_algebraic_value(v):
        r = v.approx(40)
        return Fraction(r.numerator_as_long(), r.denominator_as_long())
    raise ValueError(f"not a value: {v}")


@dataclass
class StateVars:
    """Z3 terms of one state. ``started`` may be a Python bool (known) or a Z3 Bool."""

    locs: dict[str, Any]
    vars: dict[str, Any]
    clocks: dict[str, Any]
    psig: dict[str, Any]
    started: Any

    def terms(self) -> list:
        """Every component (for Spacer's relation arguments), in a fixed order."""
        out = [self.locs[k] for k in sorted(self.locs)] + [self.vars[k] for k in sorted(self.vars)]
        out += [self.clocks[k] for k in sorted(self.clocks)] + [self.psig[k] for k in sorted(self.psig)]
        if not isinstance(self.started, bool):
            out.append(self.started)
        return out


def as_float64(v: Fraction) -> Fraction:
    """The float64 value the monitor holds for the exact number ``v`` (round to nearest,
    what ``float(Fraction(text))`` gives; SPEC section 2), as an exact rational."""
    return Fraction(float(v))


def rounding_bound(r, s, ulps: Fraction | None = None, interval: tuple[Fraction, Fraction] | None = None,
                   exact_zero: bool = False) -> Any:
    """``r`` is ``s`` rounded to float64 (``ulps`` None: round to nearest), or within
    ``ulps`` ulps of ``s`` (a libm result): ``|r - s| <= ulps (2^-52 |s| + 2^-1074)``
    (Higham's model, see :mod:`movemo.verify.float_error`; round to nearest is
    ``ulps = 1/2``), and rounding keeps the sign (0 stays 0).

    The form is chosen for the solver (Z3 pays for every case split): with an
    ``interval`` of one sign, the relative bound is linear as it is (and without the
    subnormal term where the interval is normal); otherwise it is split on the sign (a
    constant bound from the magnitude was cheaper but lost what proofs near 0 need:
    ``(30 - d) / 20 > 0`` for ``d < 30``). ``exact_zero``: ``r`` is 0 only where ``s`` is (a sum or difference
    of float64 numbers: gradual underflow keeps every nonzero one nonzero)."""
    half = Fraction(1, 2) if ulps is None else ulps
    u, eta = half * Fraction(1, 2 ** 52), half * Fraction(1, 2 ** 1074)
    up, down, e = q(1 + u), q(1 - u), q(eta)
    if exact_zero:
        sign = z3.And(z3.Implies(s > 0, r > 0), z3.Implies(s < 0, r < 0), z3.Implies(s == 0, r == 0))
    else:
        sign = z3.And(z3.Implies(s >= 0, r >= 0), z3.Implies(s <= 0, r <= 0))
    normal = Fraction(1, 2 ** 1022)
    if interval is not None and interval[0] >= 0:
        if interval[0] >= normal:
            return z3.And(r >= s * down, r <= s * up)
        return z3.And(r >= s * down - e, r <= s * up + e, sign)
    if interval is not None and interval[1] <= 0:
        if interval[1] <= -normal:
            return z3.And(r >= s * up, r <= s * down)
        return z3.And(r >= s * up - e, r <= s * down + e, sign)
    return z3.And(z3.If(s >= 0, z3.And(r >= s * down - e, r <= s * up + e),
                        z3.And(r >= s * up - e, r <= s * down + e)), sign)




def error_constant(magnitude: Fraction, ulps: Fraction) -> Fraction:
    """A power of two at least ``ulps (2^-52 m + 2^-1074)`` for every ``|s| <= magnitude``:
    with ``2^e >= max(magnitude, 2^-1022)``, ``ulps 2^(e-51)`` (a short constant)."""
    e = -1022
    if magnitude > Fraction(1, 2 ** 1022):
        n, d = magnitude.numerator, magnitude.denominator
        e = n.bit_length() - d.bit_length() + 1  # 2^e > n / d
    k = ulps.numerator.bit_length() - ulps.denominator.bit_length() + 1  # 2^k >= ulps (ulps a power of two or less)
    return Fraction(2) ** (e - 51 + k)


def _pred(c: Fraction) -> Fraction:
    """The largest float64 below the float64 ``c``."""
    return Fraction(math.nextafter(float(c), -math.inf))


def _succ(c: Fraction) -> Fraction:
    return Fraction(math.nextafter(float(c), math.inf))


# exp(a) is +inf in float64 (FloatOps, libm) for every a >= this value: it is the decimal of
# the smallest float64 whose exp overflows (ln of the largest float64 is 709.782712893383996...),
# and rounding is monotone.
EXP_OVERFLOW = Fraction("709.7827128933841")


@dataclass(frozen=True)
class Division:
    """An operation the model must never evaluate where it is undefined (a model error).

    ``kind``: ``division`` (divisor 0) and ``sqrt`` (a negative argument) are undefined
    in the reference semantics, which raises there; ``exp`` (an argument of at least
    :data:`EXP_OVERFLOW`) is defined over the reals but +inf in the float64 monitor.
    """

    condition: Any          # Z3 Bool: this step evaluates the operation where it is undefined
    what: str               # e.g. "division by zero in the reward of TrackPos.CenterRoad"
    pos: Any
    kind: str = "division"

    @property
    def undefined(self) -> bool:
        """True if the reference semantics has no value here (it raises)."""
        return self.kind != "exp"


@dataclass
class StepTerms:
    """Everything about step k: inputs, prev values, post-state, rewards, side facts."""

    k: int
    sig: dict[str, Any]
    prev: dict[str, Any]
    pre: StateVars
    post: StateVars
    rewards: dict[str, Any]
    fired: dict[str, Any]                     # automaton -> Int: edge index taken, -1 if none
    constraints: list = field(default_factory=list)
    environment: list = field(default_factory=list)
    divisions: list = field(default_factory=list)
    guards: dict = field(default_factory=dict)  # (automaton, edge index) -> (at source, guard, fires)
    approximated: bool = False                # a transcendental or nonlinear term was abstracted


#: a step read back from a Z3 model is the one step record of :mod:`movemo.trace`
ReadStep = Step


@dataclass
class Unrolling:
    """An initial (or arbitrary) state and k steps from it."""

    encoder: Encoder
    states: list[StateVars]
    steps: list[StepTerms]
    constraints: list
    environment: list

    @property
    def approximated(self) -> bool:
        return any(s.approximated for s in self.steps)

    def read(self, m: z3.ModelRef) -> list[ReadStep]:
        """Read every step's values back from a Z3 model (exact)."""
        enc = self.encoder
        out = []
        for st in self.steps:
            ev = lambda t: value_of(m.eval(t, model_completion=True))  # noqa: E731
            locs = {a: enc.loc_names[a][int(ev(t))] if 0 <= int(ev(t)) < len(enc.loc_names[a]) else "?"
                    for a, t in st.post.locs.items()}
            fired = {a: (None if int(ev(t)) < 0 else int(ev(t))) for a, t in st.fired.items()}
            out.append(ReadStep(st.k, {k: ev(t) for k, t in st.sig.items()}, locs,
                                {k: ev(t) for k, t in st.post.vars.items()},
                                {k: ev(t) for k, t in st.post.clocks.items()},
                                {k: ev(t) for k, t in st.rewards.items()}, fired))
        return out


class _Env:
    """Values visible to the expression walker (all Z3 terms)."""

    def __init__(self, sig, prev, locs, vars_, clocks, rewards):
        self.sig, self.prev, self.locs, self.vars, self.clocks, self.rewards = sig, prev, locs, vars_, clocks, rewards


class _ToZ3(ExprWalker):
    """Expression -> Z3 term in an environment; records divisions and abstracted terms."""

    def __init__(self, enc: Encoder, st: StepTerms, env: _Env):
        self.enc, self.st, self.env = enc, st, env
        self.path: list = []          # conditions under which the current node is evaluated
        self.context = z3.BoolVal(True)
        self.where = ""
        self.pos: SourcePos | None = None

    def cond(self):
        return z3.And(self.context, *self.path) if self.path else self.context

    def walk_Num(self, n: Num):
        if self.enc.float64:  # the monitor's number: the constant rounded to float64
            v = as_float64(n.value)
            return z3.IntVal(v.numerator) if n.ty == INT else q(v)
        return z3.IntVal(n.value.numerator) if n.ty == INT else q(n.value)

    def walk_BoolLit(self, n: BoolLit):
        return z3.BoolVal(n.value)

    def walk_Signal(self, n: ex.Signal):
        return (self.env.prev if n.prev else self.env.sig)[n.key]

    def walk_Var(self, n: ex.Var):
        return self.env.vars[n.name]

    def walk_Clock(self, n: Clock):
        return self.env.clocks[n.name]

    def walk_At(self, n: At):
        return self.env.locs[n.automaton] == self.enc.loc_index[n.automaton][n.location]

    def walk_AutoReward(self, n: AutoReward):
        return self.env.rewards[n.automaton]

    def walk_TotalReward(self, n: ex.TotalReward):
        return self.env.rewards["reward"]

    def walk_Unary(self, n: ex.Unary):
        v = self.walk(n.arg)
        return z3.Not(v) if n.op == "!" else -v

    def _guarded(self, c, node):
        self.path.append(c)
        try:
            return self.walk(node)
        finally:
            self.path.pop()

    def walk_Binary(self, n: Binary):
        op = n.op
        if op in ("&&", "||"):
            a = self.walk(n.left)
            # the reference semantics short-circuits: the right side runs only when needed
            b = self._guarded(a if op == "&&" else z3.Not(a), n.right)
            return z3.And(a, b) if op == "&&" else z3.Or(a, b)
        a, b = self.walk(n.left), self.walk(n.right)
        if op == "+":
            return self.enc._round(self.st, "+", a + b, a, b)
        if op == "-":
            return self.enc._round(self.st, "-", a - b, a, b)
        if op == "*":
            return self.enc._round(self.st, "*", self.enc._mul(self.st, a, b), a, b)
        if op == "/":
            return self.enc._round(self.st, "/", self.enc._div(self.st, a, b, self), a, b)
        if self.enc.float64 and op in ("<", "<=", ">", ">="):
            self.enc._gaps(self.st, a, b)
        return {"<": lambda: a < b, "<=": lambda: a <= b, ">": lambda: a > b, ">=": lambda: a >= b,
                "==": lambda: a == b, "!=": lambda: a != b}[op]()

    def walk_Pow(self, n: Pow):
        x = self.walk(n.base)  # exponent >= 0 (the checker writes x ** -n as 1 / x ** n)
        if n.exponent == 0:
            return z3.IntVal(1) if n.ty == INT else z3.RealVal(1)
        acc = x
        for _ in range(n.exponent - 1):
            acc = self.enc._round(self.st, "*", self.enc._mul(self.st, acc, x), acc, x)
        return acc

    def walk_Ite(self, n: Ite):
        c = self.walk(n.cond)
        return z3.If(c, self._guarded(c, n.then), self._guarded(z3.Not(c), n.other))

    def _noted(self, t, fn: str, args):
        """``abs``/``min``/``max`` as an ``If`` term, its interval noted in float64 mode (the
        ``If``'s own, the hull of its branches, forgets that ``abs`` is >= 0)."""
        if not self.enc.float64 or z3.is_int(t):
            return t
        got = [self.enc.interval(a) for a in args]
        ivs = [iv for iv in got if iv is not None]
        if len(ivs) != len(got):
            return t
        if fn == "abs":
            lo, hi = ivs[0]
            self.enc.note_interval(t, Fraction(0) if lo <= 0 <= hi else min(abs(lo), abs(hi)), max(abs(lo), abs(hi)))
        elif fn == "min":
            self.enc.note_interval(t, min(ivs[0][0], ivs[1][0]), min(ivs[0][1], ivs[1][1]))
        else:
            self.enc.note_interval(t, max(ivs[0][0], ivs[1][0]), max(ivs[0][1], ivs[1][1]))
        return t

    def walk_Call(self, n: Call):
        args = [self.walk(a) for a in n.args]
        if n.fn == "abs":
            return self._noted(z3.If(args[0] < 0, -args[0], args[0]), n.fn, args)
        if n.fn == "min":  # FloatOps' min(m, x): x if x < m else m (binary once desugared)
            return self._noted(z3.If(args[1] < args[0], args[1], args[0]), n.fn, args)
        if n.fn == "max":
            return self._noted(z3.If(args[1] > args[0], args[1], args[0]), n.fn, args)
        a = args[0]
        if z3.is_int(a):
            a = z3.ToReal(a)
        if n.fn == "sqrt":
            self.st.divisions.append(Division(z3.And(self.cond(), a < 0), f"sqrt of a negative number in {self.where}",
                                              self.pos, "sqrt"))
        elif n.fn == "exp":
            self.st.divisions.append(Division(z3.And(self.cond(), a >= q(EXP_OVERFLOW)),
                                              f"exp overflows float64 (argument >= {float(EXP_OVERFLOW)!r}) "
                                              f"in {self.where}", self.pos, "exp"))
        if self.enc.float64:
            return self.enc._libm(self.st, n.fn, a)
        return self.enc._transcendental(self.st, n.fn, a)


def _float_gaps(a, b) -> tuple[Any, Fraction] | None:
    """For a comparison of a float64 value ``x`` with a float64 constant ``c`` (either
    side), ``(x, c)``; None otherwise (or for ``c`` 0 or next to an infinity)."""
    if z3.is_int(a) and z3.is_int(b):
        return None
    ca, cb = z3.simplify(a), z3.simplify(b)
    if _is_rational(ca) == _is_rational(cb):
        return None
    x, c = (b, value_of(ca)) if _is_rational(ca) else (a, value_of(cb))
    f = float(c)
    if c == 0 or not math.isfinite(f) or not all(math.isfinite(math.nextafter(f, d)) for d in (-math.inf, math.inf)):
        return None
    return x, c


def gap_facts(x, c: Fraction) -> Any:
    """``x`` (a float64 value) is not strictly between ``c`` and a float64 neighbour of it:
    true of every float64 number, so it keeps the monitor's run a model. The reals
    between two float64 numbers, which no float64 run holds, are gone near the
    boundaries the model compares with: ``c - x`` for ``x < c`` is now at least an ulp of
    ``c``, as in the monitor (without it, ``x`` just below ``c`` made it round to 0)."""
    return z3.And(z3.Or(x <= q(_pred(c)), x >= q(c)), z3.Or(x <= q(c), x >= q(_succ(c))))


def _is_rational(t) -> bool:
    return z3.is_rational_value(t) or z3.is_int_value(t)


def _is_zero(t) -> bool:
    return (z3.is_rational_value(t) or z3.is_int_value(t)) and value_of(t) == 0


def _is_const(t) -> bool:
    return z3.is_rational_value(t) or z3.is_int_value(t) or z3.is_algebraic_value(t)


#: how many definitions deep an interval follows symbols (each step's state is one more:
#: deeper, the bound is "none", which is sound, and the recursion stays short)
DEF_DEPTH = 4

_ARITH = (z3.Z3_OP_UMINUS, z3.Z3_OP_ADD, z3.Z3_OP_SUB, z3.Z3_OP_MUL, z3.Z3_OP_DIV)
_FLIP = {z3.Z3_OP_LE: z3.Z3_OP_GE, z3.Z3_OP_LT: z3.Z3_OP_GT, z3.Z3_OP_GE: z3.Z3_OP_LE,
         z3.Z3_OP_GT: z3.Z3_OP_LT, z3.Z3_OP_EQ: z3.Z3_OP_EQ}
_NEGATE = {z3.Z3_OP_LE: z3.Z3_OP_GT, z3.Z3_OP_LT: z3.Z3_OP_GE, z3.Z3_OP_GE: z3.Z3_OP_LT, z3.Z3_OP_GT: z3.Z3_OP_LE}


def _xmul(a, b):
    """``a * b`` of interval ends, ``0 * inf == 0`` (an end at 0 multiplies finite values only)."""
    if a == 0 or b == 0:
        return Fraction(0)
    return a * b


def _constant(t) -> Fraction | None:
    """The value of a number term (``ToReal(5)`` too: integer constants in real contexts)."""
    if z3.is_app_of(t, z3.Z3_OP_TO_REAL):
        t = t.children()[0]
    return value_of(t) if _is_rational(t) else None


def _compared(c) -> list:
    """The terms a condition compares (under ``Not`` and ``And``)."""
    while z3.is_not(c):
        c = c.children()[0]
    if z3.is_and(c):
        return [x for d in c.children() for x in _compared(d)]
    return c.children() if z3.is_app(c) else []


def _narrowed(ctx: tuple, c, holds: bool) -> tuple:
    """``ctx`` plus what ``c`` (``holds``) or its negation says of a term compared with a
    constant (``x <= 3``, ``Not(2 > x)``, conjunctions of them); other conditions add nothing."""
    while z3.is_not(c):
        c, holds = c.children()[0], not holds
    if z3.is_and(c) and holds:
        for d in c.children():
            ctx = _narrowed(ctx, d, True)
        return ctx
    if not z3.is_app(c) or c.num_args() != 2:
        return ctx
    k = c.decl().kind()
    if k not in _FLIP:
        return ctx
    x, y = c.children()
    vx, v = _constant(x), _constant(y)
    if vx is not None and v is None:
        x, v, vx, k = y, vx, None, _FLIP[k]
    if v is None or vx is not None:
        return ctx
    if not holds:
        if k not in _NEGATE:
            return ctx  # x != v: no interval
        k = _NEGATE[k]
    lo, hi = (v, math.inf) if k in (z3.Z3_OP_GE, z3.Z3_OP_GT) else (-math.inf, v) if k != z3.Z3_OP_EQ else (v, v)
    return ctx + ((x.get_id(), lo, hi),)


class Encoder:
    """Builds Z3 terms for a model (or a cone-of-influence slice of it).

    Args:
        model: the checked model.
        cone: the slice to encode (default: everything).
        linear: abstract nonlinear terms by fresh reals (for Spacer).
        tag: a prefix for Z3 names, so that several unrollings can share a solver.
        float64: encode the float64 monitor (see the module doc), not the reals.
        implied: over the reals, bound the step inputs by the ranges the cone's assumptions
            imply (:mod:`movemo.verify.implied`), not only the declared ones. Valid only where
            the step's :meth:`environment` is asserted with its constraints: a solver that
            asserts the constraints under the declared ranges alone passes ``False``.
    """

    _ids = itertools.count()

    def __init__(self, model: Model, cone: Cone | None = None, linear: bool = False, tag: str = "",
                 float64: bool = False, implied: bool = True):
        self.model = model
        self.float64 = float64
        self.cone = cone or cone_of(model, (), everything=True)
        self.linear = linear
        self.tag = tag or f"u{next(self._ids)}"
        self.automata = [a for a in model.automata if a.name in self.cone.automata]
        self.loc_names = {a.name: a.location_names for a in self.automata}
        self.loc_index = {a.name: {n: i for i, n in enumerate(a.location_names)} for a in self.automata}
        self.variables = [v for v in model.variables if v.name in self.cone.variables]
        self.clocks = [c for c in model.clocks if c in self.cone.clocks]
        self.elements = [el for el in model.signal_elements if el.key in self.cone.signals]
        self.assumptions = [model.assumptions[i] for i in self.cone.assumptions]
        # reals: key -> the range the cone's assumptions imply (float64 ones may hold where the real ones do not)
        self.implied: Mapping[str, tuple[Fraction, Fraction]] = (
            implied_ranges(model, self.cone.assumptions) if implied and not float64 and self.assumptions else {})
        self.reward_order = [n for n in model.reward_order if n in self.cone.automata]
        self.total_in_cone = total_in_cone(model, self.cone)
        self.program = model.program
        self._fresh = itertools.count()
        self._trans: dict[tuple, Any] = {}     # (fn, arg id) -> y, per encoder
        self._trans_args: dict[str, list] = {}
        self._rounded: dict[tuple, Any] = {}   # (op, operand ids) -> the float64 result, per encoder
        self._pinned: list = []  # every term whose id is part of a key above: kept, so no id is reused
        # term id -> (the term, its interval). The term is kept so that its id cannot be
        # reused: Z3 gives a freed term's id to the next new one, and an interval found
        # under a reused id belonged to another term (2 + x got the [0, 2e-6] of x + y
        # and proved a false A[])
        self._iv: dict[int, tuple[Any, tuple[Fraction, Fraction] | None]] = {}
        self._hb: dict[int, tuple[Any, tuple[Any, Any]]] = {}  # :meth:`_bounds` without a context
        self._defs: dict[int, tuple[Any, Any]] = {}  # reals: symbol id -> (symbol, its definition)
        self._def_depth = 0  # definitions being followed now (at most DEF_DEPTH: a deep unrolling's chain)
        # float64 mode: (automaton, location index) -> the reward's bounds there, valid at every
        # step from a lemma state (movemo.verify.float64.reward_bounds; set by the engines)
        self.reward_bounds: dict[tuple[str, int], tuple[Fraction, Fraction]] = {}

    # -- symbols --------------------------------------------------------------------
    def _name(self, base: str) -> str:
        return f"{self.tag}!{base}"

    def fresh(self, base: str, sort: str = "real"):
        name = self._name(f"{base}#{next(self._fresh)}")
        return {"real": z3.Real, "int": z3.Int, "bool": z3.Bool}[sort](name)

    def _var_sym(self, name: str, ty: str, suffix: str):
        return {"real": z3.Real, "int": z3.Int, "bool": z3.Bool}[ty](self._name(f"{name}@{suffix}"))

    def inputs(self, k: int) -> dict[str, Any]:
        """Signal symbols of step k (flat keys)."""
        out = {el.key: z3.Real(self._name(f"{el.key}@{k}")) for el in self.elements}
        for el in self.elements:  # (the environment keeps them there; reals: for _closed_bound)
            self.note_interval(out[el.key], *self.implied.get(el.key, self.signal_range(el)))
        return out

    def initial_state(self) -> StateVars:
        """The initial state as constants (``psig`` are free symbols, unused at step 1)."""
        locs = {a.name: z3.IntVal(self.loc_index[a.name][a.initial]) for a in self.automata}
        vars_ = {}
        for v in self.variables:
            if v.type == BOOL:
                vars_[v.name] = z3.BoolVal(bool(v.init))
            elif v.type == INT:
                vars_[v.name] = z3.IntVal(int(v.init))
            else:
                vars_[v.name] = q(self.number(Fraction(v.init)))
        clocks = {c: z3.RealVal(0) for c in self.clocks}
        return StateVars(locs, vars_, clocks, self.inputs(0), False)

    def arbitrary_state(self, suffix: str = "s") -> StateVars:
        """A state with every component free (the pre-state of an induction step)."""
        locs = {a.name: z3.Int(self._name(f"{a.name}.loc@{suffix}")) for a in self.automata}
        vars_ = {v.name: self._var_sym(v.name, v.type, suffix) for v in self.variables}
        clocks = {c: z3.Real(self._name(f"{c}@{suffix}")) for c in self.clocks}
        psig = {el.key: z3.Real(self._name(f"{el.key}@{suffix}")) for el in self.elements}
        if self.float64:  # (well_formed keeps them there, where they are read: once started)
            for el in self.elements:
                self.note_interval(psig[el.key], *self.signal_range(el))
        return StateVars(locs, vars_, clocks, psig, z3.Bool(self._name(f"started@{suffix}")))

    def well_formed(self, s: StateVars) -> list:
        """Facts true of every state (not lemmas to prove): location indices in range,
        previous signals in their ranges. Sound because ``psig`` is only read once
        started, and then holds the previous step's (in-range) signals."""
        out = [z3.And(t >= 0, t < len(self.loc_names[a])) for a, t in s.locs.items()]
        for el in self.elements:
            if el.key in s.psig and not isinstance(s.started, bool):
                lo, hi = self.signal_range(el)
                out.append(z3.And(s.psig[el.key] >= q(lo), s.psig[el.key] <= q(hi)))
        return out

    def number(self, v: Fraction) -> Fraction:
        """A constant as this encoding's number: exact, or its float64 value."""
        return as_float64(v) if self.float64 else v

    def signal_range(self, el) -> tuple[Fraction, Fraction]:
        """The range a signal element may take: the declared one, or in float64 the
        monitor's check ``float(lo) <= x <= float(hi)`` (the float64 inputs it accepts lie
        in ``[float(lo), float(hi)]``; every real there is over-approximation)."""
        return (self.number(el.lo), self.number(el.hi))

    # -- arithmetic helpers -----------------------------------------------------------
    def _round(self, st: StepTerms, op: str, s, a, b):
        """In float64 mode, the float64 result of ``a op b`` (whose exact value is ``s``):
        folded where both operands are constants, exact where float64 is (integers, an
        operand 0 of ``+``/``-``, a factor 0 or +-1), else a fresh real within
        :func:`rounding_bound` of ``s`` (one per operation and operands)."""
        if not self.float64 or z3.is_int(s):
            return s
        ca, cb = z3.simplify(a), z3.simplify(b)
        if _is_rational(ca) and _is_rational(cb):
            if op == "/" and _is_zero(cb):
                return s  # a division by zero: a model error (recorded by _div)
            exact = value_of(z3.simplify(s))
            try:
                return q(as_float64(exact))
            except OverflowError:  # the monitor's inf; no finite value: keep the bound below
                pass
        if op in ("+", "-") and _is_zero(cb):
            return a
        if op == "+" and _is_zero(ca):
            return b
        if op == "*" and (_is_zero(ca) or _is_zero(cb)):
            return z3.RealVal(0)
        if op in ("*", "/") and _is_rational(cb) and abs(value_of(cb)) == 1:
            return a if value_of(cb) == 1 else -a
        if op == "*" and _is_rational(ca) and abs(value_of(ca)) == 1:
            return b if value_of(ca) == 1 else -b
        self._pinned += (a, b)
        ia, ib = a.get_id(), b.get_id()
        if op in ("+", "*"):  # commutative in float64 too: one number for a + b and b + a
            ia, ib = min(ia, ib), max(ia, ib)
        if op == "-" and ("-", ib, ia) in self._rounded:  # fl(a - b) == -fl(b - a): rounding is symmetric
            return -self._rounded[("-", ib, ia)]
        return self._rounded_fresh(st, (op, ia, ib), s, None)

    def _gaps(self, st: StepTerms, a, b) -> None:
        """The :func:`gap_facts` of a comparison with a constant (once per term and constant)."""
        got = _float_gaps(a, b)
        if got is None:
            return
        x, c = got
        self._pinned.append(x)
        key = ("gap", x.get_id(), c)
        if key not in self._rounded:
            self._rounded[key] = True
            st.constraints.append(gap_facts(x, c))

    def _rounded_fresh(self, st: StepTerms, key: tuple, s, ulps: Fraction | None):
        r = self._rounded.get(key)
        if r is None:
            r = self._rounded[key] = self.fresh("fl")
            iv = self.interval(s)
            st.constraints.append(rounding_bound(r, s, ulps, iv, exact_zero=key[0] in ("+", "-")))
            if iv is not None:
                self._bound_rounded(st, r, iv, ulps)
        return r

    def _bound_rounded(self, st: StepTerms, r, iv: tuple[Fraction, Fraction], ulps: Fraction | None) -> None:
        """``r``'s interval from its exact value's ``iv``: rounding to nearest is monotone,
        so ``fl(lo) <= r <= fl(hi)`` (asserted: the fact that keeps ``(4 - d) / 4 <= 1``
        in float64 too); a libm result, within its ulps of the exact one, is not known to
        be monotone: ``iv`` widened by the error constant."""
        if ulps is None:
            try:
                lo, hi = as_float64(iv[0]), as_float64(iv[1])
            except OverflowError:
                return
            st.constraints.append(z3.And(r >= q(lo), r <= q(hi)))
        else:
            e = error_constant(max(abs(iv[0]), abs(iv[1])), ulps)
            lo, hi = iv[0] - e, iv[1] + e
            lo, hi = (max(lo, Fraction(0)) if iv[0] >= 0 else lo), (min(hi, Fraction(0)) if iv[1] <= 0 else hi)
        self.note_interval(r, lo, hi)

    # -- intervals of terms (for the float64 error constants) --------------------------
    def note_interval(self, t, lo: Fraction, hi: Fraction) -> None:
        """``t`` (a symbol) lies in ``[lo, hi]`` wherever it is used (a signal's range, a
        kept lemma, a rounded result): what :meth:`interval` starts from."""
        hit = self._iv.get(t.get_id())
        old = None if hit is None else hit[1]
        if old is not None:
            lo, hi = max(lo, old[0]), min(hi, old[1])
        self._iv[t.get_id()] = (t, (lo, hi))
        self._hb.pop(t.get_id(), None)

    def define(self, sym, value) -> Any:
        """``sym == value`` (a post-state symbol's definition); in float64 mode ``sym``
        gets ``value``'s interval (the error constants need it); in the reals the
        definition is kept and followed only where an interval is asked for (by
        :meth:`_closed_bound`: ``sin(A.reward + A.reward)`` with a constant reward 5 gets
        sin(10), not [-1, 1]): computing it for every definition tripled the encoding time."""
        if z3.is_bool(sym):
            return sym == value
        if self.float64:
            iv = self.interval(value)
            if iv is not None:
                self.note_interval(sym, *iv)
        else:
            self._defs[sym.get_id()] = (sym, value)
        return sym == value

    def interval(self, t) -> tuple[Fraction, Fraction] | None:
        """An interval holding every value of the real term ``t`` (None: unbounded), by
        interval arithmetic over Z3's term structure from the noted symbols."""
        key = t.get_id()
        hit = self._iv.get(key)
        if hit is not None:
            return hit[1]
        out = self._interval(t)
        self._iv[key] = (t, out)
        return out

    def _interval(self, t) -> tuple[Fraction, Fraction] | None:
        lo, hi = self._bounds(t, (), {})
        if lo > hi or not (isinstance(lo, Fraction) and isinstance(hi, Fraction)):
            return None  # unbounded on a side (or contradictory noted facts: claim nothing)
        return (lo, hi)

    def _bounds(self, t, ctx: tuple, memo: dict) -> tuple[Any, Any]:
        """Bounds of ``t`` where the ``If`` conditions in ``ctx`` hold: ``(lo, hi)`` with
        ``-inf``/``inf`` for a missing side and ``lo > hi`` for an infeasible context.

        Path-sensitive so that ``clamp`` (an ``If`` over its own argument) bounds an
        unbounded argument: the branch that returns ``x`` in ``If(lo > x, lo, x)`` runs
        only where ``x >= lo``. ``ctx`` holds ``(term id, lo, hi)`` facts from the
        comparisons with constants on the path to ``t`` (strict ones taken as closed:
        a superset, hence sound); an infeasible branch adds nothing to its ``If``'s hull."""
        key = (t.get_id(), ctx)
        if key in memo:
            return memo[key]
        if not ctx and key[0] in self._hb:  # context-free bounds persist (terms grow by unrolling)
            return self._hb[key[0]][1]
        hit = self._iv.get(t.get_id())
        known = None if hit is None else hit[1]
        if known is not None and not ctx:
            out: tuple[Any, Any] = known
        else:
            out = self._structural(t, ctx, memo)
            if known is not None:
                out = (max(out[0], known[0]), min(out[1], known[1]))
        tid = t.get_id()
        for i, lo, hi in ctx:
            if i == tid:
                out = (max(out[0], lo), min(out[1], hi))
        memo[key] = out
        if not ctx:
            self._hb[tid] = (t, out)
        return out

    def _structural(self, t, ctx: tuple, memo: dict) -> tuple[Any, Any]:
        v = _constant(t)
        if v is not None:
            return (v, v)
        if z3.is_const(t):  # a symbol: its definition's bounds, or nothing bounds it
            d = self._defs.get(t.get_id())
            if d is None or self._def_depth >= DEF_DEPTH:
                return (-math.inf, math.inf)
            self._def_depth += 1
            try:
                return self._bounds(d[1], (), memo)
            finally:
                self._def_depth -= 1
        k = t.decl().kind()
        kids = t.children()
        if k == z3.Z3_OP_ITE:
            c = kids[0]
            live = []
            for branch, holds in ((kids[1], True), (kids[2], False)):
                inner = _narrowed(ctx, c, holds)
                facts = {i for i, _, _ in inner[len(ctx):]}
                if any(self._bounds(x, inner, memo)[0] > self._bounds(x, inner, memo)[1]
                       for x in _compared(c) if x.get_id() in facts):
                    continue  # the condition contradicts its subject's bounds: a dead branch
                iv = self._bounds(branch, inner, memo)
                if iv[0] <= iv[1]:
                    live.append(iv)
            if not live:
                return (math.inf, -math.inf)
            return (min(iv[0] for iv in live), max(iv[1] for iv in live))
        if k == z3.Z3_OP_TO_REAL:
            return self._bounds(kids[0], ctx, memo)
        if k not in _ARITH:
            return (-math.inf, math.inf)
        ivs = [self._bounds(c, ctx, memo) for c in kids]
        if any(iv[0] > iv[1] for iv in ivs):
            return (math.inf, -math.inf)
        if k == z3.Z3_OP_UMINUS:
            return (-ivs[0][1], -ivs[0][0])
        if k == z3.Z3_OP_ADD:
            return (sum((iv[0] for iv in ivs), Fraction(0)), sum((iv[1] for iv in ivs), Fraction(0)))
        if k == z3.Z3_OP_SUB:
            lo, hi = ivs[0]
            for iv in ivs[1:]:
                lo, hi = lo - iv[1], hi - iv[0]
            return (lo, hi)
        if k == z3.Z3_OP_MUL:
            lo, hi = ivs[0]
            for iv in ivs[1:]:
                ps = [_xmul(lo, iv[0]), _xmul(lo, iv[1]), _xmul(hi, iv[0]), _xmul(hi, iv[1])]
                lo, hi = min(ps), max(ps)
            return (lo, hi)
        if k == z3.Z3_OP_DIV and len(ivs) == 2:
            (alo, ahi), (blo, bhi) = ivs
            if blo <= 0 <= bhi or not (isinstance(blo, Fraction) and isinstance(bhi, Fraction)):
                return (-math.inf, math.inf)
            ps = [alo / blo, alo / bhi, ahi / blo, ahi / bhi]
            return (min(ps), max(ps))
        return (-math.inf, math.inf)

    def _libm(self, st: StepTerms, fn: str, a):
        """In float64 mode: libm's ``fn(a)`` on a float64 argument ``a``: computed as the
        monitor does for a constant argument, else within :data:`LIBM_ULPS` ulps of the
        exact value (itself a fresh real bound by the transcendental lemmas)."""
        from movemo.semantics import FloatOps
        from movemo.verify.float_error import LIBM_ULPS

        c = z3.simplify(a)
        if _is_rational(c):
            v = value_of(c)
            if not (fn == "sqrt" and v < 0):
                y = FloatOps.fn(fn, float(v))
                if math.isfinite(y):
                    return q(Fraction(y))
        exact = self._transcendental(st, fn, a)
        if fn in ("cos", "sin", "tanh"):
            self.note_interval(exact, Fraction(-1), Fraction(1))
        self._pinned.append(a)
        r = self._rounded_fresh(st, ("libm", fn, a.get_id()), exact, LIBM_ULPS[fn])
        # libm keeps cos, sin, tanh in [-1, 1] and exp, sqrt >= 0 (tests/verify/test_float64_libm.py)
        st.constraints.append(z3.And(r >= -1, r <= 1) if fn in ("cos", "sin", "tanh") else r >= 0)
        if fn in ("cos", "sin", "tanh"):
            self.note_interval(r, Fraction(-1), Fraction(1))
        return r

    def _mul(self, st: StepTerms, a, b):
        if self.linear and not (_is_const(z3.simplify(a)) or _is_const(z3.simplify(b))):
            st.approximated = True
            return self.fresh("nl")
        return a * b

    def _div(self, st: StepTerms, a, b, w: _ToZ3):
        if z3.is_int(a):
            a = z3.ToReal(a)
        if z3.is_int(b):
            b = z3.ToReal(b)
        sb = z3.simplify(b)
        if not _is_const(sb) or _is_zero(sb):  # a divisor that simplifies to 0 (`y - y`) divides by zero too
            st.divisions.append(Division(z3.And(w.cond(), b == 0), f"division by zero in {w.where}", w.pos))
        if self.linear and not _is_const(sb):
            st.approximated = True
            return self.fresh("div")
        return a / b

    def _transcendental(self, st: StepTerms, fn: str, a):
        st.approximated = True
        self._pinned.append(a)
        key = (fn, a.get_id())
        y = self._trans.get(key)
        if y is not None:
            return y
        y = self.fresh(fn)
        self._trans[key] = y
        facts = transcend.linear_lemmas(fn, a, y) if self.linear else transcend.lemmas(fn, a, y)
        c = z3.simplify(a)
        if z3.is_rational_value(c) or z3.is_int_value(c):  # a constant argument: its value, tightly
            bound = transcend.constant_bound(fn, y, value_of(c))
            if bound is not None:
                facts.append(bound)
        closed = self._closed_bound(fn, a, y)
        if closed is not None:
            facts.append(closed)
        if fn in transcend.MONOTONE:
            for a2, y2 in self._trans_args.get(fn, []):
                facts.append(transcend.monotone(a, y, a2, y2))
        self._trans_args.setdefault(fn, []).append((a, y))
        st.constraints.extend(facts)
        return y

    def _closed_bound(self, fn: str, a, y):
        """``fn(a)`` for an argument whose interval is known (a closed expression such as
        ``sqrt(1e-9) + 1e-9``, or one over this step's signals, which the environment keeps
        in their ranges: ``exp(s)`` <= ``exp(hi)``), for a monotone ``fn`` or a point: the
        values at the ends to 40 digits, rounded outward, as a fact and as ``y``'s interval
        (so an expression over it is bounded too); for cos and sin the ends' values and
        the extremes (+-1) whose points may lie inside (``cos(s - 2.5)`` for s in [0, 1e-9]
        is within 1e-9 of cos(2.5), where the Taylor lemmas allow [-0.5, -0.9]). Where
        the whole interval bounds nothing (unbounded, or cos/sin's [-1, 1]), the bounds
        under each branch of a defined ``If`` in it (:meth:`_branch_bounds`).
        None where there is none to give."""
        if self.float64:  # (float64: intervals from lemmas too)
            return None
        hull = self._value_hull(fn, self.interval(a))
        if hull is None:
            return self._branch_bounds(fn, a, y)
        lo, hi = hull
        self.note_interval(y, lo, hi)
        fact = z3.And(y >= q(lo), y <= q(hi))
        if fn in transcend.PERIODIC and lo <= -1 and hi >= 1:  # the hull says nothing: per branch, perhaps
            split = self._branch_bounds(fn, a, y)
            return fact if split is None else z3.And(fact, split)
        return fact

    @staticmethod
    def _value_hull(fn: str, iv) -> tuple[Fraction, Fraction] | None:
        """An interval holding ``fn`` over the argument interval ``iv`` (see
        :meth:`_closed_bound`), or None."""
        if iv is None or not (fn in transcend.MONOTONE or iv[0] == iv[1] or fn in transcend.PERIODIC):
            return None
        if (fn == "sqrt" and iv[0] < 0) or (fn == "exp" and iv[1] > transcend.EXP_PIN_MAX):
            return None
        if fn in transcend.PERIODIC and iv[0] != iv[1]:  # cos, sin: the ends and the extremes inside
            ends = transcend.periodic_values(fn, *iv)
            if ends is None:
                return None
        else:
            ends = sorted(transcend._mp(fn, v)[0] for v in iv)
        eps = max(Fraction(1), abs(ends[0]), abs(ends[-1])) * Fraction(1, 10 ** 40)
        return ends[0] - eps, ends[-1] + eps

    def _branch_bounds(self, fn: str, a, y):
        """Where the argument's interval bounds nothing, the interval under each branch
        of the first defined symbol in it whose definition is an ``If`` chain (a
        location's reward: ``sin(s + A.reward)`` with A's rewards 8.2 and 0.1 spans
        [0.1, 8.3] and gets [-1, 1], though in each location it lies in a point):
        ``path_i => y in fn(interval(a[sym := value_i]))``. Sound: the definition
        ``sym == If(...)`` is a constraint, so on path i ``a`` equals the substituted
        term. None where no branch is bounded."""
        found = _defined_ite(a, self._defs)
        if found is None:
            return None
        sym, value = found
        facts = []
        for path, leaf in _ite_leaves(value, (), BRANCH_LEAVES):
            if not leaf.sort().eq(sym.sort()):  # an int variable defined by a real If (fuzz seed 8000289)
                continue  # (no fact on that path: sound, only looser)
            hull = self._value_hull(fn, self.interval(z3.substitute(a, (sym, leaf))))
            if hull is not None and not (fn in transcend.PERIODIC and hull[0] <= -1 and hull[1] >= 1):
                facts.append(z3.Implies(z3.And(*path), z3.And(y >= q(hull[0]), y <= q(hull[1]))))
        return z3.And(*facts) if facts else None

    # -- one step ---------------------------------------------------------------------
    def environment(self, sig, prev, divisions: list | None = None,
                    step: StepTerms | None = None) -> list:
        """Signal ranges (with those the assumptions imply) and ``assume`` of one step; the assumptions' divisions are
        appended to ``divisions`` (a step's list: the reference semantics checks the
        assumptions first, and one that divides by zero is a model error too). An
        assumption encoded through an over-approximation (``s == sin(v)``) marks ``step``
        approximated: a candidate through it may break the real assumption."""
        out = self.ranges(sig)
        out += [z3.And(sig[k] >= q(lo), sig[k] <= q(hi)) for k, (lo, hi) in self.implied.items() if k in sig]
        terms, st = self.assumption_terms(sig, prev)
        out += terms + st.constraints
        if divisions is not None:
            divisions.extend(st.divisions)
        if step is not None and st.approximated:
            step.approximated = True
        return out

    def ranges(self, sig) -> list:
        """The signal ranges of one step's inputs ``sig``."""
        return [z3.And(sig[el.key] >= q(self.signal_range(el)[0]), sig[el.key] <= q(self.signal_range(el)[1]))
                for el in self.elements]

    def assumption_terms(self, sig, prev) -> tuple[list, StepTerms]:
        """The cone's ``assume`` terms on one step's inputs, and the terms' own step
        record (side facts in ``constraints``, their divisions, whether approximated)."""
        st = StepTerms(0, sig, prev, None, None, {}, {})  # type: ignore[arg-type]  # no state: assumptions read inputs
        w = _ToZ3(self, st, _Env(sig, prev, {}, {}, {}, {}))
        texts = {id(a): t for a, t in zip(self.model.assumptions, self.model.assumption_texts)}
        terms = []
        for a in self.assumptions:
            w.where = f"the assumption `{texts.get(id(a), '?')}`"
            terms.append(w.walk(a))
        return terms, st

    def step(self, pre: StateVars, k: int, sig: Mapping[str, Any] | None = None,
             rewards: bool = True) -> StepTerms:
        """Step k from ``pre`` (post-state symbols named ``@k``); ``rewards=False`` skips them."""
        sig = dict(sig) if sig is not None else self.inputs(k)
        if pre.started is True:
            prev = dict(pre.psig)
        elif pre.started is False:
            prev = dict(sig)
        else:
            prev = {key: z3.If(pre.started, pre.psig[key], sig[key]) for key in sig}
        st = StepTerms(k, sig, prev, pre, None, {}, {})  # type: ignore[arg-type]  # the step walk fills post
        st.environment = self.environment(sig, prev, st.divisions, st)  # first, as the reference semantics
        env = _Env(sig, prev, dict(pre.locs), dict(pre.vars), dict(pre.clocks), {})
        _Step(self, st, env, rewards).walk_program(self.program)
        self._invariant_divisions(_ToZ3(self, st, env), env)
        return st

    def _invariant_divisions(self, w: _ToZ3, env: _Env) -> None:
        """The reference semantics evaluates the invariant of every current location after
        the step: a division by zero or sqrt of a negative there is a model error too.
        Only the divisions are kept (the invariant itself is a property, checked as one)."""
        for inv in self.program.invariants:
            if inv.automaton not in env.locs:
                continue
            loc = self.model.automaton(inv.automaton).location(inv.location)
            w.context = env.locs[inv.automaton] == self.loc_index[inv.automaton][inv.location]
            w.where, w.pos = f"the invariant of {inv.automaton}.{inv.location}", loc.pos
            try:
                w.walk(inv.expr)
            except KeyError:  # reads a reward outside this cone: its divisions are another cone's
                continue

    # -- unrollings -------------------------------------------------------------------
    def unroll(self, k: int, start: StateVars | None = None) -> Unrolling:
        """``k`` steps from the initial state (or from ``start``)."""
        s = start if start is not None else self.initial_state()
        u = Unrolling(self, [s], [], [], [])
        for _ in range(k):
            self.extend(u)
        return u

    def extend(self, u: Unrolling) -> StepTerms:
        """Add one step to an unrolling (incremental BMC)."""
        k = len(u.steps) + 1
        st = self.step(u.states[-1], k)
        u.steps.append(st)
        u.states.append(st.post)
        u.constraints.extend(st.constraints)
        u.environment.extend(st.environment)
        return st

    def holds(self, body: Expr, st: StepTerms) -> Any:
        """A property body (or any expression) on the post-state of step ``st``.

        Checked trees are desugared already; a hand-built one (``prev(x)``, ``a => b``) is
        desugared here, as :meth:`movemo.semantics.Interpreter.evaluate` does."""
        env = _Env(st.sig, st.prev, st.post.locs, st.post.vars, st.post.clocks, st.rewards)
        w = _ToZ3(self, st, env)
        w.where = "the property"
        before = len(st.constraints)
        t = w.walk(ex.desugar(body))
        self._pending = st.constraints[before:]
        return t

    def take_side_facts(self) -> list:
        """Transcendental lemmas created by the last :meth:`holds` (add them to the solver)."""
        out, self._pending = getattr(self, "_pending", []), []
        return out

    def pin_transcendental(self, m: z3.ModelRef) -> list:
        """Refinement after a spurious counterexample: local facts at the model's arguments.

        For cos, sin and tanh: ``|f(a) - f(a0) - f'(a0)(a - a0)| <= (a - a0)²/2 + eps``
        (Taylor with Lagrange remainder; ``|f''| <= 1`` for all three), valid for EVERY
        ``a``; for exp and sqrt ``a == a0 => |y - f(a0)| <= eps``, and for sqrt its exact
        definition ``a >= 0 => y >= 0 && y * y == a``. ``f(a0)``, ``f'(a0)``
        come from mpmath at 60 digits, eps (1e-40 relative) far above their error.
        """
        out = []
        for fn, pairs in self._trans_args.items():
            for a, y in pairs:
                a0 = value_of(m.eval(a, model_completion=True))
                if fn == "sqrt":
                    # sqrt's own definition, exact and polynomial: a candidate that needs
                    # sqrt(|s|) == 1/3 then gets s = 1/9 instead of a point of the bounds
                    # (nonlinear, but only in this retry)
                    out.append(z3.Implies(a >= 0, z3.And(y >= 0, y * y == a)))
                    if a0 < 0:
                        continue
                out.append(transcend.local_bound(fn, a, y, a0))
        return out

    def exact_points(self, m: z3.ModelRef) -> list:
        """Assumptions ``a == 0`` for the arguments of exp, cos, sin and tanh that are not
        0 in ``m``: the one rational point where each of them is rational (Lindemann:
        ``exp(r)`` is transcendental for every rational ``r != 0``), and where the lemmas
        fix the value exactly. A goal such as ``v * exp(w) == 0.45`` over rational inputs
        is met only there, so a retry under these (as assumptions, never facts) finds a
        trace the replay confirms where the refinement near ``m`` cannot."""
        out = []
        for fn, pairs in self._trans_args.items():
            if fn == "sqrt":
                continue  # rational at every square: pin_transcendental's exact definition covers it
            for a, _ in pairs:
                if not _is_const(z3.simplify(a)) and value_of(m.eval(a, model_completion=True)) != 0:
                    out.append(a == 0)
        return out

    def fix_inputs(self, u: Unrolling, signals: Sequence[Mapping[str, Any]]) -> list:
        """Constraints fixing step i's signals to ``signals[i]`` (dicts as the Interpreter takes)."""
        from movemo.semantics import Interpreter

        norm = Interpreter(self.model, exact=True)
        out = []
        for st, sv in zip(u.steps, signals):
            flat = norm.normalize_signals(sv)
            for key, t in st.sig.items():
                out.append(t == q(Fraction(flat[key])))
        return out


#: the most branches of an ``If`` chain that :meth:`Encoder._branch_bounds` splits on
BRANCH_LEAVES = 8


def _defined_ite(t, defs: dict, limit: int = 200):
    """The first symbol in ``t`` (a few hundred nodes at most) defined as an ``If``, with
    its definition; None if there is none."""
    todo, seen = [t], 0
    while todo and seen < limit:
        n = todo.pop()
        seen += 1
        if z3.is_const(n):
            d = defs.get(n.get_id())
            if d is not None and z3.is_app_of(d[1], z3.Z3_OP_ITE):
                return d
        elif z3.is_app(n):
            todo.extend(n.children())
    return None


def _ite_leaves(t, path: tuple, limit: int) -> list:
    """``(conditions, leaf)`` for the leaves of an ``If`` tree (the whole term as one
    leaf when it has more than ``limit``: nested ``If`` in both branches of a DAG would
    otherwise be enumerated in exponential time)."""
    out: list = []
    todo = [(path, t)]
    while todo:
        p, n = todo.pop()
        if not z3.is_app_of(n, z3.Z3_OP_ITE):
            out.append((p, n))
            if len(out) > limit:
                return [(path, t)]
            continue
        c, a, b = n.children()
        todo += [(p + (z3.Not(c),), b), (p + (c,), a)]
        if len(todo) > limit:
            return [(path, t)]
    return out


class _Step(StepWalker):
    """One step of the program (SPEC section 3) as Z3 terms, on the encoder's cone.

    ``env`` starts as the pre-state and ends as the post-state; every post-state
    component gets a fresh ``@k`` symbol (Spacer needs them as relation arguments).
    """

    def __init__(self, enc: Encoder, st: StepTerms, env: _Env, rewards: bool):
        self.enc, self.st, self.env, self.with_rewards = enc, st, env, rewards
        self.w = _ToZ3(enc, st, env)

    def advance_clocks(self, ins: AdvanceClocks) -> None:
        dt = q(self.enc.number(ins.dt))
        self.env.clocks = {c: self.enc._round(self.st, "+", t + dt, t, dt) for c, t in self.env.clocks.items()}

    def switch(self, sw: Switch) -> None:
        if sw.automaton in self.env.locs:
            self._switch(sw)

    def rewards(self, ins: Rewards) -> None:
        enc, env, st, k = self.enc, self.env, self.st, self.st.k
        self._post_clocks()
        st.post = StateVars(dict(env.locs), dict(env.vars), dict(env.clocks), dict(st.sig), True)
        for r in ins.items if self.with_rewards else ():
            if r.automaton not in env.locs:
                continue
            s = z3.Real(enc._name(f"{r.automaton}.reward@{k}"))
            st.constraints.append(enc.define(s, self._location_chain(r, env.locs[r.automaton])))
            if enc.float64:
                self._reward_bounds(r.automaton, s, env.locs[r.automaton], len(r.by_location))
            env.rewards[r.automaton] = st.rewards[r.automaton] = s

    def _reward_bounds(self, automaton: str, s, loc, n: int) -> None:
        """The per-location float64 bounds of the reward (``Encoder.reward_bounds``) as facts,
        and their hull as the reward's interval where every location has one."""
        got = [self.enc.reward_bounds.get((automaton, i)) for i in range(n)]
        for i, b in enumerate(got):
            if b is not None:
                self.st.constraints.append(z3.Implies(loc == i, z3.And(s >= q(b[0]), s <= q(b[1]))))
        known = [b for b in got if b is not None]
        if known and len(known) == n:
            self.enc.note_interval(s, min(b[0] for b in known), max(b[1] for b in known))

    def combined(self, ins: Combined) -> None:
        if not (self.with_rewards and self.enc.total_in_cone):
            return
        w, st = self.w, self.st
        w.context, w.where, w.pos = z3.BoolVal(True), "the combined reward", None
        s = z3.Real(self.enc._name(f"reward@{st.k}"))
        st.constraints.append(self.enc.define(s, w.walk(ins.expr)))
        self.env.rewards["reward"] = st.rewards["reward"] = s

    def _post_clocks(self) -> None:
        post = {}
        for c, t in self.env.clocks.items():
            s = z3.Real(self.enc._name(f"{c}@{self.st.k}"))
            self.st.constraints.append(self.enc.define(s, t))
            post[c] = s
        self.env.clocks = post

    def _location_chain(self, r: RewardOf, loc_term):
        a, w = self.enc.model.automaton(r.automaton), self.w
        term = None
        for i in reversed(range(len(r.by_location))):
            loc = a.locations[i]
            w.context = loc_term == i
            w.where, w.pos = f"the reward of {a.name}.{loc.name}", loc.pos
            t = w.walk(r.by_location[i])
            term = t if term is None else z3.If(loc_term == i, t, term)
        return term

    def _switch(self, sw: Switch) -> None:
        """The first enabled edge of the current location fires (file order), else stay."""
        enc, st, env, k = self.enc, self.st, self.env, self.st.k
        cur = env.locs[sw.automaton]
        w = _ToZ3(enc, st, env)
        branches = []  # (condition, target index, {target: value}, edge index)
        kinds: dict[str, tuple[str, str]] = {}
        for case in sw.cases:
            at = cur == case.location
            earlier: list = []  # the negated guards of the earlier edges (the same terms for every later edge)
            for e in case.edges:
                w.context = z3.And(at, *earlier)
                w.where, w.pos = f"the guard of edge {e.edge.label}", e.edge.pos
                g = w.walk(e.guard)
                fire = z3.And(w.context, g)
                st.guards[(sw.automaton, e.index)] = (at, g, fire)
                earlier.append(z3.Not(g))
                local = _Env(env.sig, env.prev, env.locs, dict(env.vars), dict(env.clocks), env.rewards)
                uw = _ToZ3(enc, st, local)
                uw.context, uw.where, uw.pos = fire, f"an update of edge {e.edge.label}", e.edge.pos
                writes = {}
                for u in e.updates:
                    if u.target not in (env.vars if u.kind == "variable" else env.clocks):
                        continue  # a value cone's automaton: what nothing in the cone reads is not carried
                    v = uw.walk(u.expr)
                    (local.vars if u.kind == "variable" else local.clocks)[u.target] = v
                    writes[u.target] = v
                    kinds[u.target] = (u.kind, u.ty)
                branches.append((fire, e.target, writes, e.index))
        targets = sorted({t for _, _, wr, _ in branches for t in wr})
        new_loc, fired = cur, z3.IntVal(-1)
        new_vals = {t: (env.vars[t] if kinds[t][0] == "variable" else env.clocks[t]) for t in targets}
        for fire, tgt, writes, ei in reversed(branches):
            new_loc = z3.If(fire, z3.IntVal(tgt), new_loc)
            fired = z3.If(fire, z3.IntVal(ei), fired)
            for t in targets:
                if t in writes:
                    new_vals[t] = z3.If(fire, writes[t], new_vals[t])
        loc_sym = z3.Int(enc._name(f"{sw.automaton}.loc@{k}"))
        st.constraints.append(loc_sym == new_loc)
        env.locs[sw.automaton] = loc_sym
        fired_sym = z3.Int(enc._name(f"{sw.automaton}.fired@{k}"))
        st.constraints.append(fired_sym == fired)
        st.fired[sw.automaton] = fired_sym
        for t, v in new_vals.items():
            kind, ty = kinds[t]
            if kind == "variable":
                s = enc._var_sym(t, ty, str(k))
                if ty == "real" and z3.is_int(v):
                    v = z3.ToReal(v)
                env.vars[t] = s
            else:
                s = enc.fresh(f"{t}@{k}.{sw.automaton}")
                env.clocks[t] = s
            st.constraints.append(enc.define(s, v))
