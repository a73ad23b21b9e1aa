"""Reward queries decided from per-automaton reward bounds, without the monolithic encoding.

A query such as ``A[] reward >= -40 && reward <= 16`` on a model of 48 automata reads
the combined reward, so its cone is the whole model: one k-induction step over every
automaton, which grows heavy-tailed with the model (NOTES: monolithic encodings time
out from 12 automata). Its body, though, is a function of the automata's rewards alone.
So, for a query whose body reads nothing but rewards, locations and constants:

1. **Per automaton**, a range ``[lo, hi]`` that holds at every reachable step, proved in
   the automaton's own cone: first by interval arithmetic over each location's reward,
   with the signals boxed by what the location implies (the ``locfact`` lemmas Houdini
   proved, e.g. ``Ahead.Near => oppAhead >= 10 && oppAhead < 30``) and the variables by
   the proved range lemmas; where that is not enough, by Z3 on one step of the
   automaton's cone from a lemma state (:class:`movemo.verify.sanity._RewardStep`: the
   optimum, confirmed by an unsatisfiable check, or a bisection of proved bounds), for
   ``A[]`` queries only and for at most :data:`SOLVER_SECONDS`. A location that no edge
   links to the initial one (every guard taken as true) is in no step and adds nothing;
   an ``ite`` whose condition the box decides takes that branch only; ``exp`` and
   ``sqrt`` of a bounded argument are bounded by their (widened) values at its ends.
2. **Combined** by interval arithmetic over the query's body (the combined reward is
   :attr:`Model.reward` over those ranges), evaluated in three values: true for every
   point of the box, false for every point, or undecided.
   A body that also reads locations (``A[] Ahead.Close imply Ahead.reward < 0``) is split
   into one case per combination of the reachable locations of the automata it names
   (at most :data:`MAX_CASES`), each with those automata's rewards in that location's
   range; it is decided only when every case is.
3. True: ``A[] φ`` is ``proved`` (``E<> ¬φ`` ``unreachable``); false for every point:
   ``E<> φ`` is ``unreachable`` (``A[] ¬φ`` proved). Undecided (the composition is not
   tight enough, or the query needs a run: a violation, a witness): ``None``, and the
   caller runs the monolithic query as before.

Why it is sound: each range holds at every reachable step (the lemmas are jointly
inductive, so they hold in every reachable state; a step's reward is a function of the
post-state and that step's signals, which the boxes over-approximate), so the vector of
rewards at any reachable step lies in the product of the ranges; a body true on the
whole product (exact rational interval arithmetic, every operation over-approximated)
is true at every reachable step. A composition can only answer ``proved`` or
``unreachable``; it never produces a trace and never says ``violated``.

**float64** (``--semantics float64``): the same steps over the monitor's numbers. The
lemmas are then Houdini's float64 ones (proved in ``Encoder(float64=True)``); signal
ranges and every constant a fact compares with are widened to hold both the decimal and
its float64 value (a fact proved either way stays true); each location's reward range is
the exact value's interval of :func:`movemo.verify.float_error.error_bound` widened by its
rounding bound, so it holds the float64 reward; the body's two sides are bounded the same
way over those ranges (the combined reward as the monitor sums it), and float64
comparisons are exact, so a side's interval deciding a comparison decides it for the
monitor. No Z3 tightening (its step encoding is the reals').
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from fractions import Fraction

from movemo.lang.expr import At, AutoReward, Binary, BoolLit, Call, Clock, Expr, Num, Signal, Unary, Var, reads
from movemo.lang.model import Model
from movemo.lang.properties import Property
from movemo.verify.engines import Budget, Lemmas
from movemo.verify.float_error import LIBM_ULPS, _widen
from movemo.verify.invariants import _Interval, _mul
from movemo.verify.results import QueryResult, Verdict

__all__ = ["Range", "applies", "automaton_ranges", "location_ranges", "decide", "check_composed", "SOLVER_SHARE",
           "SOLVER_SECONDS", "MAX_CASES"]

ENABLED = True  # benchmarks/verify.py turns it off to record the verdicts without the composition
SOLVER_SHARE = 0.1  # of the query's budget, at most spent tightening ranges with Z3 before the monolithic query ...
SOLVER_SECONDS = 1.0  # [s] ... and at most this: a query the ranges do not decide is often false (a violation
#                       the monolithic BMC finds); E<> queries get no tightening (most have witnesses: line 141
#                       of torcs.q took 5.8 s instead of 0.3 s when they did)

Bound = Fraction | None
Range = tuple[Bound, Bound]  # (lo, hi); None: unbounded on that side
_FLIP = {"<": ">", "<=": ">=", ">": "<", ">=": "<=", "==": "==", "!=": "!="}
_NEGATE = {"<": ">=", "<=": ">", ">": "<=", ">=": "<", "==": "!=", "!=": "=="}


MAX_CASES = 64  # location combinations a query may split into (``A.Loc`` atoms of several automata)


def applies(model: Model, prop: Property) -> bool:
    """Whether ``prop`` is an ``A[]`` / ``E<>`` query whose body reads only rewards, constants and
    locations (``A.Close imply A.reward < 0``; at most :data:`MAX_CASES` location combinations),
    and, through ``reward``, a combined reward that reads only the automata's rewards."""
    if prop.kind not in ("A[]", "E<>"):
        return False
    r = reads(prop.body)
    if not _rewards_only(r, locations=True) or not (r.rewards or r.total):
        return False
    cases = 1
    for a in r.locations:
        cases *= len(model.automaton(a).locations)
    return cases <= MAX_CASES and (not r.total or _rewards_only(reads(model.reward)))


def _rewards_only(r, locations: bool = False) -> bool:
    return not (r.all_signals or r.variables or r.clocks or (r.locations and not locations))


# -- 1. per automaton ----------------------------------------------------------------------
@dataclass(frozen=True)
class _Box:
    """Intervals of signal elements (this step's), variables and clocks: closed over-approximations."""

    signals: Mapping[str, Range]
    names: Mapping[str, Range]  # variables and clocks

    def empty(self) -> bool:
        return any(lo is not None and hi is not None and lo > hi
                   for lo, hi in (*self.signals.values(), *self.names.values()))


def _meet(a: Range, b: Range) -> Range:
    lo = b[0] if a[0] is None else (a[0] if b[0] is None else max(a[0], b[0]))
    hi = b[1] if a[1] is None else (a[1] if b[1] is None else min(a[1], b[1]))
    return (lo, hi)


def _cmp_range(op: str, c: Fraction) -> Range | None:
    """The closed set of ``x`` with ``x op c`` (a superset for strict ops); None if not an interval."""
    return {"<": (None, c), "<=": (None, c), ">": (c, None), ">=": (c, None), "==": (c, c)}.get(op)


def _atom_facts(atom: Expr, positive: bool) -> list[tuple[str, str, Range]]:
    """``(kind, name, range)`` facts that ``atom`` (or its negation) implies of one signal,
    variable or clock; those it cannot say as an interval are left out (weaker, still sound)."""
    if isinstance(atom, Unary) and atom.op == "!":
        return _atom_facts(atom.arg, not positive)
    if isinstance(atom, Binary) and atom.op in ("&&", "||"):
        if (atom.op == "&&") == positive:  # a conjunction: both parts hold
            return _atom_facts(atom.left, positive) + _atom_facts(atom.right, positive)
        return []
    if not isinstance(atom, Binary) or atom.op not in _NEGATE:
        return []
    op, x, c = atom.op, atom.left, atom.right
    if isinstance(x, Num) and not isinstance(c, Num):
        op, x, c = _FLIP[op], c, x
    if not isinstance(c, Num):
        return []
    if not positive:
        op = _NEGATE[op]
    if isinstance(x, Call) and x.fn == "abs" and op in ("<", "<="):
        return [(*key, (-c.value, c.value)) for key in _leaf(x.args[0])]
    rng = _cmp_range(op, c.value)
    return [] if rng is None else [(*key, rng) for key in _leaf(x)]


def _leaf(x: Expr) -> list[tuple[str, str]]:
    if isinstance(x, Signal) and not x.prev:
        return [("signal", x.key)]
    if isinstance(x, (Var, Clock)):
        return [("name", x.name)]
    return []


def _state_ranges(lemmas: Lemmas) -> dict[str, Range]:
    """Variable and clock ranges from the lemmas Houdini kept (proved, unlike raw interval analysis)."""
    out: dict[str, Range] = {}
    for i in lemmas.keep:
        c = lemmas.candidates[i]
        if c.kind in ("range", "interval") and c.name is not None:
            out[c.name] = _meet(out.get(c.name, (None, None)), (c.lo, c.hi))
    return out


def _both(r: Range) -> Range:
    """``r`` widened to hold the float64 value of each end as well (float64 mode)."""
    lo, hi = r
    return (None if lo is None else min(lo, Fraction(float(lo))), None if hi is None else max(hi, Fraction(float(hi))))


def _location_boxes(model: Model, lemmas: Lemmas, names: Iterable[str], float64: bool = False
                    ) -> dict[tuple[str, str], _Box]:
    want = set(names)
    state = _state_ranges(lemmas)
    facts: dict[tuple[str, str], list] = {}
    for i in lemmas.keep:
        c = lemmas.candidates[i]
        if c.kind == "locfact" and c.automaton in want and c.atom is not None and c.location is not None:
            found = _atom_facts(c.atom, c.polarity)
            facts.setdefault((c.automaton, c.location), []).extend(
                [(k, n, _both(r)) for k, n, r in found] if float64 else found)
    declared: dict[str, Range] = {el.key: (el.lo, el.hi) for el in model.signal_elements}
    if float64:
        declared = {k: _both(r) for k, r in declared.items()}
        state = {k: _both(r) for k, r in state.items()}
    out = {}
    for n in want:
        for loc in model.automaton(n).locations:
            sig: dict[str, Range] = {}
            nam: dict[str, Range] = dict(state)
            for kind, name, rng in facts.get((n, loc.name), ()):
                d = sig if kind == "signal" else nam
                d[name] = _meet(d.get(name, declared.get(name, (None, None)) if kind == "signal" else (None, None)),
                                rng)
            out[(n, loc.name)] = _Box(sig, nam)
    return out


def automaton_ranges(model: Model, lemmas: Lemmas, names: Iterable[str] | None = None) -> dict[str, Range]:
    """Each automaton's reward range by interval arithmetic over its locations (step 1 of the
    module docstring): no solver. A location whose box is empty (the lemmas exclude it) adds
    nothing; automata are done in :attr:`Model.reward_order`, so a reward that reads another
    automaton's reward gets that one's range."""
    return location_ranges(model, lemmas, names)[0]


def location_ranges(model: Model, lemmas: Lemmas, names: Iterable[str] | None = None, float64: bool = False
                    ) -> tuple[dict[str, Range], dict[str, dict[str, Range]]]:
    """``(per automaton, per automaton and location)`` reward ranges; a location the lemmas
    exclude (its box is empty: no reachable step is in it) is not in the second.
    ``float64``: ranges of the monitor's float64 rewards (module docstring)."""
    wanted = set(model.reward_order if names is None else names)
    # an automaton whose reward reads another's needs that one first
    todo = set(wanted)
    while todo:
        n = todo.pop()
        for loc in model.automaton(n).locations:
            for m in reads(loc.reward).rewards - wanted:
                wanted.add(m)
                todo.add(m)
    boxes = _location_boxes(model, lemmas, wanted, float64)
    out: dict[str, Range] = {}
    per_loc: dict[str, dict[str, Range]] = {}

    class Boxed(_Interval):
        box = _Box({}, {})

        def walk_Signal(self, n):
            rng = super().walk_Signal(n)  # the declared range
            return rng if n.prev else _meet(rng, self.box.signals.get(n.key, (None, None)))

        def walk_Var(self, n):
            return self.box.names.get(n.name, (None, None))

        walk_Clock = walk_Var

        def walk_AutoReward(self, n):
            return out.get(n.automaton, (None, None))

        def walk_Ite(self, n):
            # a condition the box decides picks its branch (``ite((1 != 2) || ..., 1, 5)`` is 1)
            t = _box_truth(self, n.cond)
            return self.walk(n.then) if t is True else self.walk(n.other) if t is False else super().walk_Ite(n)

        def walk_Call(self, n):
            if n.fn in ("exp", "sqrt"):  # (other calls: the arguments are walked once, by super)
                got = _monotone_call(n.fn, [self.walk(a) for a in n.args])
                if got is not None:
                    return got
            return super().walk_Call(n)

    order = [a for a in model.reward_order if a in wanted]
    for n in order + sorted(wanted - set(order)):  # (an automaton reward_order leaves out: last)
        w = Boxed(model, {})
        acc: Range | None = None
        per_loc[n] = {}
        linked = _linked(model, n)
        for loc in model.automaton(n).locations:
            box = boxes[(n, loc.name)]
            if box.empty() or loc.name not in linked:
                continue
            w.box = box
            try:
                r = _float_range(model, box, out, loc.reward) if float64 else w.walk(loc.reward)
            except (ArithmeticError, ValueError, TypeError, KeyError, StopIteration):  # an interval it cannot form
                r = (None, None)
            per_loc[n][loc.name] = r
            acc = r if acc is None else _join(acc, r)
        out[n] = acc if acc is not None else (None, None)
    return out, per_loc


def _linked(model: Model, name: str) -> set[str]:
    """The locations of automaton ``name`` that its edges link to its initial one (every
    guard taken as true): a location only changes along an edge, so no step is in
    another (5000592: ``A1`` starts in ``l0``, which no edge leaves; the rewards of ``l1``
    and ``l2`` bound nothing)."""
    auto = model.automaton(name)
    seen, todo = {auto.initial}, [auto.initial]
    while todo:
        src = todo.pop()
        for e in auto.edges:
            if e.source == src and e.target not in seen:
                seen.add(e.target)
                todo.append(e.target)
    return seen


def _connective(op: str, a: bool | None, b: bool | None) -> bool | None:
    """``a op b`` for ``&&``, ``||``, ``=>`` in three-valued logic (None: either way)."""
    if op == "=>":
        a = None if a is None else not a
    if op == "&&":
        return False if False in (a, b) else (True if a is True and b is True else None)
    return True if True in (a, b) else (False if a is False and b is False else None)


def _box_truth(walker, e: Expr) -> bool | None:
    """A condition over the box: True (at every point of it), False (at none) or None."""
    if isinstance(e, BoolLit):
        return e.value
    if isinstance(e, Unary) and e.op == "!":
        t = _box_truth(walker, e.arg)
        return None if t is None else not t
    if isinstance(e, Binary) and e.op in ("&&", "||", "=>"):
        return _connective(e.op, _box_truth(walker, e.left), _box_truth(walker, e.right))
    if isinstance(e, Binary) and e.op in _NEGATE:
        return _compare(e.op, walker.walk(e.left), walker.walk(e.right))
    return None


def _up(v: Fraction) -> float:
    """The float64 number at or above ``v``."""
    f = float(v)
    return math.nextafter(f, math.inf) if Fraction(f) < v else f


def _down(v: Fraction) -> float:
    """The float64 number at or below ``v``."""
    f = float(v)
    return math.nextafter(f, -math.inf) if Fraction(f) > v else f


EXP_TOP = 700  # exp's argument above which no upper bound is formed (float64's exp overflows near 709.78)
SQRT_TOP = Fraction(10) ** 300  # sqrt's (within float64's range)


def _monotone_call(fn: str, xs: list[Range]) -> Range | None:
    """``exp`` and ``sqrt`` of an interval (both increasing): the libm values at its ends
    (at float64 numbers outside it) widened outward (:func:`_widen`), so the range holds
    the real value; None where this does not apply (another function, an end that is
    unbounded or too large, a negative ``sqrt`` argument)."""
    if fn not in ("exp", "sqrt") or len(xs) != 1:
        return None
    lo, hi = xs[0]
    if hi is None or hi > (EXP_TOP if fn == "exp" else SQRT_TOP) or (fn == "sqrt" and (lo is None or lo < 0)):
        return None
    f = math.exp if fn == "exp" else math.sqrt
    low = Fraction(0)
    if lo is not None and not (fn == "exp" and lo < -EXP_TOP):
        low = max(low, _widen(f(_down(lo)), False))
    return (low, _widen(f(_up(hi)), True))


def _float_range(model: Model, box: _Box, rewards: Mapping[str, Range], e: Expr) -> Range:
    """Where the float64 value of ``e`` lies, for signals in ``box`` (``prev``: the declared
    range), variables and clocks in ``box`` and automaton rewards in ``rewards``."""
    return _FloatInterval(model, box, rewards).walk(e)


def _fl(v: Bound) -> Bound:
    """The float64 nearest to ``v`` (Python rounds a Fraction correctly); None past the range."""
    if v is None:
        return None
    try:
        return Fraction(float(v))
    except OverflowError:
        return None


def _rounded(r: Range) -> Range:
    return (_fl(r[0]), _fl(r[1]))


class _FloatInterval(_Interval):
    """:class:`~movemo.verify.invariants._Interval` over the monitor's float64 numbers.

    Round to nearest is monotone, so the float64 results of ``+ - * /`` on operands in
    float intervals lie between the rounded ends of the exact result's interval; ``x ** n``
    is rounded after each multiplication (the reference semantics multiplies left to
    right); libm results are widened by far more than their few ulps (``_widen``);
    ``abs``, ``min``, ``max``, negation and ``ite`` (both branches) add no rounding.
    """

    def __init__(self, model: Model, box: _Box, rewards: Mapping[str, Range]):
        super().__init__(model, dict(box.names))
        self.box, self.rewards = box, rewards
        self.declared = {el.key: _both((el.lo, el.hi)) for el in model.signal_elements}

    def walk_Num(self, n):
        v = _fl(n.value)
        return (v, v)

    def walk_Signal(self, n):
        d = self.declared[n.key]
        return d if n.prev else _meet(d, self.box.signals.get(n.key, (None, None)))

    def walk_AutoReward(self, n):
        return self.rewards.get(n.automaton, (None, None))

    def walk_TotalReward(self, n):
        return self.walk(self.model.reward)

    def walk_Binary(self, n):
        r = super().walk_Binary(n)
        return _rounded(r) if n.op in ("+", "-", "*", "/") else r

    def walk_Pow(self, n):
        x = self.walk(n.base)
        if n.exponent == 0:
            return (Fraction(1), Fraction(1))
        acc = x
        for _ in range(n.exponent - 1):
            acc = _rounded(_mul(acc, x))
        return acc

    def walk_Call(self, n):
        if n.fn in ("abs", "min", "max"):
            return super().walk_Call(n)
        lo, hi = self.walk(n.args[0])
        one = 1 + LIBM_ULPS["cos"] * Fraction(1, 2 ** 52)
        if n.fn in ("cos", "sin"):
            return (-one, one)
        if n.fn == "tanh":
            return (-one if lo is None else _widen(math.tanh(lo), False),
                    one if hi is None else _widen(math.tanh(hi), True))
        if n.fn == "exp":
            if hi is not None and hi > 709:
                hi = None  # (float64 exp overflows near 709.78)
            return (Fraction(0) if lo is None or lo < -700 else max(Fraction(0), _widen(math.exp(lo), False)),
                    None if hi is None else _widen(math.exp(hi), True))
        if n.fn == "sqrt":  # a negative argument is a model error: no reward is computed there
            lo = Fraction(0) if lo is None or lo < 0 else lo
            return (max(Fraction(0), _widen(math.sqrt(lo), False)),
                    None if hi is None or hi < 0 else _widen(math.sqrt(hi), True))
        return (None, None)


def _join(a: Range, b: Range) -> Range:
    lo = None if a[0] is None or b[0] is None else min(a[0], b[0])
    hi = None if a[1] is None or b[1] is None else max(a[1], b[1])
    return (lo, hi)


def _tighten(model: Model, lemmas: Lemmas, name: str, rng: Range, end: float) -> Range:
    """A range of ``name``'s reward proved by Z3 on one step of its cone from a lemma state,
    met with ``rng`` (both hold). Optimize's optimum counts only once ``reward > v`` (``>= v``
    when not attained) is unsatisfiable; bisection keeps only unsatisfiable ends."""
    import z3

    from movemo.verify.encode import q
    from movemo.verify.sanity import _RewardStep

    rs = _RewardStep(model, lemmas, AutoReward(name, ty="real"))
    out = list(rng)
    for side, maximize in ((0, False), (1, True)):
        if time.monotonic() >= end:
            break
        opt = rs.optimum(maximize, end)
        if opt is not None:
            v, attained = opt
            beyond = (rs.term > q(v) if attained else rs.term >= q(v)) if maximize else \
                (rs.term < q(v) if attained else rs.term <= q(v))
            rs.solver.set("timeout", max(1, int(min(1.0, end - time.monotonic()) * 1000)))
            if rs.solver.check(beyond) == z3.unsat:
                out[side] = v if out[side] is None else (min(out[side], v) if maximize else max(out[side], v))
                continue
        if rng[0] is not None and rng[1] is not None and rng[0] < rng[1]:
            out[side] = rs.bisect(maximize, rng[0], rng[1], end)
    return (out[0], out[1])


# -- 2. the combination --------------------------------------------------------------------
def _value_range(model: Model, ranges: Mapping[str, Range], e: Expr, float64: bool = False) -> Range:
    if float64:  # the combined reward as the monitor sums it
        return _FloatInterval(model, _Box({}, {}), ranges).walk(e)

    class Rewards(_Interval):
        def walk_AutoReward(self, n):
            return ranges.get(n.automaton, (None, None))

        def walk_TotalReward(self, n):
            return self.walk(model.reward)

    return Rewards(model, {}).walk(e)


def decide(model: Model, body: Expr, ranges: Mapping[str, Range], at: Mapping[str, str] | None = None,
           float64: bool = False) -> bool | None:
    """``body`` at every point of the product of ``ranges`` (with the automata of ``at`` in those
    locations): True (everywhere), False (nowhere) or None (undecided, or a node this fragment
    does not cover). ``float64``: evaluated as the monitor does (module docstring)."""
    if any(lo is not None and hi is not None and lo > hi for lo, hi in ranges.values()):
        return None  # an empty range (no reachable step?): decide nothing from it
    try:
        return _truth(model, body, ranges, at or {}, float64)
    except (ArithmeticError, ValueError, TypeError, KeyError, StopIteration):
        return None


def _truth(model: Model, e: Expr, ranges: Mapping[str, Range], at: Mapping[str, str], float64: bool = False
           ) -> bool | None:
    if isinstance(e, BoolLit):
        return e.value
    if isinstance(e, At):
        return None if e.automaton not in at else at[e.automaton] == e.location
    if isinstance(e, Unary) and e.op == "!":
        t = _truth(model, e.arg, ranges, at, float64)
        return None if t is None else not t
    if isinstance(e, Binary) and e.op in ("&&", "||", "=>"):
        return _connective(e.op, _truth(model, e.left, ranges, at, float64),
                           _truth(model, e.right, ranges, at, float64))
    if isinstance(e, Binary) and e.op in _NEGATE:
        x, y = _value_range(model, ranges, e.left, float64), _value_range(model, ranges, e.right, float64)
        return _compare(e.op, x, y)
    return None


def _lt(a: Bound, b: Bound) -> bool:
    return a is not None and b is not None and a < b


def _le(a: Bound, b: Bound) -> bool:
    return a is not None and b is not None and a <= b


def _compare(op: str, x: Range, y: Range) -> bool | None:
    (xl, xh), (yl, yh) = x, y
    if op in (">", ">="):
        return _compare(_FLIP[op], y, x)
    if op == "<":
        return True if _lt(xh, yl) else (False if _le(yh, xl) else None)
    if op == "<=":
        return True if _le(xh, yl) else (False if _lt(yh, xl) else None)
    point = xl is not None and xl == xh == yl == yh
    apart = _lt(xh, yl) or _lt(yh, xl)
    eq = True if point else (False if apart else None)
    return eq if op == "==" or eq is None else not eq


# -- 3. the query --------------------------------------------------------------------------
def check_composed(model: Model, prop: Property, lemmas: Lemmas, budget: Budget, float64: bool = False
                   ) -> QueryResult | None:
    """``proved`` / ``unreachable`` from composed reward ranges, or None (run the monolithic query).
    ``float64``: for the float64 monitor, from ``lemmas`` proved in float64 (module docstring)."""
    if not ENABLED or not applies(model, prop) or lemmas.semantics != ("float64" if float64 else "reals"):
        return None
    r = reads(prop.body)
    names = set(r.rewards) | (set(reads(model.reward).rewards) if r.total else set())
    ranges, per_loc = location_ranges(model, lemmas, names | set(r.locations), float64)
    if r.locations:
        return _by_location(model, prop, budget, ranges, per_loc, sorted(r.locations), names, float64)
    verdict = _verdict(prop, decide(model, prop.body, ranges, float64=float64))
    how = "float64 intervals" if float64 else "intervals"
    if verdict is None and prop.kind == "A[]" and not float64:
        end = time.monotonic() + min(SOLVER_SECONDS, SOLVER_SHARE * max(0.0, budget.left()))
        # the widest ranges first: they are the likeliest to be loose
        for n in sorted(names, key=lambda n: _width(ranges.get(n, (None, None))), reverse=True):
            if time.monotonic() >= end:
                break
            ranges = {**ranges, n: _tighten(model, lemmas, n, ranges.get(n, (None, None)), end)}
            verdict = _verdict(prop, decide(model, prop.body, ranges))
            if verdict is not None:
                how = "intervals + z3"
                break
    if verdict is None:
        return None
    shown = ", ".join(f"{n} in [{_fmt(ranges[n][0])}, {_fmt(ranges[n][1])}]" for n in sorted(names))
    return _composed(prop, verdict, budget, f"per-automaton reward ranges ({how}) combined by interval arithmetic",
                     shown)


def _composed(prop: Property, verdict: Verdict, budget: Budget, how: str, shown: str) -> QueryResult:
    details = (("composition", how), ("ranges", shown if len(shown) <= 400 else shown[:397] + "..."))
    return QueryResult(prop.text, prop.line, verdict, "composition", budget.elapsed(), None, None,
                       prop.description, details)


def _by_location(model: Model, prop: Property, budget: Budget, ranges: dict[str, Range],
                 per_loc: dict[str, dict[str, Range]], automata: list[str], names: set[str], float64: bool = False
                 ) -> QueryResult | None:
    """A body that reads locations: one case per combination of the (reachable) locations of
    ``automata``, each with those automata's rewards in their location's range; the verdict
    needs every case (each reachable step is in one of them)."""
    import itertools

    choices = [sorted(per_loc.get(a, {})) for a in automata]
    verdict = None
    for combo in itertools.product(*choices):
        at = dict(zip(automata, combo))
        case = {**ranges, **{a: per_loc[a][loc] for a, loc in at.items() if a in names}}
        verdict = _verdict(prop, decide(model, prop.body, case, at, float64))
        if verdict is None:
            return None
    if verdict is None:  # an automaton with no reachable location: decide nothing
        return None
    shown = "; ".join(f"{a}: " + ", ".join(f"{loc} [{_fmt(lo)}, {_fmt(hi)}]" for loc, (lo, hi) in sorted(rs.items()))
                      for a, rs in ((a, per_loc[a]) for a in automata if a in names))
    return _composed(prop, verdict, budget, "per-location reward ranges (intervals), one case per location "
                     f"combination of {', '.join(automata)}", shown)


def _verdict(prop: Property, truth: bool | None) -> Verdict | None:
    if prop.kind == "A[]":
        return Verdict.PROVED if truth is True else None
    return Verdict.UNREACHABLE if truth is False else None


def _width(r: Range) -> float:
    return float("inf") if r[0] is None or r[1] is None else float(r[1] - r[0])


def _fmt(v: Bound) -> str:
    if v is None:
        return "?"
    return str(v.numerator) if v.denominator == 1 else f"{float(v):.6g}"
