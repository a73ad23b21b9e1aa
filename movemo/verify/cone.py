"""Cone-of-influence slicing: the part of a model's step that a query depends on.

One :class:`Cone` type, two grains:

- :func:`cone_of` (the verifier's): whole automata. An automaton in the cone is
  encoded with every guard, update and reward; the lemmas and the rewards a query may
  name need all of them.
- :func:`value_cone` (the grid's): only what the *values* of the expressions depend
  on. An automaton steps when its location is read (its guards matter then), a
  variable or clock is carried when it is read (the updates that write it and the
  locations of their automata matter), a reward is computed when it is read. The grid
  varies only the signals of this cone, so its size is the grid's.

Slicing is exact (not an approximation): what is outside the cone neither writes
anything the cone reads nor is read by it, so the cone's reachable post-states are
exactly the projections of the full model's, as long as the environment can always go
on. Assumptions about signals outside the cone are left out; if they cannot be met
(``assume: [x > 2]`` with ``x: [0, 1]``, or ``x > prev(x) + 0.1`` once x is near its
top), the cone has runs the model lacks. A proof on the cone still holds (more runs);
a trace whose other signals cannot be completed is searched again on
:func:`with_environment`. What an expression reads is :func:`movemo.lang.expr.reads`.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, replace

from movemo.lang.expr import BOOL, At, Expr, reads
from movemo.lang.model import Automaton, Model

__all__ = ["Cone", "cone_of", "components", "value_cone", "with_environment", "total_in_cone"]


@dataclass(frozen=True)
class Cone:
    """A slice of a model's step.

    ``automata`` step (their locations are state), ``variables`` and ``clocks`` are the
    rest of the state carried, ``signals`` the signal elements read (flat keys, those
    under ``prev`` included), ``assumptions`` the indices of the assumptions that
    constrain them. ``prev_signals`` are the elements read under ``prev`` (their last
    values are state too), ``rewards`` the automata whose reward is computed and
    ``total`` whether the combined reward is.
    """

    automata: frozenset[str]
    variables: frozenset[str]
    clocks: frozenset[str]
    signals: frozenset[str]          # flat keys
    assumptions: tuple[int, ...]     # indices into model.assumptions
    prev_signals: frozenset[str] = frozenset()
    rewards: frozenset[str] = frozenset()
    total: bool = False

    def describe(self, model: Model) -> str:
        return (f"{len(self.automata)}/{len(model.automata)} automata, "
                f"{len(self.signals)}/{len(model.signal_elements)} signal elements")


def _automaton_exprs(a: Automaton) -> list[Expr]:
    out = [loc.reward for loc in a.locations]
    for e in a.edges:
        out.append(e.guard)
        out.extend(u.expr for u in e.updates)
    return out


def _writers(model: Model) -> dict[str, set[str]]:
    """Variable or clock -> the automata that assign it."""
    out: dict[str, set[str]] = {}
    for a in model.automata:
        for e in a.edges:
            for u in e.updates:
                out.setdefault(u.target, set()).add(a.name)
    return out


def total_in_cone(model: Model, cone: Cone) -> bool:
    """Whether the combined reward can be computed on ``cone``: everything it reads is there.

    Not "every automaton is there": ``weights`` may leave automata out (weight 0) and an
    expression may read only some rewards and any signals (``A.reward - 0.1 * x``).
    """
    r = reads(model.reward)
    return (r.automata <= cone.automata and r.all_signals <= cone.signals and r.variables <= cone.variables
            and r.clocks <= cone.clocks)


def _assumptions(model: Model, sigs: set[str]) -> tuple[tuple[int, ...], set[str]]:
    """The assumptions touching ``sigs`` or reading no signal, to a fixpoint (they relate
    signals: one brings its others), and the prev keys they read."""
    chosen: list[int] = []
    prev: set[str] = set()
    changed = True
    while changed:
        changed = False
        for i, a in enumerate(model.assumptions):
            if i in chosen:
                continue
            r = reads(a)
            if r.all_signals & sigs or not r.all_signals:
                chosen.append(i)
                sigs |= r.all_signals
                prev |= r.prev_signals
                changed = True
    return tuple(sorted(chosen)), prev


def cone_of(model: Model, exprs: Iterable[Expr], everything: bool = False) -> Cone:
    """The smallest slice of ``model``, in whole automata, that determines ``exprs``."""
    if everything:
        r = reads(*model.program.expressions())
        return Cone(frozenset(a.name for a in model.automata), frozenset(v.name for v in model.variables),
                    frozenset(model.clocks), frozenset(el.key for el in model.signal_elements),
                    tuple(range(len(model.assumptions))), r.prev_signals,
                    frozenset(a.name for a in model.automata), True)
    writers = _writers(model)
    r = reads(*exprs)
    if r.total:
        tr = reads(model.reward)
        r = r | tr
        weighted = frozenset(a.name for a in model.automata if a.name in {n for n, _ in model.weights})
        r = replace(r, rewards=r.rewards | weighted)
    autos: set[str] = set()
    todo = list(r.automata)
    sigs, prev, vars_, clocks = set(r.all_signals), set(r.prev_signals), set(r.variables), set(r.clocks)
    for name in vars_ | clocks:
        todo.extend(writers.get(name, ()))
    while todo:
        name = todo.pop()
        if name in autos:
            continue
        autos.add(name)
        a = model.automaton(name)
        ar = reads(*_automaton_exprs(a))
        todo.extend(ar.automata)
        sigs |= ar.all_signals
        prev |= ar.prev_signals
        vars_ |= ar.variables
        clocks |= ar.clocks
        # What the automaton writes is part of the state the cone carries.
        for e in a.edges:
            for u in e.updates:
                (clocks if u.target in model.clocks else vars_).add(u.target)
        for v in vars_ | clocks:
            todo.extend(w for w in writers.get(v, ()) if w not in autos)
    chosen, aprev = _assumptions(model, sigs)
    cone = Cone(frozenset(autos), frozenset(vars_), frozenset(clocks), frozenset(sigs), chosen,
                frozenset(prev | aprev), frozenset(autos))
    return replace(cone, total=total_in_cone(model, cone))


def components(model: Model) -> list[Cone]:
    """The model's automata split into independent parts: the cones of automata that share
    nothing (no automaton of one reads or writes what another's reads or writes; they may
    read the same signals), one :class:`Cone` each, in the order of their first automaton.

    What holds inductively for the step of one part holds for the whole model's (the
    part's step is the model's, sliced exactly, with fewer assumptions): so the lemmas
    can be derived part by part, each on a small encoding.
    """
    cones = [cone_of(model, [At(a.name, a.initial, ty=BOOL)]) for a in model.automata]
    parent = list(range(len(cones)))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    owner: dict[tuple[str, str], int] = {}
    for i, c in enumerate(cones):
        for item in ([("a", n) for n in c.automata] + [("v", n) for n in c.variables]
                     + [("c", n) for n in c.clocks]):
            j = owner.setdefault(item, i)
            parent[root(i)] = root(j)
    groups: dict[int, list[Cone]] = {}
    for i, c in enumerate(cones):
        groups.setdefault(root(i), []).append(c)
    return [_union(model, parts) for parts in groups.values()]


def _union(model: Model, parts: list[Cone]) -> Cone:
    """The cone of several cones' automata together (with the assumptions of their signals)."""
    sigs = frozenset().union(*(c.signals for c in parts))
    chosen, aprev = _assumptions(model, set(sigs))
    return Cone(frozenset().union(*(c.automata for c in parts)),
                frozenset().union(*(c.variables for c in parts)),
                frozenset().union(*(c.clocks for c in parts)),
                sigs | frozenset().union(*(reads(model.assumptions[i]).all_signals for i in chosen)),
                chosen, frozenset().union(*(c.prev_signals for c in parts)) | frozenset(aprev),
                frozenset().union(*(c.rewards for c in parts)))


def value_cone(model: Model, exprs: Iterable[Expr]) -> Cone:
    """The part of the step the *values* of ``exprs`` (on a post-state) depend on.

    Finer than :func:`cone_of` (see the module docstring): of a stepping automaton only
    the guards and the updates of carried targets matter, of a location only its
    reward when that is read. Every assumption that touches the cone's signals is kept,
    with the signals it brings (a fixed value could break it).
    """
    need: set[tuple[str, str]] = set()
    work = _items(reads(*exprs))
    while work:
        item = work.pop()
        if item in need:
            continue
        need.add(item)
        kind, name = item
        if kind == "loc":
            work += _items(reads(*[e.guard for e in model.automaton(name).edges]))
        elif kind == "reward":
            work += _items(reads(*[loc.reward for loc in model.automaton(name).locations]))
            work.append(("loc", name))
        elif kind == "total":
            work += _items(reads(model.reward))
        elif kind in ("var", "clock"):
            for a in model.automata:
                for e in a.edges:
                    for u in e.updates:
                        if u.target == name:
                            work += _items(reads(u.expr))
                            work.append(("loc", a.name))
    sigs = {n for k, n in need if k in ("sig", "prev")}
    chosen, aprev = _assumptions(model, set(sigs)) if sigs else ((), set())
    for i in chosen:
        sigs |= reads(model.assumptions[i]).all_signals
    chosen = tuple(i for i in chosen if reads(model.assumptions[i]).all_signals)  # constants constrain nothing
    return Cone(frozenset(n for k, n in need if k == "loc"), frozenset(n for k, n in need if k == "var"),
                frozenset(n for k, n in need if k == "clock"), frozenset(sigs), chosen,
                frozenset({n for k, n in need if k == "prev"} | aprev),
                frozenset(n for k, n in need if k == "reward"), ("total", "") in need)


def _items(r) -> list[tuple[str, str]]:
    """What :func:`value_cone` tracks of one :class:`~movemo.lang.expr.Reads`."""
    out = [("sig", k) for k in r.signals] + [("prev", k) for k in r.prev_signals]
    out += [("var", n) for n in r.variables] + [("clock", n) for n in r.clocks]
    out += [("loc", n) for n in r.locations] + [("reward", n) for n in r.rewards]
    return out + ([("total", "")] if r.total else [])


def with_environment(model: Model, cone: Cone) -> Cone:
    """``cone`` plus every assumption and the signals they read: the environment exact."""
    r = reads(*model.assumptions)
    return replace(cone, signals=cone.signals | r.all_signals, prev_signals=cone.prev_signals | r.prev_signals,
                   assumptions=tuple(range(len(model.assumptions))))
