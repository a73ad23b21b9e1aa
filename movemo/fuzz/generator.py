"""Random reward models over the whole language (SPEC sections 1, 2 and 4), with queries.

One generator, two sources of choices: :class:`RandomChooser` (a seeded
``random.Random``, for long runs) and :class:`DrawChooser` (hypothesis' ``draw``, so
pytest shrinks failures); :func:`model_specs` is the hypothesis strategy. Every
choice goes through a :class:`Chooser`, whose smallest answer (``integer`` gives
``lo``, ``choice`` the first item, ``chance`` False) is the simplest model, so
hypothesis shrinks towards small models.

A model is first a :class:`ModelSpec` (plain data: texts and small expression trees,
:class:`G`) rendered to YAML and a property file; the harness loads that text like a
user's file, so the loader and the checker are tested too, and the greedy shrinker of
:mod:`movemo.fuzz.harness` edits the spec (drop an automaton, an edge, a query;
replace a sub-expression by a child or a literal). The generator aims at models that
``movemo check`` accepts, but it does not promise it: what ``check`` rejects is
counted (the rejection rate) and must be a located error, never a traceback.

What it covers: every operator and built-in (``abs min max clamp ite ?: ** prev sum
cos sin tanh sqrt exp``, ``sum/min/max`` over slices), functions with and without
parameters, clocks (reset, scaled), int/real/bool variables with and without ranges,
scalar and vector signals with ``typical`` values, ``assume`` with ``prev``, location
invariants, every ``reward:`` form (sum, weights that may leave automata out, an
expression over ``Auto.reward``), constants with awkward decimals (``0.1``, ``1/3``
written as an expression, ``1e-9`` offsets, more digits than a float64 holds), tiny,
huge, negative and degenerate signal ranges, up to many automata, divisions that can
and cannot reach zero, and ``A[]`` / ``E<>`` queries aimed at range ends and guard
constants.
"""

from __future__ import annotations

import json
import random
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from fractions import Fraction
from typing import Any, Protocol

__all__ = ["G", "Chooser", "RandomChooser", "DrawChooser", "GenConfig", "SignalSpec", "VariableSpec",
           "LocationSpec", "EdgeSpec", "AutomatonSpec", "ModelSpec", "generate_model", "model_specs",
           "CI_CONFIG", "LONG_CONFIG"]

BOOL, INT, REAL = "bool", "int", "real"


# ---------------------------------------------------------------- choices
class Chooser(Protocol):
    """Where every random decision comes from (smallest answer = simplest model)."""

    def integer(self, lo: int, hi: int) -> int: ...

    def choice(self, items: Sequence[Any]) -> Any: ...

    def chance(self, p: float) -> bool: ...


class RandomChooser:
    """Choices from a seeded ``random.Random`` (reproducible long runs)."""

    def __init__(self, seed: int | random.Random):
        self.rng = seed if isinstance(seed, random.Random) else random.Random(seed)

    def integer(self, lo: int, hi: int) -> int:
        return self.rng.randint(lo, hi)

    def choice(self, items: Sequence[Any]) -> Any:
        return items[self.rng.randrange(len(items))]

    def chance(self, p: float) -> bool:
        return self.rng.random() < p


class DrawChooser:
    """Choices drawn by hypothesis (so that failing models shrink)."""

    def __init__(self, draw: Callable):
        from hypothesis import strategies as st

        self.draw, self.st = draw, st

    def integer(self, lo: int, hi: int) -> int:
        return self.draw(self.st.integers(lo, hi))

    def choice(self, items: Sequence[Any]) -> Any:
        return items[self.draw(self.st.integers(0, len(items) - 1))]

    def chance(self, p: float) -> bool:
        # 0 (what hypothesis shrinks to) means "no": features disappear when shrinking
        return self.draw(self.st.integers(0, 999)) >= round(1000 * (1 - p))


# ---------------------------------------------------------------- expressions
@dataclass(frozen=True)
class G:
    """A generated expression: ``form`` is a format string over the children's texts.

    Compound forms parenthesise themselves, so a child can replace its parent (the
    shrinker's main move) and the text stays well formed.
    """

    ty: str
    form: str
    kids: tuple[G, ...] = ()

    def text(self) -> str:
        return self.form.format(*(k.text() for k in self.kids)) if self.kids else self.form

    def size(self) -> int:
        return 1 + sum(k.size() for k in self.kids)


def leaf(ty: str, text: str) -> G:
    return G(ty, text)


def node(ty: str, form: str, *kids: G) -> G:
    return G(ty, form, tuple(kids))


#: literals inside expressions: awkward decimals, long decimals (more digits than a
#: float64 holds), tiny offsets, forms the grammar allows (``.5``, ``7.``, ``2.5e1``)
REAL_LITERALS = ("0", "1", "0.5", "2", "0.1", "0.2", "0.3", "3", "10", "0.45", "1e-9", "1e-3", "2.5e1",
                 ".5", "7.", "0.33333333333333333333", "0.44999999999999999999", "0.09999999999999999999",
                 "1000000", "1e6", "123.456", "0.30000000000000004", "0.1000000000000000055511151231257827")
INT_LITERALS = ("0", "1", "2", "3", "5", "10", "100")
#: YAML values of constants: numbers as YAML reads them, and quoted constant expressions
CONSTANT_VALUES = ("1", "0.1", "0.45", "1e-9", "0.44999999999999999999", "0.1000000000000000000001", "-2.5",
                   "1e6", '"1/3"', '"0.1 + 1e-9"', "3", "0.33333333333333333333", "-0.000001", "12345.6789",
                   '"2/7"', "0", "-7")
#: signal ranges [lo, hi] as YAML values: usual, tiny, huge, negative, degenerate, awkward
RANGES = (("0", "40"), ("-1", "1"), ("0", "1"), ("-3", "3"), ("0", "200"),
          ("0", "1e-6"), ("1e-9", "2e-9"),
          ("-1e9", "1e9"), ("0", "1e12"),
          ("-5", "-1"), ("-100", "-0.5"),
          ("2", "2"), ("0", "0"), ("0.1", "0.1"),
          ("0.1", "0.3"), ("0", "0.45"), ("-0.44999999999999999999", "0.45"), ('"-1/3"', '"1/3"'),
          ("0", "0.30000000000000004"))
#: the racetrack simulator's scalar quantities with plausible ranges (docs/replay.md)
TORCS_SCALARS = (("trackPos", ("-1", "1")), ("speedX", ("0", "200")), ("angle", ("-3.14", "3.14")),
                 ("damage", ("0", "10000")))
DTS = (None, "0.2", "0.1", '"1/3"', "0.05", "1", "2")
WEIGHTS = ("1", "0.5", "-2", "0.1", "0", "3", '"1/3"', "0.44999999999999999999")
QUERY_NUMBERS = ("0", "1", "-1", "2", "10", "0.5", "100", "-0.1", "1e-9", "0.45", "0.44999999999999999999",
                 "-10", "1000", "0.3")


def yaml_fraction(text: str) -> Fraction:
    """The exact value SPEC gives a generated YAML number or quoted ``p/q`` text."""
    t = text.strip('"')
    if "/" in t:
        p, q = t.split("/")
        return Fraction(p.strip()) / Fraction(q.strip())
    if "+" in t[1:]:
        a, b = t.split("+")
        return Fraction(a.strip()) + Fraction(b.strip())
    return Fraction(t)


def fraction_text(v: Fraction) -> str:
    """Expression text of an exact rational (a short decimal, or ``(p/q)``)."""
    if v.denominator == 1:
        s = str(v.numerator)
    else:
        d = v.denominator
        while d % 2 == 0:
            d //= 2
        while d % 5 == 0:
            d //= 5
        s = None
        if d == 1 and len(str(v.denominator)) < 25:
            from decimal import Decimal, getcontext

            getcontext().prec = 60
            s = format(Decimal(v.numerator) / Decimal(v.denominator), "f")
        if s is None or len(s) > 40:
            s = f"({v.numerator}/{v.denominator})"
    assert s is not None
    return f"({s})" if s.startswith("-") else s


@dataclass(frozen=True)
class GenConfig:
    """Sizes of generated models."""

    max_automata: int = 3
    max_locations: int = 3
    max_edges: int = 5
    max_depth: int = 3
    max_queries: int = 4
    many_automata: float = 0.0      # chance of 4..max_many automata
    max_many: int = 8
    other_queries: float = 0.0      # chance of A<>, E[], -->, sup, inf instead of A[] / E<>


CI_CONFIG = GenConfig()
LONG_CONFIG = GenConfig(max_automata=4, max_locations=4, max_edges=7, max_depth=4, max_queries=5,
                        many_automata=0.05, max_many=10, other_queries=0.15)


# ---------------------------------------------------------------- the model description
@dataclass(frozen=True)
class SignalSpec:
    name: str
    lo: str            # YAML value texts
    hi: str
    shape: int = 0
    typical: tuple[str, ...] | None = None

    @property
    def bounds(self) -> tuple[Fraction, Fraction]:
        return yaml_fraction(self.lo), yaml_fraction(self.hi)


@dataclass(frozen=True)
class VariableSpec:
    name: str
    type: str
    init: str
    range: tuple[str, str] | None = None
    owner: int = 0     # the automaton that may assign it


@dataclass(frozen=True)
class LocationSpec:
    name: str
    reward: G | None
    invariant: G | None = None


@dataclass(frozen=True)
class EdgeSpec:
    source: str
    target: str
    when: G | None
    do: tuple[tuple[str, G], ...] = ()


@dataclass(frozen=True)
class AutomatonSpec:
    name: str
    initial: str
    locations: tuple[LocationSpec, ...]
    edges: tuple[EdgeSpec, ...] = ()


@dataclass(frozen=True)
class QuerySpec:
    kind: str          # "A[]" | "E<>" | "A<>" | "E[]" | "-->" | "sup" | "inf"
    body: G            # φ (for sup/inf: the condition, None-like ``true`` when absent)
    target: G | None = None   # ψ of φ --> ψ; e of sup/inf

    def text(self) -> str:
        if self.kind in ("-->", "sup", "inf"):
            assert self.target is not None, self.kind
        if self.kind == "-->" and self.target is not None:
            return f"{self.body.text()} --> {self.target.text()}"
        if self.kind in ("sup", "inf") and self.target is not None:
            cond = "" if self.body.text() == "true" else f"{{{self.body.text()}}}"
            return f"{self.kind}{cond}: {self.target.text()}"
        return f"{self.kind} {self.body.text()}"


def _section(out: list[str], key: str, lines: list[str]) -> None:
    """A block of the model file (``key:`` and its indented lines), left out when empty."""
    if lines:
        out.append(f"{key}:")
        out += lines


@dataclass(frozen=True)
class ModelSpec:
    """A generated model and its queries, as plain data (renders to YAML and a .q file)."""

    name: str
    dt: str | None
    constants: tuple[tuple[str, str], ...]
    signals: tuple[SignalSpec, ...]
    assume: tuple[G, ...]
    variables: tuple[VariableSpec, ...]
    clocks: tuple[str, ...]
    functions: tuple[tuple[str, G], ...]          # (head "f" or "g(a, b)", body)
    automata: tuple[AutomatonSpec, ...]
    reward: tuple                                 # ("sum",) | ("weights", ((A, w), ...)) | ("expr", G)
    queries: tuple[QuerySpec, ...] = ()
    seed: Any = field(default=None, compare=False)

    def yaml(self) -> str:
        """The model file's text (expressions as JSON strings, valid YAML double quotes)."""
        q = json.dumps
        out = ["movemo: 1", f"name: {self.name}"]
        if self.dt is not None:
            out.append(f"dt: {self.dt}")
        _section(out, "constants", [f"  {n}: {v}" for n, v in self.constants])
        out.append("signals:")
        for s in self.signals:
            if s.shape or s.typical is not None:
                parts = [f"range: [{s.lo}, {s.hi}]"]
                if s.shape:
                    parts.insert(0, f"shape: {s.shape}")
                if s.typical is not None:
                    parts.append("typical: " + (f"[{', '.join(s.typical)}]" if s.shape else s.typical[0]))
                out.append(f"  {s.name}: {{{', '.join(parts)}}}")
            else:
                out.append(f"  {s.name}: [{s.lo}, {s.hi}]")
        _section(out, "assume", [f"  - {q(a.text())}" for a in self.assume])
        if self.variables:
            out.append("variables:")
            for v in self.variables:
                rng = f", range: [{v.range[0]}, {v.range[1]}]" if v.range else ""
                out.append(f"  {v.name}: {{type: {v.type}, init: {v.init}{rng}}}")
        if self.clocks:
            out.append(f"clocks: [{', '.join(self.clocks)}]")
        _section(out, "functions", [f"  {q(h)}: {q(b.text())}" for h, b in self.functions])
        out.append("automata:")
        for a in self.automata:
            out += [f"  {a.name}:", f"    initial: {a.initial}", "    locations:"]
            for l in a.locations:
                if l.invariant is not None:
                    r = f"reward: {q(l.reward.text())}, " if l.reward is not None else ""
                    out.append(f"      {l.name}: {{{r}invariant: {q(l.invariant.text())}}}")
                elif l.reward is not None:
                    out.append(f"      {l.name}: {{reward: {q(l.reward.text())}}}")
                else:
                    out.append(f"      {l.name}: {{}}")
            if a.edges:
                out.append("    edges:")
                for e in a.edges:
                    parts = [f"from: {e.source}", f"to: {e.target}"]
                    if e.when is not None:
                        parts.append(f"when: {q(e.when.text())}")
                    if e.do:
                        parts.append("do: [" + ", ".join(q(f"{t} = {x.text()}") for t, x in e.do) + "]")
                    out.append(f"      - {{{', '.join(parts)}}}")
        kind = self.reward[0]
        if kind == "weights":
            out.append("reward: {weights: {" + ", ".join(f"{n}: {w}" for n, w in self.reward[1]) + "}}")
        elif kind == "expr":
            out.append(f"reward: {q(self.reward[1].text())}")
        elif kind == "sum-explicit":
            out.append("reward: sum")
        return "\n".join(out) + "\n"

    def properties(self) -> str:
        """The property file's text (one query a line, a comment above each)."""
        out = []
        for i, p in enumerate(self.queries):
            out += [f"// query {i}", p.text()]
        return "\n".join(out) + ("\n" if out else "")

    def size(self) -> int:
        """A rough measure the shrinker decreases."""
        n = len(self.constants) + len(self.signals) + len(self.variables) + len(self.clocks)
        n += sum(b.size() for _, b in self.functions) + sum(a.size() for a in self.assume)
        for a in self.automata:
            n += 1
            for l in a.locations:
                n += 1 + (l.reward.size() if l.reward else 0) + (l.invariant.size() if l.invariant else 0)
            for e in a.edges:
                n += 1 + (e.when.size() if e.when else 0) + sum(1 + x.size() for _, x in e.do)
        n += sum(1 + p.body.size() for p in self.queries)
        if self.reward[0] == "expr":
            n += self.reward[1].size()
        elif self.reward[0] == "weights":
            n += len(self.reward[1])
        return n


# ---------------------------------------------------------------- generation
@dataclass(frozen=True)
class _Ctx:
    """Where an expression stands: what it may mention (mirrors the checker's contexts)."""

    state: bool = True
    rewards: tuple[str, ...] = ()     # automata whose .reward may be read
    total: bool = False               # the combined `reward` (properties)
    prev: bool = True
    params: tuple[str, ...] = ()      # function parameters (function bodies only)
    in_fn: bool = False
    signals_only: bool = False        # inside prev(...) and assumptions


class _Gen:
    def __init__(self, c: Chooser, cfg: GenConfig):
        self.c, self.cfg = c, cfg

    # -- declarations --------------------------------------------------------------
    def model(self, name: str) -> ModelSpec:
        c = self.c
        self.constants = tuple((f"K{i}", c.choice(CONSTANT_VALUES)) for i in range(c.integer(0, 3)))
        self.signals = self._signals()
        n_auto = c.integer(1, self.cfg.max_automata)
        if self.cfg.many_automata and c.chance(self.cfg.many_automata):
            n_auto = c.integer(4, self.cfg.max_many)
        self.n_auto = n_auto
        self.variables = self._variables(n_auto)
        self.clocks = tuple(f"c{i}" for i in range(c.integer(0, 2)))
        self.functions: tuple = ()
        self.functions = self._functions()
        self.locs = [tuple(f"l{j}" for j in range(c.integer(1, self.cfg.max_locations))) for _ in range(n_auto)]
        automata = tuple(self._automaton(i) for i in range(n_auto))
        assume = tuple(self._assumption() for _ in range(c.integer(0, 2)))
        reward = self._reward(n_auto)
        queries = tuple(self._query() for _ in range(c.integer(1, self.cfg.max_queries)))
        return ModelSpec(name, c.choice(DTS), self.constants, self.signals, assume, self.variables,
                         self.clocks, self.functions, automata, reward, queries)

    def _signals(self) -> tuple[SignalSpec, ...]:
        c = self.c
        out = []
        # now and then the names of the simulator's quantities, so that `movemo replay`
        # drives the racetrack for some signals (and reports the others as unmatched)
        torcs = c.chance(0.2)
        for i in range(c.integer(1, 4)):
            lo, hi = c.choice(RANGES)
            typical = None
            if c.chance(0.15):
                typical = (c.choice((lo, hi)),)
            name = TORCS_SCALARS[i][0] if torcs else f"s{i}"
            if torcs and c.chance(0.7):
                lo, hi = TORCS_SCALARS[i][1]
            out.append(SignalSpec(name, lo, hi, 0, typical))
        if c.chance(0.35):
            lo, hi = c.choice(RANGES)
            shape = 19 if torcs else c.integer(1, 6)
            typical = tuple(c.choice((lo, hi)) for _ in range(shape)) if c.chance(0.2) else None
            out.append(SignalSpec("track" if torcs else "v", lo, hi, shape, typical))
        return tuple(out)

    def _variables(self, n_auto: int) -> tuple[VariableSpec, ...]:
        c = self.c
        out = []
        for i in range(c.integer(0, 4)):
            ty = c.choice((REAL, INT, BOOL, REAL))
            owner = c.integer(0, n_auto - 1)
            if ty == BOOL:
                out.append(VariableSpec(f"b{i}", BOOL, c.choice(("false", "true")), None, owner))
                continue
            init = c.choice(("0", "1", "-1", "5") if ty == INT else ("0", "1", "-0.5", "0.1", "1e-9"))
            rng = None
            if c.chance(0.3):
                rng = c.choice((("-10", "10"), ("0", "100"), ("-1", "5"), ("-1000000", "1000000")))
            out.append(VariableSpec(f"{'n' if ty == INT else 'r'}{i}", ty, init, rng, owner))
        return tuple(out)

    def _functions(self):
        c = self.c
        out = []
        ctx = _Ctx(state=False, prev=False, in_fn=True, signals_only=True)
        if c.chance(0.35):
            out.append(("f0", self.real(ctx, 2)))
        if c.chance(0.35):
            out.append(("g0(a, b)", self.real(replace(ctx, params=("a", "b")), 2)))
        if c.chance(0.2):
            out.append(("p0", self.boolean(ctx, 2)))
        return tuple(out)

    def _automaton(self, i: int) -> AutomatonSpec:
        c = self.c
        names = self.locs[i]
        reads = tuple(f"A{j}" for j in range(i))  # rewards of earlier automata: no cycles
        locs = []
        for l in names:
            reward = None if c.chance(0.1) else self.number(_Ctx(rewards=reads), self.cfg.max_depth)
            inv = self.boolean(_Ctx(rewards=reads + (f"A{i}",)), 2) if c.chance(0.1) else None
            locs.append(LocationSpec(l, reward, inv))
        edges = []
        own = [v for v in self.variables if v.owner == i]
        for _ in range(c.integer(0, self.cfg.max_edges)):
            src, dst = c.choice(names), c.choice(names)
            when = None if c.chance(0.1) else self.boolean(_Ctx(), self.cfg.max_depth - 1)
            do = []
            for _ in range(c.integer(0, 2)):
                targets = [v.name for v in own] + list(self.clocks)
                if not targets:
                    break
                t = c.choice(targets)
                do.append((t, self._update(t)))
            edges.append(EdgeSpec(src, dst, when, tuple(do)))
        return AutomatonSpec(f"A{i}", c.choice(names), tuple(locs), tuple(edges))

    def _update(self, target: str) -> G:
        c, ctx = self.c, _Ctx()
        if target in self.clocks:
            return c.choice((leaf(REAL, "0"), leaf(REAL, f"{target} * 0.5"), leaf(REAL, "1"),
                             leaf(REAL, f"{target} - 0.1")))
        v = next(v for v in self.variables if v.name == target)
        if v.type == BOOL:
            return self.boolean(ctx, 2)
        e = self.integer(ctx, 2) if v.type == INT else self.real(ctx, 2)
        if v.range is not None and c.chance(0.7):  # mostly keep the claim true
            return node(v.type, f"clamp({{0}}, {v.range[0]}, {v.range[1]})", e)
        return e

    def _assumption(self) -> G:
        c = self.c
        scalars = [s for s in self.signals if not s.shape]
        s = c.choice(scalars)
        lo, hi = s.bounds
        forms = [f"{s.name} >= {fraction_text(lo)}",
                 f"{s.name} - prev({s.name}) <= {fraction_text((hi - lo) / 2 + 1)}",
                 f"prev({s.name}) <= {s.name}"]
        if len(scalars) > 1:
            t = c.choice(scalars)
            forms.append(f"{s.name} <= {t.name} || {t.name} <= {fraction_text(t.bounds[1])}")
        if c.chance(0.5):
            return leaf(BOOL, c.choice(forms))
        return self.boolean(_Ctx(state=False, signals_only=True), 2)

    def _reward(self, n_auto: int):
        c = self.c
        k = c.integer(0, 3)
        if k == 0:
            return ("sum",)
        if k == 1:
            return ("sum-explicit",)
        if k == 2:
            keep = [f"A{i}" for i in range(n_auto) if i == 0 or c.chance(0.7)]
            return ("weights", tuple((a, c.choice(WEIGHTS)) for a in keep))
        ctx = _Ctx(rewards=tuple(f"A{i}" for i in range(n_auto)))
        return ("expr", self.real(ctx, 2))

    def _query(self) -> QuerySpec:
        c = self.c
        ctx = _Ctx(rewards=tuple(f"A{i}" for i in range(self.n_auto)), total=True)
        if self.cfg.other_queries and c.chance(self.cfg.other_queries):
            kind = c.choice(("sup", "inf", "A<>", "E[]", "-->", "sup"))
            if kind in ("sup", "inf"):
                cond = self.boolean(ctx, 1) if c.chance(0.3) else leaf(BOOL, "true")
                e = c.choice((leaf(REAL, "reward"), leaf(REAL, f"A{c.integer(0, self.n_auto - 1)}.reward")))
                return QuerySpec(kind, cond, e if c.chance(0.7) else self.real(ctx, 1))
            body = self._query().body
            if kind == "-->":
                return QuerySpec(kind, body, self._query().body)
            return QuerySpec(kind, body)
        kind = "E<>" if c.chance(0.4) else "A[]"
        op = c.choice(("<=", ">=", "<", ">", "==", "!="))
        num = lambda: c.choice(QUERY_NUMBERS)  # noqa: E731
        k = c.integer(0, 7)
        a = c.integer(0, self.n_auto - 1)
        if k == 0:
            body = leaf(BOOL, f"reward {op} {num()}")
        elif k == 1:
            body = leaf(BOOL, f"A{a}.reward {op} {num()}")
        elif k == 2:
            body = leaf(BOOL, f"{'!' if c.chance(0.5) else ''}A{a}.{c.choice(self.locs[a])}")
        elif k == 3:
            body = leaf(BOOL, f"A{a}.{c.choice(self.locs[a])} imply reward {op} {num()}")
        elif k == 4 and self.variables:
            v = c.choice(self.variables)
            body = leaf(BOOL, v.name if v.type == BOOL else f"{v.name} {op} {num()}")
        elif k == 5 and self.clocks:
            body = leaf(BOOL, f"{c.choice(self.clocks)} {op} {num()}")
        elif k == 6:
            body = self.compare(ctx, 1)
        else:
            body = self.boolean(ctx, 2)
        return QuerySpec(kind, body)

    # -- expressions ---------------------------------------------------------------
    def scalar_signals(self) -> list[SignalSpec]:
        return [s for s in self.signals if not s.shape]

    def signal_leaf(self) -> G:
        c = self.c
        vec = [s for s in self.signals if s.shape]
        if vec and c.chance(0.25):
            s = vec[0]
            return leaf(REAL, f"{s.name}[{c.integer(0, s.shape - 1)}]")
        return leaf(REAL, c.choice(self.scalar_signals()).name)

    def real_leaf(self, ctx: _Ctx) -> G:
        c = self.c
        k = c.integer(0, 9)
        if k == 0:
            t = c.choice(REAL_LITERALS)
            return leaf(REAL, f"(-{t})" if c.chance(0.2) else t)
        if k == 1 and self.constants:
            return leaf(REAL, c.choice(self.constants)[0])
        if k == 2 and ctx.params:
            return leaf(REAL, c.choice(ctx.params))
        if k == 3 and ctx.state and not ctx.signals_only:
            nums = [v.name for v in self.variables if v.type != BOOL] + list(self.clocks)
            if nums:
                return leaf(REAL, c.choice(nums))
        if k == 4 and ctx.rewards and not ctx.signals_only:
            return leaf(REAL, f"{c.choice(ctx.rewards)}.reward")
        if k == 5 and ctx.total:
            return leaf(REAL, "reward")
        if k == 6 and ctx.prev and not ctx.signals_only:
            return node(REAL, "prev({0})", self.real(_Ctx(state=False, prev=False, signals_only=True), 1))
        if k == 7 and not ctx.in_fn and any(h == "f0" for h, _ in self.functions):
            return leaf(REAL, "f0")
        return self.signal_leaf()

    def number(self, ctx: _Ctx, depth: int) -> G:
        return self.integer(ctx, depth) if self.c.chance(0.15) else self.real(ctx, depth)

    def real(self, ctx: _Ctx, depth: int) -> G:
        c = self.c
        if depth <= 0 or c.chance(0.3):
            return self.real_leaf(ctx)
        sub = lambda: self.real(ctx, depth - 1)  # noqa: E731
        k = c.integer(0, 21)
        if k <= 3:
            return node(REAL, f"({{0}} {c.choice(('+', '-', '*', '+'))} {{1}})", sub(), sub())
        if k == 4:
            return node(REAL, "(-{0})", sub())
        if k == 5:   # a division that never reaches zero
            return node(REAL, "({0} / (abs({1}) + 0.5))", sub(), sub())
        if k == 6:   # one that may
            return node(REAL, "({0} / {1})", sub(), sub()) if c.chance(0.3) else \
                node(REAL, f"({{0}} / {c.choice(('2', '3', '0.1', '1e-9', '(-4)'))})", sub())
        if k == 7:
            n = c.choice((2, 0, 1, 3, -1, -2, 4))   # a negative exponent divides
            return node(REAL, f"(({{0}}) ** {n})" if n >= 0 else f"(({{0}}) ** ({n}))", sub())
        if k == 8:
            return node(REAL, "abs({0})", sub())
        if k in (9, 10):
            n = c.integer(1, 3)
            fn = c.choice(("min", "max"))
            return node(REAL, f"{fn}(" + ", ".join(f"{{{i}}}" for i in range(n)) + ")", *(sub() for _ in range(n)))
        if k == 11:
            lo, hi = sorted((yaml_fraction(c.choice(("-1", "0", "0.5", "2", "-0.1"))),
                             yaml_fraction(c.choice(("1", "0", "2", "10", "0.3")))))
            return node(REAL, f"clamp({{0}}, {fraction_text(lo)}, {fraction_text(hi)})", sub())
        if k == 12:
            return node(REAL, "ite({0}, {1}, {2})", self.boolean(ctx, depth - 1), sub(), sub())
        if k == 13:
            return node(REAL, "({0} ? {1} : {2})", self.boolean(ctx, depth - 1), sub(), sub())
        if k == 14:
            return node(REAL, f"{c.choice(('cos', 'sin', 'tanh'))}({{0}})", sub())
        if k == 15:
            return node(REAL, "sqrt(abs({0}))", sub()) if c.chance(0.8) else node(REAL, "sqrt({0})", sub())
        if k == 16:
            return node(REAL, "exp(clamp({0}, -20, 5))", sub()) if c.chance(0.8) else node(REAL, "exp({0})", sub())
        if k == 17:
            vec = [s for s in self.signals if s.shape]
            if vec and not (ctx.prev is False and not ctx.signals_only):
                s = vec[0]
                i = c.integer(0, s.shape - 1)
                j = c.integer(i + 1, s.shape)
                return leaf(REAL, f"{c.choice(('sum', 'min', 'max'))}({s.name}[{i}:{j}])")
            return sub()
        if k == 18 and not ctx.in_fn and any(h.startswith("g0") for h, _ in self.functions):
            return node(REAL, "g0({0}, {1})", sub(), sub())
        if k == 19:
            return node(REAL, "({0} + 1e-9)", sub())
        if k == 20 and not ctx.signals_only and ctx.state:
            return node(REAL, "({0} + {1})", self.integer(ctx, depth - 1), sub())
        return self.real_leaf(ctx)

    def integer(self, ctx: _Ctx, depth: int) -> G:
        c = self.c
        ints = [v.name for v in self.variables if v.type == INT] if ctx.state and not ctx.signals_only else []
        int_consts = [n for n, v in self.constants if v.lstrip("-").isdigit()]
        if depth <= 0 or c.chance(0.35):
            pool = list(INT_LITERALS) + ints + int_consts
            t = c.choice(pool)
            return leaf(INT, f"(-{t})" if c.chance(0.15) else t)
        sub = lambda: self.integer(ctx, depth - 1)  # noqa: E731
        k = c.integer(0, 6)
        if k <= 2:
            return node(INT, f"({{0}} {c.choice(('+', '-', '*'))} {{1}})", sub(), sub())
        if k == 3:
            return node(INT, "abs({0})", sub())
        if k == 4:
            return node(INT, f"{c.choice(('min', 'max'))}({{0}}, {{1}})", sub(), sub())
        if k == 5:
            return node(INT, f"clamp({{0}}, {c.choice(('-5', '0'))}, {c.choice(('5', '10'))})", sub())
        return node(INT, "ite({0}, {1}, {2})", self.boolean(ctx, depth - 1), sub(), sub())

    def compare(self, ctx: _Ctx, depth: int) -> G:
        """A comparison aimed at a boundary: a signal against a range end or a nearby value."""
        c = self.c
        op = c.choice(("<", "<=", ">", ">=", "==", "!="))
        scal = self.scalar_signals()
        if len(scal) > 1 and c.chance(0.12):
            # a sum of two signals against the sum of their bounds: over the reals only the
            # corner reaches it, in float64 the rounded sum may pass it (the float64 gap)
            a, b = c.choice(scal), c.choice(scal)
            end = c.choice((1, 0))
            rhs = a.bounds[end] + b.bounds[end]
            return node(BOOL, f"(({a.name} + {b.name}) {op} {fraction_text(rhs)})")
        if c.chance(0.6):
            scal = self.scalar_signals()
            s = c.choice(scal)
            lo, hi = s.bounds
            vals = [lo, hi, (lo + hi) / 2, lo + (hi - lo) / 3, hi - Fraction(1, 10 ** 9), lo + Fraction(1, 10)]
            if c.chance(0.3) and self.constants:
                rhs = c.choice(self.constants)[0]
            else:
                rhs = fraction_text(c.choice(vals))
            lhs = leaf(REAL, s.name) if c.chance(0.7) else self.real(ctx, depth)
            return node(BOOL, f"({{0}} {op} {rhs})", lhs)
        return node(BOOL, f"({{0}} {op} {{1}})", self.number(ctx, depth), self.number(ctx, depth))

    def boolean(self, ctx: _Ctx, depth: int) -> G:
        c = self.c
        if depth <= 0:
            return self.compare(ctx, 0)
        sub = lambda: self.boolean(ctx, depth - 1)  # noqa: E731
        k = c.integer(0, 11)
        if k <= 3:
            return self.compare(ctx, depth - 1)
        if k == 4:
            return node(BOOL, f"({{0}} {c.choice(('&&', 'and'))} {{1}})", sub(), sub())
        if k == 5:
            return node(BOOL, f"({{0}} {c.choice(('||', 'or'))} {{1}})", sub(), sub())
        if k == 6:
            return node(BOOL, c.choice(("(!{0})", "(not {0})")), sub())
        if k == 7 and ctx.state and not ctx.signals_only:
            a = c.integer(0, self.n_auto - 1)
            return leaf(BOOL, f"A{a}.{c.choice(self.locs[a])}")
        if k == 8 and ctx.state and not ctx.signals_only:
            bools = [v.name for v in self.variables if v.type == BOOL]
            if bools:
                return leaf(BOOL, c.choice(bools))
        if k == 9 and ctx.total:
            return node(BOOL, f"({{0}} {c.choice(('=>', 'imply'))} {{1}})", sub(), sub())
        if k == 10 and not ctx.in_fn and any(h == "p0" for h, _ in self.functions):
            return leaf(BOOL, "p0")
        if k == 11:
            return leaf(BOOL, c.choice(("true", "false")))
        return self.compare(ctx, depth - 1)


def generate_model(chooser: Chooser | int, config: GenConfig = CI_CONFIG, name: str = "fuzz") -> ModelSpec:
    """One model with its queries; ``chooser`` may be a seed (a :class:`RandomChooser`)."""
    seed = chooser if isinstance(chooser, int) else None
    c = RandomChooser(chooser) if isinstance(chooser, int) else chooser
    spec = _Gen(c, config).model(name)
    return replace(spec, seed=seed)


def model_specs(config: GenConfig = CI_CONFIG):
    """The hypothesis strategy of :class:`ModelSpec` (shrinks towards small models)."""
    from hypothesis import strategies as st

    @st.composite
    def _specs(draw):
        return _Gen(DrawChooser(draw), config).model("fuzz")

    return _specs()
