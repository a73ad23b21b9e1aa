"""Write a movemo model as an UPPAAL network of timed automata (XML) plus its queries.

A walker of the model's step program (:mod:`movemo.step`); docs/uppaal.md ("Exporting: the
discretisation") says how each choice keeps the meaning of SPEC section 3.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from fractions import Fraction
from xml.sax.saxutils import escape

from movemo.errors import ModelError
from movemo.lang import expr as ex
from movemo.lang.expr import BOOL, INT, REAL, Expr, reads
from movemo.lang.model import Model
from movemo.limits import MAX_EXPR_CHARS, MAX_LITERAL_CHARS, exact_decimal
from movemo.step import AdvanceClocks, Combined, RewardOf, Rewards, StepProgram, StepWalker, Switch

__all__ = ["ExportError", "ExportResult", "export_model", "default_step", "DOCTYPE"]

DOCTYPE = ("<!DOCTYPE nta PUBLIC '-//Uppaal Team//DTD Flat System 1.1//EN' "
           "'http://www.it.uu.se/research/group/darts/uppaal/flat-1_2.dtd'>")
MAX_GRID_POINTS = 1_000_000  # per signal element: beyond this the select range is absurd


class ExportError(ModelError):
    """The model uses something the UPPAAL export cannot express faithfully."""


@dataclass(frozen=True)
class ExportResult:
    """The XML text, the query file text, and notes for the user."""

    xml: str
    queries: str
    notes: tuple[str, ...] = ()
    steps: tuple[tuple[str, Fraction], ...] = ()   # grid step per signal
    stages: tuple[tuple[str, ...], ...] = ()       # automata per broadcast channel
    integral: bool = False                         # int-only network (UPPAAL's symbolic engine)


def default_step(lo: Fraction, hi: Fraction) -> Fraction:
    """A power of ten giving at most ~100 grid points over [lo, hi] (1 for a point range)."""
    width = hi - lo
    if width <= 0:
        return Fraction(1)
    return Fraction(10) ** math.ceil(math.log10(float(width) / 100))


_MAX_EXPORT_CHARS = 10 * MAX_EXPR_CHARS

# Words UPPAAL reserves (its C-like language, its query language and its XML labels).
UPPAAL_KEYWORDS = frozenset("""
    int double bool clock chan const urgent broadcast meta void true false for while do if else
    return typedef struct select guard sync assign process state commit init trans system imply
    and or not forall exists sum default scalar priority deadlock string hybrid before_update
    after_update progress switch case break continue import inf sup Pr simulate E A
    abs fabs fmin fmax cos sin tanh sqrt exp pow log ln floor ceil round
""".split())  # noqa: SIM905 (a word list reads best as words)


def reward_var(automaton: str) -> str:
    """The double variable holding an automaton's reward (exporter; importer heuristic)."""
    return f"r_{automaton}"


#: digits per literal where an exact constant is too long for one (movemo's and the
#: import's limit is MAX_LITERAL_CHARS characters per numeric literal)
_CHUNK_DIGITS = 30


def _real_integer(n: int) -> str:
    """``n >= 0`` as double literals that movemo folds back to exactly ``n``: one literal
    when short, ``1.0e42`` for a power of ten, else a sum of ``c.0eK`` chunks."""
    digits = str(n)
    if len(digits) + 2 <= MAX_LITERAL_CHARS:
        return f"{n}.0"
    if digits.strip("0") == "1":
        return f"1.0e{len(digits) - 1}"
    terms = []
    for end in range(len(digits), 0, -_CHUNK_DIGITS):
        chunk = int(digits[max(0, end - _CHUNK_DIGITS):end])
        if chunk:
            terms.append(f"{chunk}.0e{len(digits) - end}")
    return "(" + " + ".join(reversed(terms)) + ")"


def number_text(v: Fraction, real: bool) -> str:
    """A literal for ``v`` in UPPAAL's and movemo's syntax (reals with a decimal point); a
    decimal longer than one literal is a quotient of sums of short ones, folded back to ``v``."""
    if v.denominator == 1 and not real:
        return str(v.numerator)
    dec = exact_decimal(v)
    if dec is not None and len(dec.lstrip("-")) <= MAX_LITERAL_CHARS:
        return f"({dec})" if v < 0 else dec
    den = str(v.denominator) if len(str(v.denominator)) <= MAX_LITERAL_CHARS else _real_integer(v.denominator)
    text = _real_integer(abs(v.numerator)) + ("" if v.denominator == 1 else f" / {den}")
    return f"(-{text})" if v < 0 else f"({text})"


class _Printer(ex.ExprWalker):
    """A desugared movemo expression -> UPPAAL C-like text (fully parenthesised)."""

    def __init__(self, names: _Names, query: bool = False, integral: bool = False):
        self.names = names
        self.query = query
        self.integral = integral  # every value is an integer: write ints only

    def walk_Num(self, n: ex.Num):
        return number_text(n.value, n.ty != INT and not self.integral)

    def walk_BoolLit(self, n: ex.BoolLit):
        return "true" if n.value else "false"

    def walk_Signal(self, n: ex.Signal):
        base = self.names.prev[n.name] if n.prev else self.names.of(n.name)
        return base if n.index is None else f"{base}[{n.index}]"

    def walk_Var(self, n: ex.Var | ex.Clock):
        return self.names.of(n.name)

    walk_Clock = walk_Var

    def walk_At(self, n: ex.At):
        if self.query:
            return f"{self.names.procs[n.automaton]}.{n.location}"
        idx = self.names.model.automaton(n.automaton).location_index(n.location)
        return f"({self.names.loc_var[n.automaton]} == {idx})"

    def walk_AutoReward(self, n: ex.AutoReward):
        return self.names.reward_var[n.automaton]

    def walk_TotalReward(self, n: ex.TotalReward):
        return self.names.total

    def walk_Unary(self, n: ex.Unary):
        return f"({n.op}{self.walk(n.arg)})"

    def walk_Binary(self, n: ex.Binary):
        if self.query and n.op == "||" and isinstance(n.left, ex.Unary) and n.left.op == "!":
            return f"({self.walk(n.left.arg)} imply {self.walk(n.right)})"  # `a => b`, desugared
        a, b = self.walk(n.left), self.walk(n.right)
        if n.op == "/" and n.left.ty == INT and n.right.ty == INT:
            a = f"(1.0 * {a})"  # movemo's / is real division; UPPAAL's int / truncates
        return f"({a} {n.op} {b})"

    def walk_Pow(self, n: ex.Pow):
        if n.exponent == 0:
            if n.ty == INT or self.integral:
                return "1" if n.ty == INT else "1.0"
            # pow(x, 0) is 1.0 for every x in libm too, and reads back as x ** 0: a literal
            # 1.0 would be folded with its neighbours on import (1.0 / 1e-9 is exactly 1e9,
            # while movemo's float64 (x ** 0) / 1e-9 is 999999999.9999999)
            return f"pow({self.walk(n.base)}, 0)"
        base = self.walk(n.base)
        acc = base
        for _ in range(n.exponent - 1):
            acc = f"({acc} * {base})"  # left to right, as movemo's float semantics
        return acc

    def walk_Ite(self, n: ex.Ite):
        return f"({self.walk(n.cond)} ? {self._as(n.then, n.ty)} : {self._as(n.other, n.ty)})"

    def _as(self, e: Expr, ty: str) -> str:
        """``e`` written as a double where the result is real (both branches of ?: agree in UPPAAL)."""
        if ty == INT or e.ty != INT or self.integral:
            return self.walk(e)
        if isinstance(e, ex.Num):
            return number_text(e.value, True)
        return f"(1.0 * {self.walk(e)})"

    def walk_Call(self, n: ex.Call):
        args = [self.walk(a) for a in n.args]
        real = n.ty != INT and not self.integral
        if n.fn == "abs":
            return f"{'fabs' if real else 'abs'}({args[0]})"
        if n.fn not in ("min", "max"):
            return f"{n.fn}({args[0]})"
        a, b = args  # binary after desugaring
        if real:
            return f"f{n.fn}({a}, {b})"
        out = f"(({b}) {'<' if n.fn == 'min' else '>'} ({a}) ? ({b}) : ({a}))"  # movemo: min(a, b) = b if b < a else a
        if len(out) > _MAX_EXPORT_CHARS:  # each nested int min/max doubles its operands (UPPAAL has no int fmin)
            raise ModelError(f"cannot export: nested integer {n.fn}(...) grows to more than "
                             f"{_MAX_EXPORT_CHARS:,} characters of UPPAAL text: {out[:60]}...")
        return out


@dataclass
class _Names:
    """UPPAAL identifiers for the model's names and the generated ones, all distinct."""

    model: Model
    taken: set[str] = field(default_factory=set)
    mapping: dict[str, str] = field(default_factory=dict)
    prev: dict[str, str] = field(default_factory=dict)
    loc_var: dict[str, str] = field(default_factory=dict)
    reward_var: dict[str, str] = field(default_factory=dict)
    procs: dict[str, str] = field(default_factory=dict)
    total: str = "reward"
    env: str = "Environment"
    notes: list[str] = field(default_factory=list)

    def fresh(self, want: str) -> str:
        name = want
        while name in self.taken or name in UPPAAL_KEYWORDS:
            name += "_"
        self.taken.add(name)
        return name

    def declare(self, name: str) -> str:
        got = self.fresh(name)
        if got != name:
            self.notes.append(f"{name} is called {got} in UPPAAL (the name is taken or reserved there)")
        self.mapping[name] = got
        return got

    def of(self, name: str) -> str:
        return self.mapping[name]


def _writers(program: StepProgram) -> dict[str, set[str]]:
    """Variable or clock -> the automata whose updates assign it (a clock may have several)."""
    out: dict[str, set[str]] = {}
    for sw in program.automata:
        for u in (u for case in sw.cases for e in case.edges for u in e.updates):
            out.setdefault(u.target, set()).add(sw.automaton)
    return out


def _depends_on(writers: dict[str, set[str]], exprs: Iterable[Expr], autos: set[str]) -> bool:
    r = reads(*exprs)
    return bool((r.locations | r.rewards) & autos) or any(writers.get(v, set()) & autos
                                                          for v in r.variables | r.clocks)


def _guards(sw: Switch) -> list[Expr]:
    return [e.guard for case in sw.cases for e in case.edges]


def _stages(program: StepProgram, writers) -> list[list[Switch]]:
    """Automata grouped into broadcast stages (see the module docstring)."""
    stages: list[list[Switch]] = []
    for sw in program.automata:
        current = {b.automaton for b in stages[-1]} if stages else set()
        if not stages or _depends_on(writers, _guards(sw), current - {sw.automaton}):
            stages.append([sw])
        else:
            stages[-1].append(sw)
    return stages


def _deferred_rewards(program: StepProgram, writers) -> set[str]:
    """Automata whose reward the environment computes after the last stage (docs/uppaal.md, "Rewards")."""
    order = [sw.automaton for sw in program.automata]
    by_auto = {r.automaton: r.by_location for r in program.rewards.items}
    deferred: set[str] = set()
    for i, name in enumerate(order):
        rewards = by_auto[name]
        if _depends_on(writers, rewards, set(order[i + 1:])) or reads(*rewards).rewards & deferred:
            deferred.add(name)
    return deferred


def _reward_by_location(sw: Switch, item: RewardOf) -> Expr:
    """One automaton's reward as one expression of its location (``A.l0 ? r0 : A.l1 ? r1 : r2``)."""
    rewards = item.by_location
    if all(r == rewards[0] for r in rewards):
        return rewards[0]
    ty = INT if all(r.ty == INT for r in rewards) else REAL
    acc = rewards[-1]
    for loc, r in reversed(list(zip(sw.locations[:-1], rewards[:-1]))):
        acc = ex.Ite(ex.At(sw.automaton, loc, ty=BOOL), r, acc, ty=ty)
    return acc


def _query_exprs(props) -> list[Expr]:
    """Every expression of the queries: φ, and ψ of ``-->`` / e of ``sup``/``inf``."""
    return [p.body for p in props] + [p.target for p in props if p.target is not None]


def _integral(model: Model, steps: dict[str, Fraction], props=()) -> bool:
    """Whether every value of the network is an integer (UPPAAL's symbolic engine has no doubles)."""
    def fractional(n: Expr) -> bool:
        return ((isinstance(n, ex.Num) and n.value.denominator != 1) or (isinstance(n, ex.Binary) and n.op == "/")
                or (isinstance(n, ex.Call) and n.fn not in ("abs", "min", "max")))

    nodes = (n for e in model.program.expressions() + _query_exprs(props) for n in ex.iter_nodes(e))
    return (all(steps[s.name].denominator == 1 and not s.lo % steps[s.name] and not s.hi % steps[s.name]
                for s in model.signals)
            and not (model.clocks and model.dt.denominator != 1) and all(v.type in (INT, BOOL) for v in model.variables)
            and all(w.denominator == 1 for _, w in model.weights) and not any(fractional(n) for n in nodes))


def _steps(model: Model, steps) -> dict[str, Fraction]:
    """Grid step per signal: ``steps`` is a number, or a mapping by name (``"*"``: the others)."""
    given = dict(steps) if isinstance(steps, Mapping) else ({} if steps is None else {"*": steps})
    default = given.pop("*", None)
    unknown = set(given) - {s.name for s in model.signals}
    if unknown:
        raise ExportError(f"--step for unknown signal(s): {', '.join(sorted(unknown))}")
    out = {}
    for s in model.signals:
        st = given.get(s.name, default)
        st = default_step(s.lo, s.hi) if st is None else Fraction(str(st)) if isinstance(st, float) else Fraction(st)
        if st <= 0:
            raise ExportError(f"the grid step of signal {s.name} must be positive, got {st}", s.pos)
        out[s.name] = st
    return out


def _grid(lo: Fraction, hi: Fraction, step: Fraction, name: str, pos) -> tuple[int, int]:
    """Select range: i * step covers [lo, hi] (clamped to it when lo or hi is off the grid)."""
    ilo, ihi = math.floor(lo / step), math.ceil(hi / step)
    if ilo > ihi:
        raise ExportError(f"no multiple of the step {step} lies in the range of signal {name} "
                          f"[{lo}, {hi}]: choose a smaller --step", pos)
    if ihi - ilo + 1 > MAX_GRID_POINTS:
        raise ExportError(f"signal {name} would have {ihi - ilo + 1} grid points with step {step}: "
                          f"choose a larger --step", pos)
    return ilo, ihi


# -- the XML ----------------------------------------------------------------------
def _label(kind: str, text: str, x: int, y: int) -> str:
    return f'<label kind="{kind}" x="{x}" y="{y}">{escape(text)}</label>'


def _template(name: str, locations: list[tuple[str, str, str]], init: str, transitions: list[dict]) -> str:
    """locations: (id, name, flag '' or 'committed'), laid out on a circle; self-loops get nails."""
    n = len(locations)
    radius = 0 if n == 1 else 120 + 40 * n
    coords = {}
    for k, (lid, _, _) in enumerate(locations):
        ang = 2 * math.pi * k / n - math.pi / 2
        coords[lid] = (round(radius * math.cos(ang)), round(radius * math.sin(ang)))
    out = [f"<template><name x=\"5\" y=\"5\">{escape(name)}</name>"]
    for lid, lname, flag in locations:
        x, y = coords[lid]
        out.append(f'<location id="{lid}" x="{x}" y="{y}"><name x="{x - 20}" y="{y - 34}">{escape(lname)}</name>')
        if flag:
            out.append(f"<{flag}/>")
        out.append("</location>")
    out.append(f'<init ref="{init}"/>')
    loops: dict[str, int] = {}
    for t in transitions:
        (x1, y1), (x2, y2) = coords[t["source"]], coords[t["target"]]
        out.append(f'<transition><source ref="{t["source"]}"/><target ref="{t["target"]}"/>')
        if t["source"] == t["target"]:
            k = loops.get(t["source"], 0)
            loops[t["source"]] = k + 1
            r = 60 + 45 * k
            ang = math.atan2(y1, x1) if (x1, y1) != (0, 0) else -math.pi / 2
            mx, my = x1 + round(r * math.cos(ang)), y1 + round(r * math.sin(ang))
            nails = [(mx + round(25 * math.sin(ang)), my - round(25 * math.cos(ang))),
                     (mx - round(25 * math.sin(ang)), my + round(25 * math.cos(ang)))]
            lx, ly = mx, my
        else:
            nails = []
            lx, ly = (x1 + x2) // 2, (y1 + y2) // 2
        dy = 0
        for kind in ("select", "guard", "synchronisation", "assignment"):
            if t.get(kind):
                out.append(_label(kind, t[kind], lx, ly + dy))
                dy += 17
        for nx, ny in nails:
            out.append(f'<nail x="{nx}" y="{ny}"/>')
        out.append("</transition>")
    out.append("</template>")
    return "\n".join(out)


def _and_not(guard: str, earlier: list[str]) -> str:
    parts = [guard] if guard != "true" else []
    parts += [f"!{g}" if g.startswith("(") else f"!({g})" for g in earlier]
    return " && ".join(parts) if parts else "true"


#: ``A<>``, ``E[]`` and ``-->`` are refused (docs/uppaal.md, "Queries"): UPPAAL's maximal paths differ.
_UNEXPORTED_QUERY = ("cannot export the query `{text}`: UPPAAL judges {kind} over maximal paths, and in the "
                     "exported network the environment may wait for ever in Start or Idle (or stop at an input "
                     "that breaks `assume`), so UPPAAL's answer would not be movemo's (over infinite step "
                     "sequences); check {kind} with movemo verify (A[], E<>, sup and inf queries export)")
EXPORTED_KINDS = ("A[]", "E<>", "sup", "inf")


def _check_query_kinds(props) -> None:
    for p in props:
        if p.kind not in EXPORTED_KINDS:
            raise ExportError(_UNEXPORTED_QUERY.format(kind=p.kind, text=p.text), p.pos)


def _combined_reward_text(printed: str, model: Model, names: _Names) -> str:
    """The environment's ``reward = ...`` right side: a bare signal is ``1 * x`` (``reward = x``
    would read back as a ``prev`` copy)."""
    if printed.split("[", 1)[0] in {names.of(sig.name) for sig in model.signals}:
        return f"1 * {printed}"
    return printed


class _Exporter(StepWalker):
    """One export, walking the model's step program (see the module docstring)."""

    def __init__(self, model: Model, props, steps):
        self.m = model
        self.program = model.program
        self.props = tuple(props)
        _check_query_kinds(self.props)
        self.names = _Names(model)
        self.steps = _steps(model, steps)
        writers = _writers(self.program)
        self.deferred = _deferred_rewards(self.program, writers)
        self.stages = _stages(self.program, writers)
        self.rewards_of = {r.automaton: r for r in self.program.rewards.items}
        everything = reads(*self.program.expressions(), *_query_exprs(self.props))
        self.prev_signals = {k.split("[")[0] for k in everything.prev_signals}
        self.loc_autos = self._used_locations()
        self._declare_names()
        self.integral = _integral(model, self.steps, self.props)
        self.num = "int" if self.integral else "double"
        self.p = _Printer(self.names, integral=self.integral)
        self.q = _Printer(self.names, query=True, integral=self.integral)
        self.channel_of = {sw.automaton: ch for stage, ch in zip(self.stages, self.channels) for sw in stage}
        self.templates: list[str] = []
        self.walk_program(self.program)

    def _used_locations(self) -> set[str]:
        """Automata whose location an expression outside queries reads (``loc_<Auto>``)."""
        prog = self.program
        exprs = [prog.combined.expr] + [r for item in prog.rewards.items for r in item.by_location]
        exprs += [_reward_by_location(prog.switch(a), self.rewards_of[a]) for a in self.deferred]
        for sw in prog.automata:
            exprs += [x for case in sw.cases for e in case.edges for x in (e.guard, *(u.expr for u in e.updates))]
        return set(reads(*exprs).locations)

    def _declare_names(self) -> None:
        nm, m = self.names, self.m
        for name in [n for n, _ in m.constants] + [s.name for s in m.signals] + [v.name for v in m.variables]:
            nm.declare(name)
        for c in m.clocks:
            nm.declare(c)
        for a in m.automata:
            nm.procs[a.name] = nm.declare(a.name) if a.name not in nm.mapping else nm.mapping[a.name]
        nm.env = nm.fresh("Environment")
        nm.total = nm.fresh("reward")
        for s in m.signals:
            if s.name in self.prev_signals:
                nm.prev[s.name] = nm.fresh(f"prev_{s.name}")
        for a in m.automata:
            nm.reward_var[a.name] = nm.fresh(reward_var(nm.procs[a.name]))  # the import looks for r_<Process>
            if a.name in self.loc_autos:
                nm.loc_var[a.name] = nm.fresh(f"loc_{a.name}")
        self.channels = [nm.fresh("event" if i == 0 else f"event{i + 1}") for i in range(len(self.stages))]
        self.selects = {el.key: nm.fresh("i_" + el.key.replace("[", "_").replace("]", "")) for el in m.signal_elements}

    # declarations
    def declarations(self) -> str:
        m, nm = self.m, self.names
        zero = number_text(Fraction(0), not self.integral)
        out = [f"// Generated by movemo from {m.source} (model {m.name}); dt = {m.dt} s per step.",
               ("// Signals are sampled by the Environment template on a grid; clocks are "
                f"{self.num}s advanced by dt per step;"),
               "// r_<Auto> is each automaton's reward, `reward` the combined one.",
               "", "// constants (inlined in the expressions below; kept for reading)"]
        out += [f"const {'int' if v.denominator == 1 else 'double'} {nm.of(name)} = "
                f"{number_text(v, v.denominator != 1)};" for name, v in m.constants]
        out += ["", "// signals (written by the Environment only)"]
        for s in m.signals:
            dims = f"[{s.shape}]" if s.shape else ""
            rng = f"[{float(s.lo):g}, {float(s.hi):g}]"
            ty = f"int[{s.lo}, {s.hi}]" if self.integral else "double"
            init = "" if s.shape else f" = {number_text(s.lo, not self.integral)}"  # in range before step 1
            out.append(f"{ty} {nm.of(s.name)}{dims}{init};  // range {rng}, grid step {self.steps[s.name]}")
            if s.name in nm.prev:
                out.append(f"{ty} {nm.prev[s.name]}{dims}{init};  // {s.name} at the previous step")
        out += ["", "// variables and clocks"]
        for v in m.variables:
            if v.type == BOOL:
                out.append(f"bool {nm.of(v.name)} = {'true' if v.init else 'false'};")
            elif v.type == INT:
                rng = "" if v.range is None else f"[{v.range[0]}, {v.range[1]}]"
                out.append(f"int{rng} {nm.of(v.name)} = {v.init};")
            else:
                rng = "" if v.range is None else f"  // range [{float(v.range[0]):g}, {float(v.range[1]):g}]"
                out.append(f"double {nm.of(v.name)} = {number_text(Fraction(v.init), True)};{rng}")
        out += [f"{self.num} {nm.of(c)} = {zero};  // movemo clock: + dt per step" for c in m.clocks]
        out += ["", "// rewards and locations"]
        for a in m.automata:
            out.append(f"{self.num} {nm.reward_var[a.name]} = {zero};")
            if a.name in nm.loc_var:
                out.append(f"int {nm.loc_var[a.name]} = {a.location_index(a.initial)};  // "
                           + ", ".join(f"{i} = {l}" for i, l in enumerate(a.location_names)))
        out += [f"{self.num} {nm.total} = {zero};", "",
                "broadcast chan " + ", ".join(self.channels) + ";  // one step (per stage)"]
        return "\n".join(out)

    # the step, walked
    def advance_clocks(self, ins: AdvanceClocks) -> None:
        dt = number_text(ins.dt, not self.integral)
        self.clock_updates = [f"{self.names.of(c)} = {self.names.of(c)} + {dt}" for c in ins.clocks]

    def switch(self, sw: Switch) -> None:
        """The automaton's template: every edge receives its stage's channel."""
        nm, p, channel = self.names, self.p, self.channel_of[sw.automaton]
        ids = {l: f"{sw.automaton}_{i}" for i, l in enumerate(sw.locations)}
        trans = []
        for case in sw.cases:
            earlier: list[str] = []
            for e in case.edges:
                g = "true" if isinstance(e.guard, ex.BoolLit) and e.guard.value else p.walk(e.guard)
                updates = [f"{nm.of(u.target)} = {p.walk(u.expr)}" for u in e.updates]
                trans.append(self._edge(sw, ids, case.location, e.target, _and_not(g, earlier), updates, channel))
                earlier.append(g)
                if g == "true":
                    break  # later edges can never be taken
            if not earlier or earlier[-1] != "true":  # the stay loop keeps the reward up to date
                trans.append(self._edge(sw, ids, case.location, case.location, _and_not("true", earlier), [], channel))
        locs = [(ids[l], l, "") for l in sw.locations]
        self.templates.append(_template(nm.procs[sw.automaton], locs, ids[sw.locations[sw.initial]], trans))

    def _edge(self, sw: Switch, ids, src: int, dst: int, guard: str, updates: list[str], channel: str) -> dict:
        nm = self.names
        if sw.automaton in nm.loc_var:
            updates = updates + [f"{nm.loc_var[sw.automaton]} = {dst}"]
        if sw.automaton not in self.deferred:  # else the environment sets it after the last stage
            reward = self.p.walk(self.rewards_of[sw.automaton].by_location[dst])
            updates = [*updates, f"{nm.reward_var[sw.automaton]} = {reward}"]
        t = {"source": ids[sw.locations[src]], "target": ids[sw.locations[dst]], "synchronisation": f"{channel}?",
             "assignment": ",\n".join(updates)}
        if guard != "true":
            t["guard"] = guard
        return t

    def rewards(self, ins: Rewards) -> None:
        """The deferred rewards, set by the environment in the model's reward order."""
        self.env_rewards = [f"{self.names.reward_var[r.automaton]} = "
                            f"{self.p.walk(_reward_by_location(self.program.switch(r.automaton), r))}"
                            for r in ins.items if r.automaton in self.deferred]

    def combined(self, ins: Combined) -> None:
        self.total_update = f"{self.names.total} = {_combined_reward_text(self.p.walk(ins.expr), self.m, self.names)}"

    # the environment
    def _sampling(self, first: bool) -> tuple[str, str]:
        m, nm = self.m, self.names
        selects, assigns = [], []
        for s in m.signals:
            step = self.steps[s.name]
            ilo, ihi = _grid(s.lo, s.hi, step, s.name, s.pos)
            for el in (el for el in m.signal_elements if el.name == s.name):
                idx = "" if el.index is None else f"[{el.index}]"
                target = nm.of(s.name) + idx
                selects.append(f"{self.selects[el.key]} : int[{ilo}, {ihi}]")
                value = f"{self.selects[el.key]} * {number_text(step, not self.integral)}"
                if s.lo % step or s.hi % step:  # the multiples of step inside the range, and both ends of it
                    value = f"fmax({number_text(s.lo, True)}, fmin({number_text(s.hi, True)}, {value}))"
                copy = [f"{nm.prev[s.name]}{idx} = {target}"] if s.name in nm.prev else []
                sample = [f"{target} = {value}"]
                assigns += sample + copy if first else copy + sample  # at the first step prev(x) == x
        return ",\n".join(selects), ",\n".join(assigns + self.clock_updates)

    def environment(self) -> str:
        locs = [("e_start", "Start", ""), ("e_idle", "Idle", ""), ("e_sampled", "Sampled", "committed")]
        trans = []
        for src, first in (("e_start", True), ("e_idle", False)):
            sel, asg = self._sampling(first)
            trans.append({"source": src, "target": "e_sampled", "select": sel, "assignment": asg})
        cur = "e_sampled"
        if self.program.assumptions:
            locs.append(("e_checked", "Checked", "committed"))
            guard = " && ".join(self.p.walk(a) for a in self.program.assumptions)
            trans.append({"source": cur, "target": "e_checked", "guard": guard})
            cur = "e_checked"
        for i, ch in enumerate(self.channels):
            nxt = f"e_stage{i + 1}"
            locs.append((nxt, f"Stage{i + 1}", "committed"))
            trans.append({"source": cur, "target": nxt, "synchronisation": f"{ch}!"})
            cur = nxt
        trans.append({"source": cur, "target": "e_idle",
                      "assignment": ",\n".join([*self.env_rewards, self.total_update])})
        return _template(self.names.env, locs, "e_start", trans)

    # queries
    def queries(self) -> list[tuple[str, str]]:
        env_idle = f"{self.names.env}.Idle"
        out = []
        for p in self.props:  # of EXPORTED_KINDS (checked when the export began)
            body = self.q.walk(p.body)
            if p.kind == "A[]":
                out.append((f"A[] {env_idle} imply {body}", p.description or p.text))
            elif p.kind == "E<>":
                out.append((f"E<> {env_idle} && {body}", p.description or p.text))
            else:  # sup, inf: over post-step states only, as movemo's (SPEC 4)
                cond = env_idle if isinstance(p.body, ex.BoolLit) and p.body.value else f"{env_idle} && {body}"
                out.append((f"{p.kind}{{{cond}}}: {self.q.walk(p.target)}", p.description or p.text))
        for inv in self.program.invariants:
            where = f"{self.names.procs[inv.automaton]}.{inv.location}"
            out.append((f"A[] ({env_idle} && {where}) imply {self.q.walk(inv.expr)}",
                        f"invariant of {inv.automaton}.{inv.location}"))
        return out

    def xml(self) -> str:
        parts = ['<?xml version="1.0" encoding="utf-8"?>', DOCTYPE, "<nta>",
                 f"<declaration>{escape(self.declarations())}</declaration>", self.environment()]
        parts += self.templates  # in model order, which is stage order
        procs = [self.names.env] + [self.names.procs[a.name] for a in self.m.automata]
        parts += [f"<system>{escape('system ' + ', '.join(procs) + ';')}</system>", "<queries>"]
        parts += [f"<query><formula>{escape(formula)}</formula><comment>{escape(comment)}</comment></query>"
                  for formula, comment in self.queries()]
        parts += ["</queries>", "</nta>"]
        return "\n".join(parts) + "\n"


def export_model(model: Model, properties: Iterable = (), steps: float | Fraction | Mapping | None = None
                 ) -> ExportResult:
    """Translate ``model`` (and its properties) to UPPAAL.

    Args:
        model: the checked model.
        properties: :class:`~movemo.lang.properties.Property` values to write as queries.
        steps: the grid step of every signal (a number), or per signal name (a mapping);
            default :func:`default_step` of each range.

    Raises:
        ExportError: something UPPAAL cannot express faithfully (with its position).
    """
    ex = _Exporter(model, properties, steps)
    xml = ex.xml()
    q = [line for formula, comment in ex.queries() for line in (f"/* {comment.replace('*/', '* /')} */", formula)]
    notes = list(ex.names.notes)
    if ex.integral:
        notes.append("every value is an integer: the network uses int only, so UPPAAL's symbolic verifier "
                     "can check the queries")
    else:
        notes.append("the network uses doubles (real constants, divisions or functions, real variables or "
                     "steps): UPPAAL simulates them, but its symbolic verifier (A[], E<>) does not support "
                     "floating point; scale the model to integers to verify it there")
    if ex.deferred:
        notes.append("the environment sets the rewards of " + ", ".join(sorted(ex.deferred)) + " after the last "
                     "stage: they read what later automata change in the step (SPEC 3.4)")
    if len(ex.stages) > 1:
        notes.append(f"{len(ex.stages)} broadcast stages (" + "; ".join(
            f"{ch}: {', '.join(sw.automaton for sw in st)}" for ch, st in zip(ex.channels, ex.stages))
            + "): guards of these automata read what earlier automata write in the same step")
    return ExportResult(xml, "\n".join(q) + ("\n" if q else ""), tuple(notes),
                        tuple(ex.steps.items()), tuple(tuple(sw.automaton for sw in st) for st in ex.stages),
                        ex.integral)
