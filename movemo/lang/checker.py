"""Resolve and type-check raw expressions against a model's names.

The checker turns a :class:`~movemo.lang.parser.RawNode` into a checked
:class:`~movemo.lang.expr.Expr`: names are resolved, constants folded, user
functions inlined (no recursion), vector slices expanded, and every node typed.
What an expression may mention depends on where it stands (:class:`Context`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from fractions import Fraction
from typing import NoReturn

from movemo.errors import ModelError, MovemoError, SourcePos
from movemo.lang import expr as ex
from movemo.lang.expr import BOOL, INT, REAL, Binary, BoolLit, Call, Expr, Num, Signal
from movemo.lang.parser import RawNode
from movemo.limits import CHAIN_FOLD, MAX_CONSTANT_BITS, MAX_DEPTH, balanced, check_number, parse_decimal, tree_depth

__all__ = ["Context", "Scope", "FunctionDef", "check_expression", "expr_depth", "RESERVED"]

MAX_POW_EXPONENT = 64
MAX_INLINED_NODES = 200_000

RESERVED = frozenset({"true", "false", "and", "or", "not", "imply", "prev", "ite", "sum",
                      "reward", "abs", "min", "max", "clamp", "cos", "sin", "tanh", "sqrt",
                      "exp"})


@dataclass(frozen=True)
class Context:
    """Where an expression stands, hence what it may mention."""

    what: str                      # e.g. "guard", "reward", "property" (for messages)
    state: bool = True             # variables, clocks, Auto.Loc
    rewards: bool = False          # Auto.reward, reward
    signals: bool = True
    prev: bool = True


@dataclass(frozen=True)
class FunctionDef:
    name: str
    params: tuple[str, ...]
    body: RawNode
    text: str
    pos: SourcePos


@dataclass
class Scope:
    """Every name a model declares."""

    constants: dict[str, Fraction] = field(default_factory=dict)
    constant_types: dict[str, str] = field(default_factory=dict)
    signals: dict[str, tuple[int, Fraction, Fraction]] = field(default_factory=dict)  # shape, lo, hi
    variables: dict[str, str] = field(default_factory=dict)  # name -> type
    clocks: set[str] = field(default_factory=set)
    functions: dict[str, FunctionDef] = field(default_factory=dict)
    automata: dict[str, tuple[str, ...]] = field(default_factory=dict)  # name -> locations


def _is_num(ty: str) -> bool:
    return ty in (INT, REAL)


def _join(*types: str) -> str:
    return INT if all(t == INT for t in types) else REAL


class _Checker:
    def __init__(self, scope: Scope, ctx: Context, error: type[MovemoError]):
        self.scope = scope
        self.ctx = ctx
        self.error = error
        self.params: list[dict[str, Expr]] = [{}]
        self.expanding: list[str] = []
        self.budget = MAX_INLINED_NODES
        self.in_prev = False
        self.depth = 0  # raw nodes on the current path, inlined function bodies included

    def fail(self, msg: str, node: RawNode) -> NoReturn:
        raise self.error(msg, node.pos)

    def check(self, node: RawNode) -> Expr:
        self.budget -= 1
        if self.budget < 0:
            self.fail("expression too large after inlining functions", node)
        self.depth += 1
        if self.depth > MAX_DEPTH:
            self.fail(f"expression nested too deeply after inlining functions (more than {MAX_DEPTH} levels)", node)
        try:
            return getattr(self, "k_" + node.kind)(node)
        finally:
            self.depth -= 1

    # -- leaves ---------------------------------------------------------------------
    def k_number(self, node):
        text = node.args[0]
        value = parse_decimal(text, node.pos, self.error, f"numeric literal {text}")
        is_int = all(c.isdigit() for c in text)
        return Num(value, ty=INT if is_int else REAL)

    def k_bool(self, node):
        return BoolLit(node.args[0], ty=BOOL)

    def k_name(self, node):
        name = node.args[0]
        s = self.scope
        for frame in reversed(self.params):
            if name in frame:
                return frame[name]
        if name in s.constants:
            return Num(s.constants[name], ty=s.constant_types[name])
        if name in s.signals:
            if not self.ctx.signals:
                self.fail(f"signal {name} cannot be used in {self.ctx.what}", node)
            shape = s.signals[name][0]
            if shape:
                self.fail(f"vector signal {name} (shape {shape}) needs an index, e.g. {name}[0]", node)
            return Signal(name, ty=REAL)
        if name in s.variables:
            self._need_state(name, node)
            return ex.Var(name, ty=s.variables[name])
        if name in s.clocks:
            self._need_state(name, node)
            return ex.Clock(name, ty=REAL)
        if name in s.functions:
            return self._inline(s.functions[name], [], node)
        if name == "reward":
            self._need_rewards("reward", node)
            return ex.TotalReward(ty=REAL)
        if name in s.automata:
            self.fail(f"automaton {name} is not a value; write {name}.<Location> or {name}.reward", node)
        self.fail(f"unknown name {name!r}", node)

    def _need_state(self, name, node):
        if not self.ctx.state or self.in_prev:
            where = "prev(...)" if self.in_prev else self.ctx.what
            self.fail(f"{name} is model state and cannot be used in {where} (only signals and constants)", node)

    def _need_rewards(self, name, node):
        if not self.ctx.rewards or self.in_prev:
            self.fail(f"{name} cannot be used in {self.ctx.what}: rewards exist only after the step"
                      " (use them in location rewards, the combined reward, invariants or properties)", node)

    def k_dotted(self, node):
        auto, member = node.args
        if auto not in self.scope.automata:
            self.fail(f"{auto!r} is not an automaton (attribute access is not part of the language)", node)
        if member == "reward":
            self._need_rewards(f"{auto}.reward", node)
            return ex.AutoReward(auto, ty=REAL)
        if member not in self.scope.automata[auto]:
            self.fail(f"automaton {auto} has no location {member!r}", node)
        self._need_state(f"{auto}.{member}", node)
        return ex.At(auto, member, ty=BOOL)

    def _signal_vector(self, name, node):
        if name not in self.scope.signals or self.scope.signals[name][0] == 0:
            self.fail(f"{name!r} is not a vector signal", node)
        if not self.ctx.signals:
            self.fail(f"signal {name} cannot be used in {self.ctx.what}", node)
        return self.scope.signals[name][0]

    def _const_int(self, raw, what):
        e = self.check(raw)
        if not isinstance(e, Num) or e.value.denominator != 1:
            self.fail(f"{what} must be a constant integer", raw)
        return int(e.value)

    def k_index(self, node):
        name, idx = node.args
        shape = self._signal_vector(name, node)
        i = self._const_int(idx, f"index of {name}")
        if not 0 <= i < shape:
            self.fail(f"index {i} out of range for {name} (shape {shape}: 0..{shape - 1})", idx)
        return Signal(name, i, ty=REAL)

    def _slice(self, node) -> list[Expr]:
        name, lo_raw, hi_raw = node.args
        shape = self._signal_vector(name, node)
        lo = self._const_int(lo_raw, f"slice start of {name}")
        hi = self._const_int(hi_raw, f"slice end of {name}")
        if not 0 <= lo < hi <= shape:
            self.fail(f"slice {name}[{lo}:{hi}] out of range or empty (shape {shape}; slices are "
                      "half-open: [lo:hi] means lo..hi-1)", node)
        return [Signal(name, i, ty=REAL) for i in range(lo, hi)]

    # -- operators ------------------------------------------------------------------
    def k_unary(self, node):
        op, raw = node.args
        a = self.check(raw)
        if op == "-":
            self._need_num(a, raw, "operand of unary -")
            if isinstance(a, Num):
                return Num(-a.value, ty=a.ty)
            return ex.Unary("-", a, ty=a.ty)
        self._need_bool(a, raw, "operand of !")
        if isinstance(a, BoolLit):
            return BoolLit(not a.value, ty=BOOL)
        return ex.Unary("!", a, ty=BOOL)

    def _need_num(self, e, raw, what):
        if not _is_num(e.ty):
            self.fail(f"{what} must be a number, not {e.ty}", raw)

    def _need_bool(self, e, raw, what):
        if e.ty != BOOL:
            self.fail(f"{what} must be bool, not {e.ty}", raw)

    def k_binary(self, node):
        op, lraw, rraw = node.args
        if op == "**":
            return self._pow(node, lraw, rraw)
        left, right = self.check(lraw), self.check(rraw)
        if op in ("&&", "||", "=>"):
            self._need_bool(left, lraw, f"left operand of {op}")
            self._need_bool(right, rraw, f"right operand of {op}")
            return Binary(op, left, right, ty=BOOL)
        if op in ("==", "!="):
            if left.ty == BOOL and right.ty == BOOL:
                return Binary(op, left, right, ty=BOOL)
            if left.ty == BOOL or right.ty == BOOL:
                self.fail(f"cannot compare {left.ty} with {right.ty} using {op}", node)
            return Binary(op, left, right, ty=BOOL)
        self._need_num(left, lraw, f"left operand of {op}")
        self._need_num(right, rraw, f"right operand of {op}")
        if op in ("<", "<=", ">", ">="):
            return Binary(op, left, right, ty=BOOL)
        if op == "/":
            if isinstance(right, Num) and right.value == 0:
                self.fail("division by zero", rraw)
            ty = REAL
        else:
            ty = _join(left.ty, right.ty)
        if isinstance(left, Num) and isinstance(right, Num):
            return self._fold(op, left.value, right.value, ty, node)
        return Binary(op, left, right, ty=ty)

    def _fold(self, op, a, b, ty, node):
        v = {"+": a + b, "-": a - b, "*": a * b, "/": a / b if b else None}[op]
        return self._num(v, ty, node)

    def _num(self, v: Fraction, ty, node):
        # A folded constant must fit a float64 too (the monitor's meaning): 1e300 * 1e300
        # is refused here, with its place, instead of overflowing in `check` or the monitor.
        check_number(v, node.pos, self.error, "constant")
        return Num(v, ty=ty)

    def _pow(self, node, lraw, rraw):
        base = self.check(lraw)
        self._need_num(base, lraw, "base of **")
        exp_e = self.check(rraw)
        if not isinstance(exp_e, Num) or exp_e.value.denominator != 1:
            self.fail("exponent of ** must be a constant integer", rraw)
        n = int(exp_e.value)
        if abs(n) > MAX_POW_EXPONENT:
            self.fail(f"exponent {n if abs(n) < 10**12 else 'of ' + str(n.bit_length()) + ' bits'} is too large"
                      f" (at most {MAX_POW_EXPONENT} in absolute value)", rraw)
        ty = base.ty if n >= 0 else REAL
        if isinstance(base, Num):
            if base.value == 0 and n < 0:
                self.fail("division by zero (0 to a negative power)", node)
            if max(base.value.numerator.bit_length(), base.value.denominator.bit_length()) * abs(n) > MAX_CONSTANT_BITS:
                self.fail(f"constant too large (more than {MAX_CONSTANT_BITS} bits)", node)
            return self._num(base.value ** n, ty, node)
        return ex.Pow(base, n, ty=ty)

    def k_cond(self, node):
        c_raw, a_raw, b_raw = node.args
        return self._ite(node, c_raw, a_raw, b_raw)

    def _ite(self, node, c_raw, a_raw, b_raw):
        c, a, b = self.check(c_raw), self.check(a_raw), self.check(b_raw)
        self._need_bool(c, c_raw, "condition of ?:")
        if a.ty == BOOL and b.ty == BOOL:
            ty = BOOL
        elif _is_num(a.ty) and _is_num(b.ty):
            ty = _join(a.ty, b.ty)
        else:
            self.fail(f"branches of a conditional must both be numbers or both bool ({a.ty} vs {b.ty})", node)
        if isinstance(c, BoolLit):
            return a if c.value else b
        return ex.Ite(c, a, b, ty=ty)

    # -- calls ----------------------------------------------------------------------
    def k_call(self, node):
        fn, raw_args = node.args
        if fn in self.scope.functions:
            return self._inline(self.scope.functions[fn], raw_args, node)
        if fn == "prev":
            return self._prev(node, raw_args)
        if fn == "ite":
            if len(raw_args) != 3:
                self.fail(f"ite takes 3 arguments, got {len(raw_args)}", node)
            return self._ite(node, *raw_args)
        if fn in ("sum", "min", "max"):
            return self._aggregate(node, fn, raw_args)
        arity = {"abs": 1, "clamp": 3, "cos": 1, "sin": 1, "tanh": 1, "sqrt": 1, "exp": 1}
        if fn not in arity:
            self.fail(f"unknown function {fn!r}", node)
        if len(raw_args) != arity[fn]:
            self.fail(f"{fn} takes {arity[fn]} argument{'s' if arity[fn] > 1 else ''}, got {len(raw_args)}", node)
        args = tuple(self.check(a) for a in raw_args)
        for a, r in zip(args, raw_args):
            self._need_num(a, r, f"argument of {fn}")
        consts = [a.value for a in args if isinstance(a, Num)]
        if fn == "clamp" and isinstance(args[1], Num) and isinstance(args[2], Num) and args[1].value > args[2].value:
            self.fail("clamp(x, lo, hi) needs lo <= hi", node)
        ty = _join(*(a.ty for a in args)) if fn in ("abs", "clamp") else REAL
        if fn in ("abs", "clamp") and len(consts) == len(args):
            v = abs(consts[0]) if fn == "abs" else min(max(consts[0], consts[1]), consts[2])
            return self._num(v, ty, node)
        return Call(fn, args, ty=ty)

    def _aggregate(self, node, fn, raw_args):
        items: list[Expr] = []
        for r in raw_args:
            if r.kind == "slice":
                items.extend(self._slice(r))
            elif r.kind == "name" and r.args[0] in self.scope.signals and self.scope.signals[r.args[0]][0]:
                shape = self._signal_vector(r.args[0], r)
                items.extend(Signal(r.args[0], i, ty=REAL) for i in range(shape))
            else:
                items.append(self.check(r))
        if not items:
            self.fail(f"{fn} needs at least one argument", node)
        for it in items:
            if not _is_num(it.ty):
                self.fail(f"arguments of {fn} must be numbers, not {it.ty}", node)
        ty = INT if all(i.ty == INT for i in items) else REAL
        if len(items) == 1:
            return items[0]
        if fn == "sum":
            return balanced(items, lambda a, b: Binary("+", a, b, ty=_join(a.ty, b.ty)))
        vals = [i.value for i in items if isinstance(i, Num)]
        if len(vals) == len(items):
            return Num(min(vals) if fn == "min" else max(vals), ty=ty)
        return _minmax(fn, items)

    def _prev(self, node, raw_args):
        if len(raw_args) != 1:
            self.fail(f"prev takes 1 argument, got {len(raw_args)}", node)
        if self.in_prev:
            self.fail("prev(...) cannot be nested", node)
        if not self.ctx.prev:
            self.fail(f"prev(...) cannot be used in {self.ctx.what}", node)
        self.in_prev = True
        try:
            arg = self.check(raw_args[0])
        finally:
            self.in_prev = False
        if isinstance(arg, (Num, BoolLit)):
            return arg
        return ex.Prev(arg, ty=arg.ty)

    def _inline(self, fdef: FunctionDef, raw_args, node):
        if len(raw_args) != len(fdef.params):
            self.fail(f"function {fdef.name} takes {len(fdef.params)} argument"
                      f"{'' if len(fdef.params) == 1 else 's'}, got {len(raw_args)}", node)
        if fdef.name in self.expanding:
            chain = " -> ".join(self.expanding[self.expanding.index(fdef.name):] + [fdef.name])
            self.fail(f"recursive function: {chain}", node)
        args = {p: self.check(a) for p, a in zip(fdef.params, raw_args)}
        self.expanding.append(fdef.name)
        # Function bodies see constants, model names and their own parameters only.
        saved = self.params
        self.params = [args]
        try:
            return self.check(fdef.body)
        finally:
            self.params = saved
            self.expanding.pop()


def _minmax(fn: str, items: list[Expr]) -> Expr:
    """n-ary min/max; beyond CHAIN_FOLD operands, the min/max of the two halves (the same
    value: the first least element overall is the first least element of the first half
    that holds one)."""
    if len(items) <= CHAIN_FOLD:
        return Call(fn, tuple(items), ty=_join(*(i.ty for i in items)))
    mid = (len(items) + 1) // 2
    a, b = _minmax(fn, items[:mid]), _minmax(fn, items[mid:])
    return Call(fn, (a, b), ty=_join(a.ty, b.ty))


def _weight(e: Expr) -> int:
    """Levels a node counts in the depth limit: its float64 meaning's nested operations."""
    if isinstance(e, ex.Pow):
        return max(1, abs(e.exponent) - 1) + (1 if e.exponent < 0 else 0)
    if isinstance(e, Call):
        return {"min": max(1, len(e.args) - 1), "max": max(1, len(e.args) - 1), "clamp": 2}.get(e.fn, 1)
    return 1


def expr_depth(e: Expr, limit: int | None = None) -> tuple[int, Expr | None]:
    """Depth of a checked expression as the limit counts it (see :data:`movemo.limits.MAX_DEPTH`)."""
    return tree_depth(e, ex.children, _weight, limit)


def check_expression(raw: RawNode, scope: Scope, ctx: Context, expect: str | None = None,
                     error: type[MovemoError] = ModelError) -> Expr:
    """Resolve and type-check ``raw``.

    Args:
        raw: the parsed expression.
        scope: the model's names.
        ctx: where the expression stands.
        expect: ``"bool"`` or ``"num"`` to require a type.
        error: the error class to raise.
    """
    checker = _Checker(scope, ctx, error)
    try:
        # Desugared once, here: every walker sees only lang.expr.NODE_KINDS.
        e = ex.desugar(checker.check(raw))
    except RecursionError:  # not expected: the depth counter stops first
        raise error(f"{ctx.what} is nested too deeply", raw.pos) from None
    if expr_depth(e, MAX_DEPTH)[1] is not None:
        # Function arguments are substituted into bodies: the result can be deeper than any text.
        raise error(f"{ctx.what} is nested too deeply after inlining functions (more than {MAX_DEPTH} levels)",
                    _start(raw))
    if expect == "bool" and e.ty != BOOL:
        raise error(f"{ctx.what} must be bool, not {e.ty}", _start(raw))
    if expect == "num" and e.ty == BOOL:
        raise error(f"{ctx.what} must be a number, not bool", _start(raw))
    return e


def _start(raw: RawNode) -> SourcePos:
    """Position of the first character of ``raw`` (operators carry their own position)."""
    while raw.kind in ("binary", "cond"):
        raw = raw.args[1] if raw.kind == "binary" else raw.args[0]
    return raw.pos


def retype(e: Expr, ty: str) -> Expr:
    """``e`` with its type replaced (used when an int literal stands for a real)."""
    return replace(e, ty=ty)
