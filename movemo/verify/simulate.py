"""A cheap falsifier for the engines: runs of the exact reference semantics on inputs
aimed at the model's boundaries, tried before a query is answered ``unknown``.

BMC is complete up to its depth but its cost grows with the depth and with nonlinear
terms: a counter that must be bumped 25 times, or a clock that must pass 1.5 s at
``dt = 0.1`` three times over, times out (or runs past ``--depth``) although a run that
repeats one good input finds the violation in milliseconds. A simulation can only
*find* violations and witnesses, never prove anything, so it answers nothing but
``violated``/``reachable``, and every run it finds is a real run of the model: it is
replayed, checked and nicened like every solver trace (:mod:`movemo.verify.witness`).

Inputs come from :class:`Pools`, per signal element: the range ends and values just
inside them, 0, the typical value, the midpoint, and for every comparison atom of the
model and of the query the values where its two sides meet (Z3 solves ``lhs == rhs``
once per atom, from any state; an irrational meeting point is approximated) with
neighbours on both sides; plus whole input vectors that enable an edge, or meet the
goal, in one step from some state. A run holds its input for a while with some
probability (counters and clocks need the same input many times), and its length is
drawn up to ``max_depth`` (which may exceed the BMC depth: a run is a run).
"""

from __future__ import annotations

import math
import random
import time
from dataclasses import dataclass, field
from fractions import Fraction

import z3

from movemo.lang.expr import BOOL, COMPARE_OPS, Binary, Expr, Num, Unary, iter_nodes, reads
from movemo.lang.model import Model
from movemo.limits import MAX_TRACE_STEPS

__all__ = ["Pools", "input_pools", "falsify", "Falsifier", "deep_target", "deep_names", "LONG_DEPTH", "LONG_SHARE",
           "DEEP_SHARE", "extreme", "exact_end_value", "model_error_run"]

ATOM_TIMEOUT = 0.2  # [s] per Z3 question while the pools are built


@dataclass
class Pools:
    """Candidate values per flat signal key, and whole input vectors."""

    values: dict[str, list[Fraction]]
    vectors: list[dict[str, Fraction]] = field(default_factory=list)
    #: every solver question was asked (False: the deadline cut them short, and a later,
    #: longer try may build them again: :meth:`refill`)
    complete: bool = False

    def refill(self, other: Pools) -> None:
        """Take ``other``'s candidates in place (a :class:`Falsifier`'s runs read this object)."""
        self.values.clear()
        self.values.update(other.values)
        self.vectors[:] = other.vectors
        self.complete = other.complete


def _model_exprs(model: Model) -> list[Expr]:
    out = [model.reward, *model.assumptions]
    for a in model.automata:
        for loc in a.locations:
            out.append(loc.reward)
            if loc.invariant is not None:
                out.append(loc.invariant)
        for e in a.edges:
            out.append(e.guard)
            out.extend(u.expr for u in e.updates)
    return out


def _atoms(exprs: list[Expr]) -> list[Binary]:
    """Comparisons of numbers (``x * x < 80``), in first-seen order (each node once: by
    identity, since hashing a frozen tree walks all of it)."""
    seen, out = set(), []
    for e in exprs:
        for n in iter_nodes(e):
            if isinstance(n, Binary) and n.op in COMPARE_OPS and n.left.ty != BOOL and id(n) not in seen:
                seen.add(id(n))
                out.append(n)
    return out


def _short(v: Fraction) -> Fraction:
    """A rational close to ``v`` with a small denominator (solver values can have 40 digits)."""
    return v if v.denominator < 10 ** 12 else v.limit_denominator(10 ** 12)


def _near(v: Fraction, lo: Fraction, hi: Fraction) -> list[Fraction]:
    """``v`` and its neighbours on both sides (strict comparisons need them), in range."""
    width = hi - lo
    out = [v]
    for rel in (Fraction(1, 10 ** 9), Fraction(1, 10 ** 6), Fraction(1, 10 ** 3)):
        d = width * rel if width else rel
        out += [v - d, v + d]
    return [c for c in out if lo <= c <= hi]


def input_pools(model: Model, body: Expr, deadline: float) -> Pools:
    """The candidate inputs of the module docstring; Z3 work stops at ``deadline``."""
    from movemo.verify.encode import Encoder, value_of

    values: dict[str, list[Fraction]] = {}
    for el in model.signal_elements:
        lo, hi = el.lo, el.hi
        vs = [lo, hi, (lo + hi) / 2, lo + (hi - lo) / 1000, hi - (hi - lo) / 1000]
        if lo <= 0 <= hi:
            vs.append(Fraction(0))
        if el.typical is not None:
            vs.append(el.typical)
        values[el.key] = list(dict.fromkeys(vs))
    pools = Pools(values)
    if time.monotonic() >= deadline:
        return pools
    enc = Encoder(model, tag="sim")
    pre = enc.arbitrary_state("sim")
    st = enc.step(pre, 1)
    s = z3.Solver()
    s.add(*enc.well_formed(pre), *st.constraints, *st.environment)
    bounds = {el.key: (el.lo, el.hi) for el in model.signal_elements}

    cut = False

    def ask(term) -> z3.ModelRef | None:
        nonlocal cut
        left = deadline - time.monotonic()
        if left <= 0:
            cut = True
            return None
        s.set("timeout", max(1, int(min(ATOM_TIMEOUT, left) * 1000)))
        try:
            return s.model() if s.check(term) == z3.sat else None
        except z3.Z3Exception:
            return None

    def vector(m) -> dict[str, Fraction]:
        return {k: min(max(_short(value_of(m.eval(t, model_completion=True))), bounds[k][0]), bounds[k][1])
                for k, t in st.sig.items()}

    goal = enc.holds(body, st)
    s.add(enc.take_side_facts())
    for term in (goal, z3.Not(goal)):  # A[] wants the body false, E<> true: both are cheap to ask
        m = ask(term)
        if m is not None:
            pools.vectors.append(vector(m))
    for _, _, fire in st.guards.values():
        m = ask(fire)
        if m is not None:
            pools.vectors.append(vector(m))
    for atom in _atoms([body] + _model_exprs(model)):
        keys = reads(atom).all_signals
        if not keys:
            continue
        if time.monotonic() >= deadline:
            cut = True
            break
        meet = enc.holds(Binary("==", atom.left, atom.right, ty=BOOL), st)
        s.add(enc.take_side_facts())
        m = ask(meet)
        if m is None:
            continue
        for k in keys:
            v = _short(value_of(m.eval(st.sig[k], model_completion=True)))
            values[k].extend(c for c in _near(v, *bounds[k]) if c not in values[k])
    pools.complete = not cut
    return pools


def _draw(rng: random.Random, model: Model, pools: Pools, base: dict | None) -> dict[str, Fraction]:
    """A new input vector: some elements kept from ``base`` (or an edge's vector), the
    others from the pools or uniform on a grid of 1000 steps."""
    if pools.vectors and rng.random() < 0.3:
        base = rng.choice(pools.vectors)
    keep = rng.choice((0.0, 0.5, 0.8)) if base is not None else 0.0
    out = {}
    for el in model.signal_elements:
        if base is not None and rng.random() < keep:
            out[el.key] = base[el.key]
        elif rng.random() < 0.65:
            out[el.key] = rng.choice(pools.values[el.key])
        else:
            out[el.key] = el.lo + (el.hi - el.lo) * Fraction(rng.randint(0, 1000), 1000)
    return out


def _runs(model: Model, pools: Pools, max_depth: int, t_end: float, rng: random.Random, errors: bool = False,
          ends: bool = False):
    """Random runs of the exact semantics until ``t_end``: yields ``(inputs, interpreter)``
    after every step (the list grows in place: copy it to keep it). The inputs hold
    for a while, alternate within a small palette, or are drawn anew (see the module
    docstring); an input the environment refuses is drawn again. With ``errors``, a
    legal input on which the model is undefined (a model error) is yielded as
    ``(inputs with it, None)``; otherwise it is drawn again too. With ``ends``, it
    yields ``(None, None)`` after each run: with ``t_end = inf`` (a :class:`Falsifier`'s
    runs, which its caller suspends) a model whose every first input is refused still
    yields."""
    from movemo.verify import witness

    it = witness.exact_interpreter(model)
    while time.monotonic() < t_end:
        it.reset()
        hold = rng.choice((0.0, 0.5, 0.9, 0.97))
        # every step is checked, so a long run also tries its short prefixes
        length = max_depth if rng.random() < 0.5 else rng.randint(1, max(1, max_depth))
        # a few inputs the run alternates between: "wait here, then do that" sequences
        # (a timer, a cycle through locations) are likely only with a small palette
        palette = [_draw(rng, model, pools, None) for _ in range(rng.randint(1, 4))]
        inputs: list[dict] = []
        cur = None
        for _ in range(length):
            state = it.state()
            for attempt in range(4):  # an input the environment refuses (assume) is drawn again
                if cur is not None and attempt == 0 and rng.random() < hold:
                    sv = cur
                elif attempt == 0 and rng.random() < 0.7:
                    sv = rng.choice(palette)
                else:
                    sv = _draw(rng, model, pools, cur)
                r, why = witness.step_or_error(it, sv)
                if r is not None and not witness.env_violations(r):
                    break
                if why and errors:
                    yield inputs + [sv], None
                it.set_state(state)
                r = None
            if r is None:
                break
            cur = sv
            inputs.append(sv)
            yield inputs, it
            if time.monotonic() >= t_end:
                break
        if ends:
            yield None, None


#: of :func:`falsify`'s time, the share given to long periodic runs (:func:`_long_runs`)
LONG_SHARE = 0.35
#: the longest periodic run [steps]: the longest trace ``movemo replay`` takes (the time
#: share usually ends a run first)
LONG_DEPTH = MAX_TRACE_STEPS
SLICE = 0.1  # [s] one turn of the short and the long runs in :func:`falsify`


#: a long run that watches names (:func:`deep_names`) stops after this many steps without
#: a new extreme of one of them, or as many as it took to reach the last one if more
STALL_STEPS = 256


def _long_runs(model: Model, pools: Pools, t_end: float, rng: random.Random, watch: frozenset[str] = frozenset()):
    """Runs that repeat a short cycle of inputs (one to three vectors from the pools) for
    as long as time allows, up to :data:`LONG_DEPTH` steps: a counter or clock that
    must reach a constant (``c == 100`` at ``dt = 1/3``: 300 steps) is reached only by
    repeating the input that moves it, far beyond any BMC depth. Yields like
    :func:`_runs`. A run stops early where it comes back to a state it was in at the
    same point of its cycle (locations, variables, clocks and previous signals: the
    rest of the run repeats what it did) or where the environment refuses an input;
    after each run it yields ``(None, None)`` (a point where :func:`falsify` may switch
    to the short runs even when every run ends at once).

    With ``watch`` (the clocks a deep target reads: :func:`deep_names`), a run also
    stops where none of them has reached a new largest or smallest value for
    :data:`STALL_STEPS` steps (or for as long as the run took to its last one): a clock
    its cycle resets every few steps never gets to 1000, and its 10,000 steps would have
    taken the time of forty runs that may."""
    from movemo.verify import witness

    it = witness.exact_interpreter(model)
    while time.monotonic() < t_end:
        it.reset()
        cycle = [_draw(rng, model, pools, None) for _ in range(rng.choice((1, 1, 2, 3)))]
        seen: set = set()
        inputs: list[dict] = []
        extremes: dict[str, tuple] = {}
        record = 0  # the step of the last new extreme of a watched name
        for n in range(LONG_DEPTH):
            sv = cycle[n % len(cycle)]
            r, _why = witness.step_or_error(it, sv)
            if r is None or witness.env_violations(r):
                break
            inputs.append(sv)
            yield inputs, it
            s = it.state()
            key = (n % len(cycle), s.locations, s.variables, s.clocks, s.prev_signals)
            if key in seen or time.monotonic() >= t_end:
                break
            seen.add(key)
            if watch:
                if _new_extreme(extremes, watch, s):
                    record = n
                elif n - record > max(STALL_STEPS, record):
                    break
        yield None, None


def _new_extreme(extremes: dict[str, tuple], watch: frozenset[str], state) -> bool:
    """Whether a watched clock or variable of ``state`` is above or below every value it
    had before in this run (``extremes``: name -> (least, largest), updated)."""
    new = False
    for name, v in (*state.clocks, *state.variables):
        if name not in watch or isinstance(v, bool):
            continue
        lo_hi = extremes.get(name)
        if lo_hi is None:
            extremes[name] = (v, v)
            new = True
        elif v < lo_hi[0] or v > lo_hi[1]:
            extremes[name] = (min(v, lo_hi[0]), max(v, lo_hi[1]))
            new = True
    return new


def _constant(e: Expr) -> Fraction | None:
    """The value of a literal (``1000``, ``-2.5``), else None."""
    if isinstance(e, Unary) and e.op == "-":
        v = _constant(e.arg)
        return None if v is None else -v
    return e.value if isinstance(e, Num) else None


def deep_target(model: Model, body: Expr, max_depth: int) -> bool:
    """Whether :func:`deep_names` finds any (see there)."""
    return bool(deep_names(model, body, max_depth))


def deep_names(model: Model, body: Expr, max_depth: int) -> frozenset[str]:
    """The clocks the query compares with a constant they pass only after more than
    ``max_depth`` steps (``c >= 1000`` at ``dt = 0.1``), and the int variables it compares
    with one a counter bumped once a step passes only that late: a goal that probably
    only a long periodic run reaches (see :class:`Falsifier`). Only the query's own comparisons
    count: a model's guard ``c > 1000`` seldom decides a query (fuzz models: a query in
    nine is flagged when the model's count too, one in thirty without)."""
    ints = {v.name for v in model.variables if v.type == "int"}
    out: set[str] = set()
    for atom in _atoms([body]):
        for side, other in ((atom.left, atom.right), (atom.right, atom.left)):
            c = _constant(side)
            if c is None:
                continue
            r = reads(other)
            if r.clocks and abs(c) > max_depth * model.dt:
                out |= r.clocks
            if r.variables & ints and abs(c) > max_depth:
                out |= r.variables & ints
    return frozenset(out)


#: the long runs' share (instead of :data:`LONG_SHARE`) where :func:`deep_target` holds
DEEP_SHARE = 0.8


class Falsifier:
    """The search of :func:`falsify`, kept between calls: one random generator and the
    two kinds of runs, suspended where the last call's time ended and resumed by the
    next :meth:`run`. The engines try the simulation several times per query, each for
    a second or two; a fresh search each time would restart every long run at step 0,
    and a clock compared with 1000 at ``dt = 0.1`` (10,000 steps, about 2 s of runs)
    would never be reached. Resumed, the long runs add up over the calls.

    Every run it returns is a real run of the exact semantics, as :func:`falsify`'s."""

    def __init__(self, model: Model, body: Expr, kind: str, max_depth: int, pools: Pools, seed: int = 0):
        self.model, self.body, self.kind = model, body, kind
        names = deep_names(model, body, max_depth)
        self.deep = bool(names)
        #: the clocks of a deep target (:func:`deep_names`), which the long runs watch (not
        #: its counters: one a timer bumps every 300 steps makes no new extreme for that long)
        self.watch = frozenset(n for n in names if n in model.clocks)
        #: the long runs' share of the time (:data:`DEEP_SHARE` for a deep target)
        self.long_share = DEEP_SHARE if self.deep else LONG_SHARE
        self.seconds = 0.0  #: [s] spent in :meth:`run` so far
        self._pools, self._max_depth, self._rng = pools, max_depth, random.Random(seed)
        self._short = self._new_runs(False)
        self._long = self._new_runs(True)

    def _new_runs(self, long: bool):
        # no deadline inside the runs: a run is suspended (not ended) when a call's time ends
        if long:
            return _long_runs(self.model, self._pools, math.inf, self._rng, self.watch)
        return _runs(self.model, self._pools, self._max_depth, math.inf, self._rng, ends=True)

    def run(self, seconds: float, long_share: float | None = None) -> list[dict] | None:
        """Inputs of a run whose last step meets the goal, found within ``seconds`` (the
        runs go on from where the last call stopped), or None. ``long_share``: the long
        runs' share of this call, at least their usual one (a last try before
        ``unknown`` after BMC found nothing shallow)."""
        t0 = time.monotonic()
        t_end = t0 + seconds
        share = max(self.long_share, long_share or 0.0)
        # the two kinds of runs take turns in slices of SLICE seconds (a shallow or a deep
        # answer is found in about the same time as by either alone)
        try:
            while time.monotonic() < t_end:
                for long, part in ((False, 1 - share), (True, share)):
                    found = self._turn(self._long if long else self._short,
                                       min(t_end, time.monotonic() + SLICE * part))
                    if found is not None:
                        # the run that met the goal is not continued: a caller that cannot
                        # use it (float64: the monitor does not show it) gets other runs next
                        if long:
                            self._long = self._new_runs(True)
                        else:
                            self._short = self._new_runs(False)
                        return found
            return None
        finally:
            self.seconds += time.monotonic() - t0

    def _turn(self, runs, stop: float) -> list[dict] | None:
        """The runs of one kind until ``stop``: a copy of the inputs that meet the goal, or None."""
        from movemo.verify import witness

        for inputs, it in runs:
            if it is not None:
                try:
                    met = witness.goal_met(self.model, self.body, self.kind, [], it)
                except witness.UNDEFINED:
                    met = False
                if met:
                    return list(inputs)
            if time.monotonic() >= stop:
                break
        return None


def falsify(model: Model, body: Expr, kind: str, max_depth: int, seconds: float, seed: int = 0,
            pools: Pools | None = None) -> list[dict] | None:
    """Inputs of a run whose last step meets the goal (``A[]``: ``body`` false; ``E<>``:
    true), found within ``seconds``, or None. The inputs are flat and exact, and their
    run meets the goal in the exact semantics. (One call of a new :class:`Falsifier`;
    the engines keep one per query.)

    Random runs of up to ``max_depth`` steps get most of the time, long periodic runs
    (:func:`_long_runs`) :data:`LONG_SHARE` of it (:data:`DEEP_SHARE` where
    :func:`deep_target` holds): a target thousands of steps deep is a real
    counterexample like any other (replayed), but only a run that keeps one input
    pattern gets there.

    The runs are made in the exact semantics, not in float64 (faster, but it decides
    boundaries differently, the very places the inputs aim at: a clock summing
    ``dt = 0.1`` passes 1.5 one step early in float64).
    """
    t_end = time.monotonic() + seconds
    if pools is None:
        pools = input_pools(model, body, time.monotonic() + seconds * 0.3)
    return Falsifier(model, body, kind, max_depth, pools, seed).run(t_end - time.monotonic())


def model_error_run(model: Model, max_depth: int, seconds: float, seed: int = 0,
                    pools: Pools | None = None) -> list[dict] | None:
    """Inputs of a legal run whose last step is undefined in the exact semantics (a
    division by zero, ``sqrt`` of a negative number: SPEC 6's model error), or None.

    For the sanity checks where the solver gives up: a run found is a real run."""
    from movemo.lang.expr import BoolLit

    t_end = time.monotonic() + seconds
    if pools is None:
        pools = input_pools(model, BoolLit(True, ty=BOOL), time.monotonic() + seconds * 0.3)
    for inputs, it in _runs(model, pools, max_depth, t_end, random.Random(seed), errors=True):
        if it is None:
            return inputs
    return None


def extreme(model: Model, cond: Expr, objective: Expr, max_depth: int, seconds: float, seed: int = 0,
            pools: Pools | None = None) -> tuple[Fraction, list[dict]] | None:
    """The largest rational value of ``objective`` seen at a step where ``cond`` holds,
    with the inputs of the run that reaches it, within ``seconds`` (None: no such step).

    A *reached* value: a lower bound of the supremum, never more (``movemo.verify.bounds``
    turns it into the supremum only with a proof that no step goes higher). Values that
    depend on a transcendental function's irrational value are skipped (see
    :func:`exact_end_value`): they cannot be written exactly.
    """
    from movemo.verify import witness

    t_end = time.monotonic() + seconds
    if pools is None:
        pools = input_pools(model, cond, time.monotonic() + seconds * 0.3)
    best: tuple[Fraction, list[dict]] | None = None
    for inputs, it in _runs(model, pools, max_depth, t_end, random.Random(seed)):
        try:
            if not it.evaluate(cond):
                continue
            v = it.evaluate(objective)
        except witness.UNDEFINED:
            continue
        if isinstance(v, bool) or not isinstance(v, (int, Fraction)) or (best is not None and v <= best[0]):
            continue
        if exact_end_value(model, cond, objective, inputs) == v:
            best = (Fraction(v), list(inputs))
    return _climb(model, cond, objective, best, pools, t_end + seconds / 2) if best is not None else None


def exact_end_value(model: Model, cond: Expr, objective: Expr, inputs: list[dict]) -> Fraction | None:
    """``objective`` after the last input, where the run is legal, ``cond`` holds there and
    the value is exact: the same at two precisions of the transcendental functions.

    The exact semantics evaluates ``cos sin tanh sqrt exp`` to 60 digits as rationals:
    a value that depends on one (``sqrt(3)``) is a close rational, not the value, and
    changes with the precision; a value that does not (``sqrt(4)``, ``cos(0)``, or one a
    transcendental guard only selects) stays the same."""
    from movemo.semantics import ExactOps

    v = _end_value(model, cond, objective, inputs)
    if v is None:
        return None
    digits = ExactOps.DIGITS
    ExactOps.DIGITS = digits + 30
    try:
        w = _end_value(model, cond, objective, inputs)
    finally:
        ExactOps.DIGITS = digits
    return v if w == v else None


def _end_value(model: Model, cond: Expr, objective: Expr, inputs: list[dict]) -> Fraction | None:
    """``objective`` after the last input where the run is legal and ``cond`` holds there."""
    from movemo.verify import witness

    it = witness.exact_interpreter(model)
    for sv in inputs:
        r, _ = witness.step_or_error(it, sv)
        if r is None or witness.env_violations(r):
            return None
    return objective_value(it, cond, objective)


def objective_value(it, cond: Expr, objective: Expr) -> Fraction | None:
    """``objective`` on the interpreter's post-state where ``cond`` holds there (None where
    it does not, or where either is undefined or not a number)."""
    from movemo.verify import witness

    try:
        v = it.evaluate(objective) if it.evaluate(cond) else None
    except witness.UNDEFINED:
        return None
    if v is None or isinstance(v, bool) or not isinstance(v, (int, Fraction)):
        return None
    return Fraction(v)


def _climb(model: Model, cond: Expr, objective: Expr, best: tuple[Fraction, list[dict]], pools: Pools,
           t_end: float) -> tuple[Fraction, list[dict]]:
    """Hill climbing from the best run: one input element at a time is set to each value
    of its pool (range ends, guard meeting points) while that raises the value at the
    last step (a random run seldom has every element at its best at once)."""
    v, inputs = best
    improved = True
    while improved and time.monotonic() < t_end:
        improved = False
        for n in range(len(inputs)):
            for key, cands in pools.values.items():
                for c in cands:
                    if time.monotonic() >= t_end:
                        return v, inputs
                    if inputs[n][key] == c:
                        continue
                    trial = [dict(x) for x in inputs]
                    trial[n][key] = c
                    w = exact_end_value(model, cond, objective, trial)
                    if w is not None and w > v:
                        v, inputs, improved = w, trial, True
    return v, inputs
