"""Liveness over infinite runs: ``A<> φ``, ``E[] φ``, ``φ --> ψ`` and reward farming (SPEC 4, 6).

A counterexample to ``A<> φ`` / ``φ --> ψ``, a witness of ``E[] φ`` and a farming run
are *lassos*: a finite trace whose steps ``k..n`` repeat for ever. They are found by
bounded search with loop constraints on the unrolling (:func:`_LassoSearch`): at depth
n, the state after step n must be *loop-equivalent* (:class:`LoopRule`) to the state
after step k-1 for some k, which makes repeating the inputs of steps k..n an infinite
run with the same observations in every round.

Loop equivalence (why a lasso over clocks is sound). Two states are equivalent when
they agree on every location, variable and clock of the query's cone of influence and,
where ``prev(·)`` is read, on the previous signals read through it. Components outside
the cone are not compared: they cannot influence the query (slicing is exact). A clock
grows without bound, so equality would forbid every loop in which it is not reset;
instead a clock that the cone reads *only* in comparisons with constants (``c > 1.5``,
never in arithmetic, an update or a comparison with another term) is compared by
region: equal, or both above the largest constant it is compared with (``M``). From two
such states the same inputs give the same truth of every guard, reward and property
atom, and the relation is kept by every step (a clock above ``M`` stays above it until
a reset makes both equal), so the repeated run shows the same observations for ever.
The replay checks the same relation on the exact reference semantics.

Clocks that grow for ever. A clock that is never reset on the run and is read in
arithmetic never repeats, so a run that stays in one location for ever (a counterexample
of ``A<> φ`` where φ is never entered, a witness of ``E[] φ``) has no lasso under the
relation above. A loop that closes on everything else is still accepted where Z3 proves
(:func:`_clock_tail`) that from *every* state agreeing with the one before the loop, with
each clock at least its least value on the loop, the loop's inputs give defined steps,
the same truth of the query's formulas in each step, and such a state again: by
induction every round shows what the first one shows. The clocks of such a lasso differ
at the loop ends (and a reward that reads them may differ between rounds); the relation
is checked first, and this proof only where it fails.

Proofs:

- ``A<> φ``, and ``E[] φ`` impossible (``unreachable``): **k-liveness with a bounded
  count** (Claessen and Sörensson 2012): the count of steps on which φ has not yet
  held is at most K on every run when no path of K steps from the initial state
  avoids φ; the search checks that at every depth before it looks for a loop. When the
  count is not bounded, a **ranking function** over the derived invariants: a
  variable or clock r (or -r) with ``r >= L`` on every step that still avoids φ and
  ``r`` dropping by at least δ > 0 on each such step, from every state allowed by the
  lemmas (:func:`_ranking`).
- ``φ --> ψ``: ``A[] φ => ψ`` (proved by the safety engines), or a bounded response
  from every lemma state (φ at a step implies ψ within K steps), or a ranking function
  on the steps that avoid ψ. Where that safety query met a model error (SPEC 6: a
  reachable undefined step) and the lasso search decides nothing, the error is the
  answer (:func:`_model_error_answer`).
- not farmable: after K steps without progress the (selected) reward is ``<= 0`` at the
  next step without progress, from every lemma state (K = 0: a per-step bound). Every
  step of a loop repeated for ever is preceded by K steps of the loop, so its reward is
  then ``<= 0`` and so is the loop's sum. Or: no path of K steps avoids progress.
"""

from __future__ import annotations

import dataclasses
import random
import time
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import z3

from movemo.lang import expr as ex
from movemo.lang.expr import At, AutoReward, Binary, Call, Clock, Expr, Num, Pow, TotalReward, Unary, iter_nodes, reads
from movemo.lang.model import Model
from movemo.lang.properties import Property
from movemo.semantics import Interpreter, State, StepResult
from movemo.verify import witness
from movemo.verify.cone import Cone, _automaton_exprs, cone_of
from movemo.verify.encode import Encoder, StateVars, q, value_of
from movemo.verify.engines import SEEDS, SHORT_TRY, Budget, Lemmas, _reason
from movemo.verify.results import InternalError, QueryResult, Trace, Verdict, VerifyOptions

__all__ = ["LoopRule", "loop_rule", "lasso_rule", "check_liveness", "check_lasso", "check_lasso_trace",
           "check_lasso_inputs", "FarmResult", "farm",
           "LIVE_DEPTH"]

LIVE_DEPTH = 30  # [steps] default bound of the lasso search (VerifyOptions.depth caps it)


# -- loop equivalence ------------------------------------------------------------------
@dataclass(frozen=True)
class LoopRule:
    """What two states must share for a loop between them (see the module docstring)."""

    cone: Cone                                               # what the loop compares (see _influence)
    exact_clocks: frozenset[str]
    region_clocks: tuple[tuple[str, Fraction | None], ...]   # clock -> M (None: never read)
    prev_keys: frozenset[str]                                # signals read through prev(·)
    encoding: Cone | None = None                             # the slice encoded (default: ``cone``)
    rewards_repeat: bool = False                             # a loop on growing clocks repeats the rewards too

    @property
    def encoded(self) -> Cone:
        return self.encoding if self.encoding is not None else self.cone

    def z3_equal(self, enc: Encoder, a: StateVars, b: StateVars) -> Any:
        """The relation on two encoder states (``False`` when ``a`` is initial and prev is read)."""
        if self.prev_keys and (a.started is False) != (b.started is False):
            return z3.BoolVal(False)
        eqs = [a.locs[n] == b.locs[n] for n in a.locs if n in self.cone.automata]
        eqs += [a.vars[n] == b.vars[n] for n in a.vars if n in self.cone.variables]
        eqs += [a.clocks[c] == b.clocks[c] for c in self.exact_clocks if c in a.clocks]
        for c, m in self.region_clocks:
            if m is not None and c in a.clocks:
                eqs.append(z3.Or(a.clocks[c] == b.clocks[c], z3.And(a.clocks[c] > q(m), b.clocks[c] > q(m))))
        eqs += [a.psig[key] == b.psig[key] for key in self.prev_keys if key in a.psig]
        return z3.And(*eqs) if eqs else z3.BoolVal(True)

    def states_equal(self, a: State, b: State) -> str | None:
        """``None`` if two interpreter states are related, else what differs."""
        la, lb = dict(a.locations), dict(b.locations)
        for n in sorted(self.cone.automata):
            if la[n] != lb[n]:
                return f"location of {n}: {la[n]} vs {lb[n]}"
        va, vb = dict(a.variables), dict(b.variables)
        for n in sorted(self.cone.variables):
            if va[n] != vb[n]:
                return f"variable {n}: {va[n]} vs {vb[n]}"
        ca, cb = dict(a.clocks), dict(b.clocks)
        regions = dict(self.region_clocks)
        for c in sorted(self.cone.clocks):
            m = regions.get(c, "exact")
            if m is None or ca[c] == cb[c]:
                continue
            if m == "exact" or not (ca[c] > m and cb[c] > m):
                return f"clock {c}: {ca[c]} vs {cb[c]}"
        if self.prev_keys:
            if a.prev_signals is None or b.prev_signals is None:
                return "previous signals: the initial state has none"
            pa, pb = dict(a.prev_signals), dict(b.prev_signals)
            for key in sorted(self.prev_keys):
                if pa[key] != pb[key]:
                    return f"previous {key}: {pa[key]} vs {pb[key]}"
        return None


def _cone_exprs(model: Model, cone: Cone, exprs: list[Expr]) -> list[Expr]:
    out = list(exprs) + list(model.assumptions)
    for a in model.automata:
        if a.name in cone.automata:
            out.extend(_automaton_exprs(a))
    if any(isinstance(n, TotalReward) for e in exprs for n in iter_nodes(e)):
        out.append(model.reward)
    return out


def _clock_uses(e: Expr, out: dict, parent_ok: bool = False) -> None:
    """``out[c]``: the constants clock c is compared with, or ``"exact"`` for any other read."""
    if isinstance(e, Clock):
        if not parent_ok:
            out[e.name] = "exact"
        return
    if isinstance(e, Binary) and e.op in ex.COMPARE_OPS:
        for side, other in ((e.left, e.right), (e.right, e.left)):
            if isinstance(side, Clock) and isinstance(other, Num):
                if out.get(side.name) != "exact":
                    out.setdefault(side.name, []).append(other.value)
            else:
                _clock_uses(side, out)
        return
    for n in ex.children(e):
        _clock_uses(n, out)


def _nonneg(e: Expr, positive: bool = False) -> bool:
    """``e >= 0`` (``> 0`` with ``positive``) for every value of what it reads, by its form."""
    if isinstance(e, Num):
        return e.value > 0 if positive else e.value >= 0
    if isinstance(e, Call) and e.fn == "exp":
        return True
    if isinstance(e, Call) and e.fn in ("abs", "sqrt") and not positive:
        return True
    if isinstance(e, Call) and e.fn == "max":
        return any(_nonneg(a, positive) for a in e.args)
    if isinstance(e, Call) and e.fn == "min":  # clamp(x, lo, hi) is min(max(x, lo), hi) here
        return all(_nonneg(a, positive) for a in e.args)
    if isinstance(e, Binary) and e.op == "+":
        return (_nonneg(e.left) and _nonneg(e.right, positive)) or (_nonneg(e.left, positive) and _nonneg(e.right))
    if isinstance(e, Binary) and e.op == "*":
        return _nonneg(e.left, positive) and _nonneg(e.right, positive)
    if isinstance(e, Pow) and not positive:
        return e.exponent % 2 == 0
    return False


def _nonzero_constant(e: Expr) -> bool:
    if isinstance(e, Unary) and e.op == "-":
        return _nonzero_constant(e.arg)
    return isinstance(e, Num) and e.value != 0


def _at_most(e: Expr, bound: int) -> bool:
    """``e <= bound`` for every value of what it reads, by its form (a min with a constant: a clamp)."""
    if isinstance(e, Num):
        return e.value <= bound
    if isinstance(e, Call) and e.fn == "min":
        return any(_at_most(a, bound) for a in e.args)
    if isinstance(e, Call) and e.fn == "max":
        return all(_at_most(a, bound) for a in e.args)
    return False


def _partial(e: Expr) -> bool:
    """Whether evaluating ``e`` can fail (SPEC 3's model errors), by its form: a division
    by what may be zero, a negative power of it, ``sqrt`` of what may be negative,
    ``exp`` of what may overflow (``exp(clamp(x, -20, 5))``, ``1 / (abs(x) + 0.5)`` cannot)."""
    for n in iter_nodes(e):
        if isinstance(n, Binary) and n.op == "/" and not _nonneg(n.right, True) and not _nonzero_constant(n.right):
            return True
        if isinstance(n, Call) and n.fn == "sqrt" and not _nonneg(n.args[0]):
            return True
        if isinstance(n, Call) and n.fn == "exp" and not _at_most(n.args[0], 700):
            return True
        if isinstance(n, Pow) and n.exponent < 0 and not _nonneg(n.base, True):
            return True
    return False


def _influence(model: Model, exprs: list[Expr]) -> tuple[set, set, set, set]:
    """The locations (automata), variables, clocks and previous signals whose values can
    change, over a run, the values of ``exprs``, whether the environment accepts an
    input, or whether a step is defined: what a loop must repeat.

    A fixpoint: what an expression reads; a variable or clock brings the location and
    every guard of each automaton that assigns it (which edge fires) and the assigned
    expressions; a location brings its automaton's guards and rewards; the combined
    reward brings its expression. The assumptions are read at every step, and so is
    every automaton with an expression that can fail (a division by a non-constant,
    ``sqrt``, ``exp``): whether a later round stops with a model error must not depend
    on what the loop does not compare. Everything else follows: from states that agree
    on these, the same inputs give the same values of ``exprs`` for ever.
    """
    autos: set = set()
    vs: set = set()
    cs: set = set()
    ps: set = set()
    writers: dict = {}
    for a in model.automata:
        for e in a.edges:
            for u in e.updates:
                writers.setdefault(u.target, {}).setdefault(a.name, []).append(u.expr)
    todo = list(exprs) + list(model.assumptions)
    if _partial(model.reward):
        todo.append(model.reward)
    new_autos = [a.name for a in model.automata if any(_partial(x) for x in _automaton_exprs(a))]

    def writer(name: str) -> None:
        for a, assigned in writers.get(name, {}).items():
            new_autos.append(a)
            todo.extend(assigned)

    while todo or new_autos:
        while new_autos:
            name = new_autos.pop()
            if name not in autos:
                autos.add(name)
                a = model.automaton(name)
                todo.extend(e.guard for e in a.edges)
                todo.extend(loc.reward for loc in a.locations)
                if any(_partial(x) for x in _automaton_exprs(a)):
                    todo.extend(_automaton_exprs(a))
        if not todo:
            continue
        for n in iter_nodes(todo.pop()):
            if isinstance(n, ex.Var) and n.name not in vs:
                vs.add(n.name)
                writer(n.name)
            elif isinstance(n, Clock) and n.name not in cs:
                cs.add(n.name)
                writer(n.name)
            elif isinstance(n, (At, AutoReward)):
                new_autos.append(n.automaton)
            elif isinstance(n, TotalReward):
                todo.append(model.reward)
                new_autos.extend(name for name, _w in model.weights)
            elif isinstance(n, ex.Signal) and n.prev:  # prev(x) of the checked tree
                ps.add(n.key)
    return autos, vs, cs, ps


def loop_rule(model: Model, exprs: list[Expr]) -> LoopRule:
    """The loop equivalence for a query reading ``exprs``: what :func:`_influence` finds
    is compared (clocks by region where they are only compared with constants); the
    slice encoded is the query's cone, with every assumption."""
    autos, vs, cs, prev_keys = _influence(model, exprs)
    # the encoded slice holds what the loop compares: the automata whose steps can fail too
    failing: list[Expr] = [x for a in model.automata if a.name in autos for x in _automaton_exprs(a) if _partial(x)]
    # ... and those automata themselves (what they read alone would leave their step out)
    failing += [AutoReward(a.name, ty="real") for a in model.automata
                if a.name in autos and any(_partial(x) for x in _automaton_exprs(a))]
    base = cone_of(model, list(exprs) + failing + ([model.reward] if _partial(model.reward) else []))
    sigs = set(base.signals) | set(reads(*model.assumptions).all_signals)
    cone = Cone(base.automata, base.variables, base.clocks, frozenset(sigs), tuple(range(len(model.assumptions))))
    all_exprs = _cone_exprs(model, cone, exprs)
    uses: dict = {}
    for e in all_exprs:
        _clock_uses(e, uses)
    compared = Cone(cone.automata & autos, cone.variables & vs, cone.clocks & cs, cone.signals, cone.assumptions)
    exact, region = set(), []
    for c in sorted(compared.clocks):
        u = uses.get(c)
        if u == "exact":
            exact.add(c)
        else:
            region.append((c, max(u) if u else None))
    return LoopRule(compared, frozenset(exact), tuple(region), frozenset(prev_keys & sigs), encoding=cone)


# -- goals: what a lasso must show ------------------------------------------------------
@dataclass
class _Goal:
    """Per-step facts that every step of the lasso must satisfy, and the loop's condition."""

    every: Callable[[Encoder, Any, list], Any] | None          # (enc, step, side facts) -> a fact of each step
    loop: Callable[[Encoder, list, int, int], Any] | None = None  # (enc, steps, n, k) -> extra loop fact


def _holds(enc: Encoder, e: Expr, st, side: list) -> Any:
    t = enc.holds(e, st)
    side.extend(enc.take_side_facts())
    return t


# -- the lasso search -------------------------------------------------------------------
@dataclass
class _Found:
    inputs: list
    loop_start: int
    approximated: bool
    model: Any = None             # the Z3 model (to refine transcendental bounds at its points)


class _LassoSearch:
    """BMC from the initial state: every step meets ``goal.every``; at each depth, first
    whether any such path exists (if not, the count is bounded: a proof), then a loop."""

    def __init__(self, model: Model, rule: LoopRule, goal: _Goal, seed: int = 0):
        self.model, self.rule, self.goal = model, rule, goal
        self.enc = Encoder(model, rule.encoded)
        self.s = z3.Solver()
        self.seed = seed
        self.s.set("random_seed", seed)
        self.u = self.enc.unroll(0)
        self.facts: list = []          # per step: the goal fact (for loop conditions)
        # called once the short tries of a check timed out: True stops that check (unknown)
        self.on_stall: Callable[[], bool] | None = None
        self.stalled = False           # ... and it did

    def depth(self) -> int:
        return len(self.u.steps)

    def extend(self) -> None:
        st = self.enc.extend(self.u)
        self.s.add(st.constraints)
        self.s.add(st.environment)
        # a run that divides by zero (or takes sqrt of a negative) stops with a model
        # error (the sanity checks report it): it is no infinite run, so no lasso
        self.s.add([z3.Not(d.condition) for d in st.divisions if d.undefined])
        side: list = []
        f = self.goal.every(self.enc, st, side) if self.goal.every else None
        self.s.add(side)
        if f is not None:
            self.s.add(f)

    def any_path(self, budget: Budget, extra: Any = None):
        """Is there a path of the current depth meeting the goal (and ``extra``)? When
        there is, ``self.last_inputs`` holds its inputs (the seed of a concrete lasso)."""
        self.last_inputs = None
        if extra is not None:
            self.s.push()
            self.s.add(extra)
        try:
            res = self._portfolio(budget)
            if res == z3.sat:
                steps = self.u.read(self.s.model())
                self.last_inputs = witness.complete_inputs(self.model, [dict(x.signals) for x in steps])
            return res
        finally:
            if extra is not None:
                self.s.pop()

    def _portfolio(self, budget: Budget, *assumptions):
        """NOTES: query times are heavy-tailed; short tries with a few seeds, then the rest."""
        for i in range(SEEDS):
            self.s.set("random_seed", self.seed + i)
            self.s.set("timeout", max(1, min(budget.ms(), int(SHORT_TRY * 1000))))
            res = self.s.check(*assumptions)
            if res != z3.unknown or ("timeout" not in self.s.reason_unknown() and "canceled" not in \
                    self.s.reason_unknown()):
                return res
        if self.on_stall is not None and self.on_stall():
            self.stalled = True
            return z3.unknown
        self.s.set("random_seed", self.seed)
        self.s.set("timeout", budget.ms())
        return self.s.check(*assumptions)

    def loop(self, budget: Budget, assume: tuple = ()):
        """``(result, found)``: a lasso at the current depth, if any (under the assumptions
        ``assume``)."""
        n = self.depth()
        enc, u = self.enc, self.u
        options = []
        for k in range(1, n + 1):
            eq = self.rule.z3_equal(enc, u.states[k - 1], u.states[n])
            if z3.is_false(eq):
                continue
            extra = self.goal.loop(enc, u.steps, n, k) if self.goal.loop else None
            options.append((k, eq if extra is None else z3.And(eq, extra)))
        if not options:
            return z3.unsat, None
        pick = z3.Int(f"lasso!k@{n}")
        self.s.push()
        try:
            self.s.add(z3.Or(*[z3.And(pick == k, c) for k, c in options]))
            res = self._portfolio(budget, *assume)
            if res != z3.sat:
                return res, None
            m = self.s.model()
            k = int(value_of(m.eval(pick, model_completion=True)))
            steps = u.read(m)
            algebraic = any(z3.is_algebraic_value(m.eval(t, model_completion=True))
                            for st in u.steps for t in st.sig.values())
            found = witness.complete_inputs(self.model, [dict(s.signals) for s in steps])
            return res, _Found(found, k, u.approximated or algebraic, m)
        finally:
            self.s.pop()

    def refine(self, found: _Found) -> bool:
        """After a spurious lasso: facts tight at its points, valid for every input."""
        pins = self.enc.pin_transcendental(found.model) if found.model is not None else []
        self.s.add(pins)
        return bool(pins)

    def find(self, budget: Budget, accept) -> tuple[Any, Any, str | None]:
        """A lasso at this depth that ``accept`` takes: ``(res, trace, spurious reason)``,
        refining the over-approximation up to four times (as BMC does)."""
        why = None
        for _ in range(5):
            res, found = self.loop(budget)
            if res != z3.sat:
                return res, None, why
            trace, why = accept(found)
            if trace is not None:
                return res, trace, None
            trace = self._at_exact_points(budget, found, accept)
            if trace is not None:
                return z3.sat, trace, None
            if not self.refine(found):
                break
        return z3.unknown, None, why

    def _at_exact_points(self, budget: Budget, found: _Found, accept):
        """After a spurious lasso: one short try with the arguments of exp, cos, sin and tanh
        at 0 (:meth:`Encoder.exact_points`, as assumptions), the one rational point where
        each is rational, so that the replay can confirm what the solver finds there
        (fuzz seed 7000195: ``cos(speedX) == track[18]`` holds over rational inputs only
        at ``speedX = 0``; every lasso near the solver's irrational points was spurious).
        The accepted trace, or None."""
        exact = self.enc.exact_points(found.model) if found.model is not None else []
        if not exact or budget.left() <= 0:
            return None
        res, again = self.loop(budget.capped(min(EXACT_POINTS_TRY, budget.left() / 4)), tuple(exact))
        if res != z3.sat or again is None:
            return None
        return accept(again)[0]


EXACT_POINTS_TRY = 2.0  # [s] at most, for a lasso search at the exact points (_LassoSearch._at_exact_points)


def _state_key(rule: LoopRule, st: State) -> tuple:
    """Equal keys iff the two states are related by ``rule`` (see :meth:`LoopRule.states_equal`)."""
    locs, vars_, clocks = dict(st.locations), dict(st.variables), dict(st.clocks)
    regions = dict(rule.region_clocks)
    ck = []
    for c in sorted(rule.cone.clocks):
        m = regions.get(c, "exact")
        ck.append(clocks[c] if m == "exact" else (None if m is None else (clocks[c] if clocks[c] <= m else "above")))
    prev = None
    if rule.prev_keys:
        prev = None if st.prev_signals is None else tuple(dict(st.prev_signals)[k] for k in sorted(rule.prev_keys))
    return (tuple(locs[a] for a in sorted(rule.cone.automata)), tuple(vars_[v] for v in sorted(rule.cone.variables)),
            tuple(ck), prev)


_TAIL_TRIES = (1, 4, 12, 30)   # repeats of a clockless state at which a clock-tail loop is tried


def _constant_tail(model: Model, rule: LoopRule, prefix: list[dict], judge, values, tail: int = 40,
                   t_end: float | None = None) -> _Found | None:
    """A concrete lasso: the prefix, then its last input repeated until the state repeats
    (steady driving, standing still). Cheap, and checked exactly like any lasso. First
    under the loop equivalence; then, where that finds none, comparing the state without
    its clocks: a loop on which a clock keeps growing is checked by :func:`_clock_tail`
    (a few tries, each a small Z3 query)."""
    if not prefix:
        return None
    for seed in _tail_seeds(model, prefix):
        found = _repeat_tail(model, rule, seed, judge, values, tail, rule, None, t_end) or \
            _repeat_tail(model, rule, seed, judge, values, tail, _clockless(rule), _TAIL_TRIES, t_end)
        if found is not None:
            return found
    return None


def _tail_seeds(model: Model, prefix: list[dict]) -> list[list[dict]]:
    """The prefixes whose last input :func:`_constant_tail` repeats: ``prefix`` itself,
    then ``prefix`` followed by every signal at the bottom, and at the top, of its range.

    A ``-->`` counterexample path ends where ``φ`` holds, and repeating that input often
    brings ``ψ`` back: ``(s0 < 1/3) --> A0.l0`` where A0 leaves its trap only while
    ``s0 <= 1/3`` and the environment never lets ``s0`` decrease (fuzz seed 8000298) is
    violated by any run that stays above 1/3 after a step below it, a loop that the
    lasso search under the loop equivalence never closes (a clock grows for ever), but
    ``s0 = 0.45`` repeated, with the clock tail's proof, does. Every candidate is checked
    like any lasso (:func:`check_lasso`): an input the environment refuses ends it."""
    seeds = [prefix]
    for side in (0, 1):
        corner = {el.key: (el.lo, el.hi)[side] for el in model.signal_elements}
        if corner != prefix[-1]:
            seeds.append([*prefix, corner])
    return seeds


def _repeat_tail(model: Model, rule: LoopRule, prefix: list[dict], judge, values, tail: int, keyed: LoopRule,
                 tries: tuple[int, ...] | None, t_end: float | None = None) -> _Found | None:
    """:func:`_constant_tail` with states keyed by ``keyed``: a repeated key closes a loop
    from its first visit (``tries`` None), or from its last visit at the ``tries``-th repeats.
    ``t_end`` (a ``time.monotonic()`` instant): give up then (each check replays the run)."""
    it = witness.exact_interpreter(model)
    seen = {_state_key(keyed, it.state()): (0, 0)}   # key -> (first or last step, repeats)
    inputs: list[dict] = []
    for j in range(1, len(prefix) + tail + 1):
        if t_end is not None and time.monotonic() > t_end:
            return None
        sv = prefix[j - 1] if j <= len(prefix) else prefix[-1]
        try:
            r = it.step(sv)
        except (ZeroDivisionError, ValueError):
            return None
        if [v for v in r.violations if v.startswith(("signal ", "assumption"))]:
            return None
        inputs.append(sv)
        key = _state_key(keyed, it.state())
        i, repeats = seen.get(key, (None, 0))
        seen[key] = (j if tries is not None or i is None else i, repeats + 1)
        if i is None or j <= len(prefix) - 1 or (tries is not None and repeats + 1 not in tries):
            continue
        if check_lasso(model, rule, inputs, i + 1, judge, values)[0] is None:
            return _Found(list(inputs), i + 1, False)
    return None


# -- replaying a lasso ------------------------------------------------------------------
def _run(model: Model, inputs: list[dict]) -> tuple[list[StepResult], list[State], Any, str]:
    it = witness.exact_interpreter(model)
    results: list[StepResult] = []
    states = [it.state()]
    for n, sv in enumerate(inputs, 1):
        try:
            r = it.step(sv)
        except (ZeroDivisionError, ValueError) as e:
            return results, states, it, f"step {n}: {e}"
        env = [v for v in r.violations if v.startswith(("signal ", "assumption"))]
        if env:
            return results, states, it, f"step {n}: {env[0]}"
        results.append(r)
        states.append(it.state())
    return results, states, it, ""


#: what :func:`check_lasso` says where the query itself is undefined (a division by zero)
UNDEFINED_QUERY = "the query is undefined"


def check_lasso(model: Model, rule: LoopRule, inputs: list[dict], loop_start: int,
                judge: Callable[[list[dict], int], str | None],
                values: dict[str, Expr]) -> tuple[str | None, list[StepResult]]:
    """Replay a lasso through the exact reference semantics.

    ``values`` names expressions evaluated after every step; ``judge(per_step, k)``
    says what is wrong with them (``None``: the lasso shows what it should). Returns
    ``(problem or None, steps)``.
    """
    results, states, _it, why = _run(model, inputs)
    if why:
        return why, results
    # evaluate the named expressions step by step (a second run: the interpreter's post-state),
    # with the error bounds of cos, sin, ... (movemo.balls): the formulas, and the guards taken
    # on the way, must be decided over the reals, as in witness.replay; a comparison the
    # 60-digit values cannot decide (`exp(w) * exp(-w) == 1`) shows nothing
    from movemo.balls import CheckedExactOps, Undecided

    it2 = Interpreter(model, exact=True, ops=CheckedExactOps)
    per_step = []
    for k, sv in enumerate(inputs, 1):
        try:
            it2.step(sv)
            per_step.append({name: it2.evaluate(e) for name, e in values.items()})
        except witness.UNDEFINED as e:  # the query divides by zero there: the lasso shows nothing
            return f"{UNDEFINED_QUERY} at step {k}: {e}", results
        except Undecided as e:
            return f"step {k}: not decided over the reals ({e})", results
    n = len(inputs)
    diff = rule.states_equal(states[loop_start - 1], states[n])
    if diff is not None and diff.startswith("clock ") and _clockless(rule).states_equal(states[loop_start - 1],
                                                                                        states[n]) is None:
        diff = _clock_tail(model, rule, inputs, loop_start, states, per_step, values, results)
    if diff is not None:
        return f"the state after step {n} differs from the state after step {loop_start - 1}: {diff}", results
    problem = judge(per_step, loop_start)
    return problem, results


def _clockless(rule: LoopRule) -> LoopRule:
    """``rule`` without its clocks: what must still be equal when the clocks may diverge."""
    return dataclasses.replace(rule, cone=dataclasses.replace(rule.cone, clocks=frozenset()),
                               exact_clocks=frozenset(), region_clocks=())


#: [ms] Z3's limit on one clock-tail proof (a small query: every input is a constant)
TAIL_PROOF_MS = 1500


def _z3_value(v: Any) -> Any:
    return z3.BoolVal(v) if isinstance(v, bool) else q(Fraction(v))


def _fixed(enc: Encoder, rule: LoopRule, sv: StateVars, st: State) -> list:
    """``sv`` agrees with the concrete ``st`` on every location, variable and previous signal
    the loop compares (clocks excepted)."""
    locs, vars_ = dict(st.locations), dict(st.variables)
    out = [sv.locs[a] == enc.loc_index[a][locs[a]] for a in sorted(rule.cone.automata) if a in sv.locs]
    out += [sv.vars[v] == _z3_value(vars_[v]) for v in sorted(rule.cone.variables) if v in sv.vars]
    if rule.prev_keys and st.prev_signals is not None:
        prev = dict(st.prev_signals)
        out += [sv.psig[key] == q(Fraction(prev[key])) for key in sorted(rule.prev_keys) if key in sv.psig]
    return out


def _clock_tail(model: Model, rule: LoopRule, inputs: list[dict], loop_start: int, states: list[State],
                per_step: list[dict], values: dict[str, Expr], results: list[StepResult]) -> str | None:
    """A loop that closes on everything but clocks (which grow by dt unless reset): ``None``
    if Z3 proves that repeating it for ever repeats its observations, else why not.

    S: the states equal to the one before the loop (after step ``loop_start - 1``) on the
    compared locations, variables and previous signals, with each compared clock at least
    its least value on the loop (everything else free). The proof: from EVERY state of S,
    with the loop's inputs (constants; the environment accepts them in every round as in
    the replayed one: it reads only them and the previous signals), every step is defined,
    every named value (``values``) is what it was in the replayed round, and the state
    after the loop is in S again. The state before the loop is in S, so by induction
    every round is accepted, defined, shows the same observations and ends in S: the
    lasso is an infinite run, although no clock need ever repeat. (A model with clocks
    that are never reset has no lasso under equality; this is how one is shown.) A
    reward that reads a growing clock and is not part of the query need not repeat (the
    loop is first sought under the loop equivalence, where everything repeats), unless
    ``rule.rewards_repeat`` asks for it (the loop's reward summed for ever, in replay)."""
    from movemo.semantics import Interpreter

    n, first = len(inputs), states[loop_start - 1]
    paid = [r.rewards for r in results[loop_start - 1:]] if rule.rewards_repeat else []
    if any(not isinstance(v, (bool, int, Fraction)) for row in per_step + paid for v in row.values()):
        return "a value of the loop is not exact"
    enc = Encoder(model, rule.encoded)
    pre = enc.arbitrary_state("tail")
    compared = sorted(c for c in rule.cone.clocks if c in pre.clocks)
    least = {c: min(Fraction(dict(states[j].clocks)[c]) for j in range(loop_start - 1, n + 1)) for c in compared}
    hyp = enc.well_formed(pre) + _fixed(enc, rule, pre, first) + [pre.clocks[c] >= q(least[c]) for c in compared]
    if loop_start > 1:
        hyp.append(pre.started == True)  # noqa: E712  (a Z3 Bool)
    norm = Interpreter(model, exact=True)
    goal: list = []
    cur = pre
    for j in range(loop_start, n + 1):
        flat = norm.normalize_signals(inputs[j - 1])
        st = enc.step(cur, j, {el.key: q(Fraction(flat[el.key])) for el in enc.elements})
        # the environment reads only the inputs and the previous ones, which are the same
        # in every round (the loop closes on the previous signals read): the replay checked it
        hyp += st.constraints + st.environment
        for name, e in values.items():
            side: list = []
            t = _holds(enc, e, st, side)
            hyp += side
            v = per_step[j - 1][name]
            goal.append(t == (z3.BoolVal(bool(v)) if z3.is_bool(t) else _z3_value(v)))
        # defined: the step and the named values (their divisions are noted by _holds too)
        goal += [z3.Not(d.condition) for d in st.divisions if d.undefined]
        if rule.rewards_repeat:
            goal += [t == _z3_value(results[j - 1].rewards[a]) for a, t in sorted(st.rewards.items())]
        cur = st.post
    goal += _fixed(enc, rule, cur, first) + [cur.clocks[c] >= q(least[c]) for c in compared]
    s = z3.Solver()
    s.set("timeout", TAIL_PROOF_MS)
    s.add(hyp)
    res = s.check(z3.Not(z3.And(*goal)))
    if res == z3.unsat:
        return None
    clocks = ", ".join(compared)
    return f"clock(s) {clocks} differ and the loop is not proved to repeat ({res})"


def _rounded(inputs: list[dict], keys: set, digits: int, model: Model) -> list[dict]:
    scale = Fraction(10) ** digits
    bounds = {el.key: (el.lo, el.hi) for el in model.signal_elements}
    out = []
    for st in inputs:
        d = dict(st)
        for key in keys:
            lo, hi = bounds[key]
            d[key] = min(max(Fraction(round(d[key] * scale)) / scale, lo), hi)
        out.append(d)
    return out


def _accept(model: Model, rule: LoopRule, found: _Found, judge, values, query: str,
            budget: Budget | None = None) -> tuple[Trace | None, str]:
    """The lasso as a replayed trace (inputs rounded where the lasso still holds), or why not."""
    keys = set(rule.cone.signals)
    ok = lambda inputs: check_lasso(model, rule, inputs, found.loop_start, judge, values)[0] is None  # noqa: E731
    inputs = None
    for digits in range(7):
        trial = _rounded(found.inputs, keys, digits, model)
        if ok(trial):
            inputs = trial
            break
    if inputs is None:
        problem, _ = check_lasso(model, rule, found.inputs, found.loop_start, judge, values)
        if problem is not None:
            if found.approximated:
                return None, f"spurious lasso (found through over-approximated functions): {problem}"
            if witness.first_error(model, found.inputs) is not None:
                return None, f"the lasso runs into a model error: {problem}"
            if problem.startswith(UNDEFINED_QUERY):  # the solver's x / 0 is any value: no lasso
                return None, f"no lasso: {problem}"
            raise InternalError(f"lasso for {query!r} does not replay: {problem}")
        inputs = found.inputs
    inputs = _nicen(model, inputs, keys, ok, min(0.5, max(0.05, budget.left() / 8)) if budget else 0.25)
    problem, steps = check_lasso(model, rule, inputs, found.loop_start, judge, values)
    if problem is not None:
        raise InternalError(f"nicened lasso for {query!r} does not replay: {problem}")
    return dataclasses.replace(witness.to_trace(model, query, steps), loop_start=found.loop_start), ""


def _nicen(model: Model, inputs: list[dict], keys: set, ok, seconds: float) -> list[dict]:
    """Greedy rounding of one input at a time while the lasso still holds (as witness.nicen)."""
    t_end = time.monotonic() + seconds
    bounds = {el.key: (el.lo, el.hi, el.typical) for el in model.signal_elements}
    inputs = [dict(x) for x in inputs]
    for n in range(len(inputs)):
        for key in sorted(keys):
            v = inputs[n][key]
            if v.denominator == 1 and abs(v) < 1000:
                continue
            for c in witness._round_candidates(v, *bounds[key]):
                if time.monotonic() > t_end:
                    return inputs
                if c == v:
                    break
                trial = [dict(x) for x in inputs]
                trial[n][key] = c
                if ok(trial):
                    inputs = trial
                    break
    return inputs


# -- proofs -----------------------------------------------------------------------------
def _lemma_state(model: Model, enc: Encoder, lemmas: Lemmas, solver: z3.Solver, tag: str) -> StateVars:
    from movemo.verify.invariants import lemma_terms

    pre = enc.arbitrary_state(tag)
    solver.add(enc.well_formed(pre))
    solver.add(lemma_terms(enc, list(lemmas.candidates), lemmas.keep, pre))
    return pre


def _from_lemma_state(model: Model, cone: Cone, lemmas: Lemmas, seed: int, tag: str):
    """An encoder, a seeded solver and an unrolling that starts from any state the
    derived lemmas allow (the start of the bounded sweeps below)."""
    enc = Encoder(model, cone)
    s = z3.Solver()
    s.set("random_seed", seed)
    return enc, s, enc.unroll(0, start=_lemma_state(model, enc, lemmas, s, tag))


def _ranking(model: Model, cone: Cone, avoid: Callable[[Encoder, Any, list], Any], lemmas: Lemmas,
             budget: Budget, seed: int) -> str | None:
    """A ranking function proving that no run has ``avoid`` true at every step from some
    reachable state on; returns its description, or None.

    From a lemma state s0, two steps s0 -> s1 -> s2 that both satisfy ``avoid``: with
    ``r(s1) >= L`` and ``r(s1) - r(s2) >= δ`` on every such pair, an infinite run of
    such steps would decrease r below L. Candidates: ±v for every numeric variable and
    ±c for every clock of the cone.
    """
    enc = Encoder(model, cone)
    s = z3.Solver()
    s.set("random_seed", seed)
    s0 = _lemma_state(model, enc, lemmas, s, "r0")
    st1 = enc.step(s0, 1)
    st2 = enc.step(st1.post, 2)
    side: list = []
    a1, a2 = avoid(enc, st1, side), avoid(enc, st2, side)
    s.add(st1.constraints + st1.environment + st2.constraints + st2.environment + side + [a1, a2])
    cands = []
    for v in enc.variables:
        if v.type != "bool":
            cands.append((v.name, st1.post.vars[v.name], st2.post.vars[v.name], "int" if v.type == "int" else "real"))
    for c in enc.clocks:
        cands.append((c, st1.post.clocks[c], st2.post.clocks[c], "clock"))
    deltas = {"int": [Fraction(1)], "clock": [model.dt], "real": [Fraction(1), model.dt, Fraction(1, 1000)]}
    for name, r1, r2, kind in cands:
        for sign, label in ((1, name), (-1, f"-{name}")):
            x1, x2 = (r1, r2) if sign > 0 else (-r1, -r2)
            for delta in deltas[kind]:
                if budget.left() <= 0:
                    return None
                s.set("timeout", max(1, min(budget.ms(), 2000)))
                if s.check(x1 - x2 < q(delta)) != z3.unsat:
                    continue
                bound = _lower_bound(s, x1, budget)
                if bound is not None:
                    return f"ranking function {label} (>= {bound}, drops by >= {delta} per step)"
    return None


def _lower_bound(s: z3.Solver, x, budget: Budget) -> Fraction | None:
    """A proved lower bound of ``x`` under the solver's facts (candidates 0, then Optimize's)."""
    s.set("timeout", max(1, min(budget.ms(), 2000)))
    if s.check(x < 0) == z3.unsat:
        return Fraction(0)
    o = z3.Optimize()
    o.set("timeout", max(1, min(budget.ms(), 2000)))
    o.add(s.assertions())
    h = o.minimize(x)
    if o.check() != z3.sat:
        return None
    try:
        infinite, value, _eps = (value_of(t) for t in h.lower_values())
    except ValueError:
        return None
    if infinite != 0:
        return None
    b = value - 1  # Optimize's value is rechecked; one below it leaves room for an open bound
    if s.check(x < q(b)) == z3.unsat:
        return b
    return None


def _bounded_after(model: Model, cone: Cone, first: Callable, then: Callable, lemmas: Lemmas, depth: int,
                   budget: Budget, seed: int) -> int | None:
    """The least K <= depth such that no path from a lemma state has ``first`` at step 1 and
    ``then`` at steps 1..K+1 (so ``first`` is followed by ``¬then`` within K steps)."""
    def step(enc, st, side: list, k: int) -> tuple[list, list]:
        return [then(enc, st, side)] + ([first(enc, st, side)] if k == 0 else []), []

    return _least_k(model, cone, lemmas, seed, "b0", depth, budget, step)


def _least_k(model: Model, cone: Cone, lemmas: Lemmas, seed: int, tag: str, depth: int, budget: Budget,
             step: Callable) -> int | None:
    """The least K <= depth such that, unrolled from a lemma state, the facts ``step(enc, st,
    side, k)`` gives for steps 0..K (and its assumptions at step K) are unsatisfiable; None
    when the budget runs out or Z3 gives up."""
    enc, s, u = _from_lemma_state(model, cone, lemmas, seed, tag)
    for k in range(depth + 1):
        if budget.left() <= 0:
            return None
        st = enc.extend(u)
        side: list = []
        facts, assumptions = step(enc, st, side, k)
        s.add(st.constraints + st.environment + side + facts)
        s.set("timeout", budget.ms())
        res = s.check(*assumptions)
        if res == z3.unsat:
            return k
        if res == z3.unknown:
            return None
    return None


# -- the queries ------------------------------------------------------------------------
def _not(e: Expr) -> Expr:
    return Unary("!", e, ty="bool")


def _result(prop: Property, verdict: Verdict, engine: str, budget: Budget, reason: str | None = None,
            trace: Trace | None = None, details: dict | None = None) -> QueryResult:
    return QueryResult(prop.text, prop.line, verdict, engine, budget.elapsed(), reason, trace, prop.description,
                       tuple((details or {}).items()))


def _safety(model: Model, kind: str, body: Expr, text: str, options: VerifyOptions, lemmas: Lemmas,
            budget: Budget) -> QueryResult:
    from movemo.verify.engines import check_property

    p = Property(kind, body, text)
    return check_property(model, p, dataclasses.replace(options, depth=min(options.depth, 4)), lemmas, budget)


def check_liveness(model: Model, prop: Property, options: VerifyOptions, lemmas: Lemmas,
                   budget: Budget | None = None) -> QueryResult:
    """Answer an ``A<>``, ``E[]`` or ``-->`` query (see the module docstring)."""
    budget = budget or Budget(options.timeout)
    phi, psi = prop.body, prop.target
    error: QueryResult | None = None  # a model error the safety query of a --> met (the last answer)
    if prop.kind == "-->":
        assert psi is not None  # the parser gives every --> its ψ
        same = _safety(model, "A[]", ex.implies(phi, psi), f"A[] ({ex.to_text(phi)}) imply ({ex.to_text(psi)})",
                       options, lemmas, budget.capped(budget.left() / 4))
        if same.verdict == Verdict.PROVED:
            return _result(prop, Verdict.PROVED, f"{same.engine} (A[] φ => ψ)", budget)
        error = same if same.model_error is not None else None
    exprs = [phi] + ([psi] if psi is not None else [])
    rule = loop_rule(model, exprs)
    if prop.kind == "A<>":
        goal = _Goal(lambda enc, st, side: z3.Not(_holds(enc, phi, st, side)))
        avoid, good, bad = _not(phi), Verdict.PROVED, Verdict.VIOLATED
        judge = _judge_all("phi", False)
    elif prop.kind == "E[]":
        goal = _Goal(lambda enc, st, side: _holds(enc, phi, st, side))
        avoid, good, bad = phi, Verdict.UNREACHABLE, Verdict.REACHABLE
        judge = _judge_all("phi", True)
    else:
        assert psi is not None
        goal = _leads_to_goal(phi, psi)
        avoid, good, bad = _not(psi), Verdict.PROVED, Verdict.VIOLATED
        judge = _judge_leads_to
    values = {"phi": phi} if psi is None else {"phi": phi, "psi": psi}
    avoid_fn = lambda enc, st, side: _holds(enc, avoid, st, side)  # noqa: E731
    # the solver's search leaves the simulated lasso search its share (see _simulated_lasso)
    reserve = min(SIM_LASSO_MAX, SIM_LASSO_SHARE * budget.left())
    # with a model error at hand, the lasso search leaves time to give it (Z3's timeouts are
    # soft: a search that runs to the end of the budget may see the worker killed first)
    search_budget = budget.capped(ERROR_HELD_SHARE * budget.left() if error is not None else
                                  max(0.0, budget.left() - reserve))
    simulated: list[QueryResult | None] = []

    def sim_once() -> QueryResult | None:
        if not simulated:
            simulated.append(_simulated_lasso(model, prop, rule, judge, values, budget, min(reserve, budget.left()),
                                              options.seed))
        return simulated[0]

    r = _search(model, prop, rule, goal, judge, values, avoid_fn, good, bad, options, lemmas, search_budget,
                bounded_proof=prop.kind != "-->", stall=sim_once)
    if r.verdict == Verdict.UNKNOWN:
        sim = sim_once()
        if sim is not None:
            return sim
    if r.verdict == Verdict.UNKNOWN and error is not None:
        return _model_error_answer(prop, error, budget)
    return r


#: the simulated lasso search (:func:`_simulated_lasso`): its share of the budget, at most SIM_LASSO_MAX [s]
SIM_LASSO_SHARE = 0.1
SIM_LASSO_MAX = 2.0
SIM_LASSO_PREFIX = 4   # [steps] the longest random prefix before the constant tail
SIM_TAIL = 20          # [steps] the held input after the prefix, at most
SIM_TAIL_PROOFS = 4    # tries that may close a loop on growing clocks (a Z3 proof each)
SIM_SEARCH_SHARE = 0.6  # of its time, what the search may take (the rest: accepting the lasso)


def _simulated_lasso(model: Model, prop: Property, rule: LoopRule, judge, values: dict[str, Expr], budget: Budget,
                     seconds: float, seed: int) -> QueryResult | None:
    """A lasso of the exact semantics found by simulation, where the solver's search ended
    without a verdict (it keeps :data:`SIM_LASSO_SHARE` of the budget for this).

    The solver's first depth can already be a nonlinear query that takes the whole budget
    (fuzz seed 5000097: ``E[] true``, a reward ``sqrt(f) * f`` with ``f`` an ``exp``, ended
    ``unknown`` at depth 0), while any run that stands still on one input answers it.
    Short random prefixes from the simulator's input pools (range ends, the typical value,
    where the model's comparisons meet), each followed by its last input held until the
    state repeats (:func:`_constant_tail`). Only a lasso that
    :func:`check_lasso` replays on the exact semantics is taken (as every solver lasso),
    so this answers ``reachable``/``violated`` and never proves anything."""
    from movemo.verify.simulate import input_pools

    if seconds <= 0:
        return None
    # the search stops early: the replays that round and nicen a lasso need the rest
    t_end = time.monotonic() + SIM_SEARCH_SHARE * seconds
    pools = input_pools(model, prop.body, time.monotonic() + seconds / 4)
    rng = random.Random(seed)
    # the plain input first (typical values, else 0 or the range end nearest to it): the
    # environment and the steps are checked by the replay, so no solver completes it here
    plain = {el.key: el.typical if el.typical is not None else min(max(Fraction(0), el.lo), el.hi)
             for el in model.signal_elements}
    tries: list[list[dict]] = [[plain]] + [[v] for v in pools.vectors]
    keys = [el.key for el in model.signal_elements]
    found, n = None, 0
    while found is None and time.monotonic() < t_end:
        n += 1
        if tries:
            prefix = tries.pop(0)
        else:
            prefix = [{k: rng.choice(pools.values[k]) for k in keys} for _ in range(rng.randint(1, SIM_LASSO_PREFIX))]
        # the clock-tail proofs of _constant_tail are Z3 queries: only on the first tries, in time
        proofs = n <= SIM_TAIL_PROOFS and t_end - time.monotonic() > 2 * TAIL_PROOF_MS / 1000
        found = (_constant_tail(model, rule, prefix, judge, values, SIM_TAIL, t_end) if proofs else
                 _repeat_tail(model, rule, prefix, judge, values, SIM_TAIL, rule, None, t_end))
    if found is None:
        return None
    trace, _ = _accept(model, rule, found, judge, values, prop.text, budget)
    if trace is None:
        return None
    bad = Verdict.REACHABLE if prop.kind == "E[]" else Verdict.VIOLATED
    return _result(prop, bad, "lasso-simulation", budget, trace=trace, details={"lasso": "simulated"})


ERROR_HELD_SHARE = 0.6  # of the time left that a --> query's lasso search gets where a model error is held


def _model_error_answer(prop: Property, error: QueryResult, budget: Budget) -> QueryResult:
    """SPEC 6's model error that the safety query ``A[] φ => ψ`` of a ``-->`` query met, as
    the ``-->`` query's answer where the lasso search ended without a verdict.

    The error is a reachable undefined step of the model (its run replayed by the exact
    reference semantics), so it is the model's answer to every query; as for ``A[]`` and
    ``E<>`` (:func:`movemo.verify.engines._model_error_search`) it comes only where the
    defined runs gave no verdict. Fuzz seeds 4000112 (``reward == -0.1 --> false``, a
    combined reward divided by a signal that may be 0) and 4000558 (``true --> A2.l0 imply
    reward != 0.5``, a reward ``s3 ** -2``) ended ``unknown`` with their safety query's
    model error at hand."""
    trace = error.error_trace
    if trace is not None:
        trace = dataclasses.replace(trace, query=prop.text)
    return dataclasses.replace(error, query=prop.text, line=prop.line, description=prop.description,
                               engine=f"{error.engine} (A[] φ => ψ)", seconds=budget.elapsed(),
                               error_trace=trace)


def _kind_judge(prop: Property):
    """(exprs, values, judge) of a liveness query, shared by the search and the replay."""
    phi, psi = prop.body, prop.target
    if prop.kind == "-->":
        return [phi, psi], {"phi": phi, "psi": psi}, _judge_leads_to
    return [phi], {"phi": phi}, _judge_all("phi", prop.kind == "E[]")


def check_lasso_trace(model: Model, prop: Property, trace: Trace) -> str | None:
    """Replay a lasso of an ``A<>``/``E[]``/``-->`` query exactly; ``None`` if it shows what it
    claims (the loop closes under :class:`LoopRule` and the formulas are as required)."""
    if trace.loop_start is None:
        return "not a lasso (no loop_start)"
    return check_lasso_inputs(model, prop, [st.signal_dict() for st in trace.steps], trace.loop_start)


def lasso_rule(model: Model, prop: Property, with_reward: bool = False) -> LoopRule:
    """The loop equivalence a lasso of ``prop`` is checked under (its cone: body and target;
    ``with_reward``: also the combined reward, so that the loop's reward repeats too)."""
    exprs = [e for e in (prop.body, prop.target) if e is not None]
    rule = loop_rule(model, exprs + ([TotalReward(ty="real")] if with_reward else []))
    return dataclasses.replace(rule, rewards_repeat=True) if with_reward else rule


def check_lasso_inputs(model: Model, prop: Property, inputs: list[dict], loop_start: int) -> str | None:
    """:func:`check_lasso_trace` on the signal values of each step (``movemo replay``'s entry).

    For ``A<>``/``E[]``/``-->`` the loop must close and the formulas be as the kind
    requires; for the other kinds (a lasso handed to ``replay --query "A[] ..."``) only
    that the loop closes."""
    if prop.kind in ("A<>", "E[]", "-->"):
        exprs, values, judge = _kind_judge(prop)
        rule = loop_rule(model, exprs)
    else:
        rule, values, judge = lasso_rule(model, prop), {}, (lambda per_step, k: None)
    problem, _ = check_lasso(model, rule, inputs, loop_start, judge, values)
    return problem


def _judge_all(name: str, want: bool):
    def judge(per_step, k):
        for i, v in enumerate(per_step, 1):
            if bool(v[name]) != want:
                return f"step {i}: the formula is {'false' if want else 'true'}"
        return None
    return judge


def _judge_leads_to(per_step, k):
    n = len(per_step)
    for i in range(1, n + 1):
        if per_step[i - 1]["phi"] and all(not per_step[j - 1]["psi"] for j in range(min(i, k), n + 1)):
            return None
    return "no step has φ with ψ false from then on"


def _leads_to_goal(phi: Expr, psi: Expr) -> _Goal:
    """Some step i has φ; ψ is false at every step from min(i, k) on (the loop repeats)."""
    cache: dict = {}

    def terms(enc, steps, n):
        out = cache.setdefault(id(enc), {})
        for j in range(1, n + 1):
            if j not in out:
                side: list = []
                out[j] = (_holds(enc, phi, steps[j - 1], side), _holds(enc, psi, steps[j - 1], side), side)
        return out

    def loop(enc, steps, n, k):
        t = terms(enc, steps, n)
        side = [f for j in range(1, n + 1) for f in t[j][2]]
        suffix = [None] * (n + 2)
        suffix[n + 1] = z3.BoolVal(True)
        for j in range(n, 0, -1):
            suffix[j] = z3.And(z3.Not(t[j][1]), suffix[j + 1])
        opts = [z3.And(t[i][0], suffix[min(i, k)]) for i in range(1, n + 1)]
        return z3.And(*side, z3.Or(*opts))

    return _Goal(None, loop)


def _leads_to_start(search: _LassoSearch, prop: Property) -> Any:
    """``φ ∧ ¬ψ`` at the current depth (where a --> counterexample may start)."""
    st = search.u.steps[-1]
    side: list = []
    assert prop.target is not None
    t = z3.And(_holds(search.enc, prop.body, st, side), z3.Not(_holds(search.enc, prop.target, st, side)))
    return z3.And(*side, t)


def _search(model, prop, rule, goal, judge, values, avoid_fn, good, bad, options, lemmas, budget,
            bounded_proof: bool, query_text: str | None = None,
            stall: Callable[[], QueryResult | None] | None = None) -> QueryResult:
    """The lasso search and the proofs; ``stall`` (the simulated lasso, at most once) is
    asked where a check's short tries timed out: its lasso ends the search."""
    depth_max = min(options.depth, LIVE_DEPTH)
    search = _LassoSearch(model, rule, goal, options.seed)
    if stall is not None:
        search.on_stall = lambda: stall() is not None
    tried_rank, reason, spurious = False, None, None
    query_text = query_text or prop.text
    for n in range(1, depth_max + 1):
        if budget.left() <= 0:
            reason = "timeout"
            break
        search.extend()
        if bounded_proof:
            res = search.any_path(budget)
            if res == z3.unsat:
                return _result(prop, good, "k-liveness", budget,
                               details={"bound": f"no run avoids it for {n} steps"})
            if res == z3.unknown:
                reason = _reason(search.s)
                break
        else:
            res = search.any_path(budget, _leads_to_start(search, prop))
        found = _constant_tail(model, rule, search.last_inputs or [], judge, values) if res == z3.sat else None
        if found is not None:
            trace, _ = _accept(model, rule, found, judge, values, query_text, budget)
            if trace is not None:
                return _result(prop, bad, "lasso-bmc", budget, trace=trace, details={"lasso": "constant tail"})
        res, trace, why = search.find(budget, lambda f: _accept(model, rule, f, judge, values, query_text, budget))
        if trace is not None:
            return _result(prop, bad, "lasso-bmc", budget, trace=trace)
        if why:
            spurious = why
        elif res == z3.unknown:
            reason = _reason(search.s)
            break
        if n == 2 and not tried_rank:
            tried_rank = True
            how = _ranking(model, rule.encoded, avoid_fn, lemmas, budget.capped(budget.left() / 3), options.seed)
            if how is not None:
                return _result(prop, good, "ranking", budget, details={"ranking": how})
        if prop.kind == "-->" and n in (1, 2, 4, 8, 16):
            k = _bounded_after(model, rule.encoded, lambda enc, st, side: _holds(enc, prop.body, st, side),
                               avoid_fn, lemmas, n, budget.capped(budget.left() / 4), options.seed)
            if k is not None:
                return _result(prop, good, "bounded response", budget,
                               details={"bound": f"ψ within {k} steps after φ"})
    early = stall() if stall is not None and search.stalled else None
    if early is not None:
        return early
    if not tried_rank and budget.left() > 0:
        how = _ranking(model, rule.encoded, avoid_fn, lemmas, budget, options.seed)
        if how is not None:
            return _result(prop, good, "ranking", budget, details={"ranking": how})
    what = "counterexample" if bad != Verdict.REACHABLE else "witness"
    if spurious:
        return _result(prop, Verdict.UNKNOWN, "lasso-bmc", budget, spurious)
    if reason:
        return _result(prop, Verdict.UNKNOWN, "lasso-bmc", budget,
                       f"{reason} (no lasso {what} up to depth {search.depth() - 1})")
    return _result(prop, Verdict.UNKNOWN, "lasso-bmc", budget,
                   f"no lasso {what} up to depth {search.depth()} and no proof")


# -- reward farming ---------------------------------------------------------------------
@dataclass(frozen=True)
class FarmResult:
    """``movemo farm``: can reward be collected for ever without progress? (SPEC 6)"""

    verdict: str                  # "farmable" | "not farmable" | "unknown"
    progress: str
    seconds: float
    reason: str | None = None     # unknown: why; not farmable: the proof
    trace: Trace | None = None
    loop_reward: Fraction | None = None
    automaton: str | None = None

    @property
    def exit_code(self) -> int:
        return {"farmable": 1, "not farmable": 0}.get(self.verdict, 3)

    def to_json(self) -> dict:
        v = self.verdict if self.verdict != "unknown" else f"unknown ({self.reason})"
        out: dict[str, Any] = {"verdict": v, "progress": self.progress,
                               "trace": None if self.trace is None else self.trace.to_json(),
                               "loop_reward": None if self.loop_reward is None else float(self.loop_reward),
                               "seconds": round(self.seconds, 4)}
        if self.loop_reward is not None:
            from movemo.verify.results import exact_text

            out["loop_reward_exact"] = exact_text(self.loop_reward)
            assert self.trace is not None and self.trace.loop_start is not None  # a loop reward has its lasso
            length = len(self.trace.steps) - self.trace.loop_start + 1
            out["loop_length"] = length
            out["mean_reward"] = float(self.loop_reward / length)  # the lasso's mean payoff per step
        if self.automaton:
            out["automaton"] = self.automaton
        if self.verdict == "not farmable":
            out["proof"] = self.reason
        return out


def farm(model: Model, progress: Expr, progress_text: str, options: VerifyOptions, lemmas: Lemmas,
         automaton: str | None = None, budget: Budget | None = None) -> FarmResult:
    """Is there an infinite run on which ``progress`` never holds and the reward (of
    ``automaton``, default the combined one) summed over the loop is positive?"""
    budget = budget or Budget(options.timeout)
    reward = AutoReward(automaton) if automaton else TotalReward()
    not_prog = _not(progress)
    reward_name = f"{automaton}.reward" if automaton else "reward"

    def done(verdict, reason=None, trace=None, loop_reward=None):
        return FarmResult(verdict, progress_text, budget.elapsed(), reason, trace, loop_reward, automaton)

    # proof 1: after K steps without progress, the reward is <= 0 (K = 0: a per-step bound)
    rule = loop_rule(model, [progress, reward])
    k = _reward_tail(model, rule.encoded, not_prog, reward, lemmas, 0, budget.capped(budget.left() / 4), options.seed)
    if k is not None:
        return done("not farmable", f"{reward_name} <= 0 at every step without progress")

    def every(enc, st, side):
        return _holds(enc, not_prog, st, side)

    def loop(enc, steps, n, k):
        side: list = []
        total = z3.Sum(*[_holds(enc, reward, steps[j - 1], side) for j in range(k, n + 1)])
        return z3.And(*side, total > 0)

    goal = _Goal(every, loop)
    values = {"progress": progress, "reward": reward}

    def judge(per_step, k):
        for i, v in enumerate(per_step, 1):
            if v["progress"]:
                return f"step {i}: progress holds"
        if sum(Fraction(v["reward"]) for v in per_step[k - 1:]) <= 0:
            return "the loop's reward is not positive"
        return None

    search = _LassoSearch(model, rule, goal, options.seed)
    depth_max = min(options.depth, LIVE_DEPTH)
    reason, spurious = None, None
    query = f"E[] !({progress_text})"
    for n in range(1, depth_max + 1):
        if budget.left() <= 0:
            reason = "timeout"
            break
        search.extend()
        res = search.any_path(budget)
        if res == z3.unsat:
            return done("not farmable", f"no run avoids progress for {n} steps")
        found = _constant_tail(model, rule, search.last_inputs or [], judge, values) if res == z3.sat else None
        if found is not None:
            trace, _ = _accept(model, rule, found, judge, values, query, budget)
            if trace is not None:
                return done("farmable", trace=trace, loop_reward=_loop_reward(trace, automaton))
        res, trace, why = search.find(budget, lambda f: _accept(model, rule, f, judge, values, query, budget))
        if trace is not None:
            return done("farmable", trace=trace, loop_reward=_loop_reward(trace, automaton))
        if why:
            spurious = why
        elif res == z3.unknown:
            reason = _reason(search.s)
            break
        if n in (1, 2, 4, 8, 16):
            k = _reward_tail(model, rule.encoded, not_prog, reward, lemmas, n, budget.capped(budget.left() / 4),
                             options.seed)
            if k is not None and k > 0:
                return done("not farmable", f"after {k} steps without progress, {reward_name} <= 0 at every "
                                            "further step without progress")
    if spurious:
        return done("unknown", spurious)
    return done("unknown", f"{reason or 'no farming lasso'} (searched up to depth {search.depth()}, no proof)")


def _loop_reward(trace: Trace, automaton: str | None) -> Fraction:
    """The (selected) reward summed over the loop of a lasso."""
    k = trace.loop_start if trace.loop_start is not None else 1
    return sum((Fraction(dict(s.rewards)[automaton or "reward"]) for s in trace.steps[k - 1:]), Fraction(0))


def _reward_tail(model: Model, cone: Cone, not_prog: Expr, reward: Expr, lemmas: Lemmas, depth: int,
                 budget: Budget, seed: int) -> int | None:
    """The least K <= depth such that, from every lemma state, K + 1 steps without progress
    end with a reward <= 0 (so every step of a loop without progress has a reward <= 0)."""
    def step(enc, st, side: list, k: int) -> tuple[list, list]:
        np_t = _holds(enc, not_prog, st, side)
        return [np_t], [_holds(enc, reward, st, side) > 0]

    return _least_k(model, cone, lemmas, seed, "t0", depth, budget, step)
