"""Build a checked :class:`Model` piece by piece: the Python builder API.

The YAML loader uses this builder too, so a model from a file and a model from code
go through the same checks and end as the same representation.

>>> b = ModelBuilder("fig1")
>>> b.signal("x", 0, 40)
>>> b.variable("r", "real", 0)
>>> a = b.automaton("Reward", initial="s0")
>>> a.location("s0", reward="r")
>>> a.edge("s0", "s0", when="x > 20", do=["r = -1"])
>>> a.edge("s0", "s0", when="x <= 20", do=["r = 1"])
>>> b.build().automata[0].name
'Reward'
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from io import StringIO

from ruamel.yaml import YAML
from ruamel.yaml.comments import CommentedMap, CommentedSeq
from ruamel.yaml.scalarstring import DoubleQuotedScalarString as Q

from movemo.errors import ModelError, SourcePos
from movemo.lang.checker import RESERVED, Context, FunctionDef, Scope, check_expression
from movemo.lang.expr import BOOL, INT, REAL, AutoReward, Binary, Expr, Num, TotalReward, iter_nodes
from movemo.lang.model import Assignment, Automaton, Edge, Location, Model, SignalDecl, VariableDecl
from movemo.lang.parser import RawNode, parse_expression, raw_children
from movemo.limits import MAX_AUTOMATA, MAX_EDGES, MAX_LOCATIONS, MAX_MODEL_EXPR_CHARS, balanced, check_number

__all__ = ["ModelBuilder", "AutomatonBuilder", "ConstText"]

GUARD = Context("a guard")
UPDATE = Context("an update")
LOC_REWARD = Context("a location reward", rewards=True)
INVARIANT = Context("a location invariant", rewards=True)
ASSUMPTION = Context("an assumption", state=False)
COMBINED = Context("the combined reward", rewards=True)
CONSTANT = Context("a constant", state=False, signals=False, prev=False)

_ASSIGN = re.compile(r"\s*([A-Za-z_][A-Za-z_0-9]*)\s*=(?!=)(.*)$", re.S)


@dataclass(frozen=True)
class ConstText:
    """A constant given as expression text (e.g. ``"2 * limit"``), folded at build time."""

    text: str
    pos: SourcePos | None = None


def _fraction(v, pos, what) -> Fraction | ConstText:
    if isinstance(v, ConstText):
        return v
    if isinstance(v, bool):
        raise ModelError(f"{what} must be a number, got {v!r}", pos)
    if isinstance(v, Fraction):
        return check_number(v, pos, ModelError, what)
    if isinstance(v, int):
        return check_number(Fraction(v), pos, ModelError, what)
    if isinstance(v, float):
        if v != v or abs(v) == float("inf"):
            raise ModelError(f"{what} must be finite, got {v!r}", pos)
        return Fraction(repr(v))
    if isinstance(v, str):
        return ConstText(v, pos)
    raise ModelError(f"{what} must be a number, got {v!r}", pos)


@dataclass
class _Loc:
    name: str
    reward: str
    invariant: str | None
    pos: SourcePos | None
    reward_pos: SourcePos | None
    invariant_pos: SourcePos | None


@dataclass
class _Edge:
    source: str
    target: str
    when: str
    do: list
    pos: SourcePos | None
    from_pos: SourcePos | None
    to_pos: SourcePos | None
    when_pos: SourcePos | None


@dataclass
class AutomatonBuilder:
    """Collects the locations and edges of one automaton."""

    name: str
    initial: str
    pos: SourcePos | None = None
    initial_pos: SourcePos | None = None
    locations: list[_Loc] = field(default_factory=list)
    edges: list[_Edge] = field(default_factory=list)
    counts: list[int] = field(default_factory=lambda: [0, 0, 0], repr=False)  # the model's, see ModelBuilder

    def location(self, name: str, reward: str | float = "0", invariant: str | None = None, *,
                 pos=None, reward_pos=None, invariant_pos=None) -> None:
        """Add a location with its reward expression (default 0) and optional invariant."""
        if any(l.name == name for l in self.locations):
            raise ModelError(f"duplicate location {name!r} in automaton {self.name}", pos or self.pos)
        _count(self.counts, 0, MAX_LOCATIONS, "locations", pos or self.pos)
        _count_text(self.counts, (str(reward), invariant or ""), reward_pos or pos or self.pos)
        self.locations.append(_Loc(name, str(reward), invariant, pos, reward_pos or pos,
                                   invariant_pos or pos))

    def edge(self, source: str, target: str, when: str | bool = "true",
             do: Iterable[str | tuple[str, SourcePos]] = (), *, pos=None, from_pos=None,
             to_pos=None, when_pos=None) -> None:
        """Add an edge; edges leaving a location are tried in the order they are added."""
        if isinstance(when, bool):
            when = "true" if when else "false"
        _count(self.counts, 1, MAX_EDGES, "edges", pos or self.pos)
        items = [d if isinstance(d, tuple) else (d, pos) for d in ([do] if isinstance(do, str) else do)]
        _count_text(self.counts, [str(when)] + [str(t) for t, _ in items], when_pos or pos or self.pos)
        self.edges.append(_Edge(source, target, str(when), items, pos, from_pos or pos,
                                to_pos or pos, when_pos or pos))


class ModelBuilder:
    """Builds a :class:`Model`; :meth:`build` runs every check of the language."""

    def __init__(self, name: str = "model", dt: float | Fraction = 1, *, source: str = "<builder>",
                 description: str = ""):
        self.name = name
        self.source = source
        self.description = description
        self.dt: Fraction | ConstText = _fraction(dt, None, "dt")
        self.dt_pos: SourcePos | None = None
        self.constants: list[tuple[str, Fraction | ConstText, SourcePos | None]] = []
        self.signals: list[tuple] = []
        self.variables: list[tuple] = []
        self.clocks: list[tuple[str, SourcePos | None]] = []
        self.functions: list[tuple] = []
        self.assumptions: list[tuple[str, SourcePos | None]] = []
        self.automata: list[AutomatonBuilder] = []
        self.reward_spec: tuple = ("sum",)
        self._names: dict[str, SourcePos | None] = {}
        # locations, edges and expression characters of the whole model, counted as they are
        # added, before anything is parsed (limits.MAX_LOCATIONS, MAX_EDGES, MAX_MODEL_EXPR_CHARS)
        self._counts = [0, 0, 0]

    # -- declarations ---------------------------------------------------------------
    def _declare(self, name: str, kind: str, pos: SourcePos | None) -> None:
        if not re.fullmatch(r"[A-Za-z_][A-Za-z_0-9]*", name):
            raise ModelError(f"{kind} name must be an identifier, got {name!r}", pos)
        if name in RESERVED:
            raise ModelError(f"{name!r} is a reserved word and cannot name a {kind}", pos)
        if name.startswith("__"):
            raise ModelError(f"names starting with '__' are not allowed: {name!r}", pos)
        if name in self._names:
            first = self._names[name]
            raise ModelError(f"duplicate name {name!r}" + (f" (first declared at {first})" if first else ""), pos)
        self._names[name] = pos

    def set_dt(self, dt, pos: SourcePos | None = None) -> None:
        self.dt, self.dt_pos = _fraction(dt, pos, "dt"), pos

    def constant(self, name: str, value, pos: SourcePos | None = None) -> None:
        self._declare(name, "constant", pos)
        self.constants.append((name, _fraction(value, pos, f"constant {name}"), pos))

    def signal(self, name: str, lo, hi, shape: int = 0, pos: SourcePos | None = None,
               range_pos: SourcePos | None = None, typical=None, typical_pos: SourcePos | None = None) -> None:
        """Declare a signal with closed range [lo, hi]; ``shape > 0`` makes it a vector.

        ``typical``: a value the environment typically reports (a number, or one per
        element of a vector); counterexamples prefer it where the signal is free.
        """
        self._declare(name, "signal", pos)
        if typical is not None:
            values = typical if isinstance(typical, (list, tuple)) else [typical]
            if shape and len(values) == 1:
                values = values * shape
            if len(values) != max(shape, 1):
                raise ModelError(f"typical of signal {name} needs {max(shape, 1)} values, got {len(values)}",
                                 typical_pos or pos)
            typical = (tuple(_fraction(v, typical_pos or pos, f"typical value of {name}") for v in values),
                       typical_pos or pos)
        self.signals.append((name, _fraction(lo, range_pos or pos, "range"),
                             _fraction(hi, range_pos or pos, "range"), shape, pos, range_pos or pos, typical))

    def variable(self, name: str, type: str = "real", init=0, range=None, pos=None, init_pos=None) -> None:
        self._declare(name, "variable", pos)
        if type not in ("real", "int", "bool"):
            raise ModelError(f"type of variable {name} must be real, int or bool", pos)
        if type != "bool":
            init = _fraction(init, init_pos or pos, f"init of {name}")
        rng = None if range is None else tuple(_fraction(v, pos, f"range of {name}") for v in range)
        self.variables.append((name, type, init, rng, pos, init_pos or pos))

    def clock(self, name: str, pos: SourcePos | None = None) -> None:
        self._declare(name, "clock", pos)
        self.clocks.append((name, pos))

    def function(self, name: str, params: tuple[str, ...], body: str, pos=None, body_pos=None) -> None:
        """A named expression with parameters (a macro: inlined, no recursion)."""
        self._declare(name, "function", pos)
        if len(set(params)) != len(params):
            raise ModelError(f"duplicate parameter in function {name}", pos)
        _count_text(self._counts, (str(body),), body_pos or pos)
        self.functions.append((name, tuple(params), str(body), pos, body_pos or pos))

    def assume(self, text: str, pos: SourcePos | None = None) -> None:
        _count_text(self._counts, (str(text),), pos)
        self.assumptions.append((str(text), pos))

    def automaton(self, name: str, initial: str, pos=None, initial_pos=None) -> AutomatonBuilder:
        if len(self.automata) >= MAX_AUTOMATA:
            raise ModelError(f"too many automata (at most {MAX_AUTOMATA:,})", pos)
        self._declare(name, "automaton", pos)
        a = AutomatonBuilder(name, initial, pos, initial_pos or pos, counts=self._counts)
        self.automata.append(a)
        return a

    def reward_sum(self) -> None:
        self.reward_spec = ("sum",)

    def reward_weights(self, weights: dict, positions: dict | None = None) -> None:
        self.reward_spec = ("weights", dict(weights), positions or {})

    def reward_expression(self, text: str, pos: SourcePos | None = None) -> None:
        self.reward_spec = ("expression", str(text), pos)

    # -- writing --------------------------------------------------------------------
    def yaml_text(self, comment: str = "") -> str:
        """What was declared, as the YAML text of a movemo model file (``comment`` heads it).

        Expressions are written as they were given (so text from :func:`movemo.lang.expr.to_text`
        reads back as the same trees); numbers exactly (a rational as ``p / q``). A loader's
        ``simulator:`` section is no part of the builder, so it is not written."""
        doc = CommentedMap([("movemo", 1), ("name", self.name), ("description", self.description),
                            ("dt", _yaml_number(self.dt))])
        if self.constants:
            doc["constants"] = CommentedMap((n, _yaml_number(v)) for n, v, _ in self.constants)
        doc["signals"] = CommentedMap((n, _signal_doc(lo, hi, shape, typical)) for n, lo, hi, shape, *_, typical
                                      in self.signals)
        variables = CommentedMap((n, _flow_map(type=ty, init=init if isinstance(init, bool) else _yaml_number(init)))
                                 for n, ty, init, *_ in self.variables)
        for n, _ty, _init, rng, *_ in self.variables:
            if rng is not None:
                variables[n]["range"] = _flow([_yaml_number(rng[0]), _yaml_number(rng[1])])
        sections = {"assume": CommentedSeq(Q(t) for t, _ in self.assumptions), "variables": variables,
                    "clocks": _flow([c for c, _ in self.clocks]),
                    "functions": CommentedMap((f"{n}({', '.join(ps)})" if ps else n, Q(body))
                                              for n, ps, body, *_ in self.functions)}
        doc.update((k, v) for k, v in sections.items() if v)
        doc["automata"] = CommentedMap((a.name, _automaton_doc(a)) for a in self.automata)
        kind, *spec = self.reward_spec
        doc["reward"] = "sum" if kind == "sum" else Q(spec[0]) if kind == "expression" else CommentedMap(
            weights=CommentedMap((k, _yaml_number(_fraction(w, None, "weight"))) for k, w in spec[0].items()))
        if comment:
            doc.yaml_set_start_comment(comment)
        out = StringIO()
        y = YAML()
        y.width = 4096
        y.indent(mapping=2, sequence=4, offset=2)
        y.dump(doc, out)
        return out.getvalue()

    # -- building -------------------------------------------------------------------
    def _parse(self, text: str, pos: SourcePos | None) -> RawNode:
        return parse_expression(text, pos or SourcePos(self.source), ModelError)

    def _const(self, v, scope: Scope, what: str, pos) -> Fraction:
        if not isinstance(v, ConstText):
            return check_number(v, pos, ModelError, what)
        e = check_expression(self._parse(v.text, v.pos or pos), scope, CONSTANT, "num")
        if not isinstance(e, Num):
            raise ModelError(f"{what} must be a constant expression, got {v.text!r}", v.pos or pos)
        return e.value

    def build(self) -> Model:
        scope = Scope()
        for name, value, pos in self.constants:
            v = self._const(value, scope, f"constant {name}", pos)
            scope.constants[name] = v
            scope.constant_types[name] = INT if v.denominator == 1 else REAL
        dt = self._const(self.dt, scope, "dt", self.dt_pos)
        if dt <= 0:
            raise ModelError(f"dt must be positive, got {dt}", self.dt_pos or SourcePos(self.source))
        signals = self._build_signals(scope)
        declared = self._build_variables(scope)
        for name, _pos in self.clocks:
            scope.clocks.add(name)
        for a in self.automata:
            scope.automata[a.name] = tuple(l.name for l in a.locations)
        self._build_functions(scope)
        assumptions = tuple(check_expression(self._parse(t, p), scope, ASSUMPTION, "bool")
                            for t, p in self.assumptions)
        writers: dict[str, tuple[str, SourcePos | None]] = {}
        automata = tuple(self._build_automaton(a, scope, writers) for a in self.automata)
        variables = tuple(VariableDecl(v.name, v.type, v.init, v.range, writers.get(v.name, (None,))[0], v.pos)
                          for v in declared)
        reward, kind, weights = self._build_reward(scope, automata)
        order = _reward_order(automata)
        return Model(name=self.name, dt=dt, constants=tuple(scope.constants.items()), signals=signals,
                     assumptions=assumptions, variables=variables, clocks=tuple(c for c, _ in self.clocks),
                     automata=automata, reward=reward, reward_kind=kind, weights=weights,
                     reward_order=order, assumption_texts=tuple(t for t, _ in self.assumptions),
                     functions=tuple((n, p, b) for n, p, b, _, _ in self.functions),
                     source=self.source, description=self.description)

    def _build_signals(self, scope: Scope) -> tuple[SignalDecl, ...]:
        out = []
        for name, lo, hi, shape, pos, rpos, typical in self.signals:
            lo = self._const(lo, scope, f"range of {name}", rpos)
            hi = self._const(hi, scope, f"range of {name}", rpos)
            if lo > hi:
                raise ModelError(f"range of signal {name} is empty: lo {_show(lo)} > hi {_show(hi)}", rpos)
            values = None
            if typical is not None:
                raw, tpos = typical
                values = tuple(self._const(v, scope, f"typical value of {name}", tpos) for v in raw)
                for v in values:
                    if not lo <= v <= hi:
                        raise ModelError(f"typical value {_show(v)} of signal {name} is outside its range "
                                         f"[{_show(lo)}, {_show(hi)}]", tpos)
            scope.signals[name] = (shape, lo, hi)
            out.append(SignalDecl(name, lo, hi, shape, pos, values))
        return tuple(out)

    def _build_variables(self, scope: Scope) -> list[VariableDecl]:
        out = []
        for name, ty, init, rng, pos, ipos in self.variables:
            if ty != "bool":
                init = self._const(init, scope, f"init of {name}", ipos)
                if ty == "int" and init.denominator != 1:
                    raise ModelError(f"init of int variable {name} must be an integer, got {_show(init)}", ipos)
            if rng is not None:
                lo, hi = (self._const(v, scope, f"range of {name}", pos) for v in rng)
                if lo > hi:
                    raise ModelError(f"range of variable {name} is empty: lo {_show(lo)} > hi {_show(hi)}", pos)
                if not lo <= init <= hi:
                    raise ModelError(f"init {_show(init)} of variable {name} is outside its range "
                                     f"[{_show(lo)}, {_show(hi)}]", ipos)
                rng = (lo, hi)
            scope.variables[name] = ty
            out.append(VariableDecl(name, ty, init, rng, None, pos))
        return out

    def _build_functions(self, scope: Scope) -> None:
        for name, params, body, pos, bpos in self.functions:
            for p in params:
                if p in RESERVED:
                    raise ModelError(f"parameter {p!r} of function {name} is a reserved word", pos)
            scope.functions[name] = FunctionDef(name, params, self._parse(body, bpos), body, bpos)
        _check_recursion(scope.functions)
        # Errors surface even in functions nobody calls: bodies without parameters are
        # checked whole, the others for unknown names (types depend on the call).
        for f in scope.functions.values():
            if not f.params:
                check_expression(RawNode("name", (f.name,), f.pos), scope, Context(f"function {f.name}", rewards=True))
            else:
                _check_names(f, scope)

    def _build_automaton(self, a: AutomatonBuilder, scope: Scope, writers) -> Automaton:
        names = [l.name for l in a.locations]
        if not names:
            raise ModelError(f"automaton {a.name} has no locations", a.pos)
        if a.initial not in names:
            raise ModelError(f"initial location {a.initial!r} of automaton {a.name} is not one of its "
                             f"locations ({', '.join(names)})", a.initial_pos)
        locs = []
        for l in a.locations:
            reward = check_expression(self._parse(l.reward, l.reward_pos), scope, LOC_REWARD, "num")
            inv = None
            if l.invariant is not None:
                inv = check_expression(self._parse(l.invariant, l.invariant_pos), scope, INVARIANT, "bool")
            locs.append(Location(l.name, reward, inv, l.reward, l.invariant, l.pos))
        edges = []
        for i, e in enumerate(a.edges):
            for end, p in ((e.source, e.from_pos), (e.target, e.to_pos)):
                if end not in names:
                    raise ModelError(f"automaton {a.name} has no location {end!r} (locations: {', '.join(names)})", p)
            guard = check_expression(self._parse(e.when, e.when_pos), scope, GUARD, "bool")
            updates = tuple(self._assignment(text, pos, scope, a.name, writers) for text, pos in e.do)
            edges.append(Edge(a.name, i, e.source, e.target, guard, updates, e.when, e.pos))
        return Automaton(a.name, a.initial, tuple(locs), tuple(edges), a.pos)

    def _assignment(self, text: str, pos, scope: Scope, auto: str, writers) -> Assignment:
        m = _ASSIGN.match(text)
        if not m:
            raise ModelError(f"an update must be `name = expression`, got {text!r}", pos)
        target, rhs = m.group(1), m.group(2)
        lead = len(rhs) - len(rhs.lstrip())
        rhs_pos = (pos or SourcePos(self.source)).shifted(0, m.start(2) + lead)
        if target in scope.signals:
            raise ModelError(f"cannot assign to signal {target}: signals come from the environment", pos)
        if target in scope.constants:
            raise ModelError(f"cannot assign to constant {target}", pos)
        if target not in scope.variables and target not in scope.clocks:
            raise ModelError(f"cannot assign to {target!r}: not a declared variable or clock", pos)
        if target in scope.variables:
            first = writers.setdefault(target, (auto, pos))
            if first[0] != auto:
                raise ModelError(f"variable {target} is assigned by automaton {auto} and by automaton "
                                 f"{first[0]} (at {first[1]}); a variable may be written by one automaton only", pos)
        e = check_expression(self._parse(rhs.lstrip(), rhs_pos), scope, UPDATE)
        want = scope.variables.get(target, REAL)
        if want == BOOL and e.ty != BOOL:
            raise ModelError(f"bool variable {target} cannot be assigned a {e.ty}", rhs_pos)
        if want != BOOL and e.ty == BOOL:
            raise ModelError(f"{want} {target} cannot be assigned a bool", rhs_pos)
        if want == INT and e.ty != INT:
            raise ModelError(f"int variable {target} cannot be assigned a real expression", rhs_pos)
        return Assignment(target, e, text.strip(), pos)

    def _build_reward(self, scope: Scope, automata) -> tuple[Expr, str, tuple]:
        kind = self.reward_spec[0]
        if kind == "sum":
            terms = [AutoReward(a.name, ty=REAL) for a in automata]
            return _sum(terms), "sum", tuple((a.name, Fraction(1)) for a in automata)
        if kind == "weights":
            weights, positions = self.reward_spec[1], self.reward_spec[2]
            out = []
            for name, w in weights.items():
                if name not in scope.automata:
                    raise ModelError(f"weight for unknown automaton {name!r}", positions.get(name))
                wpos = positions.get(name)
                out.append((name, self._const(_fraction(w, wpos, "weight"), scope, "weight", wpos)))
            weighted = [Binary("*", Num(w, ty=REAL), AutoReward(n, ty=REAL), ty=REAL) for n, w in out]
            return _sum(weighted), "weights", tuple(out)
        _, text, pos = self.reward_spec
        e = check_expression(self._parse(text, pos), scope, COMBINED, "num")
        if any(isinstance(n, TotalReward) for n in iter_nodes(e)):
            raise ModelError("the combined reward cannot refer to itself (`reward`)", pos)
        return e, "expression", ()


_BUILTINS = frozenset({"prev", "ite", "sum", "abs", "min", "max", "clamp", "cos", "sin", "tanh", "sqrt", "exp"})


def _check_names(f: FunctionDef, scope: Scope) -> None:
    known = (set(f.params) | set(scope.constants) | set(scope.signals) | set(scope.variables)
             | scope.clocks | set(scope.functions) | {"reward"})
    stack = [f.body]
    while stack:
        n = stack.pop()
        if n.kind == "name" and n.args[0] not in known:
            raise ModelError(f"unknown name {n.args[0]!r} in function {f.name}", n.pos)
        if n.kind == "call" and n.args[0] not in _BUILTINS and n.args[0] not in scope.functions:
            raise ModelError(f"unknown function {n.args[0]!r} in function {f.name}", n.pos)
        if n.kind == "dotted" and n.args[0] not in scope.automata:
            raise ModelError(f"{n.args[0]!r} is not an automaton (attribute access is not part of the language)", n.pos)
        stack.extend(raw_children(n))


def _sum(terms: Sequence[Expr]) -> Expr:
    """The combined reward's sum, balanced (limits.balanced): 1,000 automata give a
    37-deep tree, which every walker (Z3 encoder, monitor compilers) can recurse into."""
    if not terms:
        return Num(Fraction(0), ty=REAL)
    return balanced(terms, lambda a, b: Binary("+", a, b, ty=REAL))


def _count(counts: list[int], i: int, limit: int, what: str, pos) -> None:
    counts[i] += 1
    if counts[i] > limit:
        raise ModelError(f"too many {what} in the model (at most {limit:,})", pos)


def _count_text(counts: list[int], texts, pos) -> None:
    """All expressions together are bounded, before any is parsed: YAML aliases can
    repeat one long expression in thousands of edges of a small file."""
    counts[2] += sum(len(t) for t in texts)
    if counts[2] > MAX_MODEL_EXPR_CHARS:
        raise ModelError(f"the model's expressions are too long together (more than {MAX_MODEL_EXPR_CHARS:,} "
                         "characters; YAML aliases repeat their text)", pos)


def _show(v: Fraction) -> str:
    return str(v.numerator) if v.denominator == 1 else repr(float(v))


def _check_recursion(functions: dict[str, FunctionDef]) -> None:
    def calls(node: RawNode) -> set[str]:
        out, stack = set(), [node]
        while stack:
            n = stack.pop()
            if n.kind in ("call", "name") and n.args[0] in functions:
                out.add(n.args[0])
            stack.extend(raw_children(n))
        return out

    graph = {name: calls(f.body) for name, f in functions.items()}
    state: dict[str, int] = {}

    def visit(name: str, path: list[str]) -> None:
        state[name] = 1
        for callee in sorted(graph[name]):
            if state.get(callee) == 1:
                chain = " -> ".join(path[path.index(callee):] + [callee]) if callee in path else f"{name} -> {callee}"
                raise ModelError(f"recursive function: {chain}", functions[name].pos)
            if callee not in state:
                visit(callee, path + [callee])
        state[name] = 2

    for name in functions:
        if name not in state:
            visit(name, [name])


def _reward_order(automata: tuple[Automaton, ...]) -> tuple[str, ...]:
    """Automata ordered so that every ``Auto.reward`` a location reward uses comes first."""
    deps: dict[str, set[str]] = {a.name: set() for a in automata}
    for a in automata:
        for l in a.locations:
            for n in iter_nodes(l.reward):
                if isinstance(n, AutoReward):
                    deps[a.name].add(n.automaton)
                if isinstance(n, TotalReward):
                    raise ModelError(f"the reward of {a.name}.{l.name} cannot use the combined reward `reward`", l.pos)
    order, state = [], {}

    def visit(name, path):
        state[name] = 1
        for d in sorted(deps[name]):
            if state.get(d) == 1:
                raise ModelError("rewards depend on each other in a cycle: " + " -> ".join(path + [d]),
                                 next(x.pos for x in automata if x.name == name))
            if d not in state:
                visit(d, path + [d])
        state[name] = 2
        order.append(name)

    for a in automata:
        if a.name not in state:
            visit(a.name, [a.name])
    return tuple(order)


def _automaton_doc(a: AutomatonBuilder) -> CommentedMap:
    locations, edges = CommentedMap(), CommentedSeq()
    for l in a.locations:
        locations[l.name] = CommentedMap(reward=Q(l.reward))
        if l.invariant is not None:
            locations[l.name]["invariant"] = Q(l.invariant)
    for e in a.edges:
        edges.append(CommentedMap({"from": e.source, "to": e.target}))
        if e.when != "true":
            edges[-1]["when"] = Q(e.when)
        if e.do:
            edges[-1]["do"] = CommentedSeq(Q(t) for t, _ in e.do)
    return CommentedMap(initial=a.initial, locations=locations, edges=edges)


def _signal_doc(lo, hi, shape: int, typical) -> CommentedSeq | CommentedMap:
    rng = _flow([_yaml_number(lo), _yaml_number(hi)])
    if not shape and typical is None:
        return rng
    spec = _flow_map(shape=int(shape), range=rng) if shape else _flow_map(range=rng)
    if typical is not None:
        values = [_yaml_number(v) for v in typical[0]]
        spec["typical"] = _flow(values) if shape else values[0]
    return spec


def _yaml_number(v: Fraction | ConstText) -> int | float | str:
    """``v`` as YAML that the loader reads back exactly: an int, a float that is ``v``, else ``p / q``."""
    if isinstance(v, ConstText):
        return v.text
    if v.denominator == 1:
        return int(v)
    f = float(v)
    return f if Fraction(repr(f)) == v else f"{v.numerator} / {v.denominator}"


def _flow(items) -> CommentedSeq:
    s = CommentedSeq(items)
    s.fa.set_flow_style()
    return s


def _flow_map(**kw) -> CommentedMap:
    m = CommentedMap(kw)
    m.fa.set_flow_style()
    return m
