"""Mutants of a reward model: small, plausible bugs to measure what a checker catches.

A mutant is the checked model with one element changed, the way a reward engineer
gets it wrong: a threshold a hair off, ``<`` written for ``<=``, a comparison the wrong
way round, a reward with the wrong sign, a constant or a weight mistyped. Mutation
works on the checked intermediate representation (constants and functions are already
inlined there), so each use of a constant is its own mutation site: shifting
``centerLimit`` in the guard of one edge leaves the other edges alone, as a typo in
one place would. New nodes are built with :func:`dataclasses.replace` on the frozen
nodes; the edited element's text (``guard_text``, ``reward_text``, ``Assignment.text``)
is regenerated with :func:`movemo.lang.expr.to_text`. No text is evaluated.

Operators (``Mutant.kind``):

- ``threshold``: a number compared in a guard (or a comparison inside a reward)
  is shifted by ``±1e-3`` and ``±1e-6`` relative to itself (absolute when it is 0);
- ``strict``: ``<`` <-> ``<=`` and ``>`` <-> ``>=`` in a comparison;
- ``flip``: a comparison turned round (``<`` -> ``>``, ``<=`` -> ``>=``, ``==`` -> ``!=``, ...);
- ``sign``: a location's reward negated (``-(r)``), or an automaton's term in the
  combined reward negated;
- ``constant``: a number in a location reward or an update scaled by ``1 ± 0.1``
  (``+0.1`` absolute when it is 0);
- ``weight``: an automaton's term in the combined reward scaled by 1.1.

>>> from movemo import load_model
>>> ms = mutants(load_model("models/fig1.yaml"))
>>> ms[0].kind, ms[0].description
('strict', 'Reward#0 s0->s0 guard: x > 20 -> x >= 20')
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

from movemo.lang.expr import COMPARE_OPS, REAL, AutoReward, Binary, Call, Expr, Ite, Num, Pow, Unary, children, to_text
from movemo.lang.model import Model

__all__ = ["Mutant", "mutants", "select", "THRESHOLD_EPS", "CONSTANT_SCALE"]

THRESHOLD_EPS = (Fraction(1, 10**3), Fraction(1, 10**6))   # relative shifts of thresholds
CONSTANT_SCALE = Fraction(1, 10)                            # relative change of reward constants
WEIGHT_SCALE = Fraction(11, 10)
_STRICT = {"<": "<=", "<=": "<", ">": ">=", ">=": ">"}
_FLIP = {"<": ">", "<=": ">=", ">": "<", ">=": "<=", "==": "!=", "!=": "=="}


@dataclass(frozen=True)
class Mutant:
    """One mutant: ``model`` is the original with the element at ``location`` changed."""

    id: str
    kind: str            # threshold | strict | flip | sign | constant | weight
    automaton: str       # the automaton changed ("" for the combined reward)
    description: str     # what changed, "Auto#i src->dst guard: old -> new"
    location: str        # file:line of the mutated element
    model: Model = dataclasses.field(repr=False, compare=False)

    def to_json(self) -> dict:
        return {"id": self.id, "kind": self.kind, "automaton": self.automaton,
                "description": self.description, "location": self.location}


# --------------------------------------------------------------------------- tree paths
Path_ = tuple[int, ...]


def _sites(e: Expr, path: Path_ = ()) -> Iterator[tuple[Path_, Expr]]:
    """Every node with its path (child indices from the root); iterative for deep trees."""
    stack = [(path, e)]
    while stack:
        p, n = stack.pop()
        yield p, n
        stack.extend((p + (i,), c) for i, c in reversed(list(enumerate(children(n)))))


def _with_child(n: Expr, i: int, new: Expr) -> Expr:
    if isinstance(n, Unary):
        return dataclasses.replace(n, arg=new)
    if isinstance(n, Binary):
        return dataclasses.replace(n, left=new) if i == 0 else dataclasses.replace(n, right=new)
    if isinstance(n, Pow):
        return dataclasses.replace(n, base=new)
    if isinstance(n, Ite):
        return dataclasses.replace(n, cond=new) if i == 0 else dataclasses.replace(n, then=new) if i == 1 else \
            dataclasses.replace(n, other=new)
    if isinstance(n, Call):
        args = list(n.args)
        args[i] = new
        return dataclasses.replace(n, args=tuple(args))
    raise ValueError(f"{type(n).__name__} has no children")


def _replace(e: Expr, path: Path_, new: Expr) -> Expr:
    if not path:
        return new
    child = children(e)[path[0]]
    return _with_child(e, path[0], _replace(child, path[1:], new))


def _at(e: Expr, path: Path_) -> Expr:
    for i in path:
        e = children(e)[i]
    return e


# --------------------------------------------------------------------------- operators
Edit = tuple[str, str, Callable[[Expr], Expr]]   # (kind, label, rewrite of the whole expression)


def _shifted(v: Fraction, eps: Fraction, sign: int) -> Fraction:
    return v + sign * (eps if v == 0 else abs(v) * eps)


def _num(v: Fraction, like: Num) -> Num:
    ty = like.ty if v.denominator == 1 else REAL
    return dataclasses.replace(like, value=v, ty=ty)


def _comparison_edits(e: Expr) -> Iterator[Edit]:
    """strict / flip of each comparison, and threshold shifts of the numbers it compares."""
    for path, n in _sites(e):
        if not (isinstance(n, Binary) and n.op in COMPARE_OPS):
            continue
        for kind, table in (("strict", _STRICT), ("flip", _FLIP)):
            if n.op in table:
                new = dataclasses.replace(n, op=table[n.op])
                yield kind, f"{to_text(n)} -> {to_text(new)}", _rewrite(path, new)
        for side in (0, 1):
            c = children(n)[side]
            if not isinstance(c, Num):
                continue
            for eps in THRESHOLD_EPS:
                for sign in (+1, -1):
                    moved = _with_child(n, side, _num(_shifted(c.value, eps, sign), c))
                    label = f"{to_text(n)} -> {to_text(moved)} ({'+' if sign > 0 else '-'}{float(eps):g} rel.)"
                    yield "threshold", label, _rewrite(path, moved)


def _constant_edits(e: Expr) -> Iterator[Edit]:
    """Scale each number that is not compared (a reward constant or weight) by 1 ± 0.1."""
    compared = {p + (i,) for p, n in _sites(e) if isinstance(n, Binary) and n.op in COMPARE_OPS
                for i in (0, 1)}
    for path, n in _sites(e):
        if not isinstance(n, Num) or path in compared:
            continue
        for sign in (+1, -1):
            v = n.value + sign * (CONSTANT_SCALE if n.value == 0 else abs(n.value) * CONSTANT_SCALE)
            new = _num(v, n)
            yield "constant", f"{to_text(n)} -> {to_text(new)} in {to_text(e)}", _rewrite(path, new)


def _rewrite(path: Path_, new: Expr) -> Callable[[Expr], Expr]:
    return lambda root: _replace(root, path, new)


def _negate(e: Expr) -> Expr:
    return Unary("-", e, ty=e.ty)


# --------------------------------------------------------------------------- model edits
def _with_edge(model: Model, auto: str, index: int, **changes) -> Model:
    return _with_automaton(model, auto, lambda a: dataclasses.replace(a, edges=tuple(
        dataclasses.replace(e, **changes) if e.index == index else e for e in a.edges)))


def _with_location(model: Model, auto: str, loc: str, **changes) -> Model:
    return _with_automaton(model, auto, lambda a: dataclasses.replace(a, locations=tuple(
        dataclasses.replace(l, **changes) if l.name == loc else l for l in a.locations)))


def _with_automaton(model: Model, auto: str, change) -> Model:
    """``model`` with automaton ``auto`` replaced by ``change(auto)``."""
    return dataclasses.replace(model, automata=tuple(change(a) if a.name == auto else a for a in model.automata))


def _where(model: Model, pos) -> str:
    if pos is not None:
        return f"{pos.file}:{pos.line}"
    return f"{model.source}:{_reward_line(model.source)}"


def _reward_line(source: str) -> int | str:
    """Line of the top-level ``reward:`` key (the model keeps no position for it)."""
    try:
        for i, line in enumerate(Path(source).read_text().splitlines(), 1):
            if line.startswith("reward:"):
                return i
    except OSError:
        pass
    return "?"


def _guard_mutants(model: Model) -> Iterator[tuple]:
    for a in model.automata:
        for e in a.edges:
            for kind, label, f in _comparison_edits(e.guard):
                g = f(e.guard)
                yield (kind, a.name, f"{e.label} guard: {label}", _where(model, e.pos),
                       _with_edge(model, a.name, e.index, guard=g, guard_text=to_text(g)))


def _reward_mutants(model: Model) -> Iterator[tuple]:
    for a in model.automata:
        for l in a.locations:
            if isinstance(l.reward, Num) and l.reward.value == 0:
                continue  # -0 == 0: not a mutant
            where = _where(model, l.pos)
            neg = _negate(l.reward)
            yield ("sign", a.name, f"{a.name}.{l.name} reward: {l.reward_text} -> {to_text(neg)}", where,
                   _with_location(model, a.name, l.name, reward=neg, reward_text=to_text(neg)))
            edits = list(_constant_edits(l.reward)) + list(_comparison_edits(l.reward))
            for kind, label, f in edits:
                r = f(l.reward)
                yield (kind, a.name, f"{a.name}.{l.name} reward: {label}", where,
                       _with_location(model, a.name, l.name, reward=r, reward_text=to_text(r)))


def _update_mutants(model: Model) -> Iterator[tuple]:
    for a in model.automata:
        for e in a.edges:
            for j, u in enumerate(e.updates):
                for kind, _label, f in _constant_edits(u.expr):
                    new_u = dataclasses.replace(u, expr=f(u.expr))
                    new_u = dataclasses.replace(new_u, text=f"{u.target} = {to_text(new_u.expr)}")
                    ups = e.updates[:j] + (new_u,) + e.updates[j + 1:]
                    yield (kind, a.name, f"{e.label} update: {u.text} -> {new_u.text}",
                           _where(model, u.pos or e.pos), _with_edge(model, a.name, e.index, updates=ups))


def _combined_mutants(model: Model) -> Iterator[tuple]:
    where = _where(model, None)
    for path, n in _sites(model.reward):
        if not isinstance(n, AutoReward):
            continue
        for kind, new in (("sign", _negate(n)),
                          ("weight", Binary("*", Num(WEIGHT_SCALE, ty=REAL), n, ty=REAL))):
            r = _replace(model.reward, path, new)
            yield (kind, "", f"combined reward: {to_text(n)} -> {to_text(new)}", where,
                   dataclasses.replace(model, reward=r))


def mutants(model: Model) -> list[Mutant]:
    """Every mutant of ``model`` (guards, location rewards, updates, combined reward).

    Mutants are numbered in a fixed order (automata and edges in file order), so an
    id names the same mutant on every run for the same model.
    """
    out: list = []
    gens = (_guard_mutants, _reward_mutants, _update_mutants, _combined_mutants)
    for gen in gens:
        for kind, auto, desc, where, m in gen(model):
            out.append(Mutant(f"M{len(out) + 1:03d}", kind, auto, desc, where, m))
    return out


def select(ms: list[Mutant], n: int, weights: dict[str, int] | None = None) -> list[Mutant]:
    """A deterministic subset of ``n`` mutants, spread over kinds, automata and elements.

    Each (kind, automaton) group gets a share in round-robin order (so every operator
    and every automaton is covered), ``weights[kind]`` picks per round (default 1);
    within a group the picks are evenly spaced over its mutants (so they spread over
    edges, locations and shift sizes).
    """
    weights = weights or {}
    if n >= len(ms):
        return list(ms)
    groups: dict[tuple[str, str], list[Mutant]] = {}
    for m in ms:
        groups.setdefault((m.kind, m.automaton), []).append(m)
    keys = list(groups)
    quota = dict.fromkeys(keys, 0)
    left = n
    while left:
        for k in keys:
            for _ in range(weights.get(k[0], 1)):
                if left and quota[k] < len(groups[k]):
                    quota[k] += 1
                    left -= 1
    picked = []
    for k in keys:
        g, q = groups[k], quota[k]
        picked += [g[(i * len(g)) // q] for i in range(q)] if q else []
    return sorted(picked, key=lambda m: m.id)
