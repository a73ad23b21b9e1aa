"""Invariants movemo derives itself, to strengthen k-induction (NOTES: lemmas are essential).

Candidates come from the model text and from a cheap abstract interpretation; the
Houdini algorithm then keeps the largest subset that is *jointly inductive* (true in
the initial state and preserved by every step when all of them hold before it), so a
wrong candidate (or a bug in the interval arithmetic) can only be dropped, never
make a proof unsound. Kinds of candidates:

- ``range``: a variable's declared range, one bound per candidate (proved jointly);
- ``interval``: bounds from interval abstract interpretation with widening (clocks
  ``>= 0``, monotone counters keep their initial value as a bound, ...), which leaves
  out the edges whose guards the intervals rule out; and ``c >= 0`` for every clock
  whose lower bound it lost all the same, the initial value as a bound for every
  numeric variable whose bound on that side it lost;
- ``interval`` too: bounds from an interval analysis of whole steps widened to thresholds
  (:func:`sequential_intervals`), where the analysis above has none (a clock halved or
  reset on every step stays small, which ``c + dt`` joined on its own never shows);
- ``grid``: a clock that is always a whole multiple of ``dt`` (every update that may run
  sets it to one or adds one), proved from the kept ``A.l => false`` facts rather than
  by Houdini's solver and used only by a k-induction try of its own (:func:`grid_lemmas`);
- ``locfact``: what a location implies about the guards leading into it and keeping
  it there, ``started && Auto.Loc => atom`` with the atom read on the post-state
  (signals of the step that entered or kept the location); ``Auto.Loc => false`` for
  a location no path of (not ruled out) edges from the initial one enters;
- ``init``: before the first step the state is the initial one.

Houdini runs on each independent part of the model alone (:func:`lemma_groups`,
:func:`movemo.verify.cone.components`): candidates about one part are checked on that
part's cone, whose encoding is small, so the lemmas' cost grows with the model's size
instead of faster (on the 96-automata scaling model, Houdini on one encoding of the
whole step took 6.8 s, part by part 2.9 s, in fresh processes at a load of 2.8).
"""

from __future__ import annotations

import time
from collections import ChainMap
from collections.abc import Mapping
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import z3

from movemo.lang.expr import (
    BOOL,
    COMPARE_OPS,
    At,
    AutoReward,
    Binary,
    BoolLit,
    Clock,
    Expr,
    ExprWalker,
    Num,
    Pow,
    TotalReward,
    Unary,
    Var,
    iter_nodes,
    reads,
    to_text,
)
from movemo.lang.model import Model
from movemo.step import AdvanceClocks, Combined, Rewards, StepWalker, Switch
from movemo.verify.cone import cone_of
from movemo.verify.encode import Encoder, StateVars, StepTerms, _Env, _ToZ3, q

__all__ = ["Candidate", "candidates", "houdini", "lemma_groups", "lemma_terms", "grid_lemmas", "candidate_terms",
           "prepare_lemma_terms", "intervals", "DeadlineReached"]


class DeadlineReached(Exception):
    """The lemma derivation ran out of its share of a ``--deadline`` (the run goes on without)."""


def _check_time(t_end: float | None) -> None:
    if t_end is not None and time.monotonic() > t_end:
        raise DeadlineReached()


@dataclass(frozen=True)
class Candidate:
    kind: str                      # "range" | "interval" | "locfact" | "init" | "const" | "grid"
    text: str
    name: str | None = None        # variable or clock (range/interval)
    lo: Fraction | None = None
    hi: Fraction | None = None
    automaton: str | None = None
    location: str | None = None
    atom: Expr | None = None
    polarity: bool = True          # a locfact's atom holds (True) or not; a const's value

    def fits(self, enc: Encoder) -> bool:
        """Every name it reads is part of the encoder's cone."""
        key = (id(self), enc.cone)
        hit = _FITS.get(key)
        if hit is None or hit[0] is not self:  # ids are reused once a candidate is gone
            if len(_FITS) > 100_000:
                _FITS.clear()
            hit = _FITS[key] = (self, self._fits(enc))
        return hit[1]

    def _fits(self, enc: Encoder) -> bool:
        return _fits_cone(self, enc.cone)

    def term(self, enc: Encoder, s: StateVars, atoms: dict | None = None) -> Any:
        """The candidate as a Z3 term on state ``s``. ``atoms`` (``id(atom) -> (atom, term)``)
        memoises the translation of atoms without side facts for one encoder and one state's
        symbols (location facts of both polarities, and of several locations, share atoms)."""
        if self.kind in ("range", "interval"):
            bound = self.lo if self.lo is not None else self.hi
            assert self.name is not None and bound is not None  # set for these kinds
            t = s.vars[self.name] if self.name in s.vars else s.clocks[self.name]
            return t >= q(bound) if self.lo is not None else t <= q(bound)
        if self.kind == "grid":  # a clock on the grid of dt: c / dt is an integer
            assert self.name is not None and self.lo is not None
            return z3.IsInt(s.clocks[self.name] / q(self.lo))
        if self.kind == "const":  # a boolean variable keeps its value
            assert self.name is not None
            return s.vars[self.name] == z3.BoolVal(self.polarity)
        if self.kind == "init":
            init = enc.initial_state()
            eqs = [s.locs[a] == init.locs[a] for a in s.locs]
            eqs += [s.vars[v] == init.vars[v] for v in s.vars] + [s.clocks[c] == init.clocks[c] for c in s.clocks]
            started = s.started
            if isinstance(started, bool):
                return z3.BoolVal(True) if started else z3.And(*eqs)
            return z3.Implies(z3.Not(started), z3.And(*eqs))
        assert self.automaton is not None and self.location is not None and self.atom is not None  # a locfact
        if s.started is False:  # before the first step a location fact claims nothing (no atom to translate)
            return z3.BoolVal(True)
        at = s.locs[self.automaton] == enc.loc_index[self.automaton][self.location]
        st = StepTerms(0, s.psig, s.psig, s, s, {}, {})
        memo = None if atoms is None else atoms.get(id(self.atom))
        if memo is not None and memo[0] is self.atom:
            a = memo[1]
        else:
            w = _ToZ3(enc, st, _Env(s.psig, s.psig, s.locs, s.vars, s.clocks, {}))
            a = w.walk(self.atom)
            if atoms is not None and not st.constraints:
                atoms[id(self.atom)] = (self.atom, a)
        fact = z3.Implies(at, a if self.polarity else z3.Not(a))
        if st.constraints:  # a transcendental inside the atom: keep it sound by its lemmas
            fact = z3.Implies(z3.And(*st.constraints), fact)
        if isinstance(s.started, bool):
            return fact if s.started else z3.BoolVal(True)
        return z3.Implies(s.started, fact)


_FITS: dict = {}

# -- interval abstract interpretation ----------------------------------------------------
INF = None


class _Interval(ExprWalker):
    """Expression -> (lo, hi) over the signal ranges and current state intervals (None: unbounded).

    Booleans have no interval: a boolean node that is walked (a comparison's operands
    are, an ``ite`` condition is not) is unbounded.
    """

    def __init__(self, model: Model, env: Mapping):
        self.model, self.env = model, env

    def walk_Num(self, n):
        return (n.value, n.value)

    def walk_BoolLit(self, n):
        return (INF, INF)

    walk_At = walk_BoolLit

    def walk_Signal(self, n):  # this step's or the previous one's: the same range
        el = next(e for e in self.model.signal_elements if e.key == n.key)
        return (el.lo, el.hi)

    def walk_Var(self, n):
        return self.env.get(n.name, (INF, INF))

    def walk_Clock(self, n):
        return self.env.get(n.name, (INF, INF))

    def walk_AutoReward(self, n):
        return (INF, INF)

    walk_TotalReward = walk_AutoReward

    def walk_Unary(self, n):
        lo, hi = self.walk(n.arg)
        return (None if hi is None else -hi, None if lo is None else -lo)

    def walk_Binary(self, n):
        a, b = self.walk(n.left), self.walk(n.right)
        if n.op == "+":
            return (_add(a[0], b[0]), _add(a[1], b[1]))
        if n.op == "-":
            return (_add(a[0], _neg(b[1])), _add(a[1], _neg(b[0])))
        if n.op == "*":
            return _mul(a, b)
        if n.op == "/":
            # (an empty interval, lo > hi, of a value no state reaches, bounds nothing here)
            if b[0] is not None and b[1] is not None and b[0] <= b[1] and (b[0] > 0 or b[1] < 0):
                return _mul(a, (1 / b[1], 1 / b[0]))
            return (INF, INF)
        return (INF, INF)

    def walk_Pow(self, n):
        x = self.walk(n.base)  # exponent >= 0 (the checker writes x ** -n as 1 / x ** n)
        acc = (Fraction(1), Fraction(1))
        for _ in range(n.exponent):
            acc = _mul(acc, x)
        return acc

    def walk_Ite(self, n):
        return _join(self.walk(n.then), self.walk(n.other))

    def walk_Call(self, n):
        xs = [self.walk(a) for a in n.args]
        if n.fn == "abs":
            lo, hi = xs[0]
            if lo is not None and lo >= 0:
                return xs[0]
            if hi is not None and hi <= 0:
                return (-hi, None if lo is None else -lo)
            return (Fraction(0), None if lo is None or hi is None else max(-lo, hi))
        if n.fn in ("min", "max"):  # clamp(x, lo, hi) arrives as min(max(x, lo), hi)
            los, his = [x[0] for x in xs], [x[1] for x in xs]
            if n.fn == "min":
                return (None if None in los else min(los), _bmin_all(his))
            return (_bmax_all(los), None if None in his else max(his))
        if n.fn in ("cos", "sin", "tanh"):
            return (Fraction(-1), Fraction(1))
        if n.fn == "exp":
            return (Fraction(0), INF)
        if n.fn == "sqrt":
            return (Fraction(0), INF)
        return (INF, INF)


def _add(a, b):
    return None if a is None or b is None else a + b


def _neg(a):
    return None if a is None else -a


def _mul(a, b):
    if None in a or None in b:
        return (INF, INF)
    ps = [x * y for x in a for y in b]
    return (min(ps), max(ps))


def _join(a, b):
    lo = None if a[0] is None or b[0] is None else min(a[0], b[0])
    hi = None if a[1] is None or b[1] is None else max(a[1], b[1])
    return (lo, hi)


def _bmin(a, b):
    return b if a is None else (a if b is None else min(a, b))


def _bmax(a, b):
    return b if a is None else (a if b is None else max(a, b))


def _bmin_all(xs):
    known = [x for x in xs if x is not None]
    return min(known) if known else None


def _bmax_all(xs):
    known = [x for x in xs if x is not None]
    return max(known) if known else None


def _initial_intervals(model: Model) -> dict[str, tuple]:
    """Every numeric variable at its initial value and every clock at 0, as intervals."""
    env: dict[str, tuple] = {v.name: (Fraction(v.init), Fraction(v.init)) for v in model.variables if v.type != BOOL}
    env.update({c: (Fraction(0), Fraction(0)) for c in model.clocks})
    return env


def intervals(model: Model, rounds: int = 8, t_end: float | None = None, prune: bool = False) -> dict[str, tuple]:
    """Interval of every numeric variable and clock over reachable post-states (with widening).

    Each round takes every edge of the step program from the round's intervals (any
    location, any guard: an over-approximation) and joins what its updates give. With
    ``prune`` (the lemma candidates, which Houdini proves or drops), an edge whose guard
    the round's intervals rule out (:func:`_truth`) is left out, and so are the edges
    after one whose guard always holds.
    """
    env = _initial_intervals(model)
    for r in range(rounds + 2):
        step = _IntervalStep(model, env, t_end, prune)
        step.walk_program(model.program)
        new = step.new
        if new == env:
            break
        if r >= rounds // 2:  # widening: an unstable bound goes to infinity
            new = {k: (None if v[0] != env[k][0] else v[0], None if v[1] != env[k][1] else v[1])
                   for k, v in new.items()}
        env = new
    return env


class _IntervalStep(StepWalker):
    """One round of :func:`intervals`: ``new`` joins ``env`` with every edge's updates.

    Each edge reads the state through an overlay of what it changed (a copy of the
    whole state per edge made this quadratic in the model's size).
    """

    def __init__(self, model: Model, env: dict[str, tuple], t_end: float | None, prune: bool = False):
        self.model, self.env, self.t_end, self.prune = model, env, t_end, prune
        self.new = dict(env)
        self.advanced: dict[str, tuple] = {}

    def advance_clocks(self, ins: AdvanceClocks) -> None:
        env = self.env
        self.advanced = {c: (_add(env[c][0], ins.dt), _add(env[c][1], ins.dt)) for c in ins.clocks}
        for c, val in self.advanced.items():  # not reset: += dt
            self.new[c] = _join(self.new[c], val)

    def switch(self, sw: Switch) -> None:
        _check_time(self.t_end)
        for case in sw.cases:
            for e in case.edges:
                changed = dict(self.advanced)
                local = ChainMap(changed, self.env)
                truth = _truth(self.model, local, e.guard, sw.automaton, case.name) if self.prune else None
                if truth is False:  # its updates never run (``false``, disjoint intervals, another location)
                    continue
                for u in e.updates:
                    if u.target not in self.new:  # a boolean variable
                        continue
                    val = _Interval(self.model, local).walk(u.expr)
                    changed[u.target] = val
                    self.new[u.target] = _join(self.new[u.target], val)
                if truth is True:  # the edges after it from this location never fire
                    break

    def rewards(self, ins: Rewards) -> None:
        """Rewards are no state: nothing to carry to the next round."""

    def combined(self, ins: Combined) -> None:
        """The combined reward is no state either."""


def _ladder(model: Model) -> list[Fraction]:
    """Thresholds for :func:`sequential_intervals`' widening: 0, ``k * 10**e`` (``k`` in
    1, 2, 5; ``e`` from -3 to 6) and the model's constants, both signs, sorted."""
    out = {Fraction(0)}
    for e in range(-3, 7):
        for k in (1, 2, 5):
            out.add(Fraction(k) * Fraction(10) ** e)
    for expr in model.program.expressions():
        for n in iter_nodes(expr):
            if isinstance(n, Num) and abs(n.value) <= 10 ** 9:
                out.add(abs(n.value))
    return sorted(out | {-v for v in out})


def _widen_to(old: tuple, new: tuple, ladder: list[Fraction]) -> tuple:
    """``new``'s unstable bounds moved out to the next threshold (None past the last)."""
    lo, hi = new
    if lo is not None and (old[0] is None or lo < old[0]):
        lo = next((t for t in reversed(ladder) if t <= lo), None)
    elif lo is None or old[0] is None:
        lo = None
    if hi is not None and (old[1] is None or hi > old[1]):
        hi = next((t for t in ladder if t >= hi), None)
    elif hi is None or old[1] is None:
        hi = None
    return (lo, hi)


def sequential_intervals(model: Model, rounds: int = 12, t_end: float | None = None) -> dict[str, tuple]:
    """Bounds of the numeric variables and clocks that hold in every reachable state, from
    an interval analysis of whole steps (the clocks advance, then each automaton takes one
    of its edges, or none, reading what the earlier ones wrote: SPEC 3) widened to
    thresholds (:func:`_ladder`); an empty dict where no post-fixpoint is found.

    :func:`intervals` joins each update alone and keeps every clock's ``c + dt``, so it
    never bounds a clock from above; but a clock halved, or reset, on every step stays
    small (``c0 = c0 * 0.5`` each step: below ``2 * dt``), and ``c <= 0.2`` is the lemma
    k-induction needs to prove ``A[] c != 25``. The result is only a candidate source:
    Houdini proves or drops each bound.
    """
    env = _initial_intervals(model)
    ladder = _ladder(model)
    for r in range(rounds):
        step = _SequentialStep(model, env, t_end)
        step.walk_program(model.program)
        new = {k: _join(env[k], step.state[k]) for k in env}
        if new == env:
            return env
        if r >= rounds // 2:  # the thresholds did not help: an unstable bound goes
            new = {k: (None if v[0] != env[k][0] else v[0], None if v[1] != env[k][1] else v[1])
                   for k, v in new.items()}
        elif r >= 2:
            new = {k: _widen_to(env[k], v, ladder) for k, v in new.items()}
        env = new
    return {}


class _SequentialStep(StepWalker):
    """One step of :func:`sequential_intervals` from the intervals ``env``: ``state``
    over-approximates every post-state (each automaton joins its edges' effects, and
    staying put unless an edge of every location always fires)."""

    def __init__(self, model: Model, env: dict[str, tuple], t_end: float | None):
        self.model, self.t_end = model, t_end
        self.state = dict(env)

    def advance_clocks(self, ins: AdvanceClocks) -> None:
        for c in ins.clocks:
            lo, hi = self.state[c]
            self.state[c] = (_add(lo, ins.dt), _add(hi, ins.dt))

    def switch(self, sw: Switch) -> None:
        _check_time(self.t_end)
        before = self.state
        outs: list[dict[str, tuple]] = []
        stays = len(sw.cases) < len(sw.locations)  # (a location without edges has no case)
        for case in sw.cases:
            fired = False
            for e in case.edges:
                truth = _truth(self.model, before, e.guard, sw.automaton, case.name)
                if truth is False:
                    continue
                local = dict(before)
                for u in e.updates:
                    if u.target in local:  # (a boolean variable has no interval)
                        local[u.target] = _Interval(self.model, local).walk(u.expr)
                outs.append(local)
                if truth is True:
                    fired = True
                    break
            stays = stays or not fired
        if stays:
            outs.append(before)
        joined = dict(outs[0]) if outs else dict(before)
        for o in outs[1:]:
            for k in joined:
                joined[k] = _join(joined[k], o[k])
        self.state = joined

    def rewards(self, ins: Rewards) -> None:
        """Rewards are no state."""

    def combined(self, ins: Combined) -> None:
        """Nor is the combined reward."""


_CONST_BOOLS: dict = {}  # per process: id(model) -> (model, {name: value})


def constant_bools(model: Model) -> dict[str, bool]:
    """The boolean variables no update can change: never assigned, or assigned only the
    literal of their initial value. Their value is known in every state, so a guard that
    reads one is decided (a location entered only through ``b`` with ``b`` always false is
    never entered), and ``b == init`` is a lemma candidate: without it k-induction starts
    from a state with ``b`` true (fuzz seed 5000136: ``A[] reward <= 0.45`` ended ``no
    violation up to depth 15``, every induction check through such a state)."""
    hit = _CONST_BOOLS.get(id(model))
    if hit is not None and hit[0] is model:
        return hit[1]
    out = {v.name: bool(v.init) for v in model.variables if v.type == BOOL}
    for a in model.automata:
        for e in a.edges:
            for u in e.updates:
                if u.target in out and not (isinstance(u.expr, BoolLit) and u.expr.value == out[u.target]):
                    del out[u.target]
    if len(_CONST_BOOLS) >= 8:
        _CONST_BOOLS.clear()
    _CONST_BOOLS[id(model)] = (model, out)
    return out


_NEGATED = {"<": ">=", "<=": ">", ">": "<=", ">=": "<", "==": "!=", "!=": "=="}


def _never_compares(op: str, a: tuple, b: tuple) -> bool:
    """``a op b`` holds for no values in the intervals ``a`` and ``b`` (None: unbounded)."""
    if op in ("<", "<="):
        return a[0] is not None and b[1] is not None and (a[0] >= b[1] if op == "<" else a[0] > b[1])
    if op in (">", ">="):
        return a[1] is not None and b[0] is not None and (a[1] <= b[0] if op == ">" else a[1] < b[0])
    if op == "==":
        return _never_compares("<", a, b) or _never_compares(">", a, b)
    return None not in a and None not in b and a[0] == a[1] == b[0] == b[1]  # "!="


def _truth(model: Model, env: Mapping, e: Expr, automaton: str, location: str) -> bool | None:
    """What a guard of an edge from ``automaton.location`` is on every state the intervals
    ``env`` allow: True, False, or None (either). The interval analysis then skips edges
    that never fire and the edges shadowed by one that always does: a dead edge's
    ``c = c - 0.1`` would otherwise cost every clock its bound ``>= 0`` (and k-induction
    the lemma it needs)."""
    if isinstance(e, BoolLit):
        return e.value
    if isinstance(e, Var) and e.ty == BOOL:
        return constant_bools(model).get(e.name)
    if isinstance(e, At) and e.automaton == automaton:
        return e.location == location
    if isinstance(e, Unary) and e.op == "!":
        t = _truth(model, env, e.arg, automaton, location)
        return None if t is None else not t
    if isinstance(e, Binary) and e.op in ("&&", "||"):
        a = _truth(model, env, e.left, automaton, location)
        b = _truth(model, env, e.right, automaton, location)
        stop = e.op == "||"  # the value that decides the connective on its own
        if a is stop or b is stop:
            return stop
        return (not stop) if a is not None and b is not None else None
    if isinstance(e, Binary) and e.op in COMPARE_OPS and e.left.ty != BOOL and e.right.ty != BOOL:
        walker = _Interval(model, env)
        a, b = walker.walk(e.left), walker.walk(e.right)
        if _never_compares(e.op, a, b):
            return False
        if _never_compares(_NEGATED[e.op], a, b):
            return True
    return None


# -- candidates ---------------------------------------------------------------------------
def _atoms(e: Expr) -> list[Expr]:
    """The guard and its comparison / boolean leaves (no prev, no rewards)."""
    out = [e]
    for n in iter_nodes(e):
        if (isinstance(n, Binary) and n.op in COMPARE_OPS) or (isinstance(n, (Var, At)) and n.ty == BOOL):
            out.append(n)
    return [a for a in out if not isinstance(a, BoolLit)
            and not (reads(a).prev_signals or any(isinstance(n, (AutoReward, TotalReward)) for n in iter_nodes(a)))]


_CANDS: dict = {}  # per process: id(model) -> (model, candidates); forked children inherit it


def candidates(model: Model, t_end: float | None = None) -> list[Candidate]:
    """Every candidate lemma, in a fixed order (duplicates removed).

    Computed once per model and process (the verifier asks in the parent, in the
    lemma child and for the shared terms). Past ``t_end`` (``time.monotonic()``)
    raises :class:`DeadlineReached`.
    """
    hit = _CANDS.get(id(model))
    if hit is not None and hit[0] is model:
        return list(hit[1])
    out, seen = [], set()
    for c in _all_candidates(model, t_end):
        if c.text not in seen:
            seen.add(c.text)
            out.append(c)
    if len(_CANDS) >= 8:  # a long-lived process (tests, mutants) verifies many models
        _CANDS.clear()
    _CANDS[id(model)] = (model, tuple(out))
    return out


def _all_candidates(model: Model, t_end: float | None = None) -> list[Candidate]:
    out = [Candidate("init", "before step 1 the state is the initial one")]
    for name, value in sorted(constant_bools(model).items()):
        out.append(Candidate("const", f"{name} == {'true' if value else 'false'}", name=name, polarity=value))
    for v in model.variables:
        if v.range is not None:
            out.append(Candidate("range", f"{v.name} >= {v.range[0]}", name=v.name, lo=v.range[0]))
            out.append(Candidate("range", f"{v.name} <= {v.range[1]}", name=v.name, hi=v.range[1]))
    env = intervals(model, t_end=t_end, prune=True)
    # guards read the clocks after this step's advance
    ahead = {k: ((_add(v[0], model.dt), _add(v[1], model.dt)) if k in model.clocks else v) for k, v in env.items()}
    for a in model.automata:
        unentered = _unentered(model, ahead, a)
        # every other location too: one that only a state of its own or another automaton's
        # unentered location could enter (an edge the intervals cannot rule out) is
        # unentered jointly with those (fuzz seed 21000061: A3 leaves its initial location
        # only where n1 > -1, and n1 changes only on A3's other edges)
        for name in unentered + [n for n in a.location_names if n != a.initial and n not in unentered]:
            out.append(Candidate("locfact", f"{a.name}.{name} => false", automaton=a.name, location=name,
                                 atom=BoolLit(False, ty=BOOL)))
    for name, (lo, hi) in env.items():
        if lo is not None:
            out.append(Candidate("interval", f"{name} >= {lo}", name=name, lo=lo))
        if hi is not None:
            out.append(Candidate("interval", f"{name} <= {hi}", name=name, hi=hi))
        if lo is None and name in model.clocks:
            # the interval analysis loses a clock's lower bound to any ``c = c - 0.1`` it
            # cannot rule out (an edge only a location or another guard disables):
            # Houdini keeps ``c >= 0`` where the model's steps preserve it
            out.append(Candidate("interval", f"{name} >= 0", name=name, lo=Fraction(0)))
    for name, (lo, hi) in sequential_intervals(model, t_end=t_end).items():
        # whole-step bounds where the per-update analysis has none (a clock halved or
        # reset on every step; see sequential_intervals)
        if lo is not None and env.get(name, (None, None))[0] is None:
            out.append(Candidate("interval", f"{name} >= {lo}", name=name, lo=lo))
        if hi is not None and env.get(name, (None, None))[1] is None:
            out.append(Candidate("interval", f"{name} <= {hi}", name=name, hi=hi))
    out.extend(_grid_candidates(model, ahead))
    init = {v.name: Fraction(v.init) for v in model.variables if v.type != BOOL}
    for name, (lo, hi) in env.items():
        # a variable that only grows (or only shrinks) from its initial value: the intervals
        # lose that bound to an update they cannot bound (``1 / s`` under a guard ``s >= 1/3``)
        # (and one whose updates run only in locations never entered: bounded by them, the
        # intervals are wider than its initial value)
        if name in init and (lo is None or lo < init[name]):
            out.append(Candidate("interval", f"{name} >= {init[name]}", name=name, lo=init[name]))
        if name in init and (hi is None or hi > init[name]):
            out.append(Candidate("interval", f"{name} <= {init[name]}", name=name, hi=init[name]))
    for a in model.automata:
        _check_time(t_end)
        for loc in a.locations:
            seen = set()
            edges = [e for e in a.edges if e.target == loc.name or e.source == loc.name]
            for e in edges:
                for atom in _atoms(e.guard):
                    t = to_text(atom)
                    if t in seen:
                        continue
                    seen.add(t)
                    for pol in (True, False):
                        out.append(Candidate("locfact", f"{a.name}.{loc.name} => {'' if pol else '!'}({t})",
                                             automaton=a.name, location=loc.name, atom=atom, polarity=pol))
    return out


def _grid_step(model: Model, clock: str, e: Expr) -> bool:
    """Whether the update ``clock = e`` keeps ``clock`` a whole multiple of ``dt``:
    ``e`` is such a constant, or ``clock`` plus or minus one."""
    def multiple(x: Expr) -> bool:
        v = _number(x)
        return v is not None and (v / model.dt).denominator == 1

    if multiple(e):
        return True
    if isinstance(e, Binary) and e.op in ("+", "-"):
        own = isinstance(e.left, Clock) and e.left.name == clock
        return own and multiple(e.right)
    return False


def _number(e: Expr) -> Fraction | None:
    if isinstance(e, Unary) and e.op == "-":
        v = _number(e.arg)
        return None if v is None else -v
    return e.value if isinstance(e, Num) else None


def _grid_needs(model: Model, clock: str) -> set[tuple[str, str]]:
    """The locations (automaton, location) with an edge whose update of ``clock`` may
    take it off the grid of ``dt`` (:func:`_grid_step`)."""
    out = set()
    for a in model.automata:
        for e in a.edges:
            if any(u.target == clock and not _grid_step(model, clock, u.expr) for u in e.updates):
                out.add((a.name, e.source))
    return out


def _grid_candidates(model: Model, env: Mapping) -> list[Candidate]:
    """``c / dt is a whole number`` for each clock whose every update, on the edges from
    the locations that may be entered, keeps it one: with it, k-induction proves
    ``A[] c != 199.999999999`` at ``dt = 0.05`` (no whole step count gets there), which
    no bound on ``c`` decides. Not decided by Houdini's solver (integrality next to
    nonlinear guards made its rounds time out): see :func:`grid_lemmas`."""
    if model.dt <= 0:
        return []
    dead = {(a.name, loc) for a in model.automata for loc in _unentered(model, env, a)}
    return [Candidate("grid", f"{c} is a whole multiple of {model.dt}", name=c, lo=model.dt)
            for c in model.clocks if _grid_needs(model, c) <= dead]


def _grid_proved(model: Model, c: Candidate, kept: set[str]) -> bool:
    """A grid candidate is an invariant (over the reals) where every location with an edge
    that may move its clock off the grid is proved never entered (``A.l => false`` kept):
    by induction on the steps, the clock starts at 0, advances by ``dt``, and every
    update that runs sets it to a multiple of ``dt`` or adds one to it."""
    assert c.name is not None
    return all(f"{a}.{loc} => false" in kept for a, loc in _grid_needs(model, c.name))


def _unentered(model: Model, env: Mapping, a) -> list[str]:
    """Locations of ``a`` that no path of edges from the initial one enters (edges whose
    guard the intervals ``env`` rule out left out): ``started && a.l => false`` candidates.
    Without them k-induction starts from a state in such a location, whose reward is
    anything the query needs."""
    seen, todo = {a.initial}, [a.initial]
    while todo:
        src = todo.pop()
        for e in a.edges:
            if e.source == src and e.target not in seen and _truth(model, env, e.guard, a.name, src) is not False:
                seen.add(e.target)
                todo.append(e.target)
    return [n for n in a.location_names if n not in seen]


def lemma_terms(enc: Encoder, cands: list[Candidate], keep, s: StateVars) -> list:
    """The kept candidates that fit the encoder's cone, as Z3 terms on state ``s``."""
    return candidate_terms(enc, [cands[i] for i in keep if cands[i].fits(enc)], s)


def grid_lemmas(model: Model, cands: list[Candidate], keep) -> list[Candidate]:
    """The ``grid`` candidates (a clock is a whole multiple of ``dt``) that Houdini's kept
    lemmas ``keep`` prove (:func:`_grid_proved`; over the reals only). Not part of
    ``keep``: integrality next to nonlinear terms can make a solver give up on queries
    (and on the lemma cache's check) it answers without them, so the engines try them
    apart (``movemo.verify.engines._kind0_grid``)."""
    texts = {cands[i].text for i in keep}
    return [c for c in cands if c.kind == "grid" and _grid_proved(model, c, texts)]


_TRANSCENDENTAL = ("cos", "sin", "tanh", "sqrt", "exp")
_CANON: dict = {}  # per process: (id(model), started?) -> (model, encoder, state, {text: (cand, term)}, atoms)


def _substitutable(c: Candidate) -> bool:
    """Its term is a pure function of the state's symbols (no fresh symbols, no side facts)."""
    if c.kind in ("range", "interval", "grid"):
        return True
    if c.kind != "locfact":
        return False
    return c.atom is not None and not any(getattr(n, "fn", None) in _TRANSCENDENTAL for n in iter_nodes(c.atom))


def _canonical(model: Model, started_known: bool):
    key = (id(model), started_known)
    hit = _CANON.get(key)
    if hit is None or hit[0] is not model:
        if len(_CANON) >= 8:  # a long-lived process (tests, mutants) verifies many models
            _CANON.clear()
        other = _CANON.get((id(model), not started_known))
        if other is not None and other[0] is model:  # one encoder, its symbols and atoms for both
            enc, base, atoms = other[1], other[2], other[4]
        else:
            enc = Encoder(model, cone_of(model, (), everything=True), tag="lemma")
            base, atoms = enc.arbitrary_state("c"), {}
        started = True if started_known else z3.Bool(enc._name("started@c"))  # (arbitrary_state's own)
        st = StateVars(base.locs, base.vars, base.clocks, base.psig, started)
        hit = _CANON[key] = (model, enc, st, {}, atoms)
    return hit


def _pairs(canon: StateVars, s: StateVars) -> list:
    out = [(canon.locs[a], t) for a, t in s.locs.items()]
    out += [(canon.vars[v], t) for v, t in s.vars.items()]
    out += [(canon.clocks[c], t) for c, t in s.clocks.items()]
    out += [(canon.psig[k], t) for k, t in s.psig.items()]
    if not isinstance(s.started, bool):
        out.append((canon.started, s.started))
    return out


def prepare_lemma_terms(model: Model, t_end: float | None = None) -> None:
    """Translate every candidate on the canonical states now (the verifier does this in
    the parent while the lemmas are derived, so forked workers inherit the terms).

    Stops at ``t_end`` (``time.monotonic()``): the terms not made then are made by
    :func:`candidate_terms` where they are needed.
    """
    try:
        cands = candidates(model, t_end=t_end)
        for started_known in (False, True):
            _check_time(t_end)
            _, enc, st, cache, atoms = _canonical(model, started_known)
            for n, c in enumerate(cands):
                if n % 64 == 0:
                    _check_time(t_end)
                if _substitutable(c) and c.text not in cache:
                    cache[c.text] = (c, c.term(enc, st, atoms))
    except DeadlineReached:
        return


def candidate_terms(enc: Encoder, cands: list[Candidate], s: StateVars) -> list:
    """``[c.term(enc, s) for c in cands]``, built fast.

    Translating every lemma for every encoder's state was a large share of a run.
    Instead each candidate is translated once per process on a canonical full-model
    state and its symbols are replaced by ``s``'s in one ``z3.substitute`` call: the
    result is the same term (``tests/verify/test_engines.py`` checks that). Candidates
    whose terms create fresh symbols or side facts (transcendental atoms, the linear
    over-approximation) and ``init`` are translated directly.
    """
    out: list = [None] * len(cands)
    sub = []
    fast = not enc.linear and not enc.float64 and s.started is not False  # (the canonical terms are the reals')
    for n, c in enumerate(cands):
        if fast and _substitutable(c):
            sub.append(n)
        else:
            out[n] = c.term(enc, s)
    if not sub:
        return out
    _, cenc, cstate, cache, atoms = _canonical(enc.model, s.started is True)
    terms = []
    for n in sub:
        c = cands[n]
        hit = cache.get(c.text)  # texts are unique within a model (candidates() dedupes them)
        if hit is None or not (hit[0] is c or hit[0] == c):
            hit = cache[c.text] = (c, c.term(cenc, cstate, atoms))
        terms.append(hit[1])
    pairs = _pairs(cstate, s)
    got = z3.substitute(z3.And(*terms), *pairs).children() if len(terms) > 1 and pairs else None
    if got is None or len(got) != len(terms):
        got = [z3.substitute(t, *pairs) if pairs else t for t in terms]
    for n, t in zip(sub, got):
        out[n] = t
    return out


def _simulate_filter(model: Model, cands: list[Candidate], steps: int = 150, seed: int = 0) -> set[int]:
    """Candidates false on a random run (float64 reference semantics): certainly not invariants.

    Only a speed-up for Houdini (fewer terms, fewer rounds); Houdini decides the rest.
    """
    import random

    from movemo.semantics import Interpreter

    rng = random.Random(seed)
    it = Interpreter(model)
    dead: set[int] = set()
    by_loc: dict = {}
    for i, c in enumerate(cands):
        by_loc.setdefault((c.automaton, c.location) if c.kind == "locfact" else None, []).append(i)
    for _ in range(steps):
        sig = {}
        for el in model.signal_elements:
            lo, hi = float(el.lo), float(el.hi)
            sig[el.key] = rng.choice([lo, hi, (lo + hi) / 2, 0.0 if lo <= 0 <= hi else lo, rng.uniform(lo, hi)])
        try:
            r = it.step(sig)
        except (ZeroDivisionError, ValueError, ArithmeticError):
            return dead
        if any(v.startswith("assumption") for v in r.violations):
            it.reset()
            continue
        todo = list(by_loc.get(None, ()))
        for a, loc in r.locations.items():
            todo.extend(by_loc.get((a, loc), ()))
        for i in todo:
            c = cands[i]
            if i in dead or c.kind in ("init", "grid"):  # (float64 clocks are off the grid)
                continue
            try:
                if c.kind == "locfact":
                    ok = bool(it.evaluate(c.atom)) == c.polarity
                elif c.kind == "const":
                    ok = bool(it.variables[c.name]) == c.polarity
                else:
                    v = it.variables[c.name] if c.name in it.variables else it.clocks[str(c.name)]
                    bound = c.lo if c.lo is not None else c.hi
                    ok = bound is not None and ((v >= float(bound)) if c.lo is not None else (v <= float(bound)))
            except (ZeroDivisionError, ValueError, ArithmeticError, KeyError, RuntimeError):
                continue
            if not ok:
                dead.add(i)
    return dead


def houdini(model: Model, timeout: float = 10.0, seed: int = 0, float64: bool = False) -> tuple[int, ...]:
    """Indices of the largest jointly inductive subset of :func:`candidates` (see module doc).

    ``float64``: inductive for the float64 encoding (``Encoder(float64=True)``), the
    lemmas the float64 queries may use: what holds over the reals need not hold for the
    rounded monitor, so each semantics derives its own (``Lemmas.semantics``).

    Houdini runs on each independent part of the model (:func:`lemma_groups`) alone:
    a part's candidates read only its state, and its step is the model's sliced, so
    what is inductive there is inductive in the model, and the union of the parts'
    answers is jointly inductive. One encoding of the whole step made the solver's
    rounds grow faster than the model (see the module docstring); the parts stay small.
    A part whose solver gives up keeps none of its candidates (the others keep theirs).
    """
    cands = candidates(model)
    sim_dead = _simulate_filter(model, cands, seed=seed)
    sim_dead |= {i for i, c in enumerate(cands) if c.kind == "grid"}  # (see grid_lemmas)
    keep: set[int] = set()
    init = {i for i, c in enumerate(cands) if c.kind == "init"}
    for n, (cone, members) in enumerate(lemma_groups(model, cands)):
        enc = Encoder(model, cone, tag="houdini" if n == 0 else f"houdini{n}", float64=float64)
        got = _houdini_part(enc, cands, [i for i in members if i not in sim_dead], timeout, seed)
        # ``init`` is a candidate of every part: kept where every part keeps it
        init = {i for i in init if i in got or i not in members}
        keep |= got
    return tuple(sorted(i for i in keep if cands[i].kind != "init" or i in init))


_GROUPS: dict = {}  # per process: id(model) -> (model, candidate texts, groups)


def lemma_groups(model: Model, cands: list[Candidate]) -> list[tuple[Any, list[int]]]:
    """The cones Houdini runs on, each with the indices of the candidates it decides.

    One cone of the whole model when it has a single independent part (nothing changes
    for such a model). Otherwise one per :func:`movemo.verify.cone.components` part,
    with the candidates that read only its state (``init`` in each); the candidates that
    fit no part (about a variable no automaton reads or writes) are decided on the
    whole model's cone, last.
    """
    texts = tuple(c.text for c in cands)
    hit = _GROUPS.get(id(model))
    if hit is not None and hit[0] is model and hit[1] == texts:
        return hit[2]
    from movemo.verify.cone import components

    parts = components(model)
    everything = cone_of(model, (), everything=True)
    if len(parts) <= 1:
        out = [(everything, list(range(len(cands))))]
    else:
        part_of: dict[tuple[bool, str], int] = {}  # an automaton, variable or clock -> its part (parts share none)
        for n, cone in enumerate(parts):
            part_of.update(((True, name), n) for name in cone.automata)
            part_of.update(((False, name), n) for name in cone.variables | cone.clocks)
        members: list[list[int]] = [[] for _ in parts]
        rest = []
        for i, c in enumerate(cands):
            if c.kind == "init":
                for m in members:
                    m.append(i)
                continue
            n = part_of.get((c.kind == "locfact", str(c.automaton if c.kind == "locfact" else c.name)), -1)
            if n >= 0 and _fits_cone(c, parts[n]):
                members[n].append(i)
            else:
                rest.append(i)
        out = list(zip(parts, members))
        if rest:
            out.append((everything, rest))
    if len(_GROUPS) >= 8:
        _GROUPS.clear()
    _GROUPS[id(model)] = (model, texts, out)
    return out


def _fits_cone(c: Candidate, cone: Any) -> bool:
    """:meth:`Candidate.fits` for a cone (without an encoder)."""
    if c.kind in ("range", "interval", "const", "grid"):
        return c.name in cone.variables or c.name in cone.clocks
    if c.kind == "init":
        return True
    r = reads(c.atom)
    return (c.automaton in cone.automata and r.automata <= cone.automata and r.variables <= cone.variables
            and r.clocks <= cone.clocks and r.all_signals <= cone.signals)


#: of the time left, what a Houdini round with hard candidates (:func:`_hard`) may take
HARD_ROUND_SHARE = 0.3


def _hard(c: Candidate) -> bool:
    """A location fact whose atom is nonlinear (a product of two non-constants, a power, a
    division by a non-constant) or transcendental. One such atom can make a whole
    Houdini round time out (fuzz seed 5000783: ``sqrt(abs(f)) >= s * s`` and ``(-r) ** 3
    != 2`` among 17 candidates: 10 s, and the part kept nothing, the ranges included)."""
    if c.kind != "locfact" or c.atom is None:
        return False
    for n in iter_nodes(c.atom):
        if getattr(n, "fn", None) in _TRANSCENDENTAL or isinstance(n, Pow):
            return True
        if isinstance(n, Binary) and n.op == "/" and not isinstance(n.right, Num):
            return True
        if isinstance(n, Binary) and n.op == "*" and not isinstance(n.left, Num) and not isinstance(n.right, Num):
            return True
    return False


def _houdini_part(enc: Encoder, cands: list[Candidate], members: list[int], timeout: float,
                  seed: int) -> set[int]:
    """Houdini on one encoder's step: the largest jointly inductive subset of ``members``
    (``timeout`` per round; where a round with hard candidates gives up, after a share
    of that, they are dropped and Houdini goes on with the rest: any subset it ends
    with is proved inductive by its last round)."""
    # 1. true in the initial state (psig is irrelevant there: started is false)
    init = enc.initial_state()
    alive = []
    for i in members:
        t = z3.simplify(cands[i].term(enc, init))
        if z3.is_true(t):
            alive.append(i)
    if not alive:
        return set()
    # 2. preserved by a step, all together
    s0 = enc.arbitrary_state("h")
    st = enc.step(s0, 1, rewards=False)
    solver = z3.Solver()
    solver.set("random_seed", seed)
    solver.add(enc.well_formed(s0))
    solver.add(st.constraints)
    solver.add(st.environment)
    pre = dict(zip(alive, candidate_terms(enc, [cands[i] for i in alive], s0)))
    post = dict(zip(alive, candidate_terms(enc, [cands[i] for i in alive], st.post)))
    flags = {i: z3.Bool(f"houdini!{i}") for i in alive}
    for i in alive:
        solver.add(z3.Implies(flags[i], pre[i]))
    alive_set = set(alive)
    hard = {i for i in alive if _hard(cands[i])}
    while alive_set:
        # a round with hard candidates gets a share of the time: where it gives up they go
        solver.set("timeout", max(1, int(1000 * timeout * (HARD_ROUND_SHARE if hard & alive_set else 1))))
        solver.push()
        solver.add(z3.Or(*[z3.Not(post[i]) for i in alive_set]))
        res = solver.check(*[flags[i] for i in alive_set])
        if res == z3.unsat:
            solver.pop()
            break
        if res != z3.sat:
            solver.pop()
            if hard & alive_set:
                alive_set -= hard
                continue
            return set()
        m = solver.model()
        dead = {i for i in alive_set if not z3.is_true(m.eval(post[i], model_completion=True))}
        solver.pop()
        if not dead:  # should not happen; be safe
            return set()
        alive_set -= dead
    return alive_set
