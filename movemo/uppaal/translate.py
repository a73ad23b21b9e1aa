"""UPPAAL C-like trees -> typed movemo expression trees, with functions run symbolically.

The translation builds :mod:`movemo.lang.expr` nodes, typed and with constants folded as
movemo's checker folds them, so no movemo text is parsed again (:func:`movemo_text` writes
a tree once, for the YAML file). A call runs the function's body symbolically: locals hold
expressions, ``if/else`` merges them with ``ite``, ``return`` records the value under its
path condition.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from fractions import Fraction
from typing import NoReturn

from movemo.errors import SourcePos
from movemo.lang import expr as ex
from movemo.lang.expr import BOOL, INT, REAL, Expr
from movemo.limits import check_number
from movemo.uppaal import clike
from movemo.uppaal.clike import UppaalError

__all__ = ["Val", "Sym", "SymbolicState", "Translator", "movemo_text", "names_read", "literal", "TRUE",
           "FALSE", "MAX_TEXT"]

MAX_TEXT = 20_000  # movemo's expression limit
MAX_CALL_DEPTH = 32
_TYPES = {"int": INT, "double": REAL, "bool": BOOL}
# UPPAAL's math library (doubles) and int abs -> movemo built-ins.
MATH_TO_MOVEMO = {"fabs": "abs", "abs": "abs", "fmin": "min", "fmax": "max", "cos": "cos", "sin": "sin",
                  "tanh": "tanh", "sqrt": "sqrt", "exp": "exp"}


@dataclass(frozen=True)
class Val:
    """A translated expression and an upper bound on the length of its text (branches
    of nested if/else multiply: past movemo's expression limit they are refused)."""

    expr: Expr
    chars: int = field(default=1, compare=False)

    @property
    def ty(self) -> str:
        return self.expr.ty

    @property
    def const(self) -> Fraction | bool | None:
        return self.expr.value if isinstance(self.expr, (ex.Num, ex.BoolLit)) else None

    @property
    def text(self) -> str:
        return movemo_text(self.expr)


def _val(expr: Expr, *parts: Val) -> Val:
    return Val(expr, sum(p.chars for p in parts) + 8)


def literal(v: Fraction | int | bool, ty: str) -> Val:
    return Val(ex.BoolLit(bool(v), ty=BOOL) if ty == BOOL else ex.Num(Fraction(v), ty=ty), 24)


TRUE, FALSE = literal(True, BOOL), literal(False, BOOL)


@dataclass
class Sym:
    """What an UPPAAL name is in the movemo model."""

    kind: str        # const var signal prev clock chan func select env combined reward
    ty: str          # int real bool ("" for chan/func)
    name: str        # movemo name (for prev: the signal's name)
    shape: int = 0   # vector signals
    value: Fraction | bool | None = None   # constants
    func: clike.FuncDef | None = None
    owner: str | None = None               # process of a local
    why: str = ""                          # for kind "env": why it cannot be read

    @property
    def fn(self) -> clike.FuncDef:
        """The function of a ``func`` symbol."""
        assert self.func is not None, self
        return self.func


def _join(a: str, b: str) -> str:
    return INT if a == b == INT else REAL


@dataclass
class SymbolicState:
    """Symbolic state of a function body: name -> value; done/ret for returns."""

    vars: dict[str, Val] = field(default_factory=dict)
    locals: set[str] = field(default_factory=set)
    done: Val = FALSE
    ret: Val | None = None
    pos: SourcePos = field(default_factory=SourcePos)  # the statement being run (for messages)

    def copy(self) -> SymbolicState:
        return SymbolicState(dict(self.vars), set(self.locals), self.done, self.ret, self.pos)


def movemo_text(e: Expr) -> str:
    """``e`` as movemo expression text that parses to the same tree (literals typed)."""
    return ex.to_text(e, typed=True)


def names_read(v: Val) -> set[str]:
    """The movemo names an expression reads: variables, clocks, signals (without the
    index) and the model functions it calls (for ordering assignments)."""
    r = ex.reads(v.expr)
    calls = {n.fn for n in ex.iter_nodes(v.expr) if isinstance(n, ex.Call)}
    return set(r.variables | r.clocks) | {k.split("[")[0] for k in r.all_signals} | calls


class Translator:
    """Translates expressions and statements in a name environment.

    Args:
        lookup: ``lookup(name, process) -> Sym | None`` (process locals, then globals).
        member: ``member(process, field, pos) -> Val`` for ``P.loc`` / ``P.x`` (queries only).
        functions: ``functions(sym, proc) -> (movemo name, result type)`` for a pure
            function kept as a movemo function, or None to inline it (it writes globals).
    """

    def __init__(self, lookup: Callable[[str, str | None], Sym | None],
                 member: Callable[[str, str, SourcePos], Val] | None = None,
                 functions: Callable[[Sym, str | None], tuple[str, str] | None] | None = None):
        self.lookup = lookup
        self.member = member
        self.functions = functions
        self.depth = 0

    # -- helpers -------------------------------------------------------------------
    @staticmethod
    def fail(msg: str, pos: SourcePos | None) -> NoReturn:
        raise UppaalError(msg, pos)

    def known(self, name: str, proc, pos: SourcePos | None) -> Sym:
        sym = self.lookup(name, proc)
        if sym is None:
            self.fail(f"unknown name {name!r}", pos)
        return sym

    def _check_len(self, v: Val, pos: SourcePos) -> Val:
        if v.chars > MAX_TEXT:
            self.fail(f"the translated expression is too long (more than {MAX_TEXT} characters): "
                      "nested if/else in functions multiply their branches", pos)
        return v

    def want_bool(self, v: Val, pos: SourcePos, what: str) -> Val:
        if v.ty != BOOL:
            self.fail(f"{what} must be a boolean (movemo does not read numbers as truth values): {v.text}", pos)
        return v

    def want_num(self, v: Val, pos: SourcePos, what: str) -> Val:
        if v.ty == BOOL:
            self.fail(f"{what} must be a number, not a boolean: {v.text}", pos)
        return v

    def _arith(self, op: str, a: Val, b: Val, pos: SourcePos) -> Val:
        """``a op b``, folded exactly when both are constants (as movemo's checker folds)."""
        ty = REAL if op == "/" else _join(a.ty, b.ty)
        if a.const is not None and b.const is not None and not (op == "/" and b.const == 0):
            x, y = Fraction(a.const), Fraction(b.const)
            v = {"+": x + y, "-": x - y, "*": x * y, "/": x / y if y else x}[op]
            return literal(check_number(v, pos, UppaalError, "constant"), ty)
        return _val(ex.Binary(op, a.expr, b.expr, ty=ty), a, b)

    # -- expressions -----------------------------------------------------------------
    def expr(self, node, proc: str | None, st: SymbolicState | None = None, query: bool = False) -> Val:
        method = getattr(self, "e_" + type(node).__name__, None)
        if method is None:
            what = {"Assign": "an assignment (or ++/--)"}.get(type(node).__name__, type(node).__name__)
            self.fail(f"{what} cannot be used inside an expression here", node.pos)
        return self._check_len(method(node, proc, st, query), node.pos)

    def e_Number(self, n, proc, st, query):
        return literal(check_number(Fraction(n.text), n.pos, UppaalError, f"numeric literal {n.text}"),
                    INT if n.text.isdigit() else REAL)

    def e_BoolConst(self, n, proc, st, query):
        return literal(n.value, BOOL)

    def e_Name(self, n: clike.Name, proc, st, query):
        if st is not None and n.id in st.vars:
            return st.vars[n.id]
        return self.sym_value(self.known(n.id, proc, n.pos), n.id, n.pos, query)

    def sym_value(self, sym: Sym, uname: str, pos: SourcePos | None, query: bool) -> Val:
        k = sym.kind
        if k == "const":
            assert sym.value is not None, sym
            return literal(sym.value, sym.ty)
        if k == "var":
            return Val(ex.Var(sym.name, ty=sym.ty), len(sym.name))
        if k == "clock":
            return Val(ex.Clock(sym.name, ty=REAL), len(sym.name))
        if k in ("signal", "prev"):
            if sym.shape:
                what = "" if k == "signal" else f" (the previous value of vector signal {sym.name})"
                self.fail(f"vector signal {uname}{what} needs an index, e.g. {uname}[0]", pos)
            return Val(ex.Signal(sym.name, prev=k == "prev", ty=sym.ty), len(sym.name) + 6)
        if k == "reward":  # r_<Auto> that the environment sets after the last stage
            return Val(ex.AutoReward(sym.name, ty=REAL), len(sym.name) + 7)
        if k == "combined":
            if not query:
                self.fail(f"{uname} is the combined reward, computed by the environment after every automaton "
                          "moved: only queries may read it", pos)
            return Val(ex.TotalReward(ty=REAL), 6)
        why = {"env": f"{uname} belongs to the environment, which becomes movemo's signals: {sym.why}",
               "chan": f"channel {uname} cannot be used in an expression",
               "func": f"function {uname} must be called: {uname}(...)",
               "select": f"select variable {uname} can only be used by the environment"}
        self.fail(why.get(k, f"{uname} cannot be used here ({k})"), pos)

    def e_UnOp(self, n, proc, st, query):
        a = self.expr(n.arg, proc, st, query)
        if n.op == "!":
            self.want_bool(a, n.pos, "the operand of !")
            return literal(not a.const, BOOL) if a.const is not None else _val(ex.Unary("!", a.expr, ty=BOOL), a)
        self.want_num(a, n.pos, f"the operand of unary {n.op}")
        if n.op == "+":
            return a
        return literal(-a.const, a.ty) if a.const is not None else _val(ex.Unary("-", a.expr, ty=a.ty), a)

    def e_BinOp(self, n: clike.BinOp, proc, st, query):
        return self.binary(n.op, self.expr(n.left, proc, st, query), self.expr(n.right, proc, st, query), n.pos)

    def binary(self, op: str, a: Val, b: Val, pos: SourcePos) -> Val:
        """``a op b`` of translated operands (an operator, or ``x op= e``), typed and folded."""
        if op in ("&&", "||", "imply"):
            self.want_bool(a, pos, f"the left operand of {op}")
            self.want_bool(b, pos, f"the right operand of {op}")
            if op == "imply":
                return _val(ex.implies(a.expr, b.expr), a, b)
            if op == "&&" and a.const is True:  # `Env.Idle && φ` in a query
                return b
            return _val(ex.Binary(op, a.expr, b.expr, ty=BOOL), a, b)
        if op in ("==", "!="):
            if (a.ty == BOOL) != (b.ty == BOOL):
                self.fail(f"{op} compares a boolean with a number", pos)
            return _val(ex.Binary(op, a.expr, b.expr, ty=BOOL), a, b)
        self.want_num(a, pos, f"the left operand of {op}")
        self.want_num(b, pos, f"the right operand of {op}")
        if op in ("<", "<=", ">", ">="):
            return _val(ex.Binary(op, a.expr, b.expr, ty=BOOL), a, b)
        if op == "%":
            self.fail("the remainder operator % is not supported", pos)
        if op == "/" and a.ty == b.ty == INT:
            if a.const is not None and b.const is not None and b.const != 0:
                x, y = Fraction(a.const), Fraction(b.const)
                q = abs(x) // abs(y) * (1 if (x >= 0) == (y > 0) else -1)
                return literal(q, INT)  # C truncates towards zero
            self.fail("integer division truncates in UPPAAL and has no movemo counterpart: make one operand "
                      "a double (e.g. 1.0 * a / b)", pos)
        return self._arith(op, a, b, pos)

    def e_Cond(self, n, proc, st, query):
        c = self.want_bool(self.expr(n.cond, proc, st, query), n.pos, "the condition of ?:")
        a = self.expr(n.then, proc, st, query)
        b = self.expr(n.other, proc, st, query)
        ty = _merge_ty(a, b, n.pos)
        if c.const is not None:
            return a if c.const else b
        return _val(ex.Ite(c.expr, a.expr, b.expr, ty=ty), c, a, b)

    def e_Index(self, n: clike.Index, proc, st, query):
        if not isinstance(n.base, clike.Name):
            self.fail("only vector signals can be indexed (arrays are not supported)", n.pos)
        sym = self.known(n.base.id, proc, n.base.pos)
        if sym.kind not in ("signal", "prev") or not sym.shape:
            self.fail(f"{n.base.id} is not a vector signal: arrays are only supported as environment signals "
                      "(declare it in the mapping file, or let the environment assign it from select)", n.pos)
        i = self.expr(n.index, proc, st, query)
        if i.ty != INT or i.const is None:
            self.fail("a signal index must be a constant integer", n.pos)
        if not 0 <= i.const < sym.shape:
            self.fail(f"index {i.const} out of range for {n.base.id}[{sym.shape}]", n.pos)
        return Val(ex.Signal(sym.name, int(i.const), sym.kind == "prev", ty=sym.ty), len(sym.name) + 12)

    def e_Member(self, n, proc, st, query):
        if self.member is None:
            self.fail(f"{n.obj}.{n.field}: another process's locations or variables can only be read in "
                      "queries (UPPAAL's rule too)", n.pos)
        return self.member(n.obj, n.field, n.pos)

    def e_CallE(self, n: clike.CallE, proc, st, query):
        sym = self.lookup(n.fn, proc)
        if sym is not None and sym.kind == "func" and self.functions is not None and \
                (st is None or all(k in st.locals for k in st.vars)):
            # no global written yet in this update: a call of a movemo function means the same as inlining
            kept = self.functions(sym, proc)
            if kept is not None:
                name, ty = kept
                args = self._arguments(sym, n, proc, st, query)
                return Val(ex.Call(name, tuple(a.expr for a in args), ty=ty),
                           sum(a.chars for a in args) + len(name) + 8)
        if sym is not None and sym.kind == "func":
            value, writes = self.call(sym, n, proc, st, query)
            if writes:
                self.fail(f"function {n.fn} writes {', '.join(sorted(writes))}: a function with side effects can "
                          "only be called as an update on its own", n.pos)
            if value is None:
                self.fail(f"function {n.fn} returns nothing (void) and cannot be used in an expression", n.pos)
            return value
        args = [self.expr(a, proc, st, query) for a in n.args]
        if n.fn == "pow":
            if len(args) != 2 or args[1].ty != INT or args[1].const is None:
                self.fail("pow(x, n) is supported with a constant integer n only", n.pos)
            k = int(args[1].const)
            p = _val(ex.Pow(args[0].expr, abs(k), ty=REAL), args[0])
            return p if k >= 0 else _val(ex.Binary("/", ex.Num(Fraction(1), ty=INT), p.expr, ty=REAL), p)
        if n.fn not in MATH_TO_MOVEMO:
            self.fail(f"function {n.fn!r} is not supported (movemo has abs, fabs, fmin, fmax, cos, sin, tanh, "
                      "sqrt, exp, pow with an integer exponent, and the model's own functions)", n.pos)
        want = 2 if n.fn in ("fmin", "fmax") else 1
        if len(args) != want:
            self.fail(f"{n.fn} takes {want} argument(s), got {len(args)}", n.pos)
        for a in args:
            self.want_num(a, n.pos, f"the argument of {n.fn}")
        ty = INT if n.fn == "abs" and args[0].ty == INT else REAL
        return _val(ex.Call(MATH_TO_MOVEMO[n.fn], tuple(a.expr for a in args), ty=ty), *args)

    # -- functions, run symbolically -----------------------------------------------------
    def _run(self, sym: Sym, proc, inner: SymbolicState) -> tuple[Val | None, dict[str, Val]]:
        f = sym.fn
        self.depth += 1
        try:
            self.block(f.body, sym.owner if sym.owner is not None else proc, inner)
        finally:
            self.depth -= 1
        writes = {k: v for k, v in inner.vars.items() if k not in inner.locals}
        if f.ret.base == "void":
            return None, writes
        if inner.done.const is not True or inner.ret is None:
            self.fail(f"function {f.name} can reach its end without `return`", f.pos)
        return self._coerce(inner.ret, f.ret.base, f.pos, f"the result of {f.name}"), writes

    def call(self, sym: Sym, n: clike.CallE, proc, st: SymbolicState | None, query: bool
             ) -> tuple[Val | None, dict[str, Val]]:
        args = self._arguments(sym, n, proc, st, query)
        if self.depth >= MAX_CALL_DEPTH:
            self.fail(f"calls nested deeper than {MAX_CALL_DEPTH} (recursion is not supported)", n.pos)
        inner = SymbolicState()
        if st is not None:  # the callee sees the globals the caller has written so far
            inner.vars = {k: v for k, v in st.vars.items() if k not in st.locals}
        for p, v in zip(sym.fn.params, args):
            inner.vars[p.name] = v
            inner.locals.add(p.name)
        value, writes = self._run(sym, proc, inner)
        if st is not None:
            writes = {k: v for k, v in writes.items() if st.vars.get(k) != v}
        return value, writes

    def _arguments(self, sym: Sym, n: clike.CallE, proc, st: SymbolicState | None, query: bool) -> list[Val]:
        """The arguments of a call of a model function, translated and typed as its parameters."""
        f = sym.fn
        if len(n.args) != len(_by_value(f)):
            self.fail(f"function {f.name} takes {len(f.params)} argument(s), got {len(n.args)}", n.pos)
        return [self._coerce(self.expr(a, proc, st, query), p.type.base, a.pos, f"parameter {p.name} of {f.name}")
                for a, p in zip(n.args, f.params)]

    def function_body(self, sym: Sym, proc, param_names: list[str]) -> tuple[Val | None, dict[str, Val]]:
        """Run a function symbolically on its parameters (named ``param_names`` in movemo)."""
        f = sym.fn
        inner = SymbolicState()
        for p, name in zip(_by_value(f), param_names):
            if p.type.base not in _TYPES:
                self.fail(f"parameter {p.name} of {f.name} has unsupported type {p.type.base}", p.pos)
            inner.vars[p.name] = Val(ex.Var(name, ty=_TYPES[p.type.base]), len(name))
            inner.locals.add(p.name)
        value, writes = self._run(sym, proc, inner)
        return (None, writes) if writes else (value, writes)

    def _coerce(self, v: Val, base: str, pos: SourcePos, what: str) -> Val:
        if base == "bool" and v.ty != BOOL:
            self.fail(f"{what} is bool but gets a number: {v.text}", pos)
        if base == "int" and v.ty != INT:
            self.fail(f"{what} is int but gets a {'boolean' if v.ty == BOOL else 'double'} "
                      f"(UPPAAL would convert it; movemo does not): {v.text}", pos)
        if base == "double" and v.ty == BOOL:
            self.fail(f"{what} is double but gets a boolean: {v.text}", pos)
        if base not in _TYPES:
            self.fail(f"{what} has unsupported type {base}", pos)
        if base == "double" and v.ty == INT:  # an int where a double stands: the same value, typed real
            return Val(replace(v.expr, ty=REAL), v.chars)
        return v

    def _assign(self, st: SymbolicState, name: str, v: Val, proc=None) -> None:
        if st.done.const is not False:  # a return may already have happened: keep the old value then
            old = self._current(name, proc, st)
            v = _val(ex.Ite(st.done.expr, old.expr, v.expr, ty=_merge_ty(old, v, st.pos)), st.done, old, v)
        st.vars[name] = self._check_len(v, st.pos)

    def block(self, b: clike.Block, proc, st: SymbolicState) -> None:
        for s in b.stmts:
            self.statement(s, proc, st)
            if st.done.const is True:
                return  # what follows a certain return is dead code

    def statement(self, s, proc, st: SymbolicState) -> None:
        st.pos = s.pos
        if isinstance(s, clike.Block):
            self.block(s, proc, st)
        elif isinstance(s, clike.VarDecl):  # a local
            if s.dims:
                self.fail(f"local array {s.name} is not supported", s.pos)
            if s.type.base not in _TYPES:
                self.fail(f"local {s.type.base} {s.name} is not supported", s.pos)
            if s.name in st.locals:
                self.fail(f"{s.name} is declared twice in this function (movemo's translation needs distinct "
                          "local names)", s.pos)
            init = (self.expr(s.init, proc, st) if s.init is not None
                    else FALSE if s.type.base == "bool" else literal(0, INT))
            st.vars[s.name] = self._coerce(init, s.type.base, s.pos, f"local {s.name}")
            st.locals.add(s.name)
        elif isinstance(s, clike.If):
            c = self.want_bool(self.expr(s.cond, proc, st), s.pos, "the condition of if")
            a = st.copy()
            self.statement(s.then, proc, a)
            b = st.copy()
            if s.other is not None:
                self.statement(s.other, proc, b)
            self._merge(st, c, a, b, proc, s.pos)
        elif isinstance(s, clike.Return):
            v = None if s.value is None else self.expr(s.value, proc, st)
            if st.done.const is False or st.ret is None:
                st.ret = v
            elif v is not None:
                st.ret = self._ite(st.done, st.ret, v, s.pos)
            st.done = TRUE
        else:  # an expression statement
            self.effect(s, proc, st)

    def _ite(self, c: Val, a: Val, b: Val, pos: SourcePos) -> Val:
        if a == b:
            return a
        return self._check_len(_val(ex.Ite(c.expr, a.expr, b.expr, ty=_merge_ty(a, b, pos)), c, a, b), pos)

    def _current(self, name: str, proc, st: SymbolicState) -> Val:
        if name in st.vars:
            return st.vars[name]
        return self.sym_value(self.known(name, proc, None), name, None, False)

    def _merge(self, st: SymbolicState, c: Val, a: SymbolicState, b: SymbolicState, proc, pos: SourcePos) -> None:
        if c.const is not None:
            chosen = a if c.const else b
            st.vars, st.done, st.ret = chosen.vars, chosen.done, chosen.ret
            return
        merged = {}
        branch_locals = (a.locals | b.locals) - st.locals
        for k in {**a.vars, **b.vars}:  # in order: the YAML is the same on every run
            if k in branch_locals:
                continue  # declared inside one branch: gone after it
            va = a.vars[k] if k in a.vars else self._current(k, proc, st)
            vb = b.vars[k] if k in b.vars else self._current(k, proc, st)
            merged[k] = self._ite(c, va, vb, pos)
        st.vars = merged
        st.done = _merge_bool(c, a.done, b.done)
        if a.ret is None or a.done.const is False:
            st.ret = b.ret
        elif b.ret is None or b.done.const is False:
            st.ret = a.ret
        else:
            st.ret = self._ite(c, a.ret, b.ret, pos)

    def effect(self, e, proc, st: SymbolicState) -> None:
        """An expression statement: an assignment (``n++`` is ``n += 1``), or a call with side effects."""
        if isinstance(e, clike.Assign):
            target = self._target(e.target, proc, st)
            if isinstance(e.value, clike.CallE) and self._impure(e.value, proc):
                # v = f(...) with f writing globals: f's writes, then v, all from the state before the call
                if e.op != "=":
                    self.fail(f"{e.op} with a function that writes globals is not supported (write v = v + f(...) "
                              "as two updates)", e.pos)
                value, writes = self.call(self.known(e.value.fn, proc, e.pos), e.value, proc, st, False)
                if value is None:
                    self.fail(f"function {e.value.fn} returns nothing (void)", e.value.pos)
                for k, v in writes.items():
                    self._assign(st, k, v, proc)
                self._assign(st, target, self._coerce_target(target, value, e, proc, st), proc)
                return
            value = self.expr(e.value, proc, st)
            if e.op != "=":
                cur = self.expr(e.target, proc, st)
                value = self.binary(e.op[0], cur, value, e.pos)
            self._assign(st, target, self._coerce_target(target, value, e, proc, st), proc)
        elif isinstance(e, clike.CallE):
            sym = self.lookup(e.fn, proc)
            if sym is None or sym.kind != "func":
                self.fail(f"calling {e.fn}() has no effect here", e.pos)
            _, writes = self.call(sym, e, proc, st, False)
            for k, v in writes.items():
                self._assign(st, k, v, proc)
        else:
            self.fail("this statement has no effect (expected an assignment, ++/-- or a function call)", e.pos)

    def _impure(self, call: clike.CallE, proc) -> bool:
        """Whether a call of a model function writes globals (known by running it on fresh names)."""
        sym = self.lookup(call.fn, proc)
        if sym is None or sym.kind != "func" or sym.fn.ret.base == "void":
            return False
        _, writes = self.call(sym, call, proc, None, False)
        return bool(writes)

    def _target(self, t, proc, st: SymbolicState) -> str:
        if isinstance(t, clike.Index):
            self.fail("assignments to array elements are not supported", t.pos)
        if not isinstance(t, clike.Name):
            self.fail("the left side of an assignment must be a variable", t.pos)
        if t.id in st.locals:
            return t.id
        sym = self.known(t.id, proc, t.pos)
        if sym.kind in ("var", "clock"):
            return t.id
        reason = {"const": "it is a constant", "signal": "it is a signal (the environment writes it)",
                  "prev": "it holds a signal's previous value (the environment writes it)",
                  "combined": "it is the combined reward (the environment computes it)"}.get(sym.kind, sym.kind)
        self.fail(f"cannot assign to {t.id}: {reason}", t.pos)

    def _coerce_target(self, name: str, v: Val, e, proc, st: SymbolicState) -> Val:
        ty = st.vars[name].ty if name in st.locals else self.known(name, proc, e.pos).ty
        return self._coerce(v, {INT: "int", REAL: "double", BOOL: "bool"}[ty], e.pos, name)


def _by_value(f: clike.FuncDef) -> tuple:
    """A function's parameters, all by value (movemo has no references to pass)."""
    for p in f.params:
        if p.ref:
            raise UppaalError(f"reference parameter &{p.name} of {f.name} is not supported", p.pos)
    return f.params


def _merge_bool(c: Val, a: Val, b: Val) -> Val:
    """``c ? a : b`` for the "has returned" flags, simplified where either is a literal."""
    if a == b:
        return a
    not_c = _val(ex.Unary("!", c.expr, ty=BOOL), c)
    if a.const is not None and b.const is not None:  # true/false or false/true
        return c if a.const else not_c
    if a.const is not None:  # c ? true : b is c || b; c ? false : b is !c && b
        return _val(ex.Binary("||" if a.const else "&&", (c if a.const else not_c).expr, b.expr, ty=BOOL), c, b)
    if b.const is not None:  # c ? a : true is !c || a; c ? a : false is c && a
        return _val(ex.Binary("||" if b.const else "&&", (not_c if b.const else c).expr, a.expr, ty=BOOL), c, a)
    return _val(ex.Ite(c.expr, a.expr, b.expr, ty=BOOL), c, a, b)


def _merge_ty(a: Val, b: Val, pos: SourcePos) -> str:
    if (a.ty == BOOL) != (b.ty == BOOL):
        raise UppaalError("the branches give a boolean and a number", pos)
    return BOOL if a.ty == BOOL else _join(a.ty, b.ty)
