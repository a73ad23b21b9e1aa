"""The engines: BMC, k-induction with derived lemmas, and PDR (Z3 Spacer), used together.

For ``A[] φ`` the invariant to prove is ``φ`` and the goal BMC looks for is ``!φ``;
for ``E<> φ`` the invariant is ``!φ`` (proved: ``unreachable``) and the goal is ``φ``
(found: ``reachable``). :func:`check_property` interleaves, shortest depth first::

    kind(0), bmc(1), kind(1), bmc(2), ... up to the depth bound, then PDR.

(``E<>`` queries first try bmc(1) with a short budget: most witnesses are one step
long, and kind(0) is then a satisfiable check spent for nothing; where it finds
none, the simulation gets a short try before kind(0).) A query whose solver gave up,
or that has run :data:`ERROR_AFTER`, looks for a model error at once and, where it
finds one, holds it as its answer should the engines, given a little more time, decide
nothing (Z3's soft timeouts otherwise saw the worker killed before the error was given).

k-induction: from an *arbitrary* state satisfying the derived lemmas (invariants
proved by Houdini, :mod:`movemo.verify.invariants`), ``k`` steps where the invariant
holds cannot be followed by one where it fails. Because the lemmas hold in every
reachable state (the initial one included), ``kind(k)`` plus ``bmc(1..k)`` is a
proof for all k. PDR runs Spacer on a linear over-approximation (nonlinear products,
non-constant divisions and transcendental functions become fresh reals), so a safe
answer is a proof; its counterexamples are ignored.

Every counterexample is replayed by the exact reference semantics
(:mod:`movemo.verify.witness`) before it is reported. With
``VerifyOptions(semantics="float64")`` every engine works on the float64 encoding
(``Encoder(float64=True)``, lemmas derived in float64 too) and a counterexample is
reported only once the float reference semantics shows it on float64 inputs
(:mod:`movemo.verify.float64`); an unconfirmed one is ``unknown (rounding: ...)``. Before a query is answered
``unknown`` (and once when BMC gets slow) the simulation of
:mod:`movemo.verify.simulate` looks for a real run that meets the goal: it finds deep
violations that BMC times out on, and can never prove anything.

Where k = 0 fails on a cone that left assumptions out, it is tried once more with every
assumption (an environment no input meets has no run). BMC looks at defined runs only
(a division by zero ends a run of the reference semantics): a cone in which no run has
a defined first step, and a query that ends without a verdict from the defined runs,
get SPEC 6's model error with the run that reaches it (replayed) instead of ``unknown``.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import z3

from movemo.lang.expr import Binary, Call, Expr, Num, Unary, iter_nodes, reads
from movemo.lang.model import Model
from movemo.lang.properties import Property
from movemo.verify import witness
from movemo.verify.cone import cone_of, with_environment
from movemo.verify.encode import Encoder, StateVars, q, value_of
from movemo.verify.invariants import Candidate, candidate_terms, grid_lemmas, lemma_terms
from movemo.verify.results import InternalError, QueryResult, Verdict, VerifyOptions

__all__ = ["check_property", "Budget", "Lemmas"]


@dataclass(frozen=True)
class Lemmas:
    """Candidates and the indices Houdini kept (plain data: shared with workers by fork)."""

    candidates: tuple[Candidate, ...] = ()
    keep: tuple[int, ...] = ()
    semantics: str = "reals"  # the encoding Houdini proved them in: valid for that one only


class Budget:
    """Wall-clock budget of one query (Z3's own timeouts are soft: the worker is also killed)."""

    def __init__(self, seconds: float):
        self.t0 = time.monotonic()
        self.t_end = self.t0 + seconds

    def left(self) -> float:
        return self.t_end - time.monotonic()

    def ms(self) -> int:
        return max(1, int(self.left() * 1000))

    def elapsed(self) -> float:
        return time.monotonic() - self.t0

    def capped(self, seconds: float) -> Budget:
        """The same budget, ending at most ``seconds`` from now."""
        b = Budget(0.0)
        b.t0, b.t_end = self.t0, min(self.t_end, time.monotonic() + seconds)
        return b


def _reason(s) -> str:
    r = s.reason_unknown()
    if "timeout" in r or "canceled" in r:
        return "timeout"
    if "incomplete" in r or "nonlinear" in r or "arith" in r:
        return "nonlinear arithmetic the solver gave up on"
    return r or "solver returned unknown"


#: [ms] a check with at most this timeout runs without Z3's Gröbner-basis and Horner
#: heuristics of nonlinear arithmetic, and so does every later check on a solver one of
#: whose checks ran past its timeout by more than GROBNER_OVERRUN. Under a check with
#: assumptions (the shared bases') these heuristics do not look at the timeout: fuzz seed
#: 10000217's `A[] !A0.l0` (violated at step 1; products of `(s0 / s0) ** 4`) spent 9.2,
#: 9.3 and 6.6 s in three 1 s tries of k = 0, 10.3 s in a 0.5 s search for an undefined
#: step and 16 s in a 2 s k = 0 over the defined steps, and the query's 20 s ran out before
#: BMC began; without the two each answers in 0.06-0.3 s (either alone still overran).
#: Tangent lemmas go off with them: with the lemma terms built before the fork (as the
#: runner does), the same query's 2 s k = 0 over the defined steps, Gröbner and Horner
#: off, still took 11.2 s (``reason_unknown`` "canceled": the timeout fired, the tangent
#: lemmas did not look at it); without tangents it ends at 2.1 s and the query is
#: violated in 3 s instead of 12.5 s. Longer checks keep all three (some nonlinear proofs
#: need them).
GROBNER_SHORT_MS = 2000
GROBNER_OVERRUN = 2.0  # [s] past the timeout


def _check(solver, budget: Budget, *assumptions):
    ms = budget.ms()
    solver.set("timeout", ms)
    plain = ms > GROBNER_SHORT_MS and not getattr(solver, "movemo_overran", False)
    solver.set("smt.arith.nl.grobner", plain)
    solver.set("smt.arith.nl.horner", plain)
    solver.set("smt.arith.nl.tangents", plain)
    t0 = time.monotonic()
    res = solver.check(*assumptions)
    if time.monotonic() - t0 > ms / 1000 + GROBNER_OVERRUN:
        solver.movemo_overran = True
    return res


RATIONALIZE = 1.0  # [s] at most, per solver model, to find a rational one near it ...
RATIONALIZE_TOTAL = 2.0  # [s] ... and per query (a goal met only at irrational points costs it at every depth)


@dataclass
class _Search:
    model: Model
    prop: Property
    options: VerifyOptions
    lemmas: Lemmas
    budget: Budget
    enc: Encoder = None  # type: ignore[assignment]  # set in __post_init__
    inv_body: Any = None          # the expression that must hold everywhere
    unknown_reason: str | None = None
    spurious: bool = False
    engine_used: str = ""
    bmc_depth_done: int = 0
    details: dict = field(default_factory=dict)
    full_budget: Budget = None    # type: ignore[assignment]  # ``budget`` plus the simulation's reserve
    pools: Any = None             # the simulation's inputs (built on first use)
    pools_again: bool = False     # built again after a deadline cut them short (see _simulate)
    shooter: Any = None           # runs whose next step is solved (movemo.verify.shoot; built on first use)
    found: Any = None             # a violation found while k = 0 was hard (see _falsify_hard)
    falsifier: Any = None         # the simulation's runs, resumed by every try (built on first use)
    sim_runs: int = 0             # the simulation's tries after the solvers started (see _bmc_next)
    sim_seeds: int = 0            # every try (one search, resumed: see _simulate)
    rationalize_left: float = RATIONALIZE_TOTAL  # [s]
    full_environment: bool = False  # the cone keeps every assumption (see movemo.verify.cone)
    ivt_pending: Any = None       # a certified violation kept while exact points may give a rational one
    ivt_left: float = 2.0         # [s] what movemo.verify.ivt may spend on this query's spurious candidates

    def __post_init__(self):
        cone = cone_of(self.model, [self.prop.body])
        if self.full_environment:
            cone = with_environment(self.model, cone)
        self.enc = self.encoder(cone, tag="q")
        self.inv_body = self.prop.body if self.prop.kind == "A[]" else Unary("!", self.prop.body, ty="bool")
        self.details["cone"] = cone.describe(self.model)

    @property
    def float64(self) -> bool:
        return self.options.semantics == "float64"

    def encoder(self, cone, tag: str, linear: bool = False) -> Encoder:
        """An encoder of the query's semantics (the reals, or the float64 relaxation, with
        the per-location reward bounds the float64 lemmas give)."""
        enc = Encoder(self.model, cone, linear=linear, tag=tag, float64=self.float64)
        if self.float64:
            enc.reward_bounds = _reward_bounds(self.model, self.lemmas)
        return enc

    def inv(self, enc: Encoder, st) -> Any:
        t = enc.holds(self.inv_body, st)
        return t, enc.take_side_facts()

    def lemma_facts(self, enc: Encoder, s: StateVars) -> list:
        if self.lemmas.semantics != ("float64" if enc.float64 else "reals"):
            return []  # lemmas proved in the other semantics need not hold in this one
        if enc.float64:  # the kept bounds of variables and clocks bound the float64 errors too
            sides: dict[str, list] = {}
            for i in self.lemmas.keep:
                c = self.lemmas.candidates[i]
                if c.kind in ("range", "interval") and c.fits(enc):
                    side = sides.setdefault(str(c.name), [None, None])
                    if c.lo is not None:
                        side[0] = c.lo if side[0] is None else max(side[0], c.lo)
                    if c.hi is not None:
                        side[1] = c.hi if side[1] is None else min(side[1], c.hi)
            for name, (lo, hi) in sides.items():
                t = s.vars.get(name, s.clocks.get(name))
                if lo is not None and hi is not None and t is not None and not z3.is_bool(t):
                    enc.note_interval(t, lo, hi)
        return lemma_terms(enc, list(self.lemmas.candidates), self.lemmas.keep, s)

    def solver(self, seed: int | None = None):
        s = z3.Solver()
        s.set("random_seed", self.options.seed if seed is None else seed)
        s.set("smt.random_seed", self.options.seed if seed is None else seed)
        return s


_REWARD_BOUNDS: dict = {}  # per process: (id(model), id(lemmas)) -> (model, lemmas, bounds)


def _reward_bounds(model: Model, lemmas: Lemmas) -> dict:
    from movemo.verify import float64

    key = (id(model), id(lemmas))
    hit = _REWARD_BOUNDS.get(key)
    if hit is None or hit[0] is not model or hit[1] is not lemmas:
        if len(_REWARD_BOUNDS) > 16:
            _REWARD_BOUNDS.clear()
        hit = _REWARD_BOUNDS[key] = (model, lemmas, float64.reward_bounds(model, lemmas))
    return hit[2]


def _bmc_found(search: _Search, u, m, depth: int) -> QueryResult | None:
    """A goal state at step ``depth`` of ``u``: build and check the trace."""
    model, prop = search.model, search.prop
    steps = u.read(m)[:depth]
    if search.float64:
        return _float_found(search, witness.complete_inputs(model, [dict(s.signals) for s in steps]), "bmc")
    algebraic = any(z3.is_algebraic_value(m.eval(t, model_completion=True))
                    for st in u.steps[:depth] for t in st.sig.values())
    found = [dict(s.signals) for s in steps]
    inputs = witness.complete_inputs(model, found)
    r = witness.replay(model, prop.body, prop.kind, inputs)
    if r.error_step is not None:
        return _model_error(search, inputs, r.error_step)
    if not r.ok and (u.approximated or algebraic):
        repaired = witness.repair(model, prop.body, prop.kind, inputs, set(search.enc.cone.signals))
        if repaired is not None:
            inputs = repaired
            r = witness.replay(model, prop.body, prop.kind, inputs)
    if not r.ok and r.env_step is not None and not search.full_environment and model.assumptions:
        raise _WidenEnvironment()  # assumptions left out of the cone cannot be met: search again with them
    if not r.ok and (u.approximated or algebraic or r.undecided):
        from movemo.verify import ivt

        # the goal may be met only where an equality holds at an irrational point: certify
        # one by the intermediate value theorem (SPEC 5's "exists"); a rational point met
        # on the way is an ordinary trace
        if search.ivt_pending is not None:  # the exact points gave no rational trace: the certified one
            return dataclasses.replace(search.ivt_pending, seconds=search.budget.elapsed())
        t0 = time.monotonic()
        got = ivt.find(model, prop.body, prop.kind, inputs, set(search.enc.cone.signals),
                       budget=min(ivt.FIND_BUDGET, search.ivt_left, max(0.05, search.budget.left() / 4))
                       ) if search.ivt_left > 0.05 else None
        search.ivt_left -= time.monotonic() - t0
        cert = got[1] if got is not None else None
        if got is not None and cert is not None:
            at = got[0]
            verdict = Verdict.VIOLATED if prop.kind == "A[]" else Verdict.REACHABLE
            found_ivt = QueryResult(prop.text, prop.line, verdict, "bmc", search.budget.elapsed(), None,
                                    ivt.trace(model, prop.text, prop.body, prop.kind, at, cert), prop.description,
                                    (*search.details.items(), ("exists", cert.text())))
            if not u.encoder.exact_points(m):  # (the unrolling's encoder: the one BMC asks)
                return found_ivt
            # the engine tries the solver's exact points next: a rational trace there replays
            # in float64 too; this one is kept for the next candidate (or the end of BMC)
            search.ivt_pending = found_ivt
        elif got is not None:
            inputs = got[0]
            r = witness.replay(model, prop.body, prop.kind, inputs)
    if not r.ok:
        if u.approximated or algebraic or r.undecided:
            search.spurious = True
            why = "over-approximated functions" if u.approximated else "irrational values"
            search.details["spurious"] = f"depth {len(steps)}: {r.reason} (found through {why})"
            return None
        raise InternalError(f"trace for {prop.text!r} does not replay: {r.reason}")
    inputs = inputs[:len(r.steps)]
    nice = witness.nicen(model, prop.body, prop.kind, inputs, set(search.enc.cone.signals),
                         budget=min(0.25, max(0.05, search.budget.left() / 4)))
    r2 = witness.replay(model, prop.body, prop.kind, nice)
    if not r2.ok:
        raise InternalError(f"nicened trace for {prop.text!r} does not replay: {r2.reason}")
    trace = witness.to_trace(model, prop.text, r2.steps)
    verdict = Verdict.VIOLATED if prop.kind == "A[]" else Verdict.REACHABLE
    return QueryResult(prop.text, prop.line, verdict, "bmc", search.budget.elapsed(), None, trace,
                       prop.description, tuple(search.details.items()))


def _float_found(search: _Search, inputs: list[dict], engine: str) -> QueryResult | None:
    """A float64 candidate (exact inputs): a verdict once the monitor's semantics shows it
    on float64 inputs (:func:`movemo.verify.float64.confirm`), else a rounding gap."""
    from movemo.verify import float64

    model, prop = search.model, search.prop
    keys = set(search.enc.cone.signals)
    budget = min(float64.CONFIRM_BUDGET, max(0.05, search.full_budget.left() / 4))
    found, r = float64.confirm(model, prop.body, prop.kind, inputs, keys, budget=budget)
    if found is None and witness.replay(model, prop.body, prop.kind, inputs).ok:
        # the solver's point sits on a boundary; rounder inputs that still show it over the
        # reals usually lie inside, where float64 agrees
        nice = witness.nicen(model, prop.body, prop.kind, inputs, keys, budget=budget)
        found, r2 = float64.confirm(model, prop.body, prop.kind, nice, keys, budget=budget)
        r = r2 if found is not None else r
    if found is None:
        if r.env_step is not None and not search.full_environment and model.assumptions:
            raise _WidenEnvironment()
        search.spurious = True
        search.details["spurious"] = (f"depth {len(inputs)}: {float64.band_text(model, prop.body)} "
                                      f"({r.reason} on the nearest float64 inputs)")
        return None
    verdict = Verdict.VIOLATED if prop.kind == "A[]" else Verdict.REACHABLE
    return QueryResult(prop.text, prop.line, verdict, engine, search.budget.elapsed(), None,
                       witness.to_trace(model, prop.text, r.steps), prop.description,
                       tuple(search.details.items()))


class _WidenEnvironment(Exception):
    """A trace of the cone cannot be completed within the environment (movemo.verify.cone)."""


def _model_error(search: _Search, inputs: list[dict], n: int) -> QueryResult:
    """The search ran into a step where the model is undefined: SPEC 6's model error.

    (The BMC encoding keeps divisions away from zero, so this is rare: the completed
    signals outside the cone could not avoid one.)"""
    model, prop = search.model, search.prop
    pos, what = witness.locate_error(model, inputs, n)
    msg = f"{pos if pos is not None else model.source}: {what} at step {n}"
    trace = witness.error_trace(model, prop.text, inputs, n)
    return QueryResult(prop.text, prop.line, Verdict.UNKNOWN, "bmc", search.budget.elapsed(), f"model error: {msg}",
                       None, prop.description, tuple(search.details.items()), model_error=msg, error_trace=trace)


def _query_error(search: _Search, inputs: list[dict], n: int) -> QueryResult:
    """The query's own expression is undefined at step ``n`` of a run on which the model is
    defined: SPEC 6's error, located in the property file (exit 2, with the run)."""
    model, prop = search.model, search.prop
    pos, what = witness.locate_query_error(model, search.inv_body, inputs, n)
    pos = pos if pos is not None else prop.pos   # (the query's operations carry the query's position)
    msg = f"{pos if pos is not None else prop.text}: {what} at step {n}"
    trace = witness.query_error_trace(model, prop.text, inputs, n)
    return QueryResult(prop.text, prop.line, Verdict.UNKNOWN, "bmc", search.budget.elapsed(), f"model error: {msg}",
                       None, prop.description, tuple(search.details.items()), model_error=msg, error_trace=trace)


def _result(search: _Search, verdict: Verdict, engine: str, reason: str | None = None) -> QueryResult:
    p = search.prop
    return QueryResult(p.text, p.line, verdict, engine, search.budget.elapsed(), reason, None, p.description,
                       tuple(search.details.items()))


QUERY_ERROR_DEPTH = 4  # a proof of a query with its own divisions or sqrt: its undefined steps up to here ...
QUERY_ERROR_TRY = 1.0  # [s] ... looked for this long


def _partial(body: Expr) -> bool:
    """The query evaluates a division by a non-literal or a ``sqrt``: it can be undefined."""
    return any((isinstance(n, Binary) and n.op == "/" and not isinstance(n.right, Num))
               or (isinstance(n, Call) and n.fn == "sqrt") for n in iter_nodes(body))


def _proved(search: _Search, engine: str) -> QueryResult:
    """``proved`` / ``unreachable`` over the steps where the query is defined; a query that
    divides or takes a square root is first searched for a reachable step where it is
    undefined (SPEC 6's error in the property file: a proof over the defined steps alone
    would hide it; the model's own errors are the sanity checks' to report)."""
    if not search.float64 and _partial(search.inv_body) and search.full_budget is not None:
        err = _model_error_search(search, min(search.full_budget.left(), QUERY_ERROR_TRY), query=True,
                                  model=False, depth=max(search.bmc_depth_done, QUERY_ERROR_DEPTH))
        if err is not None:
            return err
    return _result(search, Verdict.PROVED if search.prop.kind == "A[]" else Verdict.UNREACHABLE, engine)


_BASES: dict = {}  # per process: unrollings shared by the queries of one cone


def _base(search: _Search, kind: str, seed: int | None = None):
    """The shared encoder/solver for this cone: queries differ only in what they assert."""
    seed = search.options.seed if seed is None else seed
    key = (kind, id(search.model), search.enc.cone, seed, id(search.lemmas), search.options.semantics)
    hit = _BASES.get(key)
    if hit is not None and hit.model is search.model and hit.lemmas is search.lemmas:
        return hit
    if len(_BASES) > 64:
        _BASES.clear()
    hit = _BASES[key] = (_BMCBase if kind == "bmc" else _KindBase)(search, seed)
    return hit


class _BMCBase:
    """Initial state and the steps so far (transition and environment only)."""

    def __init__(self, search: _Search, seed: int):
        self.model, self.lemmas = search.model, search.lemmas
        self.enc = search.encoder(search.enc.cone, tag=f"bmc{len(_BASES)}")
        self.solver = search.solver(seed)
        self.u = self.enc.unroll(0)

    def ensure(self, depth: int) -> None:
        while len(self.u.steps) < depth:
            st = self.enc.extend(self.u)
            self.solver.add(st.constraints)
            self.solver.add(st.environment)
            # a run of the model never divides by zero (the reference semantics stops
            # there, a model error the sanity check reports): traces only from real runs
            self.solver.add([z3.Not(d.condition) for d in st.divisions if d.undefined])


def _defined(st) -> list:
    """The step's own divisions, square roots and ``exp`` are defined (taken before the
    query's terms are added). A run stops at an undefined step (SPEC 6: a model error,
    which the engines report where the defined runs give no verdict), so induction need
    only show the invariant after defined steps, as BMC looks at defined runs only.
    Without it Z3's arbitrary ``x / 0`` broke true properties at every k (fuzz seed
    5000321: ``A[] reward != 0.5`` with a reward ``sin(x) ** -2``, which is >= 1 where
    it is defined, timed out; with it k = 0 proves it). Asserted only by k = 0's second
    try, after the search for a cone whose every first step is undefined found none (that
    error is the answer there: ``tests/verify/test_unknowns_safety.py``); k >= 1 keeps its
    plain paths (assumed there too, seed 5000783's BMC ended ``unknown`` instead of
    ``violated``)."""
    return [z3.Not(d.condition) for d in st.divisions if d.undefined]


def _add_defined_goal_step(search: _Search, solver, enc: Encoder, st) -> tuple[Any, list]:
    """Add step ``st`` (its constraints, environment, the model defined on it) and the
    side facts of the query on its post-state to ``solver``; ``(invariant term, facts
    that the query's own operations are defined there)`` (the caller adds those where it
    wants them: a witness must be defined, the later steps need not keep them)."""
    solver.add(st.constraints)
    solver.add(st.environment)
    solver.add(_defined(st))
    before = len(st.divisions)
    inv, side = search.inv(enc, st)
    solver.add(side)
    return inv, [z3.Not(d.condition) for d in st.divisions[before:] if d.undefined]


KIND0_DEFINED_TRY = 2.0  # [s] at most, for k = 0 over the defined steps (see _kind0_defined)


def _kind0_defined(search: _Search) -> bool:
    """k-induction with k = 0 again, with the step assumed defined (:func:`_defined`),
    where the step can be undefined and k = 0 failed without that assumption."""
    base = _base(search, "kind", search.options.seed)
    if not base.defined or search.budget.left() <= 0:
        return False
    inv, side = search.inv(base.enc, base.st)
    base.solver.push()
    try:
        base.solver.add(side)
        base.solver.add(base.defined)
        res = _check(base.solver, search.budget.capped(min(KIND0_DEFINED_TRY, search.budget.left() / 4)),
                     z3.Not(inv))
    finally:
        base.solver.pop()
    if res == z3.unsat:
        search.details["defined"] = "induction over the defined steps"
        return True
    return False


KIND0_GRID_TRY = 1.0  # [s] at most, for k = 0 with the grid lemmas (see _kind0_grid)


def _kind0_grid(search: _Search) -> bool:
    """k-induction with k = 0 again, with the kept ``grid`` lemmas of the cone's clocks
    too (a clock is a whole multiple of ``dt``: :func:`movemo.verify.invariants._grid_candidates`),
    where there are any: ``A[] c != 199.999999999`` at ``dt = 0.05`` holds because no
    whole number of steps gets there, which no bound says. A try of its own, on a solver
    of its own, since integrality can make a nonlinear query's solver give up."""
    lemmas = search.lemmas
    if search.float64 or lemmas.semantics != "reals" or search.budget.left() <= 0:
        return False
    clocks = reads(search.prop.body).clocks  # (what a grid decides: the query's own comparisons of clocks)
    grid = [c for c in grid_lemmas(search.model, list(lemmas.candidates), lemmas.keep) if c.name in clocks]
    if not grid:
        return False
    enc = search.encoder(search.enc.cone, tag="kindgrid")
    grid = [c for c in grid if c.fits(enc)]
    if not grid:
        return False
    solver = search.solver()
    pre = enc.arbitrary_state("grid")
    solver.add(enc.well_formed(pre))
    solver.add(lemma_terms(enc, list(lemmas.candidates), lemmas.keep, pre))
    solver.add(candidate_terms(enc, grid, pre))
    st = enc.step(pre, 1)
    solver.add(st.constraints)
    solver.add(st.environment)
    inv, side = search.inv(enc, st)
    solver.add(side)
    res = _check(solver, search.budget.capped(min(KIND0_GRID_TRY, search.budget.left() / 4)), z3.Not(inv))
    if res == z3.unsat:
        search.details["grid"] = "induction with the clocks on the grid of dt"
        return True
    return False


class _KindBase:
    """An arbitrary lemma state and one step from it (k-induction with k = 0)."""

    def __init__(self, search: _Search, seed: int):
        self.model, self.lemmas = search.model, search.lemmas
        enc = self.enc = search.encoder(search.enc.cone, tag=f"kind{len(_BASES)}")
        self.solver = search.solver(seed)
        pre = enc.arbitrary_state("ind")
        self.solver.add(enc.well_formed(pre))
        self.solver.add(search.lemma_facts(enc, pre))
        self.st = enc.step(pre, 1)
        self.solver.add(self.st.constraints)
        self.solver.add(self.st.environment)
        self.defined = _defined(self.st)  # asserted only by _kind0_defined


FLOAT64_WITNESS_TRY = 5  # the float64 encoding's satisfiable checks took 2-3 s where the reals' took 0.02-0.8 s
SEEDS = 3  # NOTES: query times are heavy-tailed; a small portfolio of seeds helps
SHORT_TRY = 1.0  # [s] a first short try per seed (wall time: leaves room for a loaded machine);
#                  NOTES: a 10 s tail on one seed was 0.1 s on the next
KIND_STALL = 1.0  # [s] a k-induction check with k >= 1 may always take this long (else a third of what is left)
KIND0_SHARE = 0.5  # of the time left that k = 0's second round may take (it used to take all of it,
#                    leaving BMC nothing on false properties whose induction check is hard)


def _kind0(search: _Search, early: bool = False, on_hard: Any = None) -> bool | None:
    """k-induction with k = 0 on the shared base (most true properties end here).

    Every seed first gets a short try (NOTES: the same query took 0.1 s on one seed
    and timed out on another), then, in a second round, a share of the time left as
    before. A timeout moves on to the next try; a solver that gives up for another
    reason (nonlinear) is not retried. ``early``: one short try on the first seed only,
    and None (instead of False) where it decided nothing. ``on_hard``: called once, after
    the first try that decided nothing; True (a violation found) ends k = 0 (False).
    """
    short = min(SHORT_TRY, search.budget.left() / (2 * SEEDS))
    tries = [(0, short)] if early else [(i, short) for i in range(SEEDS)] + [(i, None) for i in range(SEEDS)]
    goals: dict = {}  # seed index -> the invariant on that base's step
    long_end = None   # the second round ends here: BMC and the simulation need time too
    for i, limit in tries:
        if limit is None and long_end is None:
            long_end = time.monotonic() + KIND0_SHARE * search.budget.left()
        seed = search.options.seed + i
        base = _base(search, "kind", seed)
        if goals.get(i) is None:
            inv, side = search.inv(base.enc, base.st)
            base.solver.add(side)  # facts about fresh symbols: valid for every later query too
            goals[i] = inv
        inv = goals[i]
        left = search.budget.left()
        if limit is not None:
            share = Budget(min(limit, left))
        else:
            left = min(left, (long_end or 0.0) - time.monotonic())
            if left <= 0:
                return False
            share = Budget(left / (SEEDS - i) if i < SEEDS - 1 else left)
        res = _check(base.solver, share, z3.Not(inv))
        if res != z3.unknown:
            search.unknown_reason = None
            return res == z3.unsat
        if early:
            return None
        search.unknown_reason = _reason(base.solver)
        if on_hard is not None:
            hard, on_hard = on_hard, None
            if hard():
                return False
        if search.unknown_reason != "timeout" or search.budget.left() <= 0:
            return False
    return False


HARD_TRY = 0.5  # [s] at most, for the runs (and their solved next steps) where k = 0 is hard


def _falsify_hard(search: _Search) -> bool:
    """``A[]`` whose k = 0 check decided nothing in its short try: the runs of the
    simulation and their solved next steps (:mod:`movemo.verify.shoot`) first, for a
    moment. Fuzz seed 15000213: ``A[] !A2.l0`` is violated at step 2, and k = 0's five
    tries (1 s each, each run 1.3 to 8 s past it) took 19.5 s of the 20. A violation found
    is kept in ``search.found`` (replayed like every trace)."""
    seconds = min(HARD_TRY, search.budget.left() / 4)
    found = _simulate(search, seconds, early=True)
    if found is None and not search.float64:
        inputs = _shoot(search, seconds)
        found = _trace_result(search, inputs, "simulation") if inputs is not None else None
    search.found = found
    return found is not None


class _BMC:
    """Incremental BMC, shortest depth first.

    A depth whose check found only goals that do not replay (irrational values, an
    over-approximation) is a *gap*: the search goes on deeper (a 2-step rational
    witness may follow a 1-step irrational one), but from then on no depth counts as
    excluded for k-induction. A depth that timed out under a capped budget is
    ``stalled``: the caller may retry it with more time.
    """

    def __init__(self, search: _Search):
        self.s = search
        self.base = _base(search, "bmc")
        self.enc = self.base.enc
        self.invs: list = []          # "no goal at step d" for every excluded depth d
        self.depth = 0                # deepest depth searched
        self.gap = False              # some searched depth was not excluded
        self.alive = True
        self.stalled = False
        self.reason = ""

    def step(self, budget: Budget | None = None) -> QueryResult | None:
        """Look for the goal at the next depth (shortest first: earlier depths hold).

        ``budget`` limits the solver calls (default: the query's)."""
        enc, s, base = self.enc, self.s, self.base
        budget = budget or s.budget
        depth = self.depth + 1
        base.ensure(depth)
        st = base.u.steps[depth - 1]
        before = len(st.divisions)
        inv, side = s.inv(enc, st)
        base.solver.add(side)
        solver = base.solver
        solver.push()
        try:
            solver.add(self.invs)
            # the goal where the property itself is defined (its divisions away from zero)
            solver.add([z3.Not(d.condition) for d in st.divisions[before:] if d.undefined])
            goal = z3.Not(inv)
            res = _check(solver, budget, goal)
            refine_end = time.monotonic() + max(0.0, budget.left()) * REFINE_SHARE
            for rnd in range(REFINE_ROUNDS + 1):  # refine at the spurious points, then retry
                if res != z3.sat:
                    break
                m = solver.model()
                t0 = time.monotonic()
                if s.float64:  # rounded to float64 inputs in any case
                    out = _bmc_found(s, base.u, m, depth)
                    if out is not None:
                        return out
                    break
                m = _rational_model(solver, base.u.steps[:depth], m, goal,
                                    budget.capped(min(RATIONALIZE, max(0.0, s.rationalize_left)))) or m
                s.rationalize_left -= time.monotonic() - t0
                out = _bmc_found(s, base.u, m, depth)
                if out is not None:
                    return out
                exact = enc.exact_points(m)  # rational inputs meet `x * exp(w) == c` only at w == 0
                for em in _exact_models(solver, budget.capped(RATIONALIZE), goal, exact):
                    out = _bmc_found(s, base.u, em, depth)
                    if out is not None:
                        return out
                # the model after the last refinement is replayed too; past the first
                # REFINE_MIN rounds, more only while they took little of the time left
                if rnd == REFINE_ROUNDS or (rnd >= REFINE_MIN and time.monotonic() > refine_end):
                    break
                pins = enc.pin_transcendental(m)
                if not pins:
                    break
                solver.add(pins)
                res = _check(solver, budget, goal)
            if res == z3.sat:
                s.spurious = True
                self.depth, self.gap, self.stalled = depth, True, False
                # irrational models: a rational goal may follow deeper; an over-approximation
                # that refinement could not fix: deeper depths are as loose (the simulation
                # still looks for real runs)
                self.alive = not base.u.approximated
                return None
            if res == z3.unknown:
                self.stalled, self.reason = True, _reason(solver)
                return None
        finally:
            solver.pop()
        self.depth, self.stalled = depth, False
        if not self.gap:
            s.bmc_depth_done = depth
        self.invs.append(inv)
        return None


#: refinements of a spurious BMC goal: at least REFINE_MIN, up to REFINE_ROUNDS while the
#: refinement has taken under REFINE_SHARE of the query's time left (a pin moves the
#: solver's point a little each round: most converge within a few more)
REFINE_MIN = 4
REFINE_ROUNDS = 10
REFINE_SHARE = 0.25


def _exact_models(solver, budget: Budget, goal, exact: list):
    """Models of ``goal`` under the exact points of :meth:`Encoder.exact_points`: all of
    them at once, and where they conflict (``exp(s) * cos(1 / s)`` cannot have both
    arguments 0) each one alone, the usual case of a goal such as ``r + exp(w) == 10``
    that needs one function's value rational. Assumptions only, never facts: each
    model is replayed before it is believed."""
    tries = [exact] + ([[e] for e in exact] if len(exact) > 1 else [])
    for assumption in tries:
        if not assumption or budget.left() <= 0:
            return
        if _check(solver, budget, goal, *assumption) == z3.sat:
            yield solver.model()
            if assumption is exact:
                return


def _rationals_near(v: Fraction) -> list[Fraction]:
    """Decimals close to ``v``, the shortest first (0 to 12 digits, rounded both ways)."""
    out: list[Fraction] = []
    for digits in range(13):
        scale = 10 ** digits
        for c in (Fraction(round(v * scale), scale), Fraction(math.floor(v * scale), scale),
                  Fraction(math.ceil(v * scale), scale)):
            if c not in out:
                out.append(c)
    return out


def _rational_model(solver, steps, m, goal, budget: Budget):
    """A model of ``goal`` whose inputs are all rational, near the solver's ``m``.

    Z3 answers a nonlinear goal with algebraic numbers on a curved boundary (``x*x*y
    == 2`` with x = y = 2^(1/3)), and an algebraic input cannot be written in a trace,
    though rational inputs often meet the goal right beside it. Each irrational input
    in turn is fixed to the shortest nearby decimal the solver accepts (the others
    free, so they can follow); None when some input admits no such value in time.
    """
    syms = [t for st in steps for t in st.sig.values()]

    def irrational(model):
        return [t for t in syms if z3.is_algebraic_value(model.eval(t, model_completion=True))]

    if not irrational(m):
        return None
    end = budget.t_end
    if end <= time.monotonic():
        return None
    solver.push()
    try:
        solver.add(goal)
        for _ in range(2 * len(syms)):
            todo = irrational(m)
            if not todo:
                return m
            t = todo[0]
            v = value_of(m.eval(t, model_completion=True))
            for c in _rationals_near(v):
                left = end - time.monotonic()
                if left <= 0:
                    return None
                solver.set("timeout", max(1, int(min(left, 0.5) * 1000)))
                if solver.check(t == q(c)) == z3.sat:
                    try:  # read before add(); a check cut short by its timeout may leave none
                        m = solver.model()
                    except z3.Z3Exception:
                        continue
                    solver.add(t == q(c))
                    break
            else:
                return None
        return None
    finally:
        solver.pop()


class _KInduction:
    def __init__(self, search: _Search):
        self.s = search
        self.solver = search.solver()
        enc = self.enc = search.encoder(search.enc.cone, tag="kind")
        pre = enc.arbitrary_state("ind")
        self.solver.add(enc.well_formed(pre))
        self.solver.add(search.lemma_facts(enc, pre))
        self.u = enc.unroll(0, start=pre)
        self.alive = True

    def _next(self):
        """One more step of the unrolling, its constraints in the solver; its invariant term."""
        st = self.enc.extend(self.u)
        self.solver.add(st.constraints)
        self.solver.add(st.environment)
        inv, side = self.s.inv(self.enc, st)
        self.solver.add(side)
        return inv

    def step(self) -> bool:
        """Try induction with ``len(path)`` assumed steps; True if proved."""
        s = self.s
        inv = self._next()
        # a third of the time left at most: a k-induction check that times out would
        # otherwise leave BMC and Spacer nothing (Spacer then proved in 0.1 s a
        # property whose kind(4) check had taken all 3.4 s left)
        res = _check(self.solver, s.budget.capped(max(KIND_STALL, s.budget.left() / 3)), z3.Not(inv))
        if res == z3.unsat:
            return True
        if res == z3.unknown:
            s.unknown_reason = s.unknown_reason or _reason(self.solver)
            self.alive = False
            return False
        self.solver.add(inv)
        return False

    def advance(self) -> None:
        """Add a step where the invariant is assumed, without a check."""
        self.solver.add(self._next())

    @property
    def k(self) -> int:
        return len(self.u.steps) - 1


def _pdr(search: _Search) -> bool:
    """Spacer on the linear over-approximation; True if it proves the invariant."""
    enc = search.encoder(search.enc.cone, tag="pdr", linear=True)
    pre = enc.arbitrary_state("p")
    post = enc.arbitrary_state("n")
    st = enc.step(pre, 1)
    inv, side = search.inv(enc, st)
    init = enc.initial_state()
    pre_t, post_t = pre.terms(), post.terms()
    sorts = [t.sort() for t in pre_t]
    rel = z3.Function("Inv", *sorts, z3.BoolSort())
    fp = z3.Fixedpoint()
    fp.set(engine="spacer")
    fp.set("timeout", search.budget.ms())
    fp.register_relation(rel)
    err = z3.Function("Err", z3.BoolSort())
    fp.register_relation(err)
    init_eqs = [pre.locs[a] == init.locs[a] for a in pre.locs] + [pre.vars[v] == init.vars[v] for v in pre.vars]
    init_eqs += [pre.clocks[c] == init.clocks[c] for c in pre.clocks] + [z3.Not(pre.started)]
    trans = list(st.constraints) + list(st.environment) + list(enc.well_formed(pre)) + list(side)
    link = [post.locs[a] == st.post.locs[a] for a in post.locs] + [post.vars[v] == st.post.vars[v] for v in post.vars]
    link += [post.clocks[c] == st.post.clocks[c] for c in post.clocks]
    link += [post.psig[k] == st.post.psig[k] for k in post.psig] + [post.started]
    body_consts = _consts(init_eqs + trans + link + [inv] + pre_t + post_t)
    fp.declare_var(*body_consts)
    fp.rule(rel(*pre_t), init_eqs)
    fp.rule(rel(*post_t), [rel(*pre_t)] + trans + link)
    fp.rule(err(), [rel(*pre_t)] + trans + [z3.Not(inv)])
    try:
        res = fp.query(err())
    except z3.Z3Exception as e:
        search.details["pdr"] = f"spacer: {e}"
        return False
    if res == z3.unsat:
        return True
    if res == z3.unknown:
        search.details["pdr"] = f"spacer: {fp.reason_unknown()}"
    else:
        search.details["pdr"] = "spacer found a counterexample of the over-approximation" if enc.linear else "cex"
    return False


def _consts(terms) -> list:
    seen, out, stack = set(), [], list(terms)
    while stack:
        t = stack.pop()
        if t.get_id() in seen:
            continue
        seen.add(t.get_id())
        if z3.is_const(t) and t.decl().kind() == z3.Z3_OP_UNINTERPRETED:
            out.append(t)
        else:
            stack.extend(t.children())
    return out


def _witness_first(search: _Search):
    """``E<>``: BMC at depth 1, with a short budget, before k-induction.

    Most ``E<>`` queries have short witnesses, and k-induction from a lemma state is
    then a satisfiable check spent for nothing (one took 10 s on one seed). A witness
    is final (k-induction is sound, it could not have proved ``unreachable``). Returns
    ``(result, None)`` for a witness, ``(None, bmc)`` when depth 1 was searched (BMC
    goes on from depth 2), and ``(None, None)`` when the short try decided nothing: it
    is then forgotten and the query runs as if it had not happened.
    """
    bmc = _BMC(search)
    found = bmc.step(search.budget.capped(SHORT_TRY * (FLOAT64_WITNESS_TRY if search.float64 else 1)))
    if found is not None:
        return found, None
    if bmc.depth == 1:
        return None, bmc
    search.unknown_reason, search.spurious, search.bmc_depth_done = None, False, 0
    search.details.pop("spurious", None)
    return None, None


VALUE_CONE_TRY = 1.5  # [s] at most, for BMC on the query's value cone (see _value_cone_witness)


def _value_cone_witness(search: _Search) -> QueryResult | None:
    """A goal found by BMC on the query's value cone (:func:`movemo.verify.cone.value_cone`),
    confirmed by replaying it on the whole model.

    The query's cone holds whole automata, each with every reward and update: ``E<> A2.l3``
    where A2's guards read three signals but its reward reads ``A0.reward`` (a ``sin``),
    which reads the location of A5 (an ``exp``) and so on, encoded seven nonlinear
    automata, and BMC's check at depth 3 did not end in 5 s (fuzz seed 8000292: the
    witness is 3 steps deep). Where the query reads no reward, its value depends only on
    the guards (and the updates of what they read) of the value cone's automata: a far
    smaller encoding, without rewards (``rewards=False``) and without the updates of
    what nothing in it reads. The slice is exact for the goal, but it leaves out the
    divisions of the rest of the model, and the signals outside it are completed
    afterwards: so a run is kept only where the exact reference semantics shows it on
    the whole model (:func:`_trace_result`); anything else is dropped, and nothing is
    ever concluded from a goal not found here (no verdict but a replayed trace)."""
    if search.float64 or search.budget.left() <= 0:
        return None
    from movemo.verify.cone import value_cone
    from movemo.verify.encode import Unrolling

    model, prop = search.model, search.prop
    vc = value_cone(model, [prop.body])
    full = search.enc.cone
    if vc.rewards or vc.total or not vc.automata or not vc.automata < full.automata:
        return None
    if search.full_environment:
        vc = with_environment(model, vc)
    budget = search.budget.capped(min(VALUE_CONE_TRY, search.budget.left() / 4))
    try:
        enc = search.encoder(vc, tag="vcone")
        solver = search.solver()
        u = Unrolling(enc, [enc.initial_state()], [], [], [])
        for k in range(1, search.options.depth + 1):
            if budget.left() <= 0:
                return None
            st = enc.step(u.states[-1], k, rewards=False)
            u.steps.append(st)
            u.states.append(st.post)
            inv, query_defined = _add_defined_goal_step(search, solver, enc, st)
            solver.push()
            solver.add(query_defined)
            res = _check(solver, budget, z3.Not(inv))
            if res == z3.sat:
                m = _rational_model(solver, u.steps, solver.model(), z3.Not(inv), budget) or solver.model()
                inputs = witness.complete_inputs(model, [dict(r.signals) for r in u.read(m)])
                r = witness.replay(model, prop.body, prop.kind, inputs)
                if r.ok and not r.undecided:
                    search.details["value cone"] = vc.describe(model)
                    return _trace_result(search, inputs, "bmc")
            solver.pop()
            if res != z3.unsat:
                return None
            solver.add(inv)  # (shortest first: the goal is not met at step k)
    except (z3.Z3Exception, KeyError):
        return None  # (a slice the encoder cannot build: the query goes on as before)
    return None


FLOAT64_KIND0_FIRST = True  # float64 A[]: k-induction with k = 0 before the reals counterexample search
REALS_FIRST_DEPTH = 2  # float64: reals BMC depths tried first for A[] (their traces confirmed in float64) ...
REALS_FIRST_TRY = 1.5  # [s] ... at most this long, and for E<> up to the depth bound, ...
REALS_FIRST_WITNESS = 4.0  # [s] ... at most this long (a witness at depth 1 took 1.3 s under load)


def _reals_first(search: _Search) -> QueryResult | None:
    """float64: a counterexample (witness) of the reals encoding, confirmed on float64 inputs.

    The float64 encoding's satisfiable checks are slow (seconds where the reals' take
    tens of milliseconds); most float64 counterexamples are reals ones too. A reals trace
    (nicened: round inputs, off the boundaries) that the float reference semantics shows
    on float64 inputs is a float64 verdict like any other; anything else is forgotten and
    the float64 engines run as before (proofs only ever come from the float64 encoding)."""
    from dataclasses import replace as _replace

    seconds = REALS_FIRST_TRY if search.prop.kind == "A[]" else REALS_FIRST_WITNESS
    reals = _Search(search.model, search.prop, _replace(search.options, semantics="reals"), Lemmas(),
                    search.budget.capped(seconds), full_environment=search.full_environment)
    reals.full_budget = reals.budget
    bmc = _BMC(reals)
    try:
        for _ in range(REALS_FIRST_DEPTH if search.prop.kind == "A[]" else search.options.depth):
            found = bmc.step(reals.budget)
            if found is not None and found.trace is not None:
                from movemo.semantics import Interpreter

                flat = Interpreter(search.model, exact=True).normalize_signals
                inputs = [flat(st.signal_dict()) for st in found.trace.steps]
                got = _float_found(search, inputs, found.engine)
                if got is not None:
                    return got
                break
            if not bmc.alive or bmc.stalled or reals.budget.left() <= 0:
                break
    except (_WidenEnvironment, InternalError, z3.Z3Exception):
        pass
    search.spurious = False
    search.details.pop("spurious", None)
    return None


SIM_RESERVE = 0.1      # of the query's timeout kept for the simulation before ``unknown`` ...
SIM_RESERVE_MAX = 2.0  # [s] ... but at most this
SIM_STALL = 1.0        # [s] a BMC depth that takes longer first lets the simulation try ...
SIM_AFTER = 2.0        # [s] ... and so does a query that has run this long
SIM_DEPTH = 3          # simulated runs are up to this many times the BMC depth long


#: a found run longer than this [steps] is reported as the replay confirmed it, neither
#: shortened nor nicened (a long periodic run of 5,000 steps took 2.8 s to replay, and
#: each of the two took longer than its budget: 9 s in all, past the query's timeout)
PLAIN_TRACE = 1000


def _trace_result(search: _Search, inputs: list[dict], engine: str) -> QueryResult | None:
    """A found run (exact, flat inputs): replayed, nicened, made a trace (float64: None
    where the monitor's semantics does not show it)."""
    model, prop = search.model, search.prop
    if search.float64:
        return _float_found(search, inputs, engine)
    r = witness.replay(model, prop.body, prop.kind, inputs)
    if r.undecided:  # the run meets the goal only at 60 digits: no trace over the reals
        return None
    if not r.ok:
        raise InternalError(f"{engine} trace for {prop.text!r} does not replay: {r.reason}")
    verdict = Verdict.VIOLATED if prop.kind == "A[]" else Verdict.REACHABLE
    if len(r.steps) > PLAIN_TRACE:  # (shortening and nicening replay it again and again: seconds each)
        return QueryResult(prop.text, prop.line, verdict, engine, search.budget.elapsed(), None,
                           witness.to_trace(model, prop.text, r.steps), prop.description,
                           tuple(search.details.items()))
    inputs = witness.shorten(model, prop.body, prop.kind, inputs[:len(r.steps)],
                             budget=min(0.5, max(0.05, search.full_budget.left() / 4)))
    keys = {el.key for el in model.signal_elements}
    nice = witness.nicen(model, prop.body, prop.kind, inputs, keys,
                         budget=min(0.25, max(0.05, search.full_budget.left() / 4)))
    r2 = witness.replay(model, prop.body, prop.kind, nice)
    if not r2.ok:
        raise InternalError(f"nicened trace for {prop.text!r} does not replay: {r2.reason}")
    return QueryResult(prop.text, prop.line, verdict, engine, search.budget.elapsed(), None,
                       witness.to_trace(model, prop.text, r2.steps), prop.description,
                       tuple(search.details.items()))


def _simulate(search: _Search, seconds: float, early: bool = False,
              final: bool = False) -> QueryResult | None:
    """The falsifier of :mod:`movemo.verify.simulate` for ``seconds``; a run it finds is
    a verdict like a BMC trace. Its input pools and its runs are built once per query
    and every try resumes them (:class:`~movemo.verify.simulate.Falsifier`): a run
    thousands of steps long adds up over the tries. ``early``: a try before the
    solvers, which leaves the later tries (:func:`_bmc_next`) as they were. ``final``:
    the last try before ``unknown``, with :data:`SIM_FINAL_LONG` of it for the long runs
    (BMC found nothing shallow). A deep target gets :data:`SIM_DEEP` per try."""
    from movemo.verify import simulate

    seconds = min(seconds, search.full_budget.left())
    if seconds <= 0.01:
        return None
    t0 = time.monotonic()
    if search.pools is None:
        search.pools = simulate.input_pools(search.model, search.prop.body, t0 + seconds * 0.3)
    elif not early and not search.pools.complete and not search.pools_again:
        # the early try's pools were cut short by its deadline (fuzz seed 15000580: the step's
        # encoding took longer than its 0.15 s, so no input met the assumption s0 == 199.999999999,
        # and a witness the runs find in 0.6 s was never found): built again once, in place
        search.pools_again = True
        search.pools.refill(simulate.input_pools(search.model, search.prop.body, t0 + seconds * 0.3))
    if search.falsifier is None:
        search.falsifier = simulate.Falsifier(search.model, search.prop.body, search.prop.kind,
                                              SIM_DEPTH * search.options.depth, search.pools,
                                              seed=search.options.seed + 1)
    if search.falsifier.deep and not early:  # a target thousands of steps deep: runs need the time
        deep = max(min(SIM_DEEP, search.budget.left() / 3), SIM_DEEP_SHARE * search.budget.left())
        seconds = min(max(seconds, deep), search.full_budget.left())
    search.sim_seeds += 1
    if not early:
        search.sim_runs += 1
    shoot = 0.0 if early or search.float64 else SHOOT_SHARE * seconds
    inputs = search.falsifier.run(seconds - shoot - (time.monotonic() - t0), SIM_FINAL_LONG if final else None)
    if inputs is None and shoot > 0:
        inputs = _shoot(search, min(shoot, search.full_budget.left()))
    search.details["simulation"] = search.details.get("simulation", 0.0) + (time.monotonic() - t0)
    if inputs is None:
        return None
    return _trace_result(search, inputs, "simulation")


SHOOT_SHARE = 0.3  # of each simulation try after the early one, and of each BMC depth that took more than ...
SHOOT_AFTER_STEP = 0.2  # [s] ...: runs whose next step is solved (movemo.verify.shoot)


def _shoot(search: _Search, seconds: float) -> list[dict] | None:
    """Inputs of a run of the simulation whose last step, solved by Z3 from the run's
    concrete state, meets the goal in the exact reference semantics
    (:mod:`movemo.verify.shoot`); None if none was found in ``seconds``."""
    from movemo.verify import shoot, simulate

    if seconds <= 0.05 or search.float64:
        return None
    t_end = time.monotonic() + seconds
    if search.pools is None:
        search.pools = simulate.input_pools(search.model, search.prop.body, time.monotonic() + seconds * 0.3)
    if search.shooter is None:
        search.shooter = shoot.Shooter(search, search.pools, SIM_DEPTH * search.options.depth,
                                       seed=search.options.seed + 2)
    model, prop = search.model, search.prop
    while time.monotonic() < t_end:
        inputs = search.shooter.run(t_end - time.monotonic(), search.bmc_depth_done)
        if inputs is None:
            return None
        try:
            inputs = witness.complete_inputs(model, inputs)
            r = witness.replay(model, prop.body, prop.kind, inputs)
        except (ArithmeticError, ValueError, z3.Z3Exception):
            continue
        if r.ok and not r.undecided:
            search.details["shot"] = len(inputs)
            return inputs
    return None


SIM_FINAL_LONG = 0.5   # the long runs' share (at least) of the last try before ``unknown``
SIM_DEEP = 4.0         # [s] at least (and a third of the budget left), for a try after the solvers
#                        started, where the query or the model compares a clock or counter with a
#                        constant far beyond the simulated depth (simulate.deep_target) ...
SIM_DEEP_SHARE = 0.4   # ... or this share of the budget left, if more: BMC does not get that deep, and
#                        a clock compared with 1000 at dt = 0.2 needs one run of 5,000 steps (1.5 s) with
#                        an input that never resets it (fuzz seed 7000297: found after 4 to 6 s of runs)


SIM_EARLY = 0.5        # [s] at most (and a tenth of the budget), for the simulation of an E<> query
#                        whose depth-1 BMC try found no witness (before k-induction's satisfiable checks)


def _simulate_early(search: _Search) -> QueryResult | None:
    """``E<>``: the simulation before k-induction, where BMC's short depth-1 try found no witness.

    k-induction of ``!φ`` is then a satisfiable check more often than not, and one of a
    nonlinear model took 5 s before the simulation found a witness in 0.35 s (fuzz seed
    4000384, ``E<> reward <= 1000``). A witness is final (it replays); nothing found
    costs the query this short try only."""
    return _simulate(search, min(SIM_EARLY, search.budget.left() / 10), early=True)


def _deep(search: _Search) -> bool:
    """Whether the query compares a clock or counter with a constant far beyond the
    simulated depth (:func:`movemo.verify.simulate.deep_target`)."""
    from movemo.verify import simulate

    if search.falsifier is not None:
        return bool(search.falsifier.deep)
    return simulate.deep_target(search.model, search.prop.body, SIM_DEPTH * search.options.depth)


def _bmc_next(search: _Search, bmc: _BMC, use_sim: bool) -> QueryResult | None:
    """The next BMC depth, with the simulation tried once when BMC gets slow: after
    :data:`SIM_AFTER` of the query (at once for a deep target), or when one depth takes longer than
    :data:`SIM_STALL` (that depth is then retried with the whole budget; a depth that
    times out even so ends BMC)."""
    first = use_sim and search.sim_runs == 0
    # a deep target (simulate.deep_target) is out of BMC's reach: the runs go first
    if first and (search.budget.elapsed() > SIM_AFTER or _deep(search)):
        found = _simulate(search, min(SIM_STALL, search.budget.left() / 4))
        if found is not None:
            return found
        first = False
    capped = first and search.budget.left() > SIM_STALL
    t0 = time.monotonic()
    found = bmc.step(search.budget.capped(SIM_STALL) if capped else None)
    if found is None and not bmc.stalled and use_sim:  # the deep states' next steps get a share of BMC's time
        took = time.monotonic() - t0
        if took > SHOOT_AFTER_STEP:
            inputs = _shoot(search, min(SHOOT_SHARE * took, search.budget.left() / 4))
            if inputs is not None:
                return _trace_result(search, inputs, "simulation")
    if found is not None or not bmc.stalled:
        return found
    if capped:
        found = _simulate(search, min(SIM_STALL, search.budget.left() / 4))
        if found is not None:
            return found
        if search.budget.left() > 0:
            found = bmc.step()
            if found is not None or not bmc.stalled:
                return found
    bmc.alive = False
    search.unknown_reason = search.unknown_reason or bmc.reason
    return None


ENVIRONMENT_TRY = 1.5  # [s] at most, for k = 0 on the cone with every assumption (see _kind0_environment)
MODEL_ERROR_TRY = 1.5  # [s] at most, for the search of an undefined step before ``unknown``


def _kind0_environment(search: _Search) -> bool:
    """k-induction with k = 0 again, on the cone with every assumption, where the cone
    left some out and k = 0 failed on it.

    The cone keeps only the assumptions about its own signals; an environment that no
    input meets (``tanh(x) < -4.9``) or one that bounds a signal the query reads only
    through another is then lost, and ``E<> c >= 100`` of a model with no run at all
    searched BMC for its whole budget. A proof on the larger cone is a proof."""
    if search.full_environment or not search.model.assumptions or search.budget.left() <= 0:
        return False
    wide = with_environment(search.model, search.enc.cone)
    if wide == search.enc.cone:
        return False
    full = _Search(search.model, search.prop, search.options, search.lemmas,
                   search.budget.capped(min(ENVIRONMENT_TRY, search.budget.left() / 4)), full_environment=True)
    full.full_budget = full.budget
    if _kind0(full):
        search.details["environment"] = "every assumption"
        return True
    return False


NO_RUN_KIND = 4      # k-induction up to this k where no run is defined ...
NO_RUN_KIND_TRY = 3.0  # [s] ... for at most this long


def _kind_without_runs(search: _Search) -> bool:
    """k-induction alone, for a cone in which no run has a defined first step.

    Every BMC depth is then excluded (BMC looks at defined runs only, and there are
    none), so ``kind(k)`` is a proof as usual; a query it proves keeps the verdict it
    had before the model error was searched for (over the defined runs, of which there
    are none), as the queries of a model that divides by zero on some runs do."""
    search.bmc_depth_done = search.options.depth
    outer = search.budget
    search.budget = outer.capped(min(NO_RUN_KIND_TRY, outer.left() / 2))
    try:
        kind = _KInduction(search)
        kind.advance()  # k = 0 was tried: assume the invariant at step 1
        while kind.alive and kind.k < NO_RUN_KIND and search.budget.left() > 0:
            if kind.step():
                search.details["k"] = kind.k
                return True
        return False
    finally:
        search.budget = outer


def _model_error_search(search: _Search, seconds: float, max_depth: int | None = None,
                        query: bool = False, model: bool = True, depth: int | None = None) -> QueryResult | None:
    """A run of the cone whose last step is undefined (a division by zero, ``sqrt`` of a
    negative number), shortest first up to the BMC depth: SPEC 6's model error, the
    query's answer (exit status 2, with the run).

    BMC only ever looks at defined runs (the reference semantics stops at an undefined
    step), so on a model that divides by zero at step 1 of every run it finds nothing
    at any depth, and the query used to end ``unknown (no violation up to depth 15)``.
    The run is kept only if the exact reference semantics reaches the error on it.
    ``max_depth``: search only this deep (default: as deep as BMC got), and answer only
    where no run of that length is defined: otherwise the query gets its verdict from
    the defined runs first (``tests/verify/test_regressions_issue11.py``), and the error
    only where that verdict would be ``unknown``. ``query``: the query's own operations
    too (``A[] sqrt(x) <= 3`` with ``x`` negative: BMC excludes the steps where the
    property is undefined, so it finds nothing at any depth; the error is the property
    file's, at the query's position, with a run whose every step is defined). ``model``:
    False looks for the query's errors only; ``depth``: search this deep (default as
    ``max_depth``, without its "no defined run" condition)."""
    if seconds <= 0.01:
        return None
    budget = search.full_budget.capped(seconds)
    enc = search.encoder(search.enc.cone, tag="err")
    solver = search.solver()
    u = enc.unroll(0)
    for _ in range(depth or max_depth or max(1, search.bmc_depth_done)):
        if budget.left() <= 0:
            return None
        st = enc.extend(u)
        solver.add(st.constraints)
        solver.add(st.environment)
        undefined = [d.condition for d in st.divisions if d.undefined]
        if query:  # the query's operations on this step's post-state (where the model is defined)
            before = len(st.divisions)
            _, side = search.inv(enc, st)
            solver.add(side)
            defined = z3.And(*[z3.Not(c) for c in undefined]) if undefined else z3.BoolVal(True)
            mine = [z3.And(defined, d.condition) for d in st.divisions[before:] if d.undefined]
            if not model:  # runs on which the model is defined
                solver.add(defined)
            undefined = (undefined if model else []) + mine
        if not undefined:
            continue
        goal = z3.Or(*undefined)
        if max_depth is not None and _check(solver, budget, *[z3.Not(c) for c in undefined]) != z3.unsat:
            return None  # a defined run of this length exists (or may): BMC looks at those first
        if _check(solver, budget, goal) == z3.sat:
            m = _rational_model(solver, u.steps, solver.model(), goal, budget) or solver.model()
            inputs = witness.complete_inputs(search.model, [dict(r.signals) for r in u.read(m)])
            n = witness.first_error(search.model, inputs)
            if n is not None and model:
                return _model_error(search, inputs[:n], n)
            n = witness.query_error(search.model, search.inv_body, inputs) if query else None
            if n is not None:
                return _query_error(search, inputs[:n], n)
        solver.add([z3.Not(c) for c in undefined])
    return None


ERROR_AFTER = 2.0      # [s] a query that has run this long (or whose solver gave up) looks for a model error ...
ERROR_HELD_MORE = 2.0  # [s] ... and where it finds one, the engines get at most this much more time


def _hold_model_error(search: _Search, budget: Budget) -> QueryResult | None:
    """A hard query's model error, found while BMC goes on and held as its last answer.

    Where a solver gave up or the query has run :data:`ERROR_AFTER`, the later checks
    are as hard, and Z3's timeouts are soft: fuzz seed 4000343 (``A[] reward > 0.45``, a
    reward ``s0 / s0`` undefined at ``s0 = 0`` on step 1) had its worker killed at 20 s
    while a BMC check overran its limit by 20 s, and the model error that the search
    after BMC finds in 0.7 s was never given. The error is searched for now (at the
    depth BMC searched, at least 1); where there is one, the engines get at most
    :data:`ERROR_HELD_MORE` more (short checks overrun less), and it is the answer only
    where they give no verdict (the defined runs first, as before)."""
    if budget.left() <= 0:
        return None
    held = _model_error_search(search, min(budget.left(), MODEL_ERROR_TRY / 3), query=True)
    if held is not None:
        search.budget = search.budget.capped(ERROR_HELD_MORE)
        if held_sink is not None:
            held_sink(search.prop, held)
    return held


held_sink: Any = None
"""Called with ``(prop, result)`` when a query holds a model error as its answer (set by
:mod:`movemo.verify.runner` in its workers): a worker killed at the budget's end because
a Z3 check did not keep to its timeout still answers with the error, not ``timeout``
(fuzz seed 15000829: the error held at 2.8 s of 20, then one 2 s check ran 17 s)."""


def check_property(model: Model, prop: Property, options: VerifyOptions, lemmas: Lemmas,
                   budget: Budget | None = None) -> QueryResult:
    """Answer one query with the strongest honest verdict the engines reach in time.

    The solvers stop :data:`SIM_RESERVE` of the budget early: a query about to end
    ``unknown`` gets that time for the simulation, a last falsifier. A trace whose
    signals outside the cone cannot meet the assumptions (an environment that cannot
    go on) makes the query start again on the cone with every assumption.
    """
    if prop.kind not in ("A[]", "E<>"):  # a liveness or bound query read as E<> would get a wrong verdict
        raise ValueError(f"check_property decides A[] and E<> queries, not {prop.kind} "
                         "(movemo.verify.verify_property dispatches every kind)")
    budget = budget or Budget(options.timeout)
    try:
        return _check_property(model, prop, options, lemmas, budget, False)
    except _WidenEnvironment:
        return _check_property(model, prop, options, lemmas, budget, True)


def _check_property(model: Model, prop: Property, options: VerifyOptions, lemmas: Lemmas, budget: Budget,
                    full_environment: bool) -> QueryResult:
    reserve = min(SIM_RESERVE_MAX, SIM_RESERVE * options.timeout)
    use_kind = options.engine in ("auto", "kind")
    use_bmc = options.engine in ("auto", "kind", "bmc")
    use_pdr = options.engine in ("auto", "pdr")
    use_sim = use_bmc
    engines = budget.capped(max(0.0, budget.left() - reserve)) if use_sim else budget
    search = _Search(model, prop, options, lemmas, engines, full_environment=full_environment)
    search.full_budget = budget
    bmc = probed = None
    # float64 A[]: k = 0 first where it is cheap (most A[] queries are proved there, and the
    # reals counterexample search before it was half of torcs.q's float64 time)
    kind0_done = False
    if search.float64 and use_kind and prop.kind == "A[]" and FLOAT64_KIND0_FIRST:
        early = _kind0(search, early=True)
        if early:
            return _proved(search, "k-induction")
        kind0_done = early is False  # not inductive at k = 0 (decided: no need to ask again)
    if search.float64 and use_bmc:
        found = _reals_first(search)
        if found is not None:
            return found
    if use_kind and use_bmc and prop.kind == "E<>":
        found, probed = _witness_first(search)
        if found is not None:
            return found
        bmc = probed
        found = _value_cone_witness(search)
        if found is not None:
            return found
        found = _simulate_early(search) if use_sim else None
        if found is not None:
            return found
    hard = (lambda: _falsify_hard(search)) if use_sim and prop.kind == "A[]" else None
    if use_kind and not kind0_done and _kind0(search, on_hard=hard):
        return _proved(search, "k-induction")
    if search.found is not None:
        return search.found
    if use_kind and _kind0_grid(search):
        return _proved(search, "k-induction")
    if use_kind and _kind0_environment(search):
        return _proved(search, "k-induction")
    if use_bmc and not search.float64:  # every run of the cone is undefined at step 1: BMC has nothing to find
        found = _model_error_search(search, min(budget.left(), MODEL_ERROR_TRY / 3), max_depth=1)
        if found is not None:
            return _proved(search, "k-induction") if use_kind and _kind_without_runs(search) else found
        if use_kind and _kind0_defined(search):  # a first step is defined (or may be): over those
            return _proved(search, "k-induction")
    if use_bmc and prop.kind == "A[]":  # (E<>: tried after the depth-1 probe above)
        found = _value_cone_witness(search)
        if found is not None:
            return found
    held, hold = None, use_bmc and not search.float64  # (hold: the model error is still to be looked for)
    # k-induction with k >= 1 is built on its first use (most witnesses are found first)
    want_kind = use_kind and search.unknown_reason is None
    kind = None
    if bmc is None and use_bmc:
        bmc = _BMC(search)
    # k-induction again after BMC depths 1, 2, 4, 8, ...: each try costs a growing path
    kind_at = {1 << i for i in range(12)}
    for depth in range(1, options.depth + 1):
        if hold and (search.unknown_reason is not None or search.budget.elapsed() > ERROR_AFTER):
            hold, held = False, _hold_model_error(search, budget)
        if search.budget.left() <= 0:
            search.unknown_reason = "timeout"
            break
        if bmc and bmc.alive and bmc.depth < depth:  # (the probe did depth 1)
            found = _bmc_next(search, bmc, use_sim)
            if found is not None:
                return found
        if want_kind and kind is None and depth in kind_at:
            kind = _KInduction(search)
            kind.advance()  # k = 0 was tried above: assume the invariant at step 1
        if kind and kind.alive and depth in kind_at:
            while kind.k + 1 < search.bmc_depth_done:
                kind.advance()
            if kind.k + 1 == search.bmc_depth_done and kind.step():
                search.details["k"] = kind.k
                return _proved(search, "k-induction")
        if not (bmc and bmc.alive) and not (kind.alive if kind else want_kind):
            break
    if search.ivt_pending is not None:  # BMC ended with a certified violation and no rational one
        return dataclasses.replace(search.ivt_pending, seconds=search.budget.elapsed())
    if use_sim and search.sim_runs == 0 and search.budget.left() > 0:
        # BMC ended (depth bound, a gap, time): runs longer than the depth bound may
        # exist, and Spacer (next) can take all the time left
        found = _simulate(search, min(SIM_STALL, search.full_budget.left() / 4))
        if found is not None:
            return found
    if use_pdr and search.budget.left() > 0 and _pdr(search):
        return _proved(search, "pdr")
    if held is not None:  # no verdict from the defined runs: the model error found on the way
        return dataclasses.replace(held, seconds=search.budget.elapsed())
    if use_bmc and not search.float64:  # no verdict from the defined runs: an undefined step BMC stepped around
        found = _model_error_search(search, min(budget.left(), MODEL_ERROR_TRY), query=True)
        if found is not None:
            return found
    if use_sim:  # the last falsifier before unknown: the reserve and whatever the engines left
        found = _simulate(search, min(budget.left(), max(reserve, SIM_RESERVE_MAX)), final=True)
        if found is not None:
            return found
    if search.spurious and search.float64:
        return _result(search, Verdict.UNKNOWN, "bmc", "rounding: " + search.details["spurious"])
    if search.spurious:
        return _result(search, Verdict.UNKNOWN, "bmc", "spurious counterexample: " + search.details["spurious"])
    if search.unknown_reason and search.bmc_depth_done < options.depth:
        reason = search.unknown_reason
        if search.bmc_depth_done:
            reason += f" (no violation up to depth {search.bmc_depth_done})"
        return _result(search, Verdict.UNKNOWN, "bmc", reason)
    what = "violation" if prop.kind == "A[]" else "witness"
    return _result(search, Verdict.UNKNOWN, "bmc", f"no {what} up to depth {search.bmc_depth_done}")
