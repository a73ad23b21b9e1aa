"""The numpy backend: generated straight-line numpy over a block of environments (``path="vector"``).

:class:`VectorCode` walks the desugared expression tree (:class:`movemo.lang.expr.ExprWalker`)
and emits numpy statements, reusing a sub-expression while the state it reads is
unchanged. The step: per-location masks, a location's guards evaluated only if some
environment is in it, first-enabled-edge priority through a "pending" mask, updates
applied with ``np.where`` on the environments whose edge fired; an automaton with at
most :data:`TABLE_MAX_GUARDS` distinct guards steps through a lookup table instead
(every guard once, the bits and the location index select the next location).

Source is generated only from the checked tree (mangled names: ``_s3`` is element 3
of the flat signal vector, ``_v0`` variable 0, ...; constants as ``repr(float(...))``).
Transcendental functions are libm's (:data:`movemo.monitor.libm.VECTOR_FUNCTIONS`).
"""

from __future__ import annotations

import re
from collections.abc import Callable

import numpy as np

from movemo.lang import expr as ex
from movemo.lang.expr import At, AutoReward, Binary, BoolLit, Call, Clock, Expr, Ite, Num, Pow, Unary, iter_nodes, reads
from movemo.lang.model import Model
from movemo.monitor.layout import LeafNames, compile_source, signal_columns
from movemo.monitor.libm import VECTOR_FUNCTIONS
from movemo.step import AdvanceClocks, Combined, EdgeStep, RewardOf, Rewards, StepWalker, Switch, Update

__all__ = ["VectorCode", "VectorStep", "compile_vector", "compile_assumptions", "TABLE_MAX_GUARDS"]

_CMP = {"<": "np.less", "<=": "np.less_equal", ">": "np.greater", ">=": "np.greater_equal",
        "==": "np.equal", "!=": "np.not_equal"}
_ARITH = {"+": "np.add", "-": "np.subtract", "*": "np.multiply", "/": "np.divide"}


def _lit(v) -> str:
    return repr(float(v))


class VectorCode(LeafNames):
    """numpy statements for a block of environments, with common-subexpression reuse.

    :meth:`walk` returns an atom (a local name or a literal) and appends statements to
    :attr:`lines`. A sub-expression is computed once while the state it reads is
    unchanged; Python ``if`` blocks open a new reuse scope, discarded at their end.
    """

    SIGNAL, PREV, VAR, CLOCK = "_s{}", "_p{}", "_v{}", "_c{}"
    LOCATION, REWARD, TOTAL = "_L{}", "_r{}", "_R"

    def __init__(self, model: Model):
        super().__init__(model)
        self.lines: list[str] = []
        self.indent = 1
        self.ntemp = 0
        self.scopes: list[dict] = [{}]
        self.var_name = {v.name: f"_v{i}" for i, v in enumerate(model.variables)}
        self.var_name.update({c: f"_c{i}" for i, c in enumerate(model.clocks)})
        self.tables: dict[str, np.ndarray] = {}  # constant lookup tables the code refers to

    # -- emitting ------------------------------------------------------------------
    def emit(self, line: str) -> None:
        self.lines.append("    " * self.indent + line)

    def temp(self, rhs: str) -> str:
        self.ntemp += 1
        t = f"_t{self.ntemp}"
        self.emit(f"{t} = {rhs}")
        return t

    def push(self) -> None:
        self.scopes.append({})
        self.indent += 1

    def pop(self) -> None:
        self.scopes.pop()
        self.indent -= 1

    def invalidate(self, dep: str) -> None:
        """Forget reused values that read ``dep`` (a variable, clock or automaton)."""
        for sc in self.scopes:
            for k in [k for k, (_, deps) in sc.items() if dep in deps]:
                del sc[k]

    def walk(self, node: Expr) -> str:
        for sc in reversed(self.scopes):
            if node in sc:
                return sc[node][0]
        atom = super().walk(node)
        if not _is_literal(atom):
            self.scopes[-1][node] = (atom, _deps(node))
        return atom

    # -- nodes ---------------------------------------------------------------------
    def walk_Num(self, n: Num) -> str:
        return _lit(n.value)

    def walk_BoolLit(self, n: BoolLit) -> str:
        return "True" if n.value else "False"

    def walk_At(self, n: At) -> str:
        where = self.LOCATION.format(self.lay.automaton_index[n.automaton])
        return self.temp(f"np.equal({where}, {self.lay.location_index[(n.automaton, n.location)]})")

    def walk_Unary(self, n: Unary) -> str:
        a = self.walk(n.arg)
        return self.temp(f"np.logical_not({a})" if n.op == "!" else f"np.negative({a})")

    def walk_Binary(self, n: Binary) -> str:
        a, b = self.walk(n.left), self.walk(n.right)
        if n.op == "&&":
            return self.temp(f"np.logical_and({a}, {b})")
        if n.op == "||":
            return self.temp(f"np.logical_or({a}, {b})")
        return self.temp(f"{_CMP.get(n.op) or _ARITH[n.op]}({a}, {b})")

    def walk_Pow(self, n: Pow) -> str:
        x = self.walk(n.base)
        if n.exponent == 0:
            return "1.0"
        acc = x
        for _ in range(n.exponent - 1):
            acc = self.temp(f"np.multiply({acc}, {x})")
        return acc

    def walk_Ite(self, n: Ite) -> str:
        # Both branches are computed (under np.errstate(all="ignore")), one is kept.
        c, a, b = self.walk(n.cond), self.walk(n.then), self.walk(n.other)
        return self.temp(f"np.where({c}, {a}, {b})")

    def walk_Call(self, n: Call) -> str:
        args = [self.walk(a) for a in n.args]
        if n.fn == "abs":
            return self.temp(f"np.absolute({args[0]})")
        if n.fn in ("min", "max"):
            return self._min_max(args[0], args[1], "np.less" if n.fn == "min" else "np.greater")
        return self.temp(f"_F_{n.fn}({args[0]})")

    def _min_max(self, m: str, x: str, cmp: str) -> str:
        # FloatOps: m = x if x <cmp> m else m. That keeps m when x is NaN and propagates
        # a NaN m; with one operand a non-zero literal (never NaN, no signed-zero tie)
        # numpy's ufuncs give the same bits: fmax/fmin(x, c) when c is m (NaN x
        # ignored), maximum/minimum(m, c) when c is x (NaN m propagated).
        big = cmp == "np.greater"
        if _nonzero_literal(m) and not _is_literal(x):
            return self.temp(f"{'np.fmax' if big else 'np.fmin'}({x}, {m})")
        if _nonzero_literal(x) and not _is_literal(m):
            return self.temp(f"{'np.maximum' if big else 'np.minimum'}({m}, {x})")
        return self.temp(f"np.where({cmp}({x}, {m}), {x}, {m})")


def _nonzero_literal(atom: str) -> bool:
    return _is_literal(atom) and atom not in ("True", "False") and float(atom) != 0.0


def _is_literal(atom: str) -> bool:
    return atom in ("True", "False") or atom[0].isdigit() or atom[0] == "-" or atom.startswith("inf")


def _deps(node: Expr) -> frozenset:
    """The state ``node`` reads, as the names :meth:`VectorCode.invalidate` forgets."""
    r = reads(node)
    return frozenset(r.variables | r.clocks | {"@" + a for a in r.locations}
                     | {"$" + a for a in r.rewards} | ({"$"} if r.total else set()))


def _loc_dtype(n: int) -> str:
    return "np.int8" if n < 128 else "np.int16" if n < 32768 else "np.int32"


def _shared_pure(groups: list[list[Expr]], pure_only: bool = True) -> list[Expr]:
    """Sub-expressions that occur in several groups (per-location blocks).

    They are computed once, before the blocks (a value computed inside one block is
    not visible in the next). ``pure_only``: only those that read no state (for
    guards, whose state may change between blocks). Largest first.
    """
    seen: dict = {}
    for exprs in groups:
        here = set()
        for e in exprs:
            for n in iter_nodes(e):
                if not isinstance(n, (Num, BoolLit, ex.Signal, ex.Var, Clock, AutoReward)) and \
                        not (pure_only and _deps(n)):
                    here.add(n)
        for n in here:
            seen[n] = seen.get(n, 0) + 1
    shared = [n for n, c in seen.items() if c >= 2]
    return sorted(shared, key=lambda n: -sum(1 for _ in iter_nodes(n)))


#: Automata with at most this many distinct guards step through a lookup table.
TABLE_MAX_GUARDS = 8


def _is_varying(e: Expr) -> bool:
    r = reads(e)
    return bool(r.all_signals) or r.state


def _never(e: EdgeStep) -> bool:
    return isinstance(e.guard, BoolLit) and not e.guard.value


def _transition_tables(sw: Switch, atoms: list[Expr]):
    """(next location, update group) for every (location, guard bits); groups of update lists."""
    k = len(atoms)
    nl = len(sw.locations)
    nxt = np.zeros((nl, 2 ** k), dtype=np.int8 if nl < 128 else np.int16)
    grp = np.zeros((nl, 2 ** k), dtype=np.int8)
    groups: list[tuple[Update, ...]] = []
    for case in sw.cases:
        li = case.location
        edges = [e for e in case.edges if not _never(e)]
        for bits in range(2 ** k):
            nxt[li, bits] = li
            for e in edges:
                if isinstance(e.guard, BoolLit) or (bits >> (k - 1 - atoms.index(e.guard))) & 1:
                    nxt[li, bits] = e.target
                    if e.updates:
                        if e.updates not in groups:
                            groups.append(e.updates)
                        grp[li, bits] = groups.index(e.updates) + 1
                    break
    return nxt.ravel(), grp.ravel(), groups


class VectorStep(StepWalker):
    """The body of ``_vstep``: one handler per instruction of the step program."""

    def __init__(self, g: VectorCode):
        self.g = g

    def advance_clocks(self, ins: AdvanceClocks) -> None:
        g = self.g
        for c in ins.clocks:
            i = g.lay.clock_index[c]
            g.emit(f"_c{i} = np.add(C[{i}], {_lit(ins.dt)})")
            g.invalidate(c)

    def switch(self, sw: Switch) -> None:
        if not self._table(sw):
            self._masks(sw)

    def _table(self, sw: Switch) -> bool:
        """All guards at once, packed into bits; the next location from a table lookup.

        Every distinct guard of the automaton is evaluated for every environment (before
        any of its updates, as in the reference: updates run after the edge is chosen),
        the bits plus the current location index a table of the first enabled edge.
        """
        g, ai = self.g, sw.index
        edges = sorted((e for c in sw.cases for e in c.edges), key=lambda e: e.index)  # file order
        atoms: list[Expr] = []
        for e in edges:
            if not isinstance(e.guard, BoolLit) and e.guard not in atoms:
                atoms.append(e.guard)
        if len(atoms) > TABLE_MAX_GUARDS or len(sw.locations) >= 128 or TABLE_MAX_GUARDS < 0:
            return False
        if not edges:
            return True
        nxt, grp, groups = _transition_tables(sw, atoms)
        g.tables[f"_TN{ai}"], g.tables[f"_TG{ai}"] = nxt, grp
        vals = []
        for atom in atoms:
            v = g.walk(atom)
            vals.append(v if _is_varying(atom) else f"np.full(_n, {v})")
        old = f"_L{ai}"
        if atoms:
            # index = location * 2**k + guard bits, by Horner's rule in small ints (two cheap
            # adds per guard; bool arrays are read as uint8 without a copy)
            small = len(sw.locations) * 2 ** len(atoms) <= 256
            idx = g.temp(f"{old}.astype({'np.uint8' if small else 'np.int16'})")
            for v in vals:
                g.emit(f"np.add({idx}, {idx}, out={idx})")
                g.emit(f"np.add({idx}, {v}.view(np.uint8), out={idx})")
        else:
            idx = old
        if groups:
            fired = g.temp(f"np.take(_TG{ai}, {idx})")
            for gi, updates in enumerate(groups, start=1):
                m = g.temp(f"np.equal({fired}, {gi})")
                g.emit(f"if {m}.any():")
                g.push()
                for u in updates:
                    self._update(u, m)
                g.pop()
        if (nxt != np.repeat(np.arange(len(sw.locations)), len(nxt) // len(sw.locations))).any():
            g.emit(f"_L{ai} = np.take(_TN{ai}, {idx})")
            g.invalidate("@" + sw.automaton)
        return True

    def _update(self, u: Update, where: str) -> None:
        g = self.g
        val = g.walk(u.expr)
        g.emit(f"{g.var_name[u.target]} = np.where({where}, {val}, {g.var_name[u.target]})")
        g.invalidate(u.target)

    def _masks(self, sw: Switch) -> None:
        """A mask per location; its guards only if some environment is in it."""
        g, ai = self.g, sw.index
        start = len(g.lines)  # where `_D = 0` goes if the automaton moves
        old = f"_L{ai}"
        dtype = _loc_dtype(len(sw.locations))
        moves = False
        for n in _shared_pure([[e.guard for e in c.edges] for c in sw.cases]):
            g.walk(n)
        for case in sw.cases:
            edges = [e for e in case.edges if not _never(e)]
            if not edges:
                continue
            li = case.location
            m = g.temp(f"np.equal({old}, {li})")
            g.emit(f"if {m}.any():")
            head = len(g.lines)
            g.push()
            pend = m
            for k, e in enumerate(edges):
                last = k == len(edges) - 1
                guard = g.walk(e.guard)
                if guard == "True":
                    fire = pend
                else:
                    fire = g.temp(f"np.logical_and({pend}, {guard})")
                    if not last:
                        pend = g.temp(f"np.logical_and({pend}, np.logical_not({guard}))")
                for u in e.updates:
                    self._update(u, fire)
                if e.target != li:
                    moves = True
                    g.emit(f"_D{ai} = _D{ai} + np.multiply({fire}, {e.target - li}, dtype={dtype})")
                if guard == "True":
                    break
            g.pop()
            if len(g.lines) == head:  # nothing to do here (a first edge `true`, no updates, no move)
                del g.lines[head - 2:]
        if moves:
            g.lines.insert(start, "    " + f"_D{ai} = 0")
            g.emit(f"_L{ai} = np.add({old}, _D{ai}, dtype={dtype})")
            g.invalidate("@" + sw.automaton)

    def rewards(self, ins: Rewards) -> None:
        for r in ins.items:
            self._reward(r)

    def _reward(self, r: RewardOf) -> None:
        g, ai = self.g, r.index
        groups: dict = {}
        for li, reward in enumerate(r.by_location):
            groups.setdefault(reward, []).append(li)
        if len(groups) == 1:
            (expr,) = groups
            g.emit(f"_r{ai} = {g.walk(expr)}")
            return
        for n in _shared_pure([[e] for e in groups], pure_only=False):
            g.walk(n)  # the state is final here: anything shared by two locations' rewards
        # the base: a literal reward if there is one (free), else the first group, for all envs
        order = sorted(groups.items(), key=lambda kv: not _is_literal(g.walk(kv[0])) if
                       not _is_varying(kv[0]) else True)
        base, rest = order[0][0], order[1:]
        g.emit(f"_r{ai} = {g.walk(base)}")
        for expr, locs in rest:
            m = g.temp(f"np.equal(_L{ai}, {locs[0]})")
            for li in locs[1:]:
                m = g.temp(f"np.logical_or({m}, np.equal(_L{ai}, {li}))")
            g.emit(f"if {m}.any():")
            g.push()
            g.emit(f"_r{ai} = np.where({m}, {g.walk(expr)}, _r{ai})")
            g.pop()

    def combined(self, ins: Combined) -> None:
        self.g.emit(f"_R = {self.g.walk(ins.expr)}")


def _vector_source(model: Model, assumptions: tuple | None = None) -> str:
    return _vector_code(model, assumptions)[0]


def _vector_code(model: Model, assumptions: tuple | None = None) -> tuple[str, dict]:
    g = VectorCode(model)
    nl, nv, nc = len(model.automata), len(model.variables), len(model.clocks)
    used, prev = signal_columns(model)
    g.lines.append("def _vstep(S, P, L, V, C, R, _n):")
    for j in used:
        g.emit(f"_s{j} = S[{j}]")
    for j in prev:
        g.emit(f"_p{j} = P[{j}]")
    if assumptions is not None:
        # The assumption check only: returns a bool array (environments where all hold).
        ok = "True"
        for a in assumptions:
            x = g.walk(a)
            ok = x if ok == "True" else g.temp(f"np.logical_and({ok}, {x})")
        g.emit(f"return {ok}")
        return "\n".join(g.lines) + "\n", g.tables
    for i in range(nl):
        g.emit(f"_L{i} = L[{i}]")
    for i in range(nv):
        g.emit(f"_v{i} = V[{i}]")
    VectorStep(g).walk_program(model.program)
    for i in range(nl):
        g.emit(f"L[{i}][...] = _L{i}")
    for i in range(nv):
        g.emit(f"V[{i}][...] = _v{i}")
    for i in range(nc):
        g.emit(f"C[{i}][...] = _c{i}")
    for i in range(nl):
        g.emit(f"R[{i}][...] = _r{i}")
    g.emit(f"R[{nl}][...] = _R")
    return "\n".join(_free_temporaries(g.lines)) + "\n", g.tables


_TEMP = re.compile(r"\b_t\d+\b")


def _free_temporaries(lines: list[str]) -> list[str]:
    """``del`` each temporary after its last use: a block's temporaries then stay in cache."""
    last: dict[str, int] = {}
    for i, line in enumerate(lines):
        for t in _TEMP.findall(line):
            last[t] = i
    frees: dict[int, list[str]] = {}
    for t, i in last.items():
        frees.setdefault(i, []).append(t)
    out = []
    for i, line in enumerate(lines):
        out.append(line)
        if i in frees:
            ind = line[:len(line) - len(line.lstrip())]
            if line.lstrip().startswith("if "):
                ind += "    "
            # a temporary last used in an `if` test may be used in its block: skip those
            names = [t for t in frees[i] if not line.lstrip().startswith("if ")]
            if names:
                out.append(f"{ind}del {', '.join(sorted(names))}")
    return out


def _vector_env() -> dict:
    return {f"_F_{fn}": f for fn, f in VECTOR_FUNCTIONS.items()}


def compile_vector(model: Model) -> tuple[Callable, Callable, str]:
    """``(step, assumptions, source)`` of the numpy step over a block of environments.

    ``step(S, P, L, V, C, R, n)``: ``S``/``P`` sequences of signal columns (current,
    previous; only the used ones are read), ``L``/``V``/``C`` location, variable and
    clock arrays (updated in place), ``R`` reward arrays (one per automaton, then the
    combined one) written in place. Call it under ``np.errstate(all="ignore")``.
    ``assumptions(S, P, None, None, None, None, n)`` returns where every assumption holds.
    """
    src, tables = _vector_code(model)
    asrc = _vector_source(model, model.program.assumptions)
    env = {"np": np, **tables, **_vector_env()}
    return (compile_source(src, model.name, "_vstep", env), compile_source(asrc, model.name, "_vstep", env),
            src + "\n" + asrc)


def compile_assumptions(model: Model) -> list[Callable]:
    """One vector function per ``assume`` (same signature as the assumption check)."""
    return [compile_source(_vector_source(model, (a,)), model.name, "_vstep", {"np": np, **_vector_env()})
            for a in model.program.assumptions]
