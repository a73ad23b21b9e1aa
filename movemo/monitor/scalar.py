"""The scalar backend: generated Python that steps one environment (``path="scalar"``).

:class:`ScalarCode` walks the desugared expression tree (:class:`movemo.lang.expr.ExprWalker`,
one ``walk_<Node>`` per node kind) and emits one Python expression per guard, update
and reward: Python's own short-circuit ``and``/``or`` and conditional expressions, so
exactly the operations the reference interpreter performs, with the same exceptions
(``ZeroDivisionError`` for a division by zero, ``ValueError`` for ``sqrt`` of a
negative number). The step around them (:class:`ScalarStep`, a walker of the step
program) is ``if``/``elif`` over the current location with only the guards of the
edges leaving it: no numpy per operation, which is what makes it the fastest path
for one environment.

:func:`compile_scalar` wraps the step into a closure factory: each environment's
state lives in the cells of its own closure (a read or a write is one bytecode; a
step allocates no list or dict), the signal row is unpacked into locals once, and
the signal check can be fused into the step (the N = 1 fast path, docs/monitor.md).

Source is generated only from the checked tree: every name is mangled (``_s3`` is
element 3 of the flat signal row, ``_q3`` its previous value, ``_v0`` variable 0,
...) and every constant is written with ``repr(float(...))``, so no text of the
model file reaches ``compile()``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from movemo.lang.expr import Binary, BoolLit, Call, Clock, Expr, Ite, Num, Pow, Signal, Unary, Var, iter_nodes
from movemo.lang.model import Model
from movemo.monitor.layout import LeafNames, compile_source, monitor_expressions, signal_columns
from movemo.monitor.libm import libm_function
from movemo.step import AdvanceClocks, Combined, Rewards, StepWalker, Switch, Update

__all__ = ["ScalarCode", "ScalarStep", "ScalarLayout", "ScalarKernel", "compile_scalar"]


def _lit(v) -> str:
    return repr(float(v))


class ScalarCode(LeafNames):
    """Python expression text for one environment (locals named by :class:`ModelLayout`).

    Signals are locals (``_s3``, unpacked from the row once per step; ``_q3`` the
    previous step's value), so a read is one ``LOAD_FAST``, not an index.
    """

    SIGNAL, PREV, VAR, CLOCK = "_s{}", "_q{}", "_v{}", "_c{}"
    LOCATION, REWARD, TOTAL = "_L{}", "_r{}", "_R"

    def __init__(self, model: Model):
        super().__init__(model)
        self.ntemp = 0

    def temp(self) -> str:
        self.ntemp += 1
        return f"_t{self.ntemp}"

    def operand(self, n: Expr) -> tuple[str, str]:
        """(first use, later uses) of ``n`` evaluated once: a leaf is its own name,
        anything else goes through a walrus temporary."""
        x = self.walk(n)
        if isinstance(n, (Num, BoolLit, Signal, Var, Clock)):
            return x, x
        t = self.temp()
        return f"({t} := {x})", t

    def walk_Num(self, n: Num) -> str:
        return _lit(n.value)

    def walk_BoolLit(self, n: BoolLit) -> str:
        return "True" if n.value else "False"

    def walk_Unary(self, n: Unary) -> str:
        a = self.walk(n.arg)
        return f"(not {a})" if n.op == "!" else f"(-{a})"

    def walk_Binary(self, n: Binary) -> str:
        a, b = self.walk(n.left), self.walk(n.right)
        if n.op == "&&":
            return f"({a} and {b})"
        if n.op == "||":
            return f"({a} or {b})"
        return f"({a} {n.op} {b})"  # Python's / raises ZeroDivisionError like FloatOps.div

    def walk_Pow(self, n: Pow) -> str:
        if n.exponent == 0:
            return f"({self.walk(n.base)}, 1.0)[1]"  # the base is evaluated (its errors count), as in the reference
        first, again = self.operand(n.base)
        acc = first
        for _ in range(n.exponent - 1):
            acc = f"({acc} * {again})"
        return acc

    def walk_Ite(self, n: Ite) -> str:
        return f"({self.walk(n.then)} if {self.walk(n.cond)} else {self.walk(n.other)})"

    def walk_Call(self, n: Call) -> str:
        if n.fn == "abs":
            return f"abs({self.walk(n.args[0])})"
        if n.fn in ("min", "max"):
            # FloatOps: m = x if x <op> m else m; each operand evaluated once, left first
            # (``m > x`` is ``x < m`` for floats, NaN included)
            m_first, m = self.operand(n.args[0])
            x_first, x = self.operand(n.args[1])
            op = ">" if n.fn == "min" else "<"
            return f"({x} if {m_first} {op} {x_first} else {m})"
        return self._libm(n.fn, n.args[0])

    def _libm(self, fn: str, arg: Expr) -> str:
        """math's C function where it cannot raise (a checked signal is finite), else the
        wrapper that gives libm's value where math raises (:func:`libm_function`)."""
        if fn == "tanh" or (fn in ("cos", "sin") and isinstance(arg, Signal)):
            return f"_m_{fn}({self.walk(arg)})"
        first, x = self.operand(arg)
        safe = {"cos": f"{first} - {x} == 0.0", "sin": f"{first} - {x} == 0.0",
                "exp": f"{first} < 709.0", "sqrt": f"{first} >= 0.0"}[fn]
        return f"(_m_{fn}({x}) if {safe} else _f_{fn}({x}))"


def _scalar_helpers() -> dict:
    def f_sqrt(x):
        if x < 0:
            raise ValueError(f"sqrt of a negative number ({x})")
        return math.sqrt(x)

    helpers = {f"_f_{fn}": libm_function(fn) for fn in ("cos", "sin", "tanh", "exp")}
    helpers["_f_sqrt"] = f_sqrt
    # the C functions themselves, for the arguments where math does not raise (see walk_Call)
    helpers.update({f"_m_{fn}": getattr(math, fn) for fn in ("cos", "sin", "tanh", "exp", "sqrt")})
    return helpers


def may_raise(model: Model) -> bool:
    """Whether a step can raise: a division by anything but a non-zero literal, or ``sqrt``."""
    for e in monitor_expressions(model.program):
        for n in iter_nodes(e):
            if isinstance(n, Binary) and n.op == "/" and not (isinstance(n.right, Num) and n.right.value != 0):
                return True
            if isinstance(n, Call) and n.fn == "sqrt":
                return True
    return False


class ScalarStep(StepWalker):
    """The body of ``_step``: one handler per instruction of the step program.

    Statements name the state through ``g``'s templates (the closure's cells, or
    locals committed at the end). ``stints``: count a location change where the edge
    is taken (its source and target are known there), instead of comparing every
    automaton's location before and after the step.
    """

    def __init__(self, g: ScalarCode, stints: ScalarLayout | None = None):
        self.g = g
        self.stints = stints
        self.lines: list[str] = []

    def emit(self, depth: int, line: str) -> None:
        self.lines.append("    " * depth + line)

    def advance_clocks(self, ins: AdvanceClocks) -> None:
        index = self.g.lay.clock_index
        for c in ins.clocks:
            name = self.g.CLOCK.format(index[c])
            self.emit(2, f"{name} = {name} + {_lit(ins.dt)}")

    def switch(self, sw: Switch) -> None:
        # only the locations with edges get a branch: the others keep the location
        g, first = self.g, True
        loc = g.LOCATION.format(sw.index)
        for case in sw.cases:
            if not case.edges:
                continue
            self.emit(2, f"{'if' if first else 'elif'} {loc} == {case.location}:")
            first = False
            for k, e in enumerate(case.edges):
                self.emit(3, f"{'if' if k == 0 else 'elif'} {g.walk(e.guard)}:")
                for u in e.updates:
                    self.emit(4, f"{self._target(u)} = {g.walk(u.expr)}")
                self.emit(4, f"{loc} = {e.target}")
                if self.stints is not None and e.target != case.location:
                    self.lines += [" " * 16 + x for x in _stint_lines(self.stints, sw.index, str(case.location))]

    def _target(self, u: Update) -> str:
        lay = self.g.lay
        if u.kind == "variable":
            return self.g.VAR.format(lay.variable_index[u.target])
        return self.g.CLOCK.format(lay.clock_index[u.target])

    def rewards(self, ins: Rewards) -> None:
        g = self.g
        for r in ins.items:
            name = g.REWARD.format(r.index)
            if len(set(r.by_location)) == 1:  # the same reward everywhere: no branch
                self.emit(2, f"{name} = {g.walk(r.by_location[0])}")
                continue
            last = len(r.by_location) - 1
            for li, reward in enumerate(r.by_location):
                head = "if" if li == 0 else "elif" if li < last else "else"
                self.emit(2, f"{head} {g.LOCATION.format(r.index)} == {li}:" if head != "else" else "else:")
                self.emit(3, f"{name} = {g.walk(reward)}")

    def combined(self, ins: Combined) -> None:
        self.emit(2, f"{self.g.TOTAL} = {self.g.walk(ins.expr)}")


def _stint_lines(lay: ScalarLayout, a: int, old: str) -> list[str]:
    """Automaton ``a`` leaves location ``old`` at step ``_k`` (already counted)."""
    return [f"_Y[{a}] += 1", f"_Y[{lay.offsets[a]} + {old}] += _k - _Y[{lay.na + a}]", f"_Y[{lay.na + a}] = _k"]


@dataclass(frozen=True)
class ScalarLayout:
    """The order of one environment's state in ``_get()``/``_set(t)`` of the generated closure.

    Locations, variables, clocks, the previous signal row (``None`` before the first
    step), the step count ``k``, the episode's reward sums (automata, then the
    combined reward), the ``cold`` list, the last rewards (automata, then the
    combined reward). ``cold`` (touched only when a location changes): location
    changes per automaton, the step each automaton entered its current location, and
    the completed stints per location (automata in order, their locations in order).
    """

    na: int
    nv: int
    nc: int
    nloc: tuple[int, ...]

    @property
    def prev(self) -> int:
        return self.na + self.nv + self.nc

    @property
    def k(self) -> int:
        return self.prev + 1

    @property
    def sums(self) -> int:
        return self.prev + 2

    @property
    def cold(self) -> int:
        return self.sums + self.na + 1

    @property
    def rewards(self) -> int:
        return self.cold + 1

    @property
    def size(self) -> int:
        return self.rewards + self.na + 1

    @property
    def offsets(self) -> tuple[int, ...]:
        """Index in ``cold`` of each automaton's first location's completed stints."""
        out, o = [], 2 * self.na
        for m in self.nloc:
            out.append(o)
            o += m
        return tuple(out)

    def fresh_cold(self) -> list:
        return [0] * self.na + [1] * self.na + [0] * sum(self.nloc)

    def fresh(self, init: list) -> list:
        """A new episode's state (``init``: locations, variables, clocks)."""
        return [*init, None, 0, *[0.0] * (self.na + 1), self.fresh_cold(), *[0.0] * (self.na + 1)]

    @classmethod
    def of(cls, model: Model) -> ScalarLayout:
        return cls(len(model.automata), len(model.variables), len(model.clocks),
                   tuple(len(a.locations) for a in model.automata))


def _cells(lay: ScalarLayout) -> list[str]:
    """The closure's cells, in :class:`ScalarLayout` order."""
    return ([f"_L{i}" for i in range(lay.na)] + [f"_v{i}" for i in range(lay.nv)]
            + [f"_c{i}" for i in range(lay.nc)] + ["_p", "_k"] + [f"_u{i}" for i in range(lay.na + 1)]
            + ["_Y"] + [f"_r{i}" for i in range(lay.na)] + ["_R"])


class _Committed(ScalarCode):
    """Names of a step that may raise: locals, written to the cells at the end."""

    VAR, CLOCK, LOCATION, REWARD, TOTAL = "_w{}", "_d{}", "_l{}", "_x{}", "_X"


def _step_function(model: Model, name: str, check: bool, stats: bool) -> list[str]:
    """``name(s)``: one step on row ``s`` (a list of floats); with ``check`` it first
    checks the row and returns None (nothing changed) if the check fails.

    A step that cannot raise (:func:`may_raise`) works on the closure's cells
    directly; one that can works on locals and writes them back after the last
    operation that can raise, so an exception leaves the state unchanged.
    """
    lay = ScalarLayout.of(model)
    committed = may_raise(model)
    g: ScalarCode = _Committed(model) if committed else ScalarCode(model)
    step = ScalarStep(g, stints=lay if stats and not committed else None)
    _, prev = signal_columns(model)
    ns = len(model.signal_elements)
    out = [f"    def {name}(s):", f"        nonlocal {', '.join(_cells(lay))}"]
    if ns:
        out.append(f"        {', '.join(f'_s{j}' for j in range(ns))}, = s")
    if prev:
        out.append("        _P = s if _p is None else _p")
        out += [f"        _q{j} = _P[{j}]" for j in prev]
    if check:
        out += [f"        if not ({_check_expr(model, g)}):", "            return None"]
    if not committed:
        out.append("        _k = _k + 1")
    state = ([(f"_L{i}", g.LOCATION.format(i)) for i in range(lay.na)]
             + [(f"_v{i}", g.VAR.format(i)) for i in range(lay.nv)]
             + [(f"_c{i}", g.CLOCK.format(i)) for i in range(lay.nc)])
    rewards = [(f"_r{i}", g.REWARD.format(i)) for i in range(lay.na)] + [("_R", g.TOTAL)]
    if committed:
        out += [f"        {local} = {cell}" for cell, local in state]
    step.walk_program(model.program)
    out += step.lines
    if committed:  # nothing below raises: count the stints (the cells still hold the old locations), commit
        out.append("        _k = _k + 1")
        if stats:
            for i in range(lay.na):
                out.append(f"        if _l{i} != _L{i}:")
                out += [" " * 12 + x for x in _stint_lines(lay, i, f"_L{i}")]
        out += [f"        {cell} = {local}" for cell, local in state + rewards]
    out.append("        _p = s")
    if stats:
        out += [f"        _u{i} = _u{i} + _r{i}" for i in range(lay.na)]
        out.append(f"        _u{lay.na} = _u{lay.na} + _R")
    out.append("        return _R")
    return out


def _check_expr(model: Model, g: ScalarCode) -> str:
    """Every signal in range (a NaN fails every comparison), every assumption true."""
    terms = [f"{_lit(e.lo)} <= _s{j} <= {_lit(e.hi)}" for j, e in enumerate(model.program.signals)]
    terms += [g.walk(a) for a in model.program.assumptions]
    return " and ".join(f"({t})" for t in terms) or "True"


def _check_function(model: Model) -> list[str]:
    """``_ok(s)``: the check of the checked step alone (several envs are checked before any steps)."""
    _, prev = signal_columns(model)
    ns = len(model.signal_elements)
    out = ["    def _ok(s):"]
    if ns:
        out.append(f"        {', '.join(f'_s{j}' for j in range(ns))}, = s")
    if prev:
        out.append("        _P = s if _p is None else _p")
        out += [f"        _q{j} = _P[{j}]" for j in prev]
    out.append(f"        return {_check_expr(model, ScalarCode(model))}")
    return out


def _factory_source(model: Model, stats: bool) -> str:
    """``_make()``: a fresh environment's closure ``(step, checked_step, ok, get, set)``."""
    lay = ScalarLayout.of(model)
    cells = _cells(lay)
    out = ["def _make():", f"    {' = '.join(cells)} = None"]
    out += _step_function(model, "_step", check=False, stats=stats)
    out += _step_function(model, "_checked", check=True, stats=stats)
    out += _check_function(model)
    out += ["    def _get():", f"        return ({', '.join(cells)},)"]
    out += ["    def _set(t):", f"        nonlocal {', '.join(cells)}", f"        {', '.join(cells)}, = t"]
    out.append("    return _step, _checked, _ok, _get, _set")
    return "\n".join(out) + "\n"


@dataclass(frozen=True)
class ScalarKernel:
    """The generated code of one model (see :func:`compile_scalar`)."""

    make: Callable            # () -> (step, checked_step, ok, get, set) of a fresh environment
    layout: ScalarLayout
    source: str


def compile_scalar(model: Model, stats: bool = True) -> ScalarKernel:
    """A factory of per-environment closures.

    ``make()`` returns ``(step, checked_step, ok, get, set)`` for one environment,
    whose state lives in the closure's cells (reads and writes are single bytecodes,
    no per-step list or dict): ``step(s)`` steps on row ``s`` (a list of floats) and
    returns the combined reward; ``checked_step(s)`` checks the row first and returns
    None (nothing changed) if the check fails; ``ok(s)`` is that check alone;
    ``get()``/``set(t)`` read and write the state as a tuple in :class:`ScalarLayout`
    order (``set`` must be called before the first step).
    """
    src = _factory_source(model, stats)
    return ScalarKernel(compile_source(src, model.name, "_make", _scalar_helpers()), ScalarLayout.of(model), src)
