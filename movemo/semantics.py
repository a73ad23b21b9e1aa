"""The reference semantics: a small, obviously-correct interpreter of SPEC section 3.

It is the oracle the Z3 encoding, the compiled monitor and the replayer are tested
against, so it is written for clarity, not speed. Two number domains:

- ``float`` (default): IEEE float64, exactly as the compiled monitor computes
  (see :class:`FloatOps` for the meaning of every operation in float64);
- ``exact``: rationals (:class:`fractions.Fraction`); transcendental functions are
  evaluated with mpmath at 60 significant digits. Used to replay solver traces.

>>> from movemo.lang.build import ModelBuilder
>>> b = ModelBuilder("fig1"); b.signal("x", 0, 40); b.variable("r", "real", 0)
>>> a = b.automaton("Reward", "s0"); a.location("s0", reward="r")
>>> a.edge("s0", "s0", when="x > 20", do=["r = -1"]); a.edge("s0", "s0", do=["r = 1"])
>>> Interpreter(b.build()).step({"x": 25}).rewards["reward"]
-1.0
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

from movemo.errors import TraceError
from movemo.lang import expr as ex
from movemo.lang.model import Model
from movemo.limits import MAX_CONSTANT_BITS
from movemo.step import AdvanceClocks, Combined, Rewards, StepWalker, Switch
from movemo.trace import Step as StepResult  # the one step record (SPEC 3), shared with traces

__all__ = ["Interpreter", "StepResult", "State", "FloatOps", "ExactOps", "evaluate"]


_DESUGARED_MAX = 4096  # entries of Interpreter._desugared


class FloatOps:
    """float64 meaning of the operations, shared with the compiled monitor.

    - ``min(a, b)`` is ``b if b < a else a`` (folded left to right for more args),
      ``max(a, b)`` is ``b if b > a else a``; ``clamp(x, lo, hi) = min(max(x, lo), hi)``.
    - ``x ** n`` is repeated multiplication left to right (see :class:`~movemo.lang.expr.Pow`).
    - ``cos sin tanh sqrt exp`` are the C library's (libm), as Python's ``math``
      module calls them (numpy's SIMD ``tanh``/``exp`` differ from libm in the last
      bit on part of the inputs, so they are not the meaning); where libm returns a
      value and ``math`` raises, libm's value is meant: ``exp`` overflow is ``inf``,
      ``cos``/``sin`` of an infinity NaN. ``sqrt`` of a negative number raises
      ``ValueError``.
    - ``c ? a : b`` evaluates only the branch taken.
    """

    exact = False

    @staticmethod
    def num(v: Fraction) -> float:
        return float(v)

    @staticmethod
    def div(a, b):
        if b == 0:
            raise ZeroDivisionError("division by zero in the model")
        return a / b

    @staticmethod
    def fn(name: str, x):
        if name == "sqrt" and x < 0:
            raise ValueError(f"sqrt of a negative number ({x})")
        try:
            return getattr(math, name)(float(x))
        except OverflowError:   # exp: libm gives +inf (errno ERANGE), math raises
            return math.inf
        except ValueError:      # cos/sin(+-inf): libm gives NaN (errno EDOM), math raises
            return math.nan

    @staticmethod
    def signal(v) -> float:
        return float(v)


#: the largest argument whose exp ExactOps evaluates: exp(x) < 2 ** MAX_CONSTANT_BITS
EXP_EXACT_MAX = Fraction(2839)  # MAX_CONSTANT_BITS * ln 2 = 2839.1...
#: what exp of an argument below -EXP_EXACT_MAX stands as (the true value is smaller)
EXP_EXACT_TINY = Fraction(1, 2 ** (MAX_CONSTANT_BITS + 1))


class ExactOps:
    """Rational meaning (the verifier's reals); transcendental functions via mpmath."""

    exact = True
    DIGITS = 60

    @staticmethod
    def num(v: Fraction) -> Fraction:
        return v

    @staticmethod
    def div(a, b):
        if b == 0:
            raise ZeroDivisionError("division by zero in the model")
        return Fraction(a) / Fraction(b)

    @classmethod
    def fn(cls, name: str, x):
        import mpmath

        if name == "sqrt" and x < 0:
            raise ValueError(f"sqrt of a negative number ({x})")
        if name == "sqrt":  # the square of a rational has its root exactly (sqrt(1/9) is 1/3)
            f = Fraction(x)
            p, r = math.isqrt(f.numerator), math.isqrt(f.denominator)
            if p * p == f.numerator and r * r == f.denominator:
                return Fraction(p, r)
        if name == "exp" and x > EXP_EXACT_MAX:
            # exp(1e12) would be a 1.4e12-bit rational; float64 overflowed long before
            # (at 709.78: an exp overflow, a model error), and no trace could hold it
            raise ValueError(f"exp overflow: exp({_show(x)}) has more than {MAX_CONSTANT_BITS} bits")
        if name == "exp" and x < -EXP_EXACT_MAX:
            # exp(-1e12) is below 2^-4096 (a 1.4e12-bit denominator): stand in the next
            # value that small; no constant a model may write (4,096 bits) lies between
            # them, so every comparison and sign comes out as for the true value
            return EXP_EXACT_TINY
        with mpmath.workdps(cls.DIGITS):
            xv = mpmath.mpf(x.numerator) / x.denominator
            y = getattr(mpmath, name)(xv)
            sign, man, exp, _ = y._mpf_  # man_exp would drop the sign
            f = Fraction(int(man)) * (Fraction(2) ** int(exp)) if man else Fraction(0)
            return -f if sign else f

    @staticmethod
    def signal(v) -> Fraction:
        if isinstance(v, Fraction):
            return v
        if isinstance(v, str):
            return Fraction(v)
        if isinstance(v, float):
            return Fraction(v)  # the float's exact binary value
        return Fraction(v)


@dataclass(frozen=True)
class State:
    """Everything the next step depends on."""

    k: int
    locations: tuple[tuple[str, str], ...]
    variables: tuple[tuple[str, Any], ...]
    clocks: tuple[tuple[str, Any], ...]
    prev_signals: tuple[tuple[str, Any], ...] | None


class _Eval(ex.ExprWalker):
    def __init__(self, ops, env: Interpreter):
        self.ops = ops
        self.env = env

    def walk_Num(self, n: ex.Num):
        return self.ops.num(n.value)

    def walk_BoolLit(self, n: ex.BoolLit):
        return n.value

    def walk_Signal(self, n: ex.Signal):
        return (self.env._step_prev if n.prev else self.env._signals_now)[n.key]

    def walk_Var(self, n: ex.Var):
        return self.env.variables[n.name]

    def walk_Clock(self, n: ex.Clock):
        return self.env.clocks[n.name]

    def walk_At(self, n: ex.At):
        return self.env.locations[n.automaton] == n.location

    def walk_AutoReward(self, n: ex.AutoReward):
        try:
            return self.env._rewards[n.automaton]
        except KeyError:
            raise RuntimeError(f"{n.automaton}.reward used before it is computed") from None

    def walk_TotalReward(self, n: ex.TotalReward):
        return self.env._rewards["reward"]

    def walk_Unary(self, n: ex.Unary):
        v = self.walk(n.arg)
        return (not v) if n.op == "!" else -v

    def walk_Binary(self, n: ex.Binary):
        op = n.op
        if op == "&&":
            return bool(self.walk(n.left)) and bool(self.walk(n.right))
        if op == "||":
            return bool(self.walk(n.left)) or bool(self.walk(n.right))
        a, b = self.walk(n.left), self.walk(n.right)
        if op == "+":
            return a + b
        if op == "-":
            return a - b
        if op == "*":
            return a * b
        if op == "/":
            return self.ops.div(a, b)
        return {"<": a < b, "<=": a <= b, ">": a > b, ">=": a >= b, "==": a == b, "!=": a != b}[op]

    def walk_Pow(self, n: ex.Pow):
        # exponents are >= 0 in a desugared tree (x ** -n is 1 / x ** n)
        x = self.walk(n.base)
        if n.exponent == 0:
            return self.ops.num(Fraction(1))
        acc = x
        for _ in range(n.exponent - 1):
            acc = acc * x
        return acc

    def walk_Ite(self, n: ex.Ite):
        return self.walk(n.then) if self.walk(n.cond) else self.walk(n.other)

    def walk_Call(self, n: ex.Call):
        if n.fn == "abs":
            return abs(self.walk(n.args[0]))
        if n.fn == "min":   # binary in a desugared tree: b if b < a else a
            a, b = self.walk(n.args[0]), self.walk(n.args[1])
            return b if b < a else a
        if n.fn == "max":
            a, b = self.walk(n.args[0]), self.walk(n.args[1])
            return b if b > a else a
        return self.ops.fn(n.fn, self.walk(n.args[0]))


class Interpreter(StepWalker):
    """Steps a model on given signal values, exactly as SPEC section 3 says: a walker of
    the model's step IR (:mod:`movemo.step`).

    Args:
        model: the checked model.
        exact: use rationals (the verifier's reals) instead of float64.
        ops: an exact number domain other than :class:`ExactOps` (for example
            :class:`movemo.balls.CheckedExactOps`, which decides comparisons over the reals).
    """

    def __init__(self, model: Model, exact: bool = False, ops: type[ExactOps] | None = None):
        self.model = model
        self.ops = ops if ops is not None else ExactOps if exact else FloatOps
        self.program = model.program
        self._eval = _Eval(self.ops, self)
        # evaluate()'s desugared trees by the id of the tree asked for (the tree is kept
        # in the entry, so its id cannot be reused): a body evaluated at every step is
        # desugared once
        self._desugared: dict[int, tuple[ex.Expr, ex.Expr]] = {}
        self._location_index = {sw.automaton: {name: i for i, name in enumerate(sw.locations)}
                                for sw in self.program.automata}
        self._fired: dict[str, int | None] = {}
        self.reset()

    def reset(self) -> None:
        """Back to the initial state: initial locations, init values, clocks 0."""
        m, ops = self.model, self.ops
        self.k = 0
        self.locations = {a.name: a.initial for a in m.automata}
        self.variables = {v.name: (v.init if isinstance(v.init, bool) else ops.num(v.init)) for v in m.variables}
        self.clocks = {c: ops.num(Fraction(0)) for c in m.clocks}
        self._signals_prev: dict[str, Any] | None = None  # state: the last step's signals
        self._signals_now: dict[str, Any] = {}
        self._step_prev: dict[str, Any] = {}  # what prev(.) reads in the current step
        self._rewards: dict[str, Any] = {}

    # -- state ----------------------------------------------------------------------
    def state(self) -> State:
        return State(self.k, tuple(self.locations.items()), tuple(self.variables.items()),
                     tuple(self.clocks.items()),
                     None if self._signals_prev is None else tuple(self._signals_prev.items()))

    def set_state(self, s: State) -> None:
        self.k = s.k
        self.locations = dict(s.locations)
        self.variables = dict(s.variables)
        self.clocks = dict(s.clocks)
        self._signals_prev = None if s.prev_signals is None else dict(s.prev_signals)
        self._step_prev = dict(self._signals_prev or {})

    # -- stepping -------------------------------------------------------------------
    def normalize_signals(self, signals: Mapping[str, Any]) -> dict[str, Any]:
        """Flat ``key -> value`` from a dict of scalars and lists (or flat keys)."""
        out: dict[str, Any] = {}
        for s in self.model.signals:
            if s.shape == 0:
                if s.name not in signals:
                    raise TraceError(f"missing signal {s.name!r}")
                out[s.name] = self.ops.signal(signals[s.name])
            elif s.name in signals:
                vec = list(signals[s.name])
                if len(vec) != s.shape:
                    raise TraceError(f"signal {s.name} needs {s.shape} values, got {len(vec)}")
                for i, v in enumerate(vec):
                    out[f"{s.name}[{i}]"] = self.ops.signal(v)
            else:
                for key in s.keys:
                    if key not in signals:
                        raise TraceError(f"missing signal {key!r}")
                    out[key] = self.ops.signal(signals[key])
        known = {s.name for s in self.model.signals} | set(out)
        extra = [k for k in signals if k not in known]
        if extra:
            raise TraceError(f"unknown signal(s): {', '.join(map(str, extra))}")
        return out

    def step(self, signals: Mapping[str, Any]) -> StepResult:
        """One step of SPEC section 3 on the signal values of this step."""
        m = self.model
        now = self.normalize_signals(signals)
        self._signals_now = now
        self._step_prev = now if self._signals_prev is None else self._signals_prev
        self.k += 1
        violations = self._check_environment(now)
        self._fired = {}
        self.walk_program(self.program)
        violations += self._check_state()
        result = StepResult(self.k, dict(now), dict(self.locations), dict(self.variables),
                            dict(self.clocks), {**{a.name: self._rewards[a.name] for a in m.automata},
                                                "reward": self._rewards["reward"]},
                            dict(self._fired), tuple(violations))
        self._signals_prev = now
        return result

    # -- the step IR's handlers (SPEC section 3, in the order movemo.step gives) ---------
    def advance_clocks(self, ins: AdvanceClocks) -> None:
        dt = self.ops.num(ins.dt)
        for c in ins.clocks:
            self.clocks[c] = self.clocks[c] + dt

    def switch(self, sw: Switch) -> None:
        self._fired[sw.automaton] = None
        case = sw.cases[self._location_index[sw.automaton][self.locations[sw.automaton]]]
        for e in case.edges:
            if self._eval.walk(e.guard):
                for u in e.updates:
                    value = self._eval.walk(u.expr)
                    (self.variables if u.kind == "variable" else self.clocks)[u.target] = value
                self.locations[sw.automaton] = e.target_name
                self._fired[sw.automaton] = e.index
                return

    def rewards(self, ins: Rewards) -> None:
        self._rewards = {}
        for r in ins.items:
            where = self._location_index[r.automaton][self.locations[r.automaton]]
            self._rewards[r.automaton] = self._eval.walk(r.by_location[where])

    def combined(self, ins: Combined) -> None:
        self._rewards["reward"] = self._eval.walk(ins.expr)

    def evaluate(self, expr: ex.Expr) -> Any:
        """Value of ``expr`` on the current post-step state (e.g. a property body; a
        hand-built tree is desugared first, once per tree)."""
        hit = self._desugared.get(id(expr))
        if hit is None or hit[0] is not expr:
            if len(self._desugared) >= _DESUGARED_MAX:  # trees built afresh per call
                self._desugared.clear()
            hit = self._desugared[id(expr)] = (expr, ex.desugar(expr))
        return self._eval.walk(hit[1])

    def _check_environment(self, now: dict[str, Any]) -> list[str]:
        out = []
        for el in self.model.signal_elements:
            v = now[el.key]
            if not self.ops.exact and not math.isfinite(v):
                out.append(f"signal {el.key} is not finite ({v})")
            elif not (self.ops.num(el.lo) <= v <= self.ops.num(el.hi)):
                out.append(f"signal {el.key} = {float(v):g} outside [{float(el.lo):g}, {float(el.hi):g}]")
        if not out:
            for text, a in zip(self.model.assumption_texts, self.model.assumptions):
                if not self._eval.walk(a):
                    out.append(f"assumption violated: {text}")
        return out

    def _check_state(self) -> list[str]:
        out = []
        for v in self.program.ranges:
            assert v.range is not None
            if not (self.ops.num(v.range[0]) <= self.variables[v.name] <= self.ops.num(v.range[1])):
                out.append(f"variable {v.name} = {_show(self.variables[v.name])} outside its range")
        for inv in self.program.invariants:
            if self.locations[inv.automaton] == inv.location and not self._eval.walk(inv.expr):
                out.append(f"invariant of {inv.automaton}.{inv.location} violated: {inv.text}")
        return out


def _show(v) -> str:
    """A value for a message; an exact one beyond float64 (exp(1000) over the reals) too."""
    try:
        return f"{float(v):g}"
    except OverflowError:
        return f"{'-' if v < 0 else ''}2**{abs(int(v)).bit_length() - 1} (about)"


def evaluate(model: Model, expr: ex.Expr, step: StepResult, prev_signals: Mapping[str, Any] | None = None,
             exact: bool = False) -> Any:
    """Evaluate ``expr`` on a recorded post-step state (for replaying traces)."""
    it = Interpreter(model, exact=exact)
    it.locations, it.variables, it.clocks = dict(step.locations), dict(step.variables), dict(step.clocks)
    it._signals_now = dict(step.signals)
    it._step_prev = dict(prev_signals) if prev_signals is not None else dict(step.signals)
    it._rewards = dict(step.rewards)
    return it.evaluate(expr)
