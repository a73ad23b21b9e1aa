"""Built-in sanity checks of a model, run with every ``verify`` and by ``check --deep``.

Every "never" below is a proof, not a search: it holds for every step taken from a
state satisfying the derived lemmas, which include every reachable state. Every
"can" comes with a step from such a state; for division by zero the step is also
searched from the initial state (BMC) and reported as an error only when reached.
Checks are batched: one solver, one disjunction of all open questions at a time,
and every model answers all the questions it happens to satisfy.

- locations never entered (warning) and edges that never fire (warning: shadowed
  by earlier edges, or a guard that cannot hold at its source location);
- overlapping guards, where file order silently decides (warning; a later ``true``
  guard is an intended "otherwise" and not reported);
- divisions (and sqrt of negatives) that can hit zero in a reachable step, and exp
  arguments that overflow float64 (error, with the run that reaches it);
- variable ranges and location invariants that can be violated (error, with the
  depth of a counterexample) or could not be proved (warning);
- guards that float64 (the monitor) decides differently from the reals at reachable
  values (warning ``float-band``): a comparison whose float64 band (the rounding error
  of its two sides, :func:`movemo.verify.float_error.comparison_band`) contains values
  within the signal ranges and derived intervals, and a float64 input at which the two
  semantics really decide it differently (found by a search, which proves nothing when
  it finds none), with the band and the change that makes the difference vanish;
- the range of every automaton's reward and of the combined reward over reachable
  steps (severity ``info``): exact where a witness attains the bound, else a bound.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import z3

from movemo.lang.expr import At, Binary, BoolLit, Expr, Num, Var, implies
from movemo.lang.model import Model
from movemo.lang.properties import Property
from movemo.semantics import FloatOps
from movemo.verify.cone import cone_of, with_environment
from movemo.verify.encode import Encoder, q, value_of
from movemo.verify.invariants import lemma_terms

__all__ = ["Finding", "run_sanity_checks", "check_float_bands"]


@dataclass(frozen=True)
class Finding:
    """One result of a sanity check. ``severity``: ``error``, ``warning`` or ``info``."""

    severity: str
    kind: str
    message: str
    pos: str = ""
    data: tuple = ()

    def to_json(self) -> dict:
        out = {"severity": self.severity, "kind": self.kind, "message": self.message}
        if self.pos:
            out["pos"] = self.pos
        for k, v in self.data:
            out[k] = v
        return out


def _at(pos, model: Model) -> str:
    return str(pos) if pos is not None else model.source


def _satisfiable(solver, terms: dict, budget_end: float) -> tuple[set, set, set]:
    """Split ``terms`` into (satisfiable, unsatisfiable, unknown) keys, batched."""
    sat_keys: set = set()
    remaining = dict(terms)
    while remaining:
        solver.push()
        solver.add(z3.Or(*remaining.values()))
        solver.set("timeout", max(1, int(min(3.0, budget_end - time.monotonic()) * 1000)))
        res = solver.check()
        if res == z3.unsat:
            solver.pop()
            return sat_keys, set(remaining), set()
        if res != z3.sat:
            solver.pop()
            return sat_keys, set(), set(remaining)
        m = solver.model()
        hit = {k for k, t in remaining.items() if z3.is_true(m.eval(t, model_completion=True))}
        solver.pop()
        if not hit:
            return sat_keys, set(), set(remaining)
        sat_keys |= hit
        for k in hit:
            del remaining[k]
    return sat_keys, set(), set()


class _OneStep:
    """A step from an arbitrary state satisfying the lemmas: every reachable step, and more."""

    def __init__(self, model: Model, lemmas, rewards: bool = False):
        self.enc = Encoder(model, cone_of(model, (), everything=True), tag="sanity")
        pre = self.enc.arbitrary_state("pre")
        self.st = self.enc.step(pre, 1, rewards=rewards)
        self.solver = z3.Solver()
        self.solver.add(self.enc.well_formed(pre))
        if lemmas is not None:
            self.solver.add(lemma_terms(self.enc, list(lemmas.candidates), lemmas.keep, pre))
        self.solver.add(self.st.constraints)
        self.solver.add(self.st.environment)


def _locations_and_edges(model, one: _OneStep, end: float) -> list[Finding]:
    out = []
    st = one.st
    entered = {(a.name, loc.name): st.post.locs[a.name] == one.enc.loc_index[a.name][loc.name]
               for a in model.automata for loc in a.locations if loc.name != a.initial}
    _, never, _ = _satisfiable(one.solver, entered, end)
    for a in model.automata:
        for loc in a.locations:
            if (a.name, loc.name) in never:
                out.append(Finding("warning", "unreachable-location",
                                   f"{_at(loc.pos, model)}: location {a.name}.{loc.name} is never entered",
                                   _at(loc.pos, model)))
    fires = {k: v[2] for k, v in st.guards.items()}
    _, dead, _ = _satisfiable(one.solver, fires, end)
    for a in model.automata:
        for e in a.edges:
            if (a.name, e.index) not in dead or (a.name, e.source) in never:
                continue
            at, g, _ = st.guards[(a.name, e.index)]
            one.solver.push()
            one.solver.add(at, g)
            res = one.solver.check()
            one.solver.pop()
            why = ("it is shadowed by earlier edges from " + e.source) if res == z3.sat else \
                f"its guard `{e.guard_text}` never holds in {e.source}"
            out.append(Finding("warning", "dead-edge", f"{_at(e.pos, model)}: edge {e.label} never fires: {why}",
                               _at(e.pos, model)))
    pairs = {}
    for a in model.automata:
        for loc in a.locations:
            es = a.edges_from(loc.name)
            for i, e1 in enumerate(es):
                for e2 in es[i + 1:]:
                    if isinstance(e2.guard, BoolLit) or (a.name, e2.index) in dead or (a.name, e1.index) in dead:
                        continue
                    at, g1, _ = st.guards[(a.name, e1.index)]
                    _, g2, _ = st.guards[(a.name, e2.index)]
                    pairs[(a.name, e1.index, e2.index)] = z3.And(at, g1, g2)
    overlap, _, _ = _satisfiable(one.solver, pairs, end)
    for a in model.automata:
        for e1 in a.edges:
            for e2 in a.edges:
                if (a.name, e1.index, e2.index) in overlap:
                    out.append(Finding("warning", "overlapping-guards",
                                       f"{_at(e2.pos, model)}: guards of {e1.label} and {e2.label} can both hold; "
                                       f"file order decides ({e1.label} is taken)", _at(e2.pos, model)))
    return out


def _environment(model: Model, end: float) -> list[Finding]:
    """Whether any input meets the ranges and ``assume`` at step 1 (``prev(e) == e``).

    If none does the model has no run at all: every ``A[]`` holds and every ``E<>`` is
    unreachable, vacuously, which is rarely what the designer meant."""
    if not model.assumptions:
        return []
    enc = Encoder(model, cone_of(model, (), everything=True), tag="sanity-env")
    sig = enc.inputs(1)
    s = z3.Solver()
    s.add(enc.environment(sig, sig))
    s.set("timeout", max(1, int(min(2.0, end - time.monotonic()) * 1000)))
    if s.check() != z3.unsat:
        return []
    return [Finding("warning", "assume", f"{model.source}: no signal values meet the signal ranges and the "
                                         f"assumptions: the model has no run, so every A[] holds and every E<> is "
                                         f"unreachable vacuously", model.source)]


def _division_kind(d) -> str:
    return "exp-overflow" if d.kind == "exp" else "division-by-zero"


def _reaching_trace(model, enc, u, s, cond, k: int, undefined: bool = True) -> dict | None:
    """A run that reaches ``cond`` at step ``k`` and on which the exact semantics is
    undefined there (SPEC 6: the error comes with the trace that reaches it), or None.

    A solver model found through over-approximated functions (``sin`` bounds) may not
    be undefined for real: the functions are pinned at its points and the search is
    repeated a few times; a candidate that never replays is no evidence of an error.
    An ``exp`` overflow (``undefined`` False) is defined over the reals: its run is
    confirmed by the float64 semantics reaching a non-finite value at step ``k``.
    """
    from movemo.verify import witness

    s.set("timeout", 2000)
    s.push()
    try:
        for _ in range(REFINE_ROUNDS):
            if s.check(cond) != z3.sat:
                return None
            m = s.model()
            inputs = [{key: value_of(m.eval(t, model_completion=True)) for key, t in st.sig.items()}
                      for st in u.steps[:k]]
            if undefined:
                n = witness.first_error(model, inputs)
                if n is not None:
                    return witness.error_trace(model, "", inputs, n).to_json()
            elif _float_overflows(model, inputs):  # the failing step with its signals only, as for divisions
                # (the exact semantics may refuse an earlier step already: exp of a value past 4096 bits)
                n = witness.first_error(model, inputs) or len(inputs)
                return witness.error_trace(model, "", inputs, n).to_json()
            pins = enc.pin_transcendental(m)
            if not pins:
                return None
            s.add(pins)
        return None
    finally:
        s.pop()


def _float_overflows(model, inputs: list[dict]) -> bool:
    """The float64 semantics reaches an infinite or NaN value at the last of ``inputs``."""
    import math

    from movemo.semantics import Interpreter

    it = Interpreter(model)
    try:
        for sv in inputs[:-1]:
            it.step(sv)
        it.ops = it._eval.ops = _OverflowOps  # the last step: an exp overflow raises, even in an assume
        r = it.step(inputs[-1])
    except (OverflowError, ZeroDivisionError, ValueError):
        return True
    values = list(r.rewards.values()) + list(r.variables.values())
    return any(isinstance(v, float) and not math.isfinite(v) for v in values)


class _OverflowOps(FloatOps):
    """The float64 semantics, except that an ``exp`` that overflows raises (as
    ``math.exp`` does) instead of giving +inf: in an ``assume`` (``s0 / 7.5 == exp(s0)``,
    fuzz seed 7000126) the comparison with +inf is merely false, and the overflow, a
    model error of a reached step (docs/verify.md), would go unseen."""

    @staticmethod
    def fn(name: str, x):
        if name == "exp":
            return math.exp(float(x))
        return FloatOps.fn(name, x)


#: refinements of the over-approximated functions before a division candidate is given up
REFINE_ROUNDS = 4


def _key(d) -> str:
    """One division, sqrt or exp of the model (the same one on every step)."""
    return d.what + "|" + str(d.pos)


def _divisions(model, one: _OneStep, end: float, depth: int, settled: frozenset[str] = frozenset()
               ) -> list[Finding]:
    """Divisions by zero, sqrt of negatives (undefined) and exp overflows (+inf in float64).

    A one-step check from lemma states says which can happen at all; BMC from the
    initial state then looks for each one, along runs that are defined up to there
    (an earlier division by zero would have stopped the run), and the run it finds
    is replayed and attached as ``trace`` (its last step has signals only where the
    model is undefined). ``settled``: the :func:`_key` of those already reported.
    """
    divs = {i: d.condition for i, d in enumerate(one.st.divisions)}
    if not divs:
        return []
    possible, _, unknown = _satisfiable(one.solver, divs, end)
    out = []
    if possible:
        # search from the initial state: an error only when reached
        enc = Encoder(model, cone_of(model, (), everything=True), tag="sanity-bmc")
        u = enc.unroll(0)
        s = z3.Solver()
        reached: dict[str, int] = {}
        candidates: dict[str, int] = {}  # hit by the exact encoding, but no replayed run
        traces: dict[str, dict] = {}
        open_what = {_key(one.st.divisions[i]) for i in possible} - settled
        for k in range(1, depth + 1):
            if not open_what or time.monotonic() > end:
                break
            st = enc.extend(u)
            s.add(st.constraints)
            s.add(st.environment)
            conds: dict = {}
            undefined: dict = {}
            for d in st.divisions:
                key = _key(d)
                if key in open_what:
                    conds[key] = z3.Or(conds[key], d.condition) if key in conds else d.condition
                    undefined[key] = d.undefined
            hit, _, _ = _satisfiable(s, conds, end)
            for key in hit:
                t = (_reaching_trace(model, enc, u, s, conds[key], k, undefined[key])
                     if time.monotonic() < end else None)
                if t is not None:  # an error only with a run that shows it
                    reached[key] = k
                    traces[key] = t
                    open_what.discard(key)
                elif not st.approximated:
                    candidates.setdefault(key, k)
            # later steps: only runs that got there (the reference semantics stops at a zero divisor)
            s.add([z3.Not(d.condition) for d in st.divisions if d.undefined])
        seen = set()
        for i in sorted(possible):
            d = one.st.divisions[i]
            key = _key(d)
            if key in seen or key in settled:
                continue
            seen.add(key)
            if key in reached:
                data = (("step", reached[key]), ("trace", traces[key]))
                out.append(Finding("error", _division_kind(d),
                                   f"{_at(d.pos, model)}: {d.what} can happen (reached at step {reached[key]})",
                                   _at(d.pos, model), data))
            elif key in candidates:
                out.append(Finding("warning", _division_kind(d),
                                   f"{_at(d.pos, model)}: {d.what} may happen at step {candidates[key]} "
                                   "(the solver found a case, but no run replays it in time)", _at(d.pos, model)))
            else:
                out.append(Finding("warning", _division_kind(d),
                                   f"{_at(d.pos, model)}: {d.what} is not excluded by the derived invariants "
                                   f"(no reachable case found up to step {depth})", _at(d.pos, model)))
    for i in sorted(unknown):
        d = one.st.divisions[i]
        out.append(Finding("warning", _division_kind(d), f"{_at(d.pos, model)}: could not decide whether {d.what} "
                                                         f"can happen (solver gave up)", _at(d.pos, model)))
    if any(f.severity == "warning" and f.kind in ("division-by-zero", "exp-overflow") for f in out):
        out = _simulated_error(model, out, depth, min(SIM_ERROR_SECONDS, max(1.0, end - time.monotonic())))
    return out


#: [s] at most, of runs of the exact semantics looking for a division by zero the solver left open
SIM_ERROR_SECONDS = 1.5


def _assumption_errors(model: Model, end: float) -> dict[str, Finding]:
    """An ``assume`` that is undefined on an input inside the signal ranges (``s0 ==
    exp(sqrt(s0))`` with ``s0`` negative): the reference semantics evaluates every
    assumption of the step and raises there, a model error at step 1, whatever the other
    assumptions say. The step search of :func:`_divisions` asks for the assumptions to
    hold, which an undefined one cannot (fuzz seed 5000153 read as "no run": the error
    was missed); here only the ranges are asked for. Keyed by :func:`_key`."""
    if not model.assumptions:
        return {}
    enc = Encoder(model, cone_of(model, (), everything=True), tag="sanity-assume", implied=False)  # ranges only
    u = enc.unroll(1)
    st = u.steps[0]
    _, env = enc.assumption_terms(st.sig, st.prev)
    divs = list(env.divisions)  # undefined ones, and exp overflows (the float64 semantics raises there too)
    if not divs:
        return {}
    s = z3.Solver()
    s.add(st.constraints)
    s.add(enc.ranges(st.sig))
    s.add(env.constraints)
    out: dict[str, Finding] = {}
    tried = set()
    for d in divs:
        key = _key(d)
        if key in tried or time.monotonic() > end:
            continue
        tried.add(key)
        t = _reaching_trace(model, enc, u, s, d.condition, 1, d.undefined)
        if t is not None:
            out[key] = Finding("error", _division_kind(d), f"{_at(d.pos, model)}: {d.what} can happen "
                                                           "(reached at step 1)", _at(d.pos, model),
                               (("step", 1), ("trace", t)))
    return out


def _simulated_error(model, out: list[Finding], depth: int, seconds: float) -> list[Finding]:
    """Where the solver left a division open (gave up, or found no run in time): runs of
    the exact semantics (:func:`movemo.verify.simulate.model_error_run`). A run that
    reaches one is a real run: an error with its trace, in place of the warnings at
    that place; none found changes nothing (it proves nothing)."""
    from movemo.verify import simulate, witness

    inputs = simulate.model_error_run(model, depth, seconds)
    if inputs is None:
        return out
    n = len(inputs)
    pos, what = witness.locate_error(model, inputs, n)
    where = _at(pos, model) if pos is not None else model.source
    trace = witness.error_trace(model, "", inputs, n).to_json()
    kind = "exp-overflow" if what.startswith("exp") else "division-by-zero"
    err = Finding("error", kind, f"{where}: {what} can happen (reached at step {n}, by a run of the exact semantics)",
                  where, (("step", n), ("trace", trace)))
    return [f for f in out if not (f.severity == "warning" and f.kind == kind and f.pos == where)] + [err]


def _ranges_and_invariants(model, lemmas, end: float, depth: int) -> list[Finding]:
    from movemo.verify.engines import Budget, check_property
    from movemo.verify.results import Verdict, VerifyOptions

    out = []
    kept = set()
    if lemmas is not None:
        kept = {(c.name, c.lo is not None) for i, c in enumerate(lemmas.candidates)
                if i in lemmas.keep and c.kind == "range"}
    props = []
    for v in model.variables:
        if v.range is None or ((v.name, True) in kept and (v.name, False) in kept):
            continue
        body: Expr = Binary("&&", Binary(">=", Var(v.name, ty=v.type), Num(v.range[0], ty="real"), ty="bool"),
                            Binary("<=", Var(v.name, ty=v.type), Num(v.range[1], ty="real"), ty="bool"), ty="bool")
        props.append((f"variable {v.name} stays in its range [{v.range[0]}, {v.range[1]}]", v.pos,
                      Property("A[]", body, f"A[] {v.name} in range", 0)))
    for a in model.automata:
        for loc in a.locations:
            if loc.invariant is None:
                continue
            body = implies(At(a.name, loc.name, ty="bool"), loc.invariant)
            props.append((f"invariant of {a.name}.{loc.name} ({loc.invariant_text})", loc.pos,
                          Property("A[]", body, f"A[] {a.name}.{loc.name} imply {loc.invariant_text}", 0)))
    for what, pos, p in props:
        left = end - time.monotonic()
        if left <= 0:
            out.append(Finding("warning", "range", f"{_at(pos, model)}: {what}: not checked (time)", _at(pos, model)))
            continue
        opts = VerifyOptions(depth=depth, timeout=max(0.1, left))
        r = check_property(model, p, opts, lemmas, Budget(min(left, max(0.2, left / 2))))
        kind = "range" if what.startswith("variable") else "invariant"
        if r.verdict == Verdict.VIOLATED:
            n = len(r.trace.steps) if r.trace else "?"
            out.append(Finding("error", kind, f"{_at(pos, model)}: {what} is violated at step {n}", _at(pos, model),
                               (("trace", r.trace.to_json() if r.trace else None),)))
        elif r.verdict != Verdict.PROVED:
            out.append(Finding("warning", kind, f"{_at(pos, model)}: {what} could not be proved: {r.reason}",
                               _at(pos, model)))
    return out


class _RewardStep:
    """One step of the cone of one reward term, from lemma states (Optimize / bisection)."""

    def __init__(self, model: Model, lemmas, expr, extra: list | None = None):
        self.cone = cone_of(model, [expr])
        self.enc = Encoder(model, self.cone, tag="rw")
        pre = self.enc.arbitrary_state("pre")
        self.st = self.enc.step(pre, 1)
        self.term = self.enc.holds(expr, self.st)
        self.facts = [*self.enc.well_formed(pre), *self.st.constraints, *self.st.environment,
                      *self.enc.take_side_facts()]
        if lemmas is not None:
            self.facts += lemma_terms(self.enc, list(lemmas.candidates), lemmas.keep, pre)
        self.facts += [f(self.enc, self.st) for f in (extra or [])]
        self.solver = z3.Solver()
        self.solver.add(self.facts)

    def optimum(self, maximize: bool, end: float):
        """(value, attained?) by Optimize on a linear cone, else None."""
        if self.st.approximated:
            return None
        o = z3.Optimize()
        o.add(self.facts)
        h = o.maximize(self.term) if maximize else o.minimize(self.term)
        # Optimize can be heavy-tailed: a bounded try, then bisection with proofs
        o.set("timeout", max(1, int(min(1.0, end - time.monotonic()) * 1000)))
        if o.check() != z3.sat:
            return None
        v = h.value()
        if z3.is_rational_value(v) or z3.is_int_value(v):
            return self._proved(value_of(v), True, maximize, end)
        # sup/inf not attained: "c - epsilon"; the bound is the rational part
        try:
            hi = h.upper() if maximize else h.lower()
            if z3.is_rational_value(hi) or z3.is_int_value(hi):
                return self._proved(value_of(hi), False, maximize, end)
        except z3.Z3Exception:
            pass
        return None

    def _proved(self, v: Fraction, attained: bool, maximize: bool, end: float):
        """``(v, attained)`` where the solver proves no step beyond ``v``, else None.
        Optimize's answer is not a proof: on a nonlinear cone (``x ** 4``) it can stop
        at a value that is no optimum (fuzz seed 8000352: the reward of A0 "lies in
        [-1.00039e+09, 6.7e+08]" where trackPos = 1 gives 1e9), so it is rechecked."""
        s = self.solver
        s.push()
        s.add(self.term > q(v) if maximize else self.term < q(v))
        s.set("timeout", max(1, int(min(1.0, end - time.monotonic()) * 1000)))
        res = s.check()
        s.pop()
        return (v, attained) if res == z3.unsat else None

    def bisect(self, maximize: bool, lo, hi, end: float, iters: int = 10):
        """A proved bound: ``term > c`` (``term < c``) has no model.

        A model moves the other end to the value it shows (not just to ``c``), so the
        search closes in fast; it stops when the gap is below 1e-3 of the range.
        """
        s = self.solver
        best = hi if maximize else lo
        a, b = lo, hi
        tol = (hi - lo) / 1000
        for _ in range(iters):
            if time.monotonic() > end or b - a <= tol:
                break
            c = (a + b) / 2
            s.push()
            s.add(self.term > q(c) if maximize else self.term < q(c))
            s.set("timeout", max(1, int(min(0.5, end - time.monotonic()) * 1000)))
            res = s.check()
            seen = value_of(s.model().eval(self.term, model_completion=True)) if res == z3.sat else None
            s.pop()
            if seen is not None:
                if maximize:
                    a = min(max(c, seen), b)
                else:
                    b = max(min(c, seen), a)
                continue
            if res == z3.unsat:
                best = c
                if maximize:
                    b = c
                else:
                    a = c
            elif maximize:
                a = c
            else:
                b = c
        return best


class _Attained:
    """Runs from the initial state where ``expr`` takes a value (BMC, a few steps; one
    unrolling shared by both ends of a range). Steps are encoded only when a shorter
    run did not attain the value (most ends are reached in one step)."""

    def __init__(self, model: Model, expr, depth: int = 2):
        # with every assumption: "reached" must be by a run the environment allows
        self.enc = Encoder(model, with_environment(model, cone_of(model, [expr])), tag="rwbmc")
        self.expr, self.depth = expr, depth
        self.u = self.enc.unroll(0)
        self.s = z3.Solver()
        self.terms: list = []

    def _term(self, i: int):
        while len(self.terms) <= i:
            st = self.enc.extend(self.u)
            self.s.add(st.constraints)
            self.s.add(st.environment)
            self.terms.append(self.enc.holds(self.expr, st))
            self.s.add(self.enc.take_side_facts())
        return self.terms[i]

    def __call__(self, v, end: float) -> bool:
        for i in range(self.depth):
            if time.monotonic() > end:
                return False
            t = self._term(i)
            self.s.set("timeout", max(1, int(min(1.0, end - time.monotonic()) * 1000)))
            if self.s.check(t == q(Fraction(v))) == z3.sat:
                return True
        return False


def _reward_ranges(model, lemmas, end: float) -> list[Finding]:
    from movemo.lang.expr import AutoReward, TotalReward
    from movemo.verify.invariants import _Interval, intervals

    env = intervals(model)
    out: list[Finding] = []
    bounds: dict = {}
    for a in model.automata:
        expr = AutoReward(a.name, ty="real")
        bs = [_Interval(model, env).walk(loc.reward) for loc in a.locations]
        lo0 = None if any(b[0] is None for b in bs) else min(b[0] for b in bs)
        hi0 = None if any(b[1] is None for b in bs) else max(b[1] for b in bs)
        if lo0 is not None and hi0 is not None and lo0 > hi0:  # bisection trusts these ends: never an empty one
            lo0 = hi0 = None
        out.append(_one_range(model, lemmas, expr, f"the reward of {a.name}", a.name, lo0, hi0, end, bounds))
    # the combined reward: per-automaton bounds combined linearly, then tightened with
    # those bounds as hints (NOTES: monolithic encodings time out; hints help 100x)
    lo0, hi0 = _combine(model, bounds)
    # only the automata the combined reward reads (weights may leave some out) are in its cone
    hints = [_reward_hint(n, b) for n, b in bounds.items() if b[0] is not None and b[1] is not None]
    out.append(_one_range(model, lemmas, TotalReward(ty="real"), "the combined reward", "reward", lo0, hi0, end,
                          bounds, hints))
    return out


def _reward_hint(name: str, b: tuple):
    """``lo <= reward of name <= hi`` on an encoder step (true where that reward is not encoded)."""
    def hint(enc, st):
        if name not in st.rewards:
            return z3.BoolVal(True)
        return z3.And(st.rewards[name] >= q(b[0]), st.rewards[name] <= q(b[1]))
    return hint


def _combine(model: Model, bounds: dict):
    if model.reward_kind not in ("sum", "weights"):
        return None, None
    w = dict(model.weights) if model.reward_kind == "weights" else {a.name: Fraction(1) for a in model.automata}
    lo = hi = Fraction(0)
    for n, c in w.items():
        b = bounds.get(n, (None, None))
        if b[0] is None or b[1] is None:
            return None, None
        lo += c * (b[0] if c >= 0 else b[1])
        hi += c * (b[1] if c >= 0 else b[0])
    return lo, hi


def _one_range(model, lemmas, expr, what, name, lo0, hi0, end, bounds, hints=None) -> Finding:
    rs = _RewardStep(model, lemmas, expr, hints)
    res = []
    reached: _Attained | None = None
    for maximize in (False, True):
        opt = rs.optimum(maximize, end)
        if opt is not None:
            v, attained = opt
            if attained and reached is None:
                reached = _Attained(model, expr)
            res.append((v, "attained" if attained and reached is not None and reached(v, end) else "bound"))
        elif lo0 is not None and hi0 is not None:
            res.append((rs.bisect(maximize, lo0, hi0, end), "bound"))
        else:
            res.append((None, "unknown"))
    (lo, lo_k), (hi, hi_k) = res
    if lo is not None and hi is not None and lo > hi:  # the bounds of no step at all: no input meets the environment
        bounds[name] = (None, None)
        return Finding("info", "reward-range", f"{model.source}: {what} has no value: no step is possible "
                                               "(no input meets the signal ranges and the assumptions)",
                       model.source, (("automaton", name), ("range", None), ("exact", False)))
    bounds[name] = (lo, hi)
    exact = lo_k == hi_k == "attained"
    show = lambda v: "?" if v is None else f"{float(v):g}"  # noqa: E731
    if lo is None and hi is None:
        msg = f"{model.source}: {what}: no bound found (the solver gave up on both ends)"
    else:
        msg = f"{model.source}: {what} lies in [{show(lo)}, {show(hi)}]" + (
            " (both ends reached)" if exact else " (a proved bound; an end may not be reached)" if None not in (lo, hi)
            else " (a proved bound on one side; ?: the solver gave up on the other)")
    return Finding("info", "reward-range", msg, model.source,
                   (("automaton", name),
                    ("range", [None if lo is None else float(lo), None if hi is None else float(hi)]),
                    ("exact", exact)))


def _reward_divides(model: Model) -> bool:
    from movemo.lang.expr import Binary as B
    from movemo.lang.expr import Call, Pow, iter_nodes

    exprs = [loc.reward for a in model.automata for loc in a.locations] + [model.reward]
    for e in exprs:
        for n in iter_nodes(e):
            if (isinstance(n, B) and n.op == "/" and not isinstance(n.right, Num)) or \
                    (isinstance(n, Call) and n.fn in ("sqrt", "exp")) or (isinstance(n, Pow) and n.exponent < 0):
                return True
    return False


#: the parts the verifier runs as separate tasks, each with its own budget: ``errors``
#: (divisions by zero, sqrt of negatives, exp overflows: SPEC 6's model errors) is its own
#: part so that a ``structure`` part that runs out of time never hides a reachable one
PARTS = ("errors", "structure", "rewards")
REWARD_BUDGET = 5.0  # [s] for all reward ranges: past it, ranges are the bounds found so far
#: kinds of the structure findings reported before the model errors (the historical order)
_BEFORE_ERRORS = ("assume", "unreachable-location", "dead-edge", "overlapping-guards")


def run_sanity_checks(model: Model, timeout: float = 10.0, lemmas=None, depth: int = 10,
                      parts: tuple[str, ...] = PARTS) -> list[Finding]:
    """Every built-in check of the module docstring; findings in a stable order.

    ``parts`` selects ``errors`` (divisions, sqrt, exp overflows), ``structure``
    (locations, edges, overlaps, ranges, invariants, float64 bands) and/or ``rewards``
    (reward ranges); the verifier runs them in parallel, each with its own budget.
    """
    end = time.monotonic() + timeout
    if lemmas is None:
        from movemo.verify.engines import Lemmas
        from movemo.verify.invariants import candidates, houdini

        lemmas = Lemmas(tuple(candidates(model)), houdini(model, timeout=timeout / 2))
    by_part: dict[str, list[Finding]] = {}
    if "errors" in parts:
        # the rewards' divisions need the rewards encoded: only pay for that when there are some
        settled = _assumption_errors(model, end)
        by_part["errors"] = list(settled.values()) + _divisions(
            model, _OneStep(model, lemmas, rewards=_reward_divides(model)), end, depth, frozenset(settled))
    if "structure" in parts:
        out = _environment(model, end)
        out += _locations_and_edges(model, _OneStep(model, lemmas), end)
        out += _ranges_and_invariants(model, lemmas, end, depth)
        out += _float_bands(model, min(end, time.monotonic() + FLOAT_BAND_SECONDS))
        by_part["structure"] = out
    if "rewards" in parts:
        by_part["rewards"] = _reward_ranges(model, lemmas, min(end, time.monotonic() + REWARD_BUDGET))
    return ordered(by_part)


def ordered(by_part: dict[str, list[Finding]]) -> list[Finding]:
    """The findings of the parts run (``{part: findings}``) in the one stable order:
    environment, locations, edges, overlaps, then the model errors, then ranges,
    invariants, float64 bands, then reward ranges (whichever part ran first)."""
    structure = by_part.get("structure", [])
    head = [f for f in structure if f.kind in _BEFORE_ERRORS]
    tail = [f for f in structure if f.kind not in _BEFORE_ERRORS]
    return head + by_part.get("errors", []) + tail + by_part.get("rewards", [])


#: [s] of exact-semantics runs looking for a model error when the ``errors`` part was stopped
UNFINISHED_SEARCH_SECONDS = 1.0


def unfinished(model: Model, part: str, why: str, depth: int = 10) -> list[Finding]:
    """What a sanity part that did not finish (killed at its budget) reports: a warning
    that says so and, for ``errors``, a reachable model error found by runs of the
    exact semantics (a cheap falsifier that needs no solver: a real run, with its
    trace), so that a division by zero reached early is reported even then."""
    out = [Finding("warning", "sanity", f"{model.source}: sanity checks ({part}) did not finish: {why}",
                   model.source)]
    if part != "errors" or why in ("deadline", "interrupted"):  # a deadline holds end to end
        return out
    found = _simulated_error(model, [], depth, UNFINISHED_SEARCH_SECONDS)
    return out + found


# ---------------------------------------------------------------- float64 bands of guards
#: float64 inputs sampled over a signal's range to find where a comparison's exact sides cross
BAND_SAMPLES = 48
#: floats tried on each side of a crossing (the band of a comparison is a few ulps wide)
BAND_WALK = 40
#: steps since a reset followed when a clock's float64 value is compared with a constant
CLOCK_STEPS = 5_000
#: [s] at most, for the searches of all guards (a search proves nothing: it may stop early)
FLOAT_BAND_SECONDS = 1.5


@dataclass(frozen=True)
class _BandWitness:
    """A float64 input at which a comparison is decided differently: ``where`` says it."""

    where: str
    exact: bool
    float64: bool
    point: tuple = ()   # ((name, "now" | "prev" | "state", value), ...): signals, prev(signal), state


class _PointEval:
    """A comparison evaluated at a point in both semantics (the reals read the float64
    inputs exactly), without a step: it reads signals, variables and clocks only."""

    def __init__(self, model: Model):
        from movemo.semantics import Interpreter

        self.exact, self.flt = Interpreter(model, exact=True), Interpreter(model, exact=False)

    def values(self, expr: Expr, signals: dict, prev: dict, state: dict, exact_state: dict | None = None
               ) -> tuple:
        """(exact value, float64 value) of ``expr``; ``state`` holds variables and clocks
        (their exact values may differ: ``exact_state``)."""
        out = []
        for it, st in ((self.exact, state if exact_state is None else exact_state), (self.flt, state)):
            conv: Any = Fraction if it is self.exact else float
            # what semantics.evaluate sets, kept across calls (one Interpreter per semantics)
            it._signals_now = {k: conv(v) for k, v in signals.items()}
            it._step_prev = {k: conv(v) for k, v in prev.items()}
            it.variables = {k: (v if isinstance(v, bool) else conv(v)) for k, v in st.items()}
            it.clocks = dict(it.variables)
            try:
                out.append(it.evaluate(expr))
            except (ZeroDivisionError, ValueError, OverflowError):
                out.append(None)
        return tuple(out)


def _comparisons(guard: Expr) -> list[Binary]:
    """The numeric comparisons in a guard (conditions of its ``ite`` too)."""
    from movemo.lang.expr import BOOL, COMPARE_OPS, iter_nodes

    return [n for n in iter_nodes(guard) if isinstance(n, Binary) and n.op in COMPARE_OPS
            and n.left.ty != BOOL and n.right.ty != BOOL]


def _float_ranges(model: Model) -> tuple[dict, dict]:
    """What guards read, as :class:`~movemo.verify.float_error.Bound` s: signals over the
    float64 inputs of their ranges (error 0: both semantics read the same number),
    variables over :func:`~movemo.verify.invariants.intervals` with the error their
    updates can carry (a few rounds; None where it grows), clocks unbounded in error
    (their float64 sum grows with every step: :func:`_clock_witness` follows it).
    Also returns the intervals."""
    from movemo.lang.expr import BOOL
    from movemo.verify.float_error import Bound, error_bound
    from movemo.verify.invariants import intervals

    env = intervals(model)
    ranges: dict = {}
    for el in model.signal_elements:
        lo, hi = min(el.lo, Fraction(float(el.lo))), max(el.hi, Fraction(float(el.hi)))
        ranges[el.key] = Bound(lo, hi, Fraction(0))
    for c in model.clocks:
        lo, hi = env.get(c, (None, None))
        ranges[c] = Bound(lo, hi, None)
    updates: dict[str, list] = {}
    for a in model.automata:
        for e in a.edges:
            for u in e.updates:
                updates.setdefault(u.target, []).append(u.expr)
    for v in model.variables:
        if v.type == BOOL:
            ranges[v.name] = Bound(Fraction(0), Fraction(1), Fraction(0))
        else:
            init = Fraction(v.init)
            lo, hi = env.get(v.name, (None, None))
            ranges[v.name] = Bound(lo, hi, abs(Fraction(float(init)) - init))
    numeric = [v.name for v in model.variables if v.type != BOOL]
    grown: list[str] = []
    for _ in range(4):  # the error a variable's updates carry over, to a fixed point
        grown = []
        for name in numeric:
            b = ranges[name]
            errs = [error_bound(x, ranges).err for x in updates.get(name, ())]
            err = None if b.err is None or None in errs else max([b.err, *[e for e in errs if e is not None]])
            if err != b.err:
                ranges[name] = Bound(b.lo, b.hi, err)
                grown.append(name)
        if not grown:
            break
    for name in grown:  # still growing (x = x + 0.1 adds a rounding every step): no bound
        ranges[name] = Bound(ranges[name].lo, ranges[name].hi, None)
    return ranges, env


def _assigned_constants(model: Model) -> dict[str, tuple[Fraction, ...]]:
    """Numeric variables whose every update assigns a number: the numbers they can hold
    (``init`` and those; over the reals the number, in float64 its float64 value)."""
    from movemo.lang.expr import BOOL

    out: dict[str, set] = {v.name: {Fraction(v.init)} for v in model.variables if v.type != BOOL}
    for a in model.automata:
        for e in a.edges:
            for u in e.updates:
                if u.target in out:
                    if isinstance(u.expr, Num):
                        out[u.target].add(u.expr.value)
                    else:
                        del out[u.target]
    return {k: tuple(sorted(v)) for k, v in out.items() if len(v) <= 8}


def _float_key(x: float) -> int:
    """float64 order as integers (adjacent floats are adjacent integers)."""
    import struct

    i = struct.unpack("<q", struct.pack("<d", x))[0]
    return i if i >= 0 else -(i & 0x7FFFFFFFFFFFFFFF)


def _from_key(i: int) -> float:
    import struct

    return struct.unpack("<d", struct.pack("<q", i if i >= 0 else (-i) | -0x8000000000000000))[0]


class _OutOfTime(Exception):
    """The band search's time is up (it proves nothing, so it may stop anywhere)."""


class _BandSearch:
    """Looks for a float64 input at which one comparison is decided differently by the
    two semantics: along each input it reads (the others fixed at a few points), at the
    floats next to every place where its exact sides cross or come within the band."""

    def __init__(self, model: Model, ev: _PointEval, atom: Binary, band: Fraction, ranges: dict):
        self.model, self.ev, self.atom, self.band = model, ev, atom, band
        self.diff = Binary("-", atom.left, atom.right)
        self.ranges = ranges
        self.end = math.inf

    def _at(self, point: dict) -> tuple:
        """(signals, prev signals, float64 state, exact state) of a point; a variable held at
        an assigned constant (a Fraction) is that constant over the reals and its float64
        value in the monitor."""
        sig = {k[0]: v for k, v in point.items() if k[1] == "now"}
        prev = {k[0]: v for k, v in point.items() if k[1] == "prev"}
        state = {k[0]: float(v) for k, v in point.items() if k[1] == "state"}
        exact_state = {k[0]: Fraction(v) for k, v in point.items() if k[1] == "state"}
        for el in self.model.signal_elements:  # what the comparison does not read: any value
            sig.setdefault(el.key, prev.get(el.key, float(el.lo)))
            prev.setdefault(el.key, sig[el.key])
        return sig, prev, state, exact_state

    def decisions(self, point: dict) -> tuple:
        return self.ev.values(self.atom, *self._at(point))

    def gap(self, point: dict):
        """The exact ``left - right`` at ``point`` (None: undefined)."""
        if time.monotonic() > self.end:
            raise _OutOfTime
        return self.ev.values(self.diff, *self._at(point))[0]

    def run(self, dims: dict, values: dict, end: float) -> _BandWitness | None:
        """``dims``: (name, kind) -> (lo, hi) floats, kind ``now``/``prev``/``state``, searched
        along; ``values``: (name, "state") -> the few values a variable can hold (the
        constants it is assigned), tried in every combination. Gives up (None) at ``end``."""
        import itertools

        self.end = end
        fixed = [dict(zip(values, combo)) for combo in itertools.islice(itertools.product(*values.values()), 16)]
        bases = [{d: lo for d, (lo, _) in dims.items()}, {d: (lo + hi) / 2 for d, (lo, hi) in dims.items()},
                 {d: hi for d, (_, hi) in dims.items()}]
        try:
            for held in fixed:
                if not dims:
                    w = self._at_point(held)
                    if w is not None:
                        return w
                for moving, (lo, hi) in dims.items():
                    for base in bases[:1] if len(dims) == 1 else bases:
                        w = self._along({**base, **held}, moving, lo, hi)
                        if w is not None:
                            return w
        except _OutOfTime:
            return None
        return None

    def _at_point(self, point: dict) -> _BandWitness | None:
        e, f = self.decisions(point)
        if e is not None and f is not None and bool(e) != bool(f):
            # an assigned constant that float64 rounds is not one value in both: kind "assigned"
            return _BandWitness(", ".join(_point_text(d, v) for d, v in point.items()), bool(e), bool(f),
                                tuple((d[0], "assigned" if isinstance(v, Fraction) and Fraction(float(v)) != v
                                       else d[1], float(v)) for d, v in point.items()))
        return None

    def _along(self, base: dict, moving, lo: float, hi: float) -> _BandWitness | None:
        def gap(x: float):
            return self.gap({**base, moving: x})

        samples = sorted({lo, hi, *(lo + (hi - lo) * i / BAND_SAMPLES for i in range(1, BAND_SAMPLES)),
                          *(float(v) for v in _numbers_in(self.atom) if lo <= v <= hi),
                          *(-float(v) for v in _numbers_in(self.atom) if lo <= -v <= hi),
                          *((0.0,) if lo <= 0 <= hi else ())})
        gaps = [gap(x) for x in samples]
        starts = []
        for (x0, g0), (x1, g1) in zip(zip(samples, gaps), zip(samples[1:], gaps[1:])):
            if g0 is None or g1 is None:
                continue
            if abs(g0) <= self.band:
                starts.append(x0)
            if (g0 < 0) != (g1 < 0):
                starts.append(self._crossing(gap, x0, x1, g0 < 0))
        if gaps and gaps[-1] is not None and abs(gaps[-1]) <= self.band:
            starts.append(samples[-1])
        for x in dict.fromkeys(starts):
            w = self._walk(base, moving, x, lo, hi)
            if w is not None:
                return w
        return None

    @staticmethod
    def _crossing(gap, x0: float, x1: float, neg0: bool) -> float:
        """A float next to where the exact gap changes sign between ``x0`` and ``x1``."""
        a, b = _float_key(x0), _float_key(x1)
        while b - a > 1:
            m = (a + b) // 2
            g = gap(_from_key(m))
            if g is None:
                break
            if (g < 0) == neg0:
                a = m
            else:
                b = m
        return _from_key(a)

    def _walk(self, base: dict, moving, x: float, lo: float, hi: float) -> _BandWitness | None:
        k0 = _float_key(x)
        for step in (1, -1):
            for i in range(BAND_WALK):
                k = k0 + step * i
                v = _from_key(k)
                if not lo <= v <= hi:
                    break
                point = {**base, moving: v}
                w = self._at_point(point)
                if w is not None:
                    return w
                g = self.gap(point)
                if i > 1 and (g is None or abs(g) > self.band):
                    break
        return None


def _point_text(dim, v) -> str:
    name, kind = dim
    if isinstance(v, Fraction) and Fraction(float(v)) != v:  # an assigned constant float64 rounds
        from decimal import Decimal

        from movemo.lang.expr import to_text

        return (f"{name} holding its assigned {to_text(Num(v))} (exact over the reals, "
                f"{format(Decimal(float(v)), 'f')} in float64)")
    return f"{'prev(' + name + ')' if kind == 'prev' else name} = {float(v)!r}"


def _numbers_in(e: Expr) -> list[Fraction]:
    from movemo.lang.expr import iter_nodes

    return [n.value for n in iter_nodes(e) if isinstance(n, Num)]


def _clock_witness(model: Model, ev: _PointEval, atom: Binary, clock: str, env: dict, end: float
                   ) -> _BandWitness | None:
    """A comparison of one clock with constants, followed step by step from every value the
    clock starts from (0, and each constant it is reset to): the clock's float64 value is
    a sum of float64 ``dt`` s, which drifts from the exact ``k * dt``."""
    starts = {Fraction(0)}
    for a in model.automata:
        for e in a.edges:
            for u in e.updates:
                if u.target == clock:
                    if not isinstance(u.expr, Num):
                        return None  # reset to a computed value: not followed
                    starts.add(u.expr.value)
    dt = Fraction(model.dt)
    bound = max([abs(v) for v in _numbers_in(atom)] + [Fraction(0)]) * 2 + 10 * dt
    hi = env.get(clock, (None, None))[1]
    for s in sorted(starts):
        exact, flt = s, float(s)
        for k in range(1, CLOCK_STEPS + 1):
            if time.monotonic() > end:
                return None
            exact, flt = exact + dt, flt + float(dt)
            if (hi is not None and exact > hi) or exact - s > bound:
                break
            e, f = ev.values(atom, {}, {}, {clock: flt}, {clock: exact})
            if e is not None and f is not None and bool(e) != bool(f):
                return _BandWitness(f"{clock} = {flt!r} in float64 and {float(exact):g} over the reals "
                                    f"({k} step(s) after it was {float(s):g})", bool(e), bool(f),
                                    ((clock, "clock", flt),))
    return None


def _margin(atom: Binary, band: Fraction, ranges: dict) -> tuple[Fraction, str] | None:
    """How far to move the comparison's right side so that float64 holds it only where the
    reals hold the original (``a >= b`` becomes ``a >= b + m``: float64 true means the
    exact ``a - b - m >= -band'``, so ``a - b >= m - band' >= 0``, with ``band'`` the new
    comparison's band), and the new text."""
    from movemo.lang.expr import to_text
    from movemo.verify.float_error import comparison_band

    if atom.op in ("==", "!="):
        return None
    up = atom.op in (">", ">=")
    m = _round_up(band)
    for _ in range(12):
        # as the checker builds it: a constant side is folded exactly
        right = (Num(atom.right.value + (m if up else -m)) if isinstance(atom.right, Num)
                 else Binary("+" if up else "-", atom.right, Num(m)))
        w = comparison_band(Binary(atom.op, atom.left, right, ty=atom.ty), ranges)
        if w is not None and w <= m:
            return m, f"{to_text(atom.left, 6)} {atom.op} {to_text(atom.right, 6)} {'+' if up else '-'} {float(m):.2g}"
        m = _round_up(2 * m if w is None else max(2 * m, w))
    return None


def _round_up(x: Fraction) -> Fraction:
    """``x`` rounded up to two significant decimal digits (a margin a person can write)."""
    if x <= 0:
        return Fraction(0)
    # (the decimal exponent from the digits, not float(x): 1e-400 is 0.0 in float64 and
    # log10 of it raised, fuzz seed 13000078; 1e400 would overflow)
    e = len(str(x.numerator)) - len(str(x.denominator))
    while Fraction(10) ** e > x:
        e -= 1
    while Fraction(10) ** (e + 1) <= x:
        e += 1
    scale = Fraction(10) ** (e - 1)
    return math.ceil(x / scale) * scale


def _exact_constant(atom: Binary, ranges: dict) -> str | None:
    """Where the band is only a constant's float64 rounding: the constant's float64 value
    written out exactly (then both semantics read the same number; at most 60 characters,
    the literal limit)."""
    from decimal import Decimal

    from movemo.verify.float_error import error_bound

    for const, other in ((atom.right, atom.left), (atom.left, atom.right)):
        if isinstance(const, Num) and error_bound(other, ranges).err == 0:
            f = float(const.value)
            text = format(Decimal(f), "f")
            if Fraction(f) != const.value and len(text) <= 60:
                return text
    return None


def check_float_bands(model: Model, timeout: float = FLOAT_BAND_SECONDS) -> list[Finding]:
    """The ``float-band`` findings alone (:func:`run_sanity_checks` runs them with the
    structure checks): guards float64 decides differently from the reals."""
    return _float_bands(model, time.monotonic() + timeout)


def _float_bands(model: Model, end: float) -> list[Finding]:
    """Guards whose comparisons float64 can decide differently from the reals at reachable
    values: the comparison's band (:func:`~movemo.verify.float_error.comparison_band`:
    the rounding error of its two sides) contains values within the ranges and derived
    intervals, and a float64 input is found at which the two semantics really decide it
    differently (or, where the comparison reads state whose exact value is not the float64
    one, none can be searched for: then it is a "may"). A warning: the model is what the
    designer wrote; the finding says where the reals' proof and the monitor part."""
    from movemo.lang.expr import reads, to_text
    from movemo.verify.float_error import comparison_band, error_bound

    ranges, env = _float_ranges(model)
    assigned = _assigned_constants(model)
    by_atom: dict[Binary, list] = {}
    for a in model.automata:
        for e in a.edges:
            for atom in _comparisons(e.guard):
                by_atom.setdefault(atom, []).append(e)
    ev = _PointEval(model)
    out = []
    for atom, edges in by_atom.items():
        if time.monotonic() > end:
            break
        r = reads(atom)
        band = comparison_band(atom, ranges)
        witness, searched = None, True
        if band is None:
            if len(r.clocks) == 1 and not (r.signals or r.prev_signals or r.variables):
                witness = _clock_witness(model, ev, atom, next(iter(r.clocks)), env, end)
            if witness is None:
                continue  # no bound on the error, and no run found: nothing to say
            band_text = "unbounded (a clock's float64 sum drifts further from k * dt with every step)"
        else:
            if band == 0:
                continue
            d = error_bound(Binary("-", atom.left, atom.right), ranges)
            if not ((d.lo is None or d.lo <= band) and (d.hi is None or d.hi >= -band)):
                continue  # the sides never come that close
            dims: dict = {}
            for key in sorted(r.signals):
                dims[(key, "now")] = (float(ranges[key].lo), float(ranges[key].hi))
            for key in sorted(r.prev_signals):
                dims[(key, "prev")] = (float(ranges[key].lo), float(ranges[key].hi))
            held: dict = {}
            for name in sorted(r.variables | r.clocks):
                b = ranges[name]
                if name in assigned:
                    held[(name, "state")] = assigned[name]
                elif b.err != 0 or b.lo is None or b.hi is None:
                    searched = False
                else:
                    dims[(name, "state")] = (float(b.lo), float(b.hi))
            if searched:
                witness = _BandSearch(model, ev, atom, band, ranges).run(dims, held, end)
                if witness is None:
                    continue  # every float64 input tried decides it alike
            gap = to_text(Binary("-", atom.left, atom.right))
            band_text = f"±{float(band):.2g} around the boundary (the two agree wherever |{gap}| > {float(band):.2g})"
        out.append(_band_finding(model, atom, edges, band, band_text, witness, ranges))
    return out


def _band_finding(model, atom: Binary, edges: list, band, band_text: str, witness, ranges) -> Finding:
    from movemo.lang.expr import to_text

    text = to_text(atom)
    e0 = edges[0]
    where = (f"`{e0.guard_text}` " if e0.guard_text != text else "") + "of " + e0.label + (
        f" and {len(edges) - 1} more edge(s)" if len(edges) > 1 else "")
    if witness is not None:
        what = (f"float64 decides `{text}` (in the guard {where}) differently from the reals: at {witness.where} "
                f"the reals say {str(witness.exact).lower()}, float64 {str(witness.float64).lower()}")
    else:
        what = (f"float64 may decide `{text}` (in the guard {where}) differently from the reals: it reads "
                "state whose float64 value carries rounding, so no input was searched")
    fixes = []
    exact = _exact_constant(atom, ranges) if band is not None else None
    if exact is not None:
        fixes.append(f"write the constant as its float64 value, {exact} (then both semantics read the "
                     "same number)")
    if band is None:
        fixes.append("use a dt that float64 adds exactly (a power of two such as 0.25 or 0.125), or compare "
                     "the clock with a constant half a step away from a multiple of dt")
    margin = _margin(atom, band, ranges) if band is not None else None
    msg = f"{_at(e0.pos, model)}: {what}; its float64 band is {band_text}"
    if fixes:
        msg += "; to make the difference vanish, " + " or ".join(fixes)
    if margin is not None:
        msg += (f"; to keep float64 on the reals' side, move the boundary by {float(margin[0]):.2g} "
                f"(`{margin[1]}`: float64 then holds it only where the reals hold `{text}`)")
    data = (("band", None if band is None else float(band)), ("edges", [e.label for e in edges]),
            ("comparison", text), ("witness", None if witness is None else witness.where),
            ("witness_point", None if witness is None else [list(p) for p in witness.point]),
            ("margin", None if margin is None else float(margin[0])),
            ("exact_constant", exact))
    return Finding("warning", "float-band", msg, _at(e0.pos, model), data)
