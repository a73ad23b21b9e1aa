"""The C backend: a generated kernel that steps N environments (``path="c"``).

:class:`CStep` walks the model's step program (:mod:`movemo.step`, one handler per
instruction: clocks, a ``switch`` per automaton, rewards, the combined reward) and
:class:`CCode` the desugared expression tree (:class:`movemo.lang.expr.ExprWalker`, one
``walk_<Node>`` per node kind), emitting C; :func:`c_source` wraps the step into two
functions over N environments:

- ``mv_check``: the first environment of a block whose signals are not finite, not
  in their declared ranges, or break an ``assume``;
- ``mv_run(i0, n, S, ctx, flags, err)``: per block of :data:`CHECK_BLOCK`
  environments the check, then per environment exactly what the scalar path does
  (the step program's order: clocks += dt, automata in order, first enabled edge
  from the current location, sequential updates, the new locations' rewards, the
  combined reward), then the episode statistics the runtime keeps (reward sums,
  location changes, completed stints per location).

Where evaluating more is harmless (:func:`eager_ok`: no libm call, no division that
can fail), an automaton without updates takes its next location from a table indexed
by its location and the bits of its guards (or, for large automata, of ``?:`` chains
over branch-free guards) and a location reward from a table of every location's
reward, so the kernel does not branch on data that differs between consecutive
environments; ``min``/``max`` are ``minsd``/``maxsd``. Location changes are counted
after each sub-block of envs, from a copy of its locations before the step and the
locations after it (:func:`_change_counter`).

Where nothing in the step can fail (:func:`vector_ok`) and the step calls libm at most
:data:`VECTOR_MAX_LIBM` times, a sub-block is stepped :data:`LANES` envs at a time in
GCC vector extensions (:class:`VStep`, :class:`VCode`): every guard of every location
as a mask, the first enabled edge by ``pend`` masks in file order, updates and rewards
by bit selects, libm called lane by lane (the same calls); the scalar body steps the
rest of the sub-block. Each lane computes the operations the scalar body computes
(IEEE ``+ - * /`` and comparisons lane by lane, no contraction), so the results are
bit for bit the same; what differs is only what is evaluated and thrown away.

Source comes only from the checked tree: mangled names (``s[3]`` element 3 of the
flat signal row, ``p3`` its previous value, ``v0`` variable 0, ``c0`` clock 0, ``L2``
automaton 2's location) and constants as exact hex-float literals of
``float(Fraction)``, so no model text reaches the compiler. Float semantics are
:class:`movemo.semantics.FloatOps` bit for bit: IEEE double without contraction or
fast-math (:data:`CFLAGS`), ``min``/``max`` as ``x < m ? x : m`` folds, powers as
repeated multiplication left to right, ``?:`` evaluating the taken branch only,
transcendental functions from libm (the ones Python's ``math`` calls); a taken
division by zero or ``sqrt`` of a negative number sets an error code that the
runtime raises (``ZeroDivisionError`` / ``ValueError``: the first error of the step
counts) before that environment's state is written back.

The shared library is built with the system C compiler once per model source and
cached by the source's SHA-256 (:func:`load_kernel`); without a compiler
:class:`CCompileError` tells the runtime to use the numpy path. Loading a library runs
its code, so the cache is private (:func:`cache_dir`: a directory of this user with mode
0700, else a fresh temporary one), a cached file is loaded only if this user owns it
and nobody else may write it, and every loaded kernel is checked against the source
it is loaded for: the library returns the SHA-256 of its source
(``mv_source_sha256``) and the caller's ``check`` (the runtime steps a few known rows
through it and the scalar path) must pass, else the kernel is rebuilt.
"""

from __future__ import annotations

import atexit
import contextlib
import ctypes
import hashlib
import os
import platform
import re
import shutil
import stat
import subprocess
import tempfile
import time
from collections.abc import Callable
from fractions import Fraction
from pathlib import Path

from movemo.lang.expr import (
    BOOL,
    At,
    AutoReward,
    Binary,
    BoolLit,
    Call,
    Clock,
    Expr,
    Ite,
    Num,
    Pow,
    Signal,
    TotalReward,
    Unary,
    Var,
    iter_nodes,
)
from movemo.lang.model import Model
from movemo.monitor.layout import LeafNames, monitor_expressions, signal_columns
from movemo.step import AdvanceClocks, Combined, Rewards, StepWalker, Switch, Update

__all__ = ["CCode", "CStep", "CCompileError", "CKernel", "c_source", "load_kernel", "find_compiler",
           "cache_dir", "prune_cache", "trusted_file", "source_sha256", "CFLAGS"]

#: IEEE double exactly: no FMA contraction, no fast-math (so vector instructions,
#: where the compiler uses them, compute the same correctly rounded operations); libm
#: calls stay calls (no constant folding with MPFR, no sin+cos -> sincos merging).
CFLAGS = ("-O3", "-fPIC", "-shared", "-ffp-contract=off", "-fno-fast-math",
          "-fno-builtin-cos", "-fno-builtin-sin", "-fno-builtin-tanh", "-fno-builtin-exp",
          "-fno-builtin-sincos")
#: tried first (the range check vectorises: ~15 % faster at N = 1,024 here); the
#: cache key includes this CPU's identity, and without it the build is retried plain
NATIVE = ("-march=native",)

#: error codes of ``mv_run`` (returned, with the environment in ``err[0]``)
ERR_DIV, ERR_SQRT, ERR_NONFINITE = 1, 2, 4


class CCompileError(RuntimeError):
    """No C compiler, or the generated source did not compile or load."""


class CCompileTimeout(CCompileError):
    """The compiler ran past :data:`COMPILE_TIMEOUT_S` (other flags would not help)."""


#: the most one compiler run may take [s]
COMPILE_TIMEOUT_S = 120
#: larger generated sources take the numpy path without trying the compiler: the kernel
#: is one function, and cc -O3 time grows steeply with it (200 automata, 185 KB: 64 s;
#: 1,000 automata: past the timeout), while the TORCS model's source is 20 KB
MAX_C_SOURCE_BYTES = 120_000


def _lit(v) -> str:
    return f"({float(Fraction(v)).hex()})"


class CCode(LeafNames):
    """C expression text for one environment (locals named by :class:`ModelLayout`)."""

    SIGNAL, PREV, VAR, CLOCK = "s[{}]", "p{}", "v{}", "c{}"
    LOCATION, REWARD, TOTAL = "L{}", "r{}", "R_"

    def __init__(self, model: Model):
        super().__init__(model)
        self.powers: set[int] = set()
        #: evaluate ``&&``/``||`` without short-circuit (bitwise on 0/1): only for
        #: expressions :func:`eager_ok` accepts, where evaluating more changes nothing
        self.eager = False

    def walk_Num(self, n: Num) -> str:
        return _lit(n.value)

    def walk_BoolLit(self, n: BoolLit) -> str:
        return "1" if n.value else "0"

    def walk_Unary(self, n: Unary) -> str:
        return f"(!{self.walk(n.arg)})" if n.op == "!" else f"(-{self.walk(n.arg)})"

    def walk_Binary(self, n: Binary) -> str:
        a, b = self.walk(n.left), self.walk(n.right)
        if n.op == "&&":
            return f"({a} & {b})" if self.eager else f"({a} && {b})"
        if n.op == "||":
            return f"({a} | {b})" if self.eager else f"({a} || {b})"
        if n.op == "/":
            return f"({a} / {b})" if _nonzero_num(n.right) else f"mv_div({a}, {b}, &e)"
        return f"({a} {n.op} {b})"

    def walk_Pow(self, n: Pow) -> str:
        x = self.walk(n.base)
        if n.exponent == 0:
            return f"((void)({x}), 1.0)"  # the base is evaluated (its errors count), as in the reference
        self.powers.add(n.exponent)
        return f"mv_pw{n.exponent}({x})"

    def walk_Ite(self, n: Ite) -> str:
        c, a, b = self.walk(n.cond), self.walk(n.then), self.walk(n.other)
        if self.eager:  # both branches are evaluated anyway: select without a branch
            return f"mv_{'' if n.ty == BOOL else 'f'}sel({c}, {a}, {b})"
        return f"({c} ? {a} : {b})"

    def walk_Call(self, n: Call) -> str:
        args = [self.walk(a) for a in n.args]
        if n.fn == "abs":
            return f"fabs({args[0]})"
        if n.fn in ("min", "max"):
            return f"mv_{n.fn}({args[0]}, {args[1]})"
        if n.fn == "sqrt":
            return f"mv_sqrt({args[0]}, &e)"
        return f"{n.fn}({args[0]})"


def _nonzero_num(n: Expr) -> bool:
    return isinstance(n, Num) and n.value != 0


def eager_ok(*exprs: Expr) -> bool:
    """Whether evaluating ``exprs`` when they are not needed is harmless and cheap: no
    division that can fail, no libm call (``sqrt`` can fail; the others cost tens of ns)."""
    for e in exprs:
        for n in iter_nodes(e):
            if isinstance(n, Call) and n.fn not in ("abs", "min", "max"):
                return False
            if isinstance(n, Binary) and n.op == "/" and not _nonzero_num(n.right):
                return False
    return True


_PRELUDE = """\
#include <math.h>
#include <stdint.h>
#include <string.h>
/* generated by movemo.monitor.ccode from a checked model: do not edit */
static inline double mv_div(double a, double b, int *e) {
    if (b == 0.0) { if (!*e) *e = 1; return 0.0; }  /* the first error counts */
    return a / b;
}
static inline double mv_sqrt(double x, int *e) {
    if (x < 0.0) { if (!*e) *e = 2; return 0.0; }
    return sqrt(x);
}
/* FloatOps: min folds m = x if x < m else m (not fmin: NaN and signed zeros) */
#if defined(__SSE2__)
#include <emmintrin.h>
/* minsd/maxsd dst, src give dst < src ? dst : src (src when unordered or both zeros):
   exactly the fold, without a branch (the ternary compiles to one, mispredicted on
   data that changes between environments) */
static inline double mv_min(double m, double x) { return _mm_cvtsd_f64(_mm_min_sd(_mm_set_sd(x), _mm_set_sd(m))); }
static inline double mv_max(double m, double x) { return _mm_cvtsd_f64(_mm_max_sd(_mm_set_sd(x), _mm_set_sd(m))); }
#else
static inline double mv_min(double m, double x) { return x < m ? x : m; }
static inline double mv_max(double m, double x) { return x > m ? x : m; }
#endif
/* a prefetch for writing (a hint: never faults, changes no value) */
#if defined(__GNUC__)
#define MV_PF(p) __builtin_prefetch((p), 1)
#else
#define MV_PF(p) ((void)(p))
#endif
/* c ? a : b for c in {0, 1}, both already evaluated, as a bit select (no branch) */
static inline int32_t mv_sel(int32_t c, int32_t a, int32_t b) { return b ^ (-c & (a ^ b)); }
static inline double mv_fsel(int32_t c, double a, double b) {
    uint64_t x, y, m = -(uint64_t)(c != 0);
    memcpy(&x, &a, 8); memcpy(&y, &b, 8);
    x = (x & m) | (y & ~m);
    memcpy(&a, &x, 8);
    return a;
}
"""


def _pow_helper(k: int) -> str:
    body = "".join("    a = a * x;\n" for _ in range(k - 1))
    return f"static inline double mv_pw{k}(double x) {{\n    double a = x;\n{body}    return a;\n}}\n"


class CStep(StepWalker):
    """The per-environment body of ``mv_run``: one handler per instruction of the step program."""

    def __init__(self, g: CCode):
        self.g = g
        self.lines: list[str] = []

    def advance_clocks(self, ins: AdvanceClocks) -> None:
        for c in ins.clocks:
            i = self.g.lay.clock_index[c]
            self.lines.append(f"        c{i} = c{i} + {_lit(ins.dt)};")

    def switch(self, sw: Switch) -> None:
        """``switch`` over the location; the guards of its edges in priority order (lazy).

        An automaton whose edges update nothing and whose guards :func:`eager_ok`
        accepts takes its next location from a table instead: per location the first
        enabled edge's target (a ``?:`` chain over guards evaluated without
        short-circuit), indexed by the current location. No branch: the location of
        consecutive environments is unpredictable, and a mispredicted ``switch``
        costs more than evaluating every guard (the compiler shares the common ones).
        """
        if not any(e.updates for c in sw.cases for e in c.edges) and \
                eager_ok(*[e.guard for c in sw.cases for e in c.edges]):
            self._table_switch(sw)
            return
        g = self.g
        # cheap guards that cannot fail are evaluated without short-circuit: one branch
        # per edge instead of one per operand of && and ||
        lazy = not eager_ok(*[e.guard for c in sw.cases for e in c.edges])
        bodies = []
        for case in sw.cases:
            body = []
            for k, e in enumerate(case.edges):
                g.eager = not lazy
                guard = g.walk(e.guard)
                g.eager = False
                body.append(f"{'if' if k == 0 else 'else if'} ({guard}) {{")
                body += [f"    {self._target(u)} = {g.walk(u.expr)};" for u in e.updates]
                body += [f"    L{sw.index} = {e.target};", "}"]
            bodies.append(body)
        if len(sw.cases) == len(sw.locations) and bodies[0] and all(b == bodies[0] for b in bodies):
            # every location has the same edges: no switch (its target would be
            # mispredicted where consecutive envs are in different locations)
            self.lines += ["        " + x for x in bodies[0]]
            return
        cases = []
        for case, body in zip(sw.cases, bodies):
            if body:
                cases += [f"        case {case.location}:", *["            " + x for x in body], "            break;"]
        if cases:
            self.lines += [f"        switch (L{sw.index}) {{", *cases, "        default: break;", "        }"]

    def _table_switch(self, sw: Switch) -> None:
        if self._bits_switch(sw):
            return
        g, nexts = self.g, []
        g.eager = True
        for case in sw.cases:
            t = str(case.location)
            for e in reversed(case.edges):
                t = f"mv_sel({g.walk(e.guard)}, {e.target}, {t})"
            nexts.append(t)
        g.eager = False
        if any(t != str(c.location) for t, c in zip(nexts, sw.cases)):
            self.lines += [f"        {{ const int32_t nx[{len(nexts)}] = {{{', '.join(nexts)}}};",
                           f"          L{sw.index} = nx[L{sw.index}]; }}"]

    def _bits_switch(self, sw: Switch) -> bool:
        """The next location from a compile-time table indexed by location and guard bits.

        Each distinct guard of the automaton is evaluated once (without short-circuit)
        into one bit; ``NX[location << g | bits]`` is the first enabled edge's target
        (file-order priority), or the location itself. Fewer instructions than a
        ``?:`` chain per location (measured: docs/monitor.md "C kernel"); only where
        the table stays small (:data:`BITS_TABLE_MAX` entries).
        """
        g = self.g
        g.eager = True
        texts = {id(e): g.walk(e.guard) for c in sw.cases for e in c.edges}
        g.eager = False
        guards = list(dict.fromkeys(t for t in texts.values() if t not in ("0", "1")))
        nloc = len(sw.cases)
        if not guards or nloc << len(guards) > BITS_TABLE_MAX:
            return False
        bit = {t: 1 << j for j, t in enumerate(guards)}
        table = []
        for case in sw.cases:
            for bits in range(1 << len(guards)):
                nxt = case.location
                for e in case.edges:
                    t = texts[id(e)]
                    if t == "1" or (t != "0" and bits & bit[t]):
                        nxt = e.target
                        break
                table.append(nxt)
        if all(t == i >> len(guards) for i, t in enumerate(table)):
            return True  # no edge ever changes the location
        ctype = "int8_t" if nloc < 128 else "int16_t" if nloc < 32768 else "int32_t"
        expr = " | ".join(f"(({t}) != 0) << {j}" if j else f"(({t}) != 0)" for j, t in enumerate(guards))
        self.lines += [(f"        {{ static const {ctype} NX{sw.index}[{len(table)}] = "
                        f"{{{', '.join(map(str, table))}}};"),
                       f"          L{sw.index} = NX{sw.index}[(L{sw.index} << {len(guards)}) | {expr}]; }}"]
        return True

    def _target(self, u: Update) -> str:
        lay = self.g.lay
        return f"v{lay.variable_index[u.target]}" if u.kind == "variable" else f"c{lay.clock_index[u.target]}"

    def rewards(self, ins: Rewards) -> None:
        """``r<i>`` of each (new) location: one expression, or a ``switch``."""
        g = self.g
        for r in ins.items:
            if len(set(r.by_location)) == 1:
                self.lines.append(f"        r{r.index} = {g.walk(r.by_location[0])};")
                continue
            if eager_ok(*r.by_location):  # every location's reward, one picked: no branch
                g.eager = True
                values = ", ".join(g.walk(x) for x in r.by_location)
                g.eager = False
                self.lines += [f"        {{ const double rr[{len(r.by_location)}] = {{{values}}};",
                               f"          r{r.index} = rr[L{r.index}]; }}"]
                continue
            self.lines.append(f"        switch (L{r.index}) {{")
            last = len(r.by_location) - 1
            for li, reward in enumerate(r.by_location):
                self.lines.append(f"        {'default' if li == last else f'case {li}'}: "
                                  f"r{r.index} = {g.walk(reward)}; break;")
            self.lines.append("        }")

    def combined(self, ins: Combined) -> None:
        self.lines.append(f"        R_ = {self.g.walk(ins.expr)};")


# ------------------------------------------------------------- SIMD lanes
#: environments per vector chunk (four float64 lanes: one AVX2 register)
LANES = 4
#: the vector chunks roughly double the source and triple the compiler's time (TORCS:
#: 41 KB, 0.6 s of cc instead of 15 KB, 0.2 s); larger sources keep the scalar body only
VECTOR_MAX_SOURCE_BYTES = 64_000
#: the most libm calls per env in the chunks (each costs ~12 ns on every lane, where the
#: scalar body calls only those on the path it takes; measured: docs/monitor.md)
VECTOR_MAX_LIBM = 1

_VPRELUDE = """\
/* LANES environments at once (GCC vector extensions; without AVX2 the compiler
   splits them into SSE2 pairs). Every lane computes exactly the scalar operation:
   IEEE + - * / and comparisons lane by lane, selects by bit masks (-1 / 0). */
typedef double mv_d __attribute__((vector_size(32)));
typedef int64_t mv_l __attribute__((vector_size(32)));
#define MV_D(c) ((mv_d){(c), (c), (c), (c)})
#define MV_I(c) ((mv_l){(c), (c), (c), (c)})
static inline mv_d mv_vsel(mv_l m, mv_d a, mv_d b) { return (mv_d)(((mv_l)a & m) | ((mv_l)b & ~m)); }
static inline mv_l mv_lsel(mv_l m, mv_l a, mv_l b) { return (a & m) | (b & ~m); }
static inline mv_d mv_vabs(mv_d x) { return (mv_d)((mv_l)x & MV_I(INT64_MAX)); }
/* the folds of mv_min / mv_max: x < m ? x : m (m where unordered or both zeros) */
static inline mv_d mv_vmin(mv_d m, mv_d x) { return mv_vsel(x < m, x, m); }
static inline mv_d mv_vmax(mv_d m, mv_d x) { return mv_vsel(x > m, x, m); }
static inline mv_d mv_vld(const double *p) { mv_d x; memcpy(&x, p, sizeof x); return x; }
static inline void mv_vst(double *p, mv_d x) { memcpy(p, &x, sizeof x); }
/* the first m (1..8) bytes at p as the low bytes of a word, and back (m a constant) */
static inline int64_t mv_lw(const void *p, int m) { uint64_t x = 0; memcpy(&x, p, (size_t)m); return (int64_t)x; }
static inline void mv_sw(void *p, int64_t x, int m) { memcpy(p, &x, (size_t)m); }
/* the first m (1..4) elements: a row's last piece (m a constant: one load or store) */
static inline mv_d mv_vldn(const double *p, int m) { mv_d x = MV_D(0.0); memcpy(&x, p, (size_t)m * 8); return x; }
static inline void mv_vstn(double *p, mv_d x, int m) { memcpy(p, &x, (size_t)m * 8); }
#if defined(__clang__)
#define MV_SHUF(a, b, ...) __builtin_shufflevector(a, b, __VA_ARGS__)
#else
#define MV_SHUF(a, b, ...) __builtin_shuffle(a, b, (mv_l){__VA_ARGS__})
#endif
/* o[q] = {a[q], b[q], c[q], d[q]}: lanes (envs) to rows, a 4x4 transpose (moves bits only) */
static inline void mv_t4(mv_d a, mv_d b, mv_d c, mv_d d, mv_d *o) {
    const mv_d u0 = MV_SHUF(a, b, 0, 4, 2, 6), u1 = MV_SHUF(a, b, 1, 5, 3, 7);
    const mv_d u2 = MV_SHUF(c, d, 0, 4, 2, 6), u3 = MV_SHUF(c, d, 1, 5, 3, 7);
    o[0] = MV_SHUF(u0, u2, 0, 1, 4, 5); o[1] = MV_SHUF(u1, u3, 0, 1, 4, 5);
    o[2] = MV_SHUF(u0, u2, 2, 3, 6, 7); o[3] = MV_SHUF(u1, u3, 2, 3, 6, 7);
}
"""


def _vlibm(fn: str) -> str:
    """libm per lane: the same calls as the scalar kernel (no vector libm)."""
    return (f"static inline mv_d mv_v{fn}(mv_d x) {{ return (mv_d){{{fn}(x[0]), {fn}(x[1]), "
            f"{fn}(x[2]), {fn}(x[3])}}; }}\n")


def _vpow_helper(k: int) -> str:
    body = "".join("    a = a * x;\n" for _ in range(k - 1))
    return f"static inline mv_d mv_vpw{k}(mv_d x) {{\n    mv_d a = x;\n{body}    return a;\n}}\n"


#: the nodes :class:`VCode` writes (anything else: the scalar kernel only)
_VECTOR_NODES = (Num, BoolLit, Unary, Binary, Pow, Ite, Call, Signal, Var, Clock, At, AutoReward, TotalReward)
_VECTOR_LIBM = ("cos", "sin", "tanh", "exp")


def vector_ok(model: Model) -> bool:
    """Whether every expression of the step may be evaluated on every lane: nothing
    can fail (no division by anything but a non-zero literal, no ``sqrt``), so that
    evaluating a guard, an update or a reward that the scalar step would not reach
    changes nothing; libm's ``cos sin tanh exp`` are called per lane (they cannot fail).
    """
    for e in monitor_expressions(model.program)[len(model.program.assumptions):]:
        for n in iter_nodes(e):
            if not isinstance(n, _VECTOR_NODES):
                return False
            if isinstance(n, Call) and n.fn not in ("abs", "min", "max", *_VECTOR_LIBM):
                return False
            if isinstance(n, Binary) and n.op == "/" and not _nonzero_num(n.right):
                return False
            if isinstance(n, Pow) and n.exponent < 0:
                return False
    return True


class VCode(LeafNames):
    """C vector-extension text for :data:`LANES` environments (:func:`vector_ok` models).

    Reals are ``mv_d``, booleans ``mv_l`` masks (-1 true, 0 false); ``&&``/``||`` are
    ``&``/``|`` and ``?:`` a select: both sides are evaluated on every lane, which
    :func:`vector_ok` makes harmless.
    """

    SIGNAL, PREV, VAR, CLOCK = "xs{}", "xp{}", "xv{}", "xc{}"
    LOCATION, REWARD, TOTAL = "xL{}", "xr{}", "xR_"

    def __init__(self, model: Model):
        super().__init__(model)
        self.powers: set[int] = set()
        self.libm: set[str] = set()
        #: libm calls of the statement being written: one temporary per distinct call
        #: (the compiler cannot merge calls to cos: libm may set errno), its definition
        #: emitted before the statement (every lane evaluates everything anyway)
        self.calls: dict[str, str] = {}
        self.pre: list[str] = []
        self.ntemp = 0

    def statement(self, e: Expr) -> tuple[list[str], str]:
        """``e``'s text and the temporaries it needs, for one statement (no assignment
        between the temporaries and the statement, so equal calls are equal values)."""
        self.calls, self.pre = {}, []
        text = self.walk(e)
        return self.pre, text

    def walk_Num(self, n: Num) -> str:
        return f"MV_D{_lit(n.value)}"

    def walk_BoolLit(self, n: BoolLit) -> str:
        return "MV_I(-1)" if n.value else "MV_I(0)"

    def walk_At(self, n: At) -> str:
        where = self.LOCATION.format(self.lay.automaton_index[n.automaton])
        return f"({where} == MV_I({self.lay.location_index[(n.automaton, n.location)]}))"

    def walk_Unary(self, n: Unary) -> str:
        return f"(~{self.walk(n.arg)})" if n.op == "!" else f"(-{self.walk(n.arg)})"

    def walk_Binary(self, n: Binary) -> str:
        a, b = self.walk(n.left), self.walk(n.right)
        op = {"&&": "&", "||": "|"}.get(n.op, n.op)
        return f"({a} {op} {b})"

    def walk_Pow(self, n: Pow) -> str:
        if n.exponent == 0:
            return "MV_D(1.0)"  # the base cannot fail (vector_ok): nothing to evaluate
        self.powers.add(n.exponent)
        return f"mv_vpw{n.exponent}({self.walk(n.base)})"

    def walk_Ite(self, n: Ite) -> str:
        c, a, b = self.walk(n.cond), self.walk(n.then), self.walk(n.other)
        return f"mv_{'l' if n.ty == BOOL else 'v'}sel({c}, {a}, {b})"

    def walk_Call(self, n: Call) -> str:
        args = [self.walk(a) for a in n.args]
        if n.fn == "abs":
            return f"mv_vabs({args[0]})"
        if n.fn in ("min", "max"):
            return f"mv_v{n.fn}({args[0]}, {args[1]})"
        self.libm.add(n.fn)
        call = f"mv_v{n.fn}({args[0]})"
        if call not in self.calls:
            self.calls[call] = f"t{self.ntemp}"
            self.ntemp += 1
            self.pre.append(f"const mv_d {self.calls[call]} = {call};")
        return self.calls[call]


class VStep(StepWalker):
    """The body of a :data:`LANES`-environment chunk: the step program with selects.

    Per automaton, the lanes still looking for an edge (``pend``: in the case's
    location, no earlier edge enabled) take an edge where its guard holds; its
    updates are selected into those lanes in order, so each lane sees what the scalar
    step computes (one edge fires per lane; the others leave it as it was). The new
    location is written after all cases, as the scalar step's guards read the old one.
    """

    def __init__(self, g: VCode):
        self.g = g
        self.lines: list[str] = []

    def advance_clocks(self, ins: AdvanceClocks) -> None:
        for c in ins.clocks:
            i = self.g.lay.clock_index[c]
            self.lines.append(f"        xc{i} = xc{i} + MV_D{_lit(ins.dt)};")

    def switch(self, sw: Switch) -> None:
        g, a = self.g, sw.index
        body = [f"        {{ mv_l nl = xL{a};"]
        for case in sw.cases:
            if not case.edges:
                continue
            body.append(f"          {{ mv_l pend = (xL{a} == MV_I({case.location}));")
            for e in case.edges:
                pre, guard = g.statement(e.guard)
                body += [f"            {x}" for x in pre]
                body.append(f"            {{ const mv_l f = pend & {guard};")
                body.append("              pend = pend & ~f;")
                for u in e.updates:
                    t = self._target(u)
                    sel = "mv_lsel" if u.ty == BOOL else "mv_vsel"
                    pre, value = g.statement(u.expr)
                    body += [f"              {x}" for x in pre]
                    body.append(f"              {t} = {sel}(f, {value}, {t});")
                body.append(f"              nl = mv_lsel(f, MV_I({e.target}), nl); }}")
            body.append("            (void)pend; }")
        body.append(f"          xL{a} = nl; }}")
        self.lines += body

    def _target(self, u: Update) -> str:
        lay = self.g.lay
        return f"xv{lay.variable_index[u.target]}" if u.kind == "variable" else f"xc{lay.clock_index[u.target]}"

    def rewards(self, ins: Rewards) -> None:
        g = self.g
        for r in ins.items:
            g.calls, g.pre = {}, []
            values = [g.walk(x) for x in r.by_location]  # one statement: calls shared
            self.lines += [f"        {x}" for x in g.pre]
            t = values[-1]
            for li in reversed(range(len(values) - 1)):
                if values[li] != t:
                    t = f"mv_vsel((xL{r.index} == MV_I({li})), {values[li]}, {t})"
            self.lines.append(f"        xr{r.index} = {t};")

    def combined(self, ins: Combined) -> None:
        pre, text = self.g.statement(ins.expr)
        self.lines += [f"        {x}" for x in pre]
        self.lines.append(f"        xR_ = {text};")


def _vector_chunk(model: Model, lt: str, kinds: list[str], row: dict[int, int],
                  ncol: int) -> tuple[list[str], str]:
    """The loop over the :data:`LANES`-env chunks of a sub-block (``i`` from ``sb0``;
    the scalar loop after it steps the rest) and the helpers it needs."""
    g = VCode(model)
    step = VStep(g)
    step.walk_program(model.program)
    cols, prev = signal_columns(model)
    na, nc, ns = len(model.automata), len(model.clocks), len(model.signal_elements)
    W = LANES
    lanes = range(W)
    lines = [f"    for (; i + {W} <= sb1; i += {W}) {{"]
    lines += [f"        const mv_d xs{j} = {{{', '.join(f'S[(i + {q}) * {ns} + {j}]' for q in lanes)}}};"
              for j in cols]
    if prev:
        lines.append(f"        const mv_l fm = (mv_l){{{', '.join(f'fresh[i + {q}]' for q in lanes)}}} != MV_I(0);")
        lines += [f"        const mv_d xp{j} = mv_vsel(fm, xs{j}, mv_vld(P + {j} * n + i));" for j in prev]
    load_l, store_l = _location_words(na, lt)
    lines += load_l
    for v, kind in enumerate(kinds):
        if kind == "int":
            lines.append(f"        mv_l xv{v} = (mv_l){{{', '.join(f'B[{row[v]} * n + i + {q}]' for q in lanes)}}}"
                         " != MV_I(0);")
        else:
            lines.append(f"        mv_d xv{v} = mv_vld(V + {row[v]} * n + i);")
    lines += [f"        mv_d xc{c} = mv_vld(C + {c} * n + i);" for c in range(nc)]
    lines += [f"        mv_d xr{a} = MV_D(0.0);" for a in range(na)]
    lines.append("        mv_d xR_;")
    lines += step.lines
    # write back, lane by lane where the arrays are per-env rows
    lines += store_l
    for v, kind in enumerate(kinds):
        if kind == "int":
            lines += [f"        B[{row[v]} * n + i + {q}] = (uint8_t)(xv{v}[{q}] != 0);" for q in lanes]
        else:
            lines.append(f"        mv_vst(V + {row[v]} * n + i, xv{v});")
    lines += [f"        mv_vst(C + {c} * n + i, xc{c});" for c in range(nc)]
    rows, sums = _reward_rows(na)
    lines += rows
    lines.append("        mv_vst(out + i, xR_);")
    lines += [f"        mv_vst(P + {j} * n + i, xs{j});" for j in prev]
    lines += [f"        memset(fresh + i, 0, {W});",
              *[f"        k[i + {q}] += 1;" for q in lanes],
              f"        for (int q = 0; q < {W}; q++) if (!isfinite(xR_[q]) && bad < 0) bad = i + q;"]
    lines += _prefetch_rows(na, ncol, lanes=W)
    lines += ["        if (stats) {", *sums, "        }", "    }"]
    helpers = (_VPRELUDE + "".join(_vpow_helper(k) for k in sorted(g.powers))
               + "".join(_vlibm(f) for f in sorted(g.libm)))
    return lines, helpers


def _location_words(na: int, lt: str) -> tuple[list[str], list[str]]:
    """The chunk's loads of the location vectors ``xL<a>`` and their stores: each
    env's row of ``na`` locations is read (and written) as 64-bit words, one vector of
    the four envs' words per eight automata (int8 locations), a location a shift and
    a mask of it; little-endian targets only (else lane by lane).

    Why: gathered byte by byte into int64 lanes (and extracted back), the locations
    took about 13 instructions per automaton and chunk to load; as words the TORCS
    kernel runs 403 instead of 448 instructions per env-step (callgrind,
    docs/monitor.md). The words hold exactly the row's bytes (a
    ``memcpy`` of the row's part, never past it), and a location index is never
    negative and fits its field, so the shifts and masks move bits only.
    """
    if not na:
        return [], []
    width = int(lt[3:-2]) // 8  # bytes per location
    per = 8 // width  # locations per word
    mask = (1 << (8 * width)) - 1
    lanes = range(LANES)
    load = [f"        mv_l {', '.join(f'xL{a}' for a in range(na))};",
            "#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__"]
    store = ["#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__"]
    for w0 in range(0, na, per):
        auts = range(w0, min(na, w0 + per))
        nbytes = len(auts) * width
        words = ", ".join(f"mv_lw(L + (i + {q}) * {na} + {w0}, {nbytes})" for q in lanes)
        load.append(f"        {{ const mv_l w = {{{words}}};")
        load += [f"          xL{a} = (w >> {8 * width * (a - w0)}) & MV_I({mask});" for a in auts]
        load.append("        }")
        fields = " | ".join(f"(xL{a} << {8 * width * (a - w0)})" if a > w0 else f"xL{a}" for a in auts)
        store.append(f"        {{ const mv_l w = {fields};")
        store += [f"          mv_sw(L + (i + {q}) * {na} + {w0}, w[{q}], {nbytes});" for q in lanes]
        store.append("        }")
    load.append("#else")
    load += [f"        xL{a} = (mv_l){{{', '.join(f'L[(i + {q}) * {na} + {a}]' for q in lanes)}}};" for a in range(na)]
    store.append("#else")
    for q in lanes:
        store += [f"        L[(i + {q}) * {na} + {a}] = ({lt})xL{a}[{q}];" for a in range(na)]
    return load + ["#endif"], store + ["#endif"]


def _reward_rows(na: int) -> tuple[list[str], list[str]]:
    """The chunk's writes of the reward rows ``R`` and the adds to the reward sums
    ``sums`` (both (n, na + 1), one row per env): the lane vectors ``xr0 .. xR_`` are
    transposed four at a time (:func:`mv_t4`) into four-element pieces of each env's
    row, stored (and added to ``sums``) with whole-vector loads and stores.

    Why: written lane by lane, the 4 (na + 1) element extracts, stores and scalar
    load-add-stores cost the TORCS kernel 29 more instructions per env-step (477
    against 448, callgrind, docs/monitor.md). Each element is still ``sums + r``, one
    IEEE add, so the sums are bit for bit those of the scalar body.
    """
    w = na + 1
    vals = [f"xr{a}" for a in range(na)] + ["xR_"]
    pieces = [vals[a:a + LANES] for a in range(0, w, LANES)]
    rows = [f"        mv_d rt[{len(pieces)}][{LANES}];  /* rt[g][q]: env i + q, row elements 4 g .. 4 g + 3 */"]
    for gi, piece in enumerate(pieces):
        args = piece + ["MV_D(0.0)"] * (LANES - len(piece))
        rows.append(f"        mv_t4({', '.join(args)}, rt[{gi}]);")
    sums = []
    for q in range(LANES):
        for gi, piece in enumerate(pieces):
            at, m = f"(i + {q}) * {w} + {LANES * gi}", len(piece)
            rows.append(f"        mv_vstn(R + {at}, rt[{gi}][{q}], {m});")
            sums.append(f"            mv_vstn(sums + {at}, mv_vldn(sums + {at}, {m}) + rt[{gi}][{q}], {m});")
    return rows, sums


def _step_body(model: Model, g: CCode) -> list[str]:
    step = CStep(g)
    step.walk_program(model.program)
    return step.lines


#: environments checked before any of them steps (their rows, 240 KB for the TORCS
#: model, stay in a 512 KB L2 until the step reads them again; a violation leaves this
#: block and those after it unstepped, the blocks before have stepped)
CHECK_BLOCK = 1024

#: the most entries of a next-location table indexed by location and guard bits
#: (:meth:`CStep._bits_switch`; larger automata take the ``?:`` chains)
BITS_TABLE_MAX = 1024

#: from this many envs on, the statistics rows are prefetched ahead (in cache below:
#: measured 1.05x slower with them at N = 1,024, 0.92x at N = 65,536)
PREFETCH_MIN_ENVS = 4096
#: how many envs ahead (:func:`_prefetch_rows`)
PREFETCH_AHEAD = 16

#: the most bytes of locations copied before a sub-block steps (a stack buffer in
#: L1; the changes are counted by comparing it with the locations after the step)
OLD_BYTES = 16384


def _prefetch_rows(na: int, ncol: int, lanes: int = 1) -> list[str]:
    """Prefetch the rows of ``changes``, ``entered`` and ``counts`` of the env
    :data:`PREFETCH_AHEAD` envs on (every line of each row), where N is large.

    Why: a location change updates these rows, and after a sub-block the changed ones
    are scattered; at N = 65,536 (rows in memory) counting them was a fifth of the
    kernel's time. Read one after the other, the rows are a stream the caches fetch
    ahead; at N = 1,024 (in cache) the prefetches only cost instructions, hence
    :data:`PREFETCH_MIN_ENVS`. In a vector chunk the rows of ``R`` and ``sums`` too
    (whole lines of the chunk's four rows): every step writes them (and adds to
    ``sums``), and beside the signals and the other per-env streams the hardware
    prefetcher seems not to keep up with them (the TORCS kernel at N = 65,536: 0.91-0.94 of
    the time with them prefetched; the scalar body, slower per env, gained nothing:
    docs/monitor.md).
    """
    if not na:
        return []
    lines = []
    for arr, w in (("changes", na), ("entered", na), ("counts", ncol)):
        offs = sorted({min(8 * j, w - 1) for j in range((w + 7) // 8)} | {w - 1})
        if len(offs) > 8:  # a wide row: its first lines only
            offs = offs[:8]
        lines += [f"MV_PF(&{arr}[ip * {w} + {o}]);" for o in offs]
    rw = na + 1  # the rows of R and sums, written (and read) by every step
    if lanes > 1:  # a vector chunk: the rows of each of its envs, PREFETCH_AHEAD on
        return [f"        if (pf) for (long iq = i; iq < i + {lanes}; iq++) {{",
                f"            const long ip = iq + {PREFETCH_AHEAD} < n ? iq + {PREFETCH_AHEAD} : iq;",
                *["            " + x for x in lines], "        }",
                f"        if (pf && i + {PREFETCH_AHEAD + lanes} <= n)  /* the chunk's R and sums rows, whole lines */",
                f"            for (long o = 0; o < {lanes * rw}; o += 8) {{",
                f"                MV_PF(&R[(i + {PREFETCH_AHEAD}) * {rw} + o]);",
                f"                MV_PF(&sums[(i + {PREFETCH_AHEAD}) * {rw} + o]);",
                "            }"]
    return [f"        if (pf) {{  /* ip: the env {PREFETCH_AHEAD} on, or this one near the end */",
            f"            const long ip = i + {PREFETCH_AHEAD} < n ? i + {PREFETCH_AHEAD} : i;",
            *["            " + x for x in lines], "        }"]


def _change_counter(na: int, ncol: int, offsets: list[int], lt: str) -> list[str]:
    """``mv_changes(L, old, k, ..., c0, c1)``: count the location changes of envs
    ``c0 .. c1-1`` (``old`` their locations before the step, ``L`` after it): a stint of
    the old location (column ``OFF[a] + old`` of ``counts``) ends at step ``k``.

    Why after the step, from the two copies: recording a change per env and automaton
    in the step took about 90 instructions per env-step for the TORCS model (9
    automata, every record written and kept if the location changed: no branch, as a
    location changes on about 6 % of automaton-steps, unpredictably). Comparing the
    copies is 16 bytes per SSE2 compare, and only the changed ones cost more.
    """
    if not na:
        return []
    one = ["        const long x = c0 * NA + q, i = x / NA;",
           "        changes[x] += 1;",
           f"        counts[i * {max(ncol, 1)} + OFF[x - i * NA] + old[q]] += k[i] - entered[x];",
           "        entered[x] = k[i];"]
    simd = []
    if lt == "int8_t":  # 16 locations per compare; the rest (and other widths) one by one
        simd = ["#if defined(__SSE2__) && defined(__GNUC__)",
                "    for (; q0 + 16 <= m; q0 += 16) {",
                "        const __m128i a = _mm_loadu_si128((const __m128i *)(L + c0 * NA + q0));",
                "        const __m128i b = _mm_loadu_si128((const __m128i *)(old + q0));",
                "        unsigned bits = ~(unsigned)_mm_movemask_epi8(_mm_cmpeq_epi8(a, b)) & 0xffffu;",
                "        while (bits) {",
                "            const long q = q0 + __builtin_ctz(bits); bits &= bits - 1;",
                *["    " + x for x in one], "        }", "    }", "#endif"]
    return [f"#define NA {na}",
            f"static const int32_t OFF[{na}] = {{{', '.join(str(o) for o in offsets)}}};",
            f"static void mv_changes(const {lt} *L, const {lt} *old, const int64_t *k, int64_t *changes,",
            "                       int64_t *counts, int64_t *entered, long c0, long c1) {",
            "    const long m = (c1 - c0) * NA;",
            "    long q0 = 0;",
            *simd,
            "    for (long q = q0; q < m; q++) {",
            "        if (L[c0 * NA + q] == old[q]) continue;",
            *one,
            "    }",
            "}",
            "#undef NA"]


def location_ctype(model: Model) -> tuple[str, str]:
    """C and numpy type of the location array: the smallest that holds every index."""
    m = max((len(a.locations) for a in model.automata), default=1)
    return ("int8_t", "int8") if m < 128 else ("int16_t", "int16") if m < 32768 else ("int32_t", "int32")


#: the state arrays ``mv_run`` reads through its ``ctx`` pointer table, in order
CTX = ("P", "fresh", "L", "V", "B", "C", "R", "k", "changes", "sums", "counts", "entered")


def c_source(model: Model, vector: bool | None = None) -> str:
    """The C source of ``mv_run`` (check, then step, every environment) for ``model``.

    ``long mv_run(long i0, long n, const double *S, void **ctx, long flags, long *err,
    double *out)`` steps envs ``i0 .. n-1`` (combined rewards also into ``out``): ``S`` the
    (n, signals) C-ordered rows, ``ctx`` the
    addresses of :data:`CTX` (per env rows: ``L``, ``changes``, ``entered`` (n,
    automata), ``R`` and ``sums`` (n, automata + 1), ``counts`` (n, locations of all
    automata: the changes are counted after each block of envs, and a per-env row
    measured faster there than one column per location, whose sparse accesses each
    miss the caches at N = 65,536: docs/monitor.md); the rest (rows, n) columns,
    ``P[j * n + i]``, ``V[r * n + i]``); ``flags`` bit 0: check each block of
    :data:`CHECK_BLOCK` envs first, bit 1: statistics. Returns 0; ``-1 - i`` if env
    ``i`` is the first whose signals fail the check (its block and the later ones
    not stepped); or an error code (:data:`ERR_DIV`, :data:`ERR_SQRT`: the envs before
    ``err[0]`` have stepped; :data:`ERR_NONFINITE`: all have, ``err[0]`` the first
    with a non-finite combined reward).

    ``vector``: step chunks of :data:`LANES` envs with SIMD selects (:class:`VStep`),
    the rest of each sub-block with the scalar body; None: where :func:`vector_ok`
    the source stays below :data:`VECTOR_MAX_SOURCE_BYTES` and the chunks call libm at
    most :data:`VECTOR_MAX_LIBM` times per env (else the scalar body only).
    """
    if vector is None:
        if not vector_ok(model):
            return _c_source(model, False)
        src = _c_source(model, True)
        calls = len(re.findall(r"const mv_d t\d+ = ", src))  # the libm temporaries of VCode
        return src if len(src) <= VECTOR_MAX_SOURCE_BYTES and calls <= VECTOR_MAX_LIBM else _c_source(model, False)
    if vector and not vector_ok(model):
        raise ValueError("the model's step can fail or uses nodes the vector chunks do not write")
    return _c_source(model, vector)


def _c_source(model: Model, vector: bool) -> str:
    g = CCode(model)
    _, prev = signal_columns(model)
    na, nc, ns = len(model.automata), len(model.clocks), len(model.signal_elements)
    offsets, ncol = [], 0
    for a in model.automata:
        offsets.append(ncol)
        ncol += len(a.locations)
    kinds = ["int" if v.type == BOOL else "double" for v in model.variables]
    row: dict[int, int] = {}
    for kind in ("int", "double"):
        for i in [i for i, k in enumerate(kinds) if k == kind]:
            row[i] = sum(1 for j in row if kinds[j] == kind)
    unpack = ["    double *P = ctx[0];", "    uint8_t *fresh = ctx[1];", f"    {location_ctype(model)[0]} *L = ctx[2];",
              "    double *V = ctx[3];", "    uint8_t *B = ctx[4];", "    double *C = ctx[5];",
              "    double *R = ctx[6];", "    int64_t *k = ctx[7];", "    int64_t *changes = ctx[8];",
              "    double *sums = ctx[9];", "    int64_t *counts = ctx[10];", "    int64_t *entered = ctx[11];"]
    env_head = [f"        const double *s = S + i * {ns};",
                "        const int fr = fresh[i];",
                "        int e = 0;",
                *[f"        const double p{j} = fr ? s[{j}] : P[{j} * n + i];" for j in prev]]

    # -- the check: every range term evaluated (bitwise &: no branches, vectorises),
    # then the assumptions (signals, constants, prev only)
    terms = [f"({g.walk(x)} != 0)" for x in model.program.assumptions]
    lo = ", ".join(_lit(e.lo) for e in model.signal_elements) or "0"
    hi = ", ".join(_lit(e.hi) for e in model.signal_elements) or "0"
    tables = [f"static const double LO[{max(ns, 1)}] = {{{lo}}};",
              f"static const double HI[{max(ns, 1)}] = {{{hi}}};"]
    chk = ["static long mv_check(long b0, long b1, long n, const double *S, const double *P,",
           "                     const uint8_t *fresh) {",
           "    for (long i = b0; i < b1; i++) {", *env_head,
           # a 64-bit accumulator: the vectorised comparisons give 64-bit lanes, and an
           # int one made the compiler narrow every vector of them (45 instead of 78
           # instructions per env for the TORCS model's 30 signals)
           "        int64_t ok = 1;",
           (f"        for (int j = 0; j < {ns}; j++) ok &= (int64_t)((LO[j] <= s[j]) & (s[j] <= HI[j]));"
            "  /* NaN fails */"),
           *[f"        ok &= (int64_t){t};" for t in terms],
           "        (void)e; (void)fr;",
           "        if (!ok) return i;",
           "    }", "    return -1;", "}"]

    body = _step_body(model, g)
    lt = location_ctype(model)[0]
    sub = max(1, min(CHECK_BLOCK, OLD_BYTES // (max(na, 1) * int(lt[3:-2]) // 8)))
    def count(a: str, b: str) -> str:
        return f"mv_changes(L, old, k, changes, counts, entered, {a}, {b});" if na else f"(void){a}; (void){b};"

    st = ["long mv_run(long i0, long n, const double *S, void **ctx, long flags, long *err, double *out) {",
          *unpack,
          "    const int stats = (flags & 2) != 0;",
          f"    const int pf = stats && n >= {PREFETCH_MIN_ENVS};",
          "    long bad = -1;",
          f"    {lt} old[{sub * max(na, 1)}];  /* the locations of a sub-block before its step */",
          f"    for (long b0 = i0; b0 < n; b0 += {CHECK_BLOCK}) {{",
          f"    const long b1 = b0 + {CHECK_BLOCK} < n ? b0 + {CHECK_BLOCK} : n;",
          "    if (flags & 1) {  /* check a block (its rows stay in cache), then step it */",
          "        const long b = mv_check(b0, b1, n, S, P, fresh);",
          "        if (b >= 0) return -1 - b;",
          "    }",
          # sb0/sb1, not c0/c1: the clocks are c0, c1, ... (a clock would shadow the
          # sub-block's start in the error path's count)
          f"    for (long sb0 = b0; sb0 < b1; sb0 += {sub}) {{",
          f"    const long sb1 = sb0 + {sub} < b1 ? sb0 + {sub} : b1;",
          f"    if (stats) memcpy(old, L + sb0 * {na}, (size_t)(sb1 - sb0) * {na} * sizeof({lt}));",
          "    long i = sb0;"]
    vhelpers = ""
    if vector:
        chunk, vhelpers = _vector_chunk(model, lt, kinds, row, ncol)
        st += chunk
    st += ["    for (; i < sb1; i++) {"]
    st += env_head
    st += [f"        int32_t L{ai} = L[i * {na} + {ai}];" for ai in range(na)]
    for i, kind in enumerate(kinds):
        st.append(f"        {kind} v{i} = {'B' if kind == 'int' else 'V'}[{row[i]} * n + i];")
    st += [f"        double c{i} = C[{i} * n + i];" for i in range(nc)]
    st += [f"        double r{ai} = 0.0;" for ai in range(na)]
    st.append("        double R_;")
    st += body
    st += ["        if (e) {  /* state of env i not written */",
           f"            if (stats) {{ {count('sb0', 'i')} }}",
           "            err[0] = i; return e;", "        }"]
    st += [f"        L[i * {na} + {ai}] = L{ai};" for ai in range(na)]
    for i, kind in enumerate(kinds):
        st.append(f"        B[{row[i]} * n + i] = (uint8_t)(v{i} != 0);" if kind == "int"
                  else f"        V[{row[i]} * n + i] = v{i};")
    st += [f"        C[{i} * n + i] = c{i};" for i in range(nc)]
    st += [f"        R[i * {na + 1} + {ai}] = r{ai};" for ai in range(na)]
    st.append(f"        R[i * {na + 1} + {na}] = R_;")
    st.append("        out[i] = R_;  /* the combined rewards, dense: what step() returns */")
    st += [f"        P[{j} * n + i] = s[{j}];" for j in prev]
    st += ["        fresh[i] = 0;",
           "        const int64_t ki = k[i] + 1;",
           "        k[i] = ki;",
           "        if (!isfinite(R_) && bad < 0) bad = i;",
           *_prefetch_rows(na, ncol),
           "        if (stats) {"]
    st += [f"            sums[i * {na + 1} + {ai}] += r{ai};" for ai in range(na)]
    st.append(f"            sums[i * {na + 1} + {na}] += R_;")
    # location changes are counted after each sub-block, from its locations before
    # and after the step (mv_changes), not recorded per env in the step
    st += ["        }", "        (void)fr;", "    }",
           f"    if (stats) {{ {count('sb0', 'sb1')} }}",
           "    }", "    }",
           "    (void)P; (void)B; (void)V; (void)C; (void)changes; (void)counts; (void)entered; (void)sums;",
           f"    if (bad >= 0) {{ err[0] = bad; return {ERR_NONFINITE}; }}", "    return 0;", "}"]
    stints = _change_counter(na, ncol, offsets, lt)
    helpers = "".join(_pow_helper(k) for k in sorted(g.powers))
    return (_PRELUDE + vhelpers + helpers + "\n".join(tables) + "\n\n" + "\n".join(chk) + "\n\n"
            + "\n".join(stints) + "\n\n" + "\n".join(st) + "\n")


# ----------------------------------------------------------------------------- build
def find_compiler() -> str | None:
    """``$CC`` if set and found, else ``cc``, else ``gcc`` (None: no C compiler)."""
    for name in (os.environ.get("CC"), "cc", "gcc"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


def cache_dir() -> Path:
    """The private directory of compiled kernels.

    ``$XDG_CACHE_HOME/movemo`` (or ``~/.cache/movemo``), else ``$TMPDIR/movemo-<uid>``:
    the first that is (or can be made) a directory owned by this user with mode 0700
    (a directory of this user with a wider mode is narrowed to 0700). A directory of
    another user, or one that cannot be made private, is never used: another user
    could plant a library there, and loading a library runs its code. If neither
    qualifies, a fresh private temporary directory for this process (removed at exit).
    """
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    user = os.getuid() if hasattr(os, "getuid") else "user"
    for d in (Path(base) / "movemo", Path(tempfile.gettempdir()) / f"movemo-{user}"):
        if _private_dir(d):
            return d
    return _process_dir()


def _owner_ok(st: os.stat_result) -> bool:
    return not hasattr(os, "geteuid") or st.st_uid == os.geteuid()


def _private_dir(d: Path) -> bool:
    """``d`` exists (created 0700 if missing), is this user's and only this user's."""
    try:
        d.mkdir(mode=0o700, parents=True, exist_ok=True)
        st = os.stat(d)  # follows a link: the owner and mode of what is used count
        if not stat.S_ISDIR(st.st_mode) or not _owner_ok(st):
            return False
        if stat.S_IMODE(st.st_mode) & 0o077:
            os.chmod(d, 0o700)
            st = os.stat(d)
    except OSError:
        return False
    return stat.S_IMODE(st.st_mode) & 0o077 == 0 and os.access(d, os.W_OK | os.X_OK)


_PROCESS_DIR: list[Path] = []


def _process_dir() -> Path:
    """A fresh 0700 temporary directory (``mkdtemp``), one per process, removed at exit."""
    if not _PROCESS_DIR:
        try:
            d = Path(tempfile.mkdtemp(prefix="movemo-kernels-"))
        except OSError as e:
            raise CCompileError(f"no private directory for the compiled monitor: {e}") from e
        atexit.register(shutil.rmtree, d, ignore_errors=True)
        _PROCESS_DIR.append(d)
    return _PROCESS_DIR[0]


def trusted_file(path: Path) -> bool:
    """``path`` is a regular file (not a link) of this user that nobody else may write."""
    try:
        st = os.lstat(path)
    except OSError:
        return False
    return stat.S_ISREG(st.st_mode) and _owner_ok(st) and stat.S_IMODE(st.st_mode) & 0o022 == 0


def source_sha256(source: str) -> str:
    """The hash a kernel built from ``source`` embeds (``mv_source_sha256``)."""
    return hashlib.sha256(source.encode()).hexdigest()


def _with_identity(source: str) -> str:
    return source + f'\nconst char *mv_source_sha256(void) {{ return "{source_sha256(source)}"; }}\n'


class CKernel:
    """The loaded shared library: ``run`` (``mv_run``, see :func:`c_source`)."""

    def __init__(self, path: Path, source: str):
        self.path, self.source = path, source
        try:
            self.lib = ctypes.CDLL(str(path))
        except OSError as e:
            raise CCompileError(f"cannot load {path}: {e}") from e
        vp, lg = ctypes.c_void_p, ctypes.c_long
        try:
            self.run = self.lib.mv_run
        except AttributeError as e:
            raise CCompileError(f"{path} is not a movemo kernel (no mv_run)") from e
        self.run.argtypes, self.run.restype = [lg, lg, vp, vp, lg, vp, vp], lg

    def embedded_sha256(self) -> str | None:
        """The source hash the library was built with (None: not a movemo kernel)."""
        try:
            fn = self.lib.mv_source_sha256
        except AttributeError:
            return None
        fn.argtypes, fn.restype = [], ctypes.c_char_p
        got = fn()
        return got.decode("ascii", "replace") if got else None

    def verify(self, check: Callable[[CKernel], None] | None) -> None:
        """Raise :class:`CCompileError` unless this is the kernel of ``self.source``."""
        want, got = source_sha256(self.source), self.embedded_sha256()
        if got != want:
            raise CCompileError(f"{self.path} was built from another source "
                                f"(sha256 {got or 'missing'}, expected {want})")
        if check is not None:
            check(self)


_LOADED: dict[str, CKernel] = {}


def _cpu_identity() -> str:
    ident = [platform.machine(), platform.system()]
    try:
        with open("/proc/cpuinfo") as f:
            ident += sorted({ln.strip() for ln in f if ln.startswith(("model name", "flags"))})
    except OSError:
        ident.append(platform.processor())
    return "\n".join(ident)


def _build(cc: str, flags: tuple, source: str, directory: Path) -> Path:
    """Compile ``source`` (with its identity) into a fresh file in ``directory``."""
    fd, tmp = tempfile.mkstemp(suffix=".so", prefix="build-", dir=directory)
    os.close(fd)
    src = Path(tmp).with_suffix(".c")
    try:
        src.write_text(_with_identity(source))
        r = subprocess.run([cc, *flags, "-o", tmp, str(src), "-lm"], capture_output=True, text=True, check=False,
                           timeout=COMPILE_TIMEOUT_S)
        if r.returncode != 0:
            raise CCompileError(f"{cc} failed: {r.stderr.strip()[-2000:]}")
        os.chmod(tmp, 0o700)  # the linker's mode follows the umask: make it this user's only
        return Path(tmp)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise CCompileTimeout(f"{cc} took more than {COMPILE_TIMEOUT_S} s "
                              f"({len(source)} bytes of C)") from None
    except (OSError, subprocess.SubprocessError) as e:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise CCompileError(f"cannot compile the monitor with {cc}: {e}") from e
    except CCompileError:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    finally:
        with contextlib.suppress(OSError):
            src.unlink()


def load_kernel(source: str, check: Callable[[CKernel], None] | None = None) -> CKernel:
    """Compile ``source`` (once: cached on disk by a hash of the source, the flags,
    the compiler and this CPU, and in this process), load it and verify it.

    ``check(kernel)`` raises :class:`CCompileError` if the kernel does not compute what
    it should (the runtime compares a few known steps with the scalar path); a cached
    kernel that fails it, or whose embedded source hash differs, is rebuilt; a fresh
    build that fails it raises.
    """
    if len(source) > MAX_C_SOURCE_BYTES:
        raise CCompileError(f"generated C source too large to compile quickly ({len(source):,} bytes, "
                            f"at most {MAX_C_SOURCE_BYTES:,})")
    cc = find_compiler()
    if cc is None:
        raise CCompileError("no C compiler found (cc, gcc or $CC)")
    last: CCompileError | None = None
    for flags in (CFLAGS + NATIVE, CFLAGS):
        key = "\0".join([source, " ".join(flags), cc, _cpu_identity() if flags != CFLAGS else ""])
        digest = hashlib.sha256(key.encode()).hexdigest()[:24]
        if digest in _LOADED:
            return _LOADED[digest]
        so = cache_dir() / f"monitor-{digest}.so"
        try:
            kern = _load_or_build(cc, flags, source, so, check)
        except CCompileTimeout:
            raise  # a second run without -march=native would take as long
        except CCompileError as e:
            last = e
            continue
        _LOADED[digest] = kern
        return kern
    assert last is not None  # the loop returns or records an error for each flag set
    raise last


#: Compiled kernels kept in the cache directory (least recently used ones go first).
CACHE_MAX = 256
#: a build file this old was left by a killed process [s]
STALE_BUILD_S = 3600


def _load_or_build(cc: str, flags: tuple, source: str, so: Path,
                   check: Callable[[CKernel], None] | None) -> CKernel:
    kern = _load_cached(so, source, check)
    if kern is not None:
        return kern
    tmp = _build(cc, flags, source, so.parent)
    try:
        # loaded under its fresh name: the dynamic loader would hand back a library
        # already loaded under the cache name (say, a stale one just rejected)
        kern = CKernel(tmp, source)
        kern.verify(check)
        os.replace(tmp, so)  # atomic: parallel processes may compile the same model
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    kern.path = so
    prune_cache(so.parent, keep=CACHE_MAX, protect=so)
    return kern


def _load_cached(so: Path, source: str, check: Callable[[CKernel], None] | None) -> CKernel | None:
    """The cached kernel if it is safe to load and verified; None: build it (again)."""
    if not trusted_file(so):  # missing, a link, another user's or writable by others
        return None
    with contextlib.suppress(OSError):  # best effort: mark as recently used for pruning
        os.utime(so)
    try:
        kern = CKernel(so, source)
        kern.verify(check)
    except CCompileError:
        return None  # pruned meanwhile, damaged, another model's or failing its check
    return kern


def prune_cache(directory: Path, keep: int = CACHE_MAX, protect: Path | None = None) -> int:
    """Delete all but the ``keep`` most recently used ``monitor-*.so`` in ``directory``.

    A kernel's mtime is refreshed whenever it is loaded from the cache, so the ones
    deleted are those unused for longest. Already loaded libraries stay mapped in
    the processes that use them (POSIX unlink). Returns the number deleted.
    """
    entries = []
    for p in directory.glob("monitor-*.so"):
        try:
            entries.append((p.stat().st_mtime, p))
        except OSError:
            continue
    entries.sort(reverse=True)
    removed = 0
    for p in directory.glob("build-*"):  # left by a process killed while compiling
        with contextlib.suppress(OSError):
            if p.stat().st_mtime < time.time() - STALE_BUILD_S:
                p.unlink()
    for _, p in entries[keep:]:
        if protect is not None and p == protect:
            continue
        try:
            p.unlink()
            removed += 1
        except OSError:
            continue
    return removed
