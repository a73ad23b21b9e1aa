"""``sup: e``, ``inf: e`` and ``sup{φ}: e``: the least upper / greatest lower bound of an
expression over all reachable steps (where φ holds), SPEC section 4.

1. **Candidate**: ``z3.Optimize`` over the unrolling from the initial state, depth 1 to
   a few steps, maximises ``e`` (``-e`` for ``inf``) at the last step. Over linear real
   arithmetic the optimum is exact, and Z3 says whether it is attained
   (``v - ε``: approached but not reached). Where the optimiser gives up (nonlinear or
   transcendental terms), the optimum of the linear relaxation (products as free reals,
   the linear bounds of cos, sin, ...) is the candidate: it is only kept if 2 and 3 hold.
2. **Bound for every step**: ``A[] φ => e <= v`` (``e < v`` when not attained) is proved
   by the safety engines (k-induction on the derived lemmas, PDR). A counterexample
   means a deeper step goes higher: the search continues from its depth.
3. **Tightness**: attained: a witness of ``E<> φ && e >= v``, replayed by the reference
   semantics like every trace, is the trace that reaches it. Not attained: a closed
   formula ``∀ε > 0 ∃ path: φ ∧ e > v - ε`` at the depth of the optimum, decided by Z3
   (linear arithmetic only).

Where φ holds at no explored step, ``E<> φ`` decides: ``unreachable`` (proved) makes the
answer ``unreachable`` (the set of steps is empty: there is no value), a witness deeper
than the explored depth extends the exploration to it.

Where the candidate is an optimum of the relaxation (or of an unrolling that
over-approximates ``exp``, ``sin``, ...) and 2 or 3 fails, the largest value simulated runs
reach is the next candidate (a relaxation's bound is rarely reached by any step), after the
optimum of the exact unrollings at the depths before Optimize gave up; a run's value that
no proof pins exactly is bracketed where a bound just beyond it is proved. The highest
run of the exact semantics is first polished by a bounded local search over its last
step's inputs (an extreme inside a range, ``cos`` at -1, is met by no random run), and
such a run is tried as a bracket's witness before the solver's search (whose witnesses
near a bound of ``cos``, ``exp``, ... go through their over-approximation). Bounds on
rewards alone are first tried by the per-automaton composition
(:mod:`movemo.verify.compose`), as the runner does for safety queries. Before an
``unknown``, a short search for a run on which ``e`` or φ is undefined (a division by zero)
looks for SPEC 6's model error: each bound's counterexample may climb towards it (``1 / x``
as ``x`` nears 0) while no safety check on the way meets it.

The interval analysis (variable and clock intervals, signal ranges, the rewards of the
locations an edge path leads to) bounds the objective at every step with no solver call:
a candidate equal to its bound, or within the bracket's tolerance below it (then with a
replayed step near it, a bracket), needs no proof of its own. One query decides each
safety check once (an ``unknown`` again only with more time), and polishes its highest
run once.

Where no bound is found, ``sup = +inf`` (``inf = -inf``) is proved by a pumping
certificate (:func:`_pump_bound`): a replayed run, then one input repeated for ever, each
repetition provably taking the same edges to the same state with the growing clocks (and
real variables) raised, and the objective above a rising line; the answer is ``proved``
with no ``value`` and the certificate in ``unbounded`` (SPEC 6). Over the reals only.

Only a value that passed 2 and 3 is reported (``proved``, with ``value``,
``value_exact`` and ``attained``); otherwise the result is ``unknown`` and its reason
says which bound is known (a value reached, or a bound not shown tight): a bound that
is not tight is never reported as the value.
"""

from __future__ import annotations

import contextvars
import dataclasses
import decimal
import math
import warnings
from fractions import Fraction
from typing import Any

import z3

from movemo.lang.expr import BOOL, INT, REAL, Binary, BoolLit, Expr, Num, Unary, implies, to_text
from movemo.lang.model import Model
from movemo.lang.properties import Property
from movemo.verify import witness
from movemo.verify.cone import cone_of
from movemo.verify.encode import Encoder, StateVars, q, value_of
from movemo.verify.engines import Budget, Lemmas, check_property
from movemo.verify.results import InternalError, QueryResult, Verdict, VerifyOptions

__all__ = ["check_bound", "EXPLORE_DEPTH"]

EXPLORE_DEPTH = 6  # [steps] Optimize on unrollings up to this depth (deeper ones via counterexamples)
OPTIMIZE_TRY = 3.0  # [s] per depth before the linear relaxation is tried (nonlinear Optimize rarely recovers)


def _num(v: Fraction) -> Num:
    return Num(v, ty="real")


def _cmp(op: str, e: Expr, v: Fraction) -> Expr:
    return Binary(op, e, _num(v), ty=BOOL)


def _imply(cond: Expr, body: Expr) -> Expr:
    if isinstance(cond, BoolLit) and cond.value:
        return body
    return implies(cond, body)


def _and(cond: Expr, body: Expr) -> Expr:
    if isinstance(cond, BoolLit) and cond.value:
        return body
    return Binary("&&", cond, body, ty=BOOL)


class _Explorer:
    """Optimize over the unrolling, one depth at a time."""

    def __init__(self, model: Model, cond: Expr, objective: Expr, seed: int, linear: bool = False):
        self.enc = Encoder(model, cone_of(model, [cond, objective]), linear=linear)
        self.cond, self.objective = cond, objective
        self.u = self.enc.unroll(0)
        self.o = z3.Optimize()
        self.o.set("random_seed", seed)
        self.models: dict = {}

    def at(self, depth: int, budget: Budget) -> tuple[str, Fraction | None, bool, Any]:
        """``(status, value, attained, objective term)`` at ``depth``: status ``ok``,
        ``unbounded``, ``none`` (φ never holds there) or ``unknown``."""
        while len(self.u.steps) < depth:
            st = self.enc.extend(self.u)
            self.o.add(st.constraints)
            self.o.add(st.environment)
        st = self.u.steps[depth - 1]
        c = self.enc.holds(self.cond, st)
        side = self.enc.take_side_facts()
        t = self.enc.holds(self.objective, st)
        side += self.enc.take_side_facts()
        self.o.add(side)  # lemmas of fresh symbols: valid for every later depth too
        self.o.push()
        try:
            self.o.add(c)
            h = self.o.maximize(t)
            self.o.set("timeout", budget.ms())
            res = self.o.check()
            if res == z3.unsat:
                return "none", None, False, t
            if res != z3.sat:
                return "unknown", None, False, t
            try:
                inf, val, eps = (value_of(x) for x in h.upper_values())
            except ValueError:
                return "unknown", None, False, t
            if inf != 0:
                return ("unknown" if self.u.approximated else "unbounded"), None, False, t
            self.models[depth] = self.o.model()
            return "ok", val, eps == 0, t
        finally:
            self.o.pop()

    def tight(self, depth: int, value: Fraction, budget: Budget) -> bool:
        """From the optimum's state before step ``depth`` (fixed), ``∀ε > 0 ∃`` signals of
        that step with φ and the objective ``> value - ε`` (a closed formula Z3 decides;
        the quantifiers range over one step only, so it stays small)."""
        if self.u.approximated or self.enc.linear or depth not in self.models:
            return False
        m = self.models[depth]
        st = self.u.steps[depth - 1]
        pre = self.u.states[depth - 1]
        c = self.enc.holds(self.cond, st)
        t = self.enc.holds(self.objective, st)
        side = self.enc.take_side_facts()
        fixed = [x == m.eval(x, model_completion=True) for x in pre.terms()]
        if depth > 1:
            fixed += [x == m.eval(x, model_completion=True) for x in st.prev.values()]
        body = z3.And(*st.constraints, *st.environment, *side, *fixed, c)
        syms = _consts(z3.And(body, t > 0))
        eps = z3.Real("sup!eps")
        phi = z3.ForAll([eps], z3.Implies(eps > 0, z3.Exists(syms, z3.And(body, t > q(value) - eps))))
        g = z3.Goal()
        g.add(z3.Not(phi))
        # quantifier elimination (linear real arithmetic) decides it; the SMT core's MBQI does not
        tactic = z3.TryFor(z3.Then(z3.Tactic("qe"), z3.Tactic("smt")), max(1, min(budget.ms(), 5000)))
        try:
            return z3.is_false(tactic(g).as_expr())
        except z3.Z3Exception:
            return False


def _consts(t) -> list:
    from movemo.verify.engines import _consts as consts

    seen, out = set(), []
    for c in consts([t]):
        if c.get_id() not in seen:
            seen.add(c.get_id())
            out.append(c)
    return out


def _result(prop: Property, verdict: Verdict, engine: str, budget: Budget, reason=None, trace=None,
            value=None, attained=None, details=None, bracket=None) -> QueryResult:
    return QueryResult(prop.text, prop.line, verdict, engine, budget.elapsed(), reason, trace, prop.description,
                       tuple((details or {}).items()), value, attained, bracket=bracket)


@dataclasses.dataclass
class _Memo:
    """What one bound query has found already. Its candidates often meet the same check
    twice: the relaxation's optimum and the runs' value are both 1 (8000659: the same
    ``A[] φ => reward <= 1`` timed out twice, 10 s and 2 s), and each bracket attempt
    polishes the same highest run again (8000647: three times 1-3 s). A check's answer
    is a function of the property, the model and the lemmas, which one query does not
    change; an ``unknown`` is only tried again with more time than it had."""

    decided: dict = dataclasses.field(default_factory=dict)  # (property, options) -> (result, seconds it had)
    near: dict = dataclasses.field(default_factory=dict)     # objective text -> (run, seconds it had)


_MEMO: contextvars.ContextVar[_Memo | None] = contextvars.ContextVar("movemo_bounds_memo", default=None)


class _ModelError(Exception):
    """A safety check on the way ran into a model error (SPEC 6): it is the query's answer."""

    def __init__(self, result: QueryResult):
        super().__init__(result.model_error)
        self.result = result


def _decide(model: Model, p: Property, options: VerifyOptions, lemmas: Lemmas, budget: Budget) -> QueryResult:
    """:func:`check_property`; a model error it reaches ends the bound query (:class:`_ModelError`).
    A bound on rewards alone (``A[] reward <= v``) is first tried by the per-automaton
    composition (:func:`movemo.verify.compose.check_composed`, as the runner does for a
    safety query): 5000592's ``sup: reward`` over ``s3 / (abs(...) + 0.5)`` timed out in
    the monolithic BMC, while the sum of the automata's reward ranges proves its bound."""
    memo, key, had = _MEMO.get(), (p.kind, p.text, options), budget.left()
    if memo is not None and key in memo.decided:
        old, seconds = memo.decided[key]
        if old.verdict != Verdict.UNKNOWN or had <= seconds:
            return old
    r = None
    if options.engine == "auto":
        from movemo.verify.compose import check_composed

        r = check_composed(model, p, lemmas, budget, float64=options.semantics == "float64")
    if r is None:
        r = check_property(model, p, options, lemmas, budget)
        if r.model_error is not None:
            raise _ModelError(r)
    if memo is not None:
        memo.decided[key] = (r, had)
    return r


def check_bound(model: Model, prop: Property, options: VerifyOptions, lemmas: Lemmas,
                budget: Budget | None = None) -> QueryResult:
    """Answer ``sup: e`` / ``inf: e`` / ``sup{φ}: e`` (see the module docstring).

    A run that the checks on the way find to reach a model error (a division by zero,
    SPEC 6) is the answer: ``unknown (model error: ...)`` with that run, exit status 2."""
    budget = budget or Budget(options.timeout)
    token = _MEMO.set(_Memo())
    try:
        out = _check_bound(model, prop, options, lemmas, budget)
        if out.verdict == Verdict.UNKNOWN and out.model_error is None:
            _undefined_step(model, prop, options, lemmas, budget)
            # no finite bound found (and no model error): one that grows for ever (a clock no
            # edge resets) is +inf
            sign = 1 if prop.kind == "sup" else -1
            e = prop.target
            assert e is not None  # the parser gives every sup/inf its expression
            pumped = _pump_bound(model, prop, options, budget, sign, e if sign > 0 else Unary("-", e, ty=e.ty))
            if pumped is not None:
                return pumped
        return out
    except _ModelError as e:
        r = e.result
        return dataclasses.replace(r, query=prop.text, line=prop.line, engine="optimize", seconds=budget.elapsed(),
                                   description=prop.description, value=None, attained=None)
    finally:
        _MEMO.reset(token)


UNDEFINED_DEPTH = 4    # [steps] of the last search for an undefined step, before ``unknown``
UNDEFINED_SECONDS = 1.5  # [s] at most, of it


def _undefined_step(model: Model, prop: Property, options: VerifyOptions, lemmas: Lemmas, budget: Budget) -> None:
    """Before ``unknown``: a run on which the objective (or φ) is undefined, a division by
    zero (4000113: ``sup: A2.reward`` with ``s2 ** (-1)``, ``s2`` in ``[0, 0.45]``; each bound's
    counterexample goes higher as ``s2`` nears 0, and ``s2 = 0`` ends the run). The bounds'
    safety checks never meet it: a defined run violates each bound first. Raises
    :class:`_ModelError` with the run (SPEC 6: it is the answer) where the exact reference
    semantics reaches the error on it (:func:`movemo.verify.engines._model_error_search`)."""
    from movemo.verify.engines import _model_error_search, _Search

    seconds = min(UNDEFINED_SECONDS, budget.left())
    if options.semantics == "float64" or seconds <= 0.01:
        return
    e = prop.target
    assert e is not None  # the parser gives every sup/inf its expression
    body = _and(prop.body, Binary("==", e, e, ty=BOOL))
    inner = budget.capped(seconds)
    search = _Search(model, Property("A[]", body, f"A[] {to_text(body)}"), options, lemmas, inner)
    search.full_budget = inner
    search.bmc_depth_done = min(options.depth, UNDEFINED_DEPTH)  # (how deep it looks, with no max_depth)
    found = _model_error_search(search, seconds)
    if found is not None:
        raise _ModelError(found)


def _check_bound(model: Model, prop: Property, options: VerifyOptions, lemmas: Lemmas,
                 budget: Budget) -> QueryResult:
    sign = 1 if prop.kind == "sup" else -1
    e, cond = prop.target, prop.body
    assert e is not None  # the parser gives every sup/inf its expression
    objective = e if sign > 0 else Unary("-", e, ty=e.ty)
    if cone_of(model, [cond, objective]).clocks or any(v.type == REAL and v.range is None for v in model.variables):
        # a clock (or unranged real) the objective reads may grow for ever: a short look first, since
        # Optimize's unrollings and each bound's proof spend the budget before a counterexample
        # pumps (8000303: 9 s of Optimize, then a 6 s counterexample that pumps)
        pumped = _pump_bound(model, prop, options, budget, sign, objective, sim_seconds=PUMP_EARLY_SECONDS)
        if pumped is not None:
            return pumped
    ex = _Explorer(model, cond, objective, options.seed)
    best: tuple[Fraction, bool, int] | None = None   # (objective value, attained, depth)
    last = min(EXPLORE_DEPTH, options.depth)
    exact: tuple[Fraction, bool, int] | None = None  # best before the switch to the relaxation
    exact_ex = ex
    depth, unknown = 0, None
    for _round in range(4):
        while depth < last and budget.left() > 0:
            depth += 1
            status, val, attained, _t = ex.at(depth, budget.capped(min(OPTIMIZE_TRY, budget.left() / 4)))
            if status == "unknown" and not ex.enc.linear:
                # nonlinear/transcendental: a candidate from the linear relaxation (cos <= 1, ...);
                # it is only a candidate: the proof and a replayed witness below decide
                exact, exact_ex = best, ex  # (the optimum of the shallower exact unrollings: a candidate too)
                ex = _Explorer(model, cond, objective, options.seed, linear=True)
                status, val, attained, _t = ex.at(depth, budget.capped(budget.left() / 4))
                attained = True  # try the candidate as a maximum: the witness must show it
            if status == "unbounded":
                what = "above" if sign > 0 else "below"
                return _result(prop, Verdict.UNKNOWN, "optimize", budget,
                               f"unbounded: {to_text(e)} is {what} every bound at step {depth}")
            if status == "unknown":
                unknown = "the optimiser gave up (nonlinear or transcendental terms)"
                ran = _from_runs(model, prop, options, lemmas, budget, sign, objective)
                if ran is not None:
                    return ran
                break
            if status == "ok" and val is not None and (best is None or val > best[0] or (
                    val == best[0] and attained and not best[1])):
                best = (val, attained, depth)
        if best is None:
            if unknown is not None:
                # no candidate at all: the set of steps may be empty (or every run a model error)
                empty = _condition_reach(model, prop, options, lemmas, budget) if budget.left() > 0 else None
                if empty is not None and empty.verdict == Verdict.UNREACHABLE:
                    return _result(prop, Verdict.UNREACHABLE, f"{empty.engine} (E<> φ)", budget,
                                   "φ holds at no reachable step: the bound of an empty set")
                return _result(prop, Verdict.UNKNOWN, "optimize", budget, unknown)
            # φ held at no step explored: the set may be empty, or φ may first hold deeper
            empty = _condition_reach(model, prop, options, lemmas, budget)
            if empty.verdict == Verdict.UNREACHABLE:
                return _result(prop, Verdict.UNREACHABLE, f"{empty.engine} (E<> φ)", budget,
                               "φ holds at no reachable step: the bound of an empty set")
            if empty.verdict == Verdict.REACHABLE and empty.trace is not None and len(empty.trace.steps) > last:
                last = len(empty.trace.steps)  # φ first holds deeper: explore up to its witness
                continue
            return _result(prop, Verdict.UNKNOWN, "optimize", budget,
                           f"φ holds at no step up to depth {depth}; E<> φ: {empty.reason or empty.verdict.value}")
        value, attained, at = best
        v = value * sign
        op = ("<=" if attained else "<") if sign > 0 else (">=" if attained else ">")
        bound = _imply(cond, _cmp(op, e, v))
        text = f"A[] {to_text(bound)}"
        top = _interval_top(model, objective)
        if attained and top == value:
            # no state has the objective above it: the bound holds at every step without a solver
            out = _tighten(model, prop, options, lemmas, budget, ex, sign, v, attained, at, "intervals")
            return _settle(model, prop, options, lemmas, budget, ex, sign, objective, out, exact, exact_ex)
        # (an exact unrolling's optimum is a value some step may reach exactly: its own proof first)
        near_top = _near_interval_top(model, prop, options, lemmas, budget, sign, value, top) \
            if _relaxed(ex) else None
        if near_top is not None:
            return near_top
        r = _decide(model, Property("A[]", bound, text), options, lemmas, budget.capped(budget.left() * 2 / 3))
        if r.verdict == Verdict.VIOLATED and r.trace is not None:
            # a step beyond the optimum: where a clock grows for ever, it is the run that pumps
            pumped = _pump_bound(model, prop, options, budget, sign, objective,
                                 runs=[[st.signal_dict() for st in r.trace.steps]])
            if pumped is not None:
                return pumped
        if r.verdict == Verdict.VIOLATED and r.trace is not None and len(r.trace.steps) > last:
            last = len(r.trace.steps)  # a deeper step goes beyond: explore up to it
            continue
        if r.verdict == Verdict.VIOLATED and r.trace is not None:
            last = len(r.trace.steps) + 1
            if last > options.depth:
                break
            continue
        if r.verdict != Verdict.PROVED:
            why = f"no proof that it bounds every step: {r.reason}"
            if not _relaxed(ex):
                return _unproved(prop, budget, sign, v, attained, why)
            # (no step is known to reach an optimum of the relaxation: what runs reach, if anything)
            return _relaxed_runs(model, prop, options, lemmas, budget, ex, sign, objective, settle=True) or \
                _result(prop, Verdict.UNKNOWN, "optimize", budget,
                        f"the optimum {_fmt(v)} is of over-approximated functions (no step shown to reach it); {why}")
        out = _tighten(model, prop, options, lemmas, budget, ex, sign, v, attained, at, r.engine)
        return _settle(model, prop, options, lemmas, budget, ex, sign, objective, out, exact, exact_ex)
    return _result(prop, Verdict.UNKNOWN, "optimize", budget,
                   unknown or "the optimum kept growing with the depth (no bound found)")


def _settle(model, prop, options, lemmas, budget, ex, sign, objective, out: QueryResult,
            exact: tuple[Fraction, bool, int] | None, exact_ex: _Explorer) -> QueryResult:
    """``out`` for the relaxation's optimum, unless it is ``unknown``: then the other
    candidates. The optimum of the exact unrollings before the switch to the relaxation
    (5000603: ``clamp(A0.reward * min(K0, ...), 1, 2)`` is 1 at every step up to depth 3,
    the relaxation's 2 no step reaches: ``sup <= 2`` is proved but not tight), by the same
    proof and replayed witness as every candidate (:func:`_exact_candidate`, with
    ``exact_ex``, their explorer, for the closed formula); then the
    runs' extreme (:func:`_relaxed_runs`)."""
    if out.verdict != Verdict.UNKNOWN or out.model_error is not None or not _relaxed(ex):
        return out
    return _exact_candidate(model, prop, options, lemmas, budget, exact_ex, sign, exact) or \
        _relaxed_runs(model, prop, options, lemmas, budget, ex, sign, objective) or out


def _exact_candidate(model, prop, options, lemmas, budget, ex, sign, exact: tuple[Fraction, bool, int] | None
                     ) -> QueryResult | None:
    """The exact unrollings' optimum ``exact`` (objective value, attained, depth) as the
    answer: ``A[] φ => e <= v`` (``<`` when not attained) proved for every step and
    :func:`_tighten` (a replayed witness, or the closed formula) shows it tight. None
    where either fails (or there is no such optimum, or no time)."""
    if exact is None or budget.left() <= 0:
        return None
    value, attained, at = exact
    v = value * sign
    op = ("<=" if attained else "<") if sign > 0 else (">=" if attained else ">")
    bound = _imply(prop.body, _cmp(op, prop.target, v))
    r = _decide(model, Property("A[]", bound, f"A[] {to_text(bound)}"), options, lemmas,
                budget.capped(budget.left() / 2))
    if r.verdict != Verdict.PROVED:
        return None
    out = _tighten(model, prop, options, lemmas, budget, ex, sign, v, attained, at, r.engine)
    return out if out.verdict != Verdict.UNKNOWN or out.model_error is not None else None


def _relaxed(ex: _Explorer) -> bool:
    """Whether ``ex``'s optimum is of an over-approximation (a bound, not a value any step reaches)."""
    return ex.enc.linear or ex.u.approximated


def _relaxed_runs(model, prop, options, lemmas, budget, ex, sign, objective, settle: bool = False
                  ) -> QueryResult | None:
    """The candidate came from the linear relaxation (``sqrt(x) >= 0``, ``sin <= 1``): a bound,
    rarely the value (4000139: ``0.1`` bounds ``0.1 - sqrt(10 s0) + ...``, no step reaches it).
    The same where the unrolling over-approximates ``exp``, ``sin``, ... (4000444: the chord
    of ``exp`` on ``[-20, 5]`` makes ``0.1 * exp(s0)`` reach ``0.1 e^5``). The runs' extreme
    (:func:`_from_runs`) is then the candidate: proved and replayed, or bracketed, it is the
    answer; None (keep the first answer) otherwise, and where the optimum was exact (its
    value is then the candidate already). ``settle``: an ``unknown`` from the runs too (its
    ``sup >= v (reached)`` is of a replayed run; there is no better answer to keep)."""
    if not _relaxed(ex) or budget.left() <= 0:
        return None
    ran = _from_runs(model, prop, options, lemmas, budget, sign, objective)
    if ran is None or (not settle and ran.verdict == Verdict.UNKNOWN and ran.model_error is None):
        return None
    return ran


RUN_SECONDS = 1.0  # [s] at most, of simulated runs for a candidate where Optimize gives up
RUN_ROUNDS = 4     # candidates raised by counterexamples of the bound before giving up


def _from_runs(model: Model, prop: Property, options: VerifyOptions, lemmas: Lemmas, budget: Budget,
               sign: int, objective: Expr) -> QueryResult | None:
    """Where Optimize gives up: the largest value simulated runs of the exact semantics
    reach (:func:`movemo.verify.simulate.extreme`) is the candidate, and it is the
    ``sup`` (attained) only when ``A[] φ => e <= v`` is proved; a counterexample of that
    bound reaches a higher value, the next candidate. None when no run reaches a
    rational value at a step where φ holds; ``unknown`` with the value reached when no
    candidate is proved."""
    from movemo.verify import simulate

    cond, e = prop.body, prop.target
    assert e is not None  # the parser gives every sup/inf its expression
    found = simulate.extreme(model, cond, objective, 2 * options.depth, min(RUN_SECONDS, budget.left() / 4),
                             seed=options.seed)
    # runs go higher through sqrt, exp, ... (values simulate.extreme skips), polished (a random
    # run stops short of an extreme inside a range, 7000577: ``sqrt(s2 / 1e-9) * 2 * s1`` as ``s1``
    # nears 1/3): bracketed first where they beat the exact values (which then are not the sup;
    # each bound the ladder below tries costs a search for its counterexample)
    near = _run_near(model, prop, options, budget, objective) if budget.left() > 0 else None
    if near is not None and (found is None or near[0] > found[0] + _tolerance(found[0])):
        val, inputs = near
        exact = simulate.exact_end_value(model, cond, objective, inputs)
        if exact is not None:  # (a rational value, at a range's end: the ladder below tries it exactly)
            found = (exact, inputs)
        else:
            bracket = _run_bracket(model, prop, options, lemmas, budget, sign, objective, val - _tolerance(val),
                                   inputs, share=0.75)  # (the best candidate there is: the ladder's are lower)
            if bracket is not None:
                return bracket
    why = "no proof that it bounds every step"
    for _round in range(RUN_ROUNDS):
        if found is None or budget.left() <= 0:
            break
        val, inputs = found
        v = val * sign
        bound = _imply(cond, _cmp("<=" if sign > 0 else ">=", e, v))
        if _interval_top(model, objective) == val:
            r = _result(prop, Verdict.PROVED, "intervals", budget)  # no state goes above it
        else:
            r = _decide(model, Property("A[]", bound, f"A[] {to_text(bound)}"), options, lemmas,
                        budget.capped(budget.left() / 2))
        if r.verdict == Verdict.PROVED:
            goal = _and(cond, _cmp(">=" if sign > 0 else "<=", e, v))
            w = witness.replay(model, goal, "E<>", inputs)
            if w.undecided:  # reached at 60 digits only: not shown over the reals
                why = "the value reached is not decided over the reals"
                break
            if not w.ok:
                raise InternalError(f"the run reaching {_fmt(v)} for {prop.text!r} does not replay: {w.reason}")
            trace = witness.to_trace(model, f"E<> {to_text(goal)}", w.steps)
            return _result(prop, Verdict.PROVED, f"simulation + {r.engine}", budget, trace=trace, value=v,
                           attained=True, details={"candidate": "the largest value simulated runs reached"})
        if r.verdict != Verdict.VIOLATED or r.trace is None:
            why = f"no proof that it bounds every step: {r.reason}"
            break
        inputs = [st.signal_dict() for st in r.trace.steps]
        higher = simulate.exact_end_value(model, cond, objective, inputs)
        if higher is None:  # it goes higher through sqrt, exp, ...: an irrational value, bracketed
            got = _run_bracket(model, prop, options, lemmas, budget, sign, objective, val, inputs)
            if got is not None:
                return got
            break
        if higher <= val:
            break
        found = (higher, inputs)
    if found is not None:
        simple = _simple_bound(model, prop, options, lemmas, budget, sign, objective, found)
        if simple is not None:
            return simple
        # no exact value shown: the highest run brackets it where a bound just above it is proved
        # (5000592: the composition proves 11/3 + 1.8e-9, the run reaches 3.6e-18 below it)
        bracket = _run_bracket(model, prop, options, lemmas, budget, sign, objective, found[0], found[1])
        if bracket is not None:
            return bracket
    if found is None:
        return None
    return _unproved(prop, budget, sign, found[0] * sign, True, why)


SIMPLE_WIDTHS = (Fraction(1, 10), Fraction(1, 100), Fraction(1, 10 ** 6))  # relative, above the value reached


def _simple_bound(model, prop, options, lemmas, budget, sign, objective, found) -> QueryResult | None:
    """Runs climb towards a supremum (``prev(a) / a`` → 3 as ``a`` → 0.15 from above) but each
    counterexample of the last candidate is only a little higher. The simplest rational just
    above the highest value reached (:func:`_simplest`, within :data:`SIMPLE_WIDTHS` of it,
    the widest first: its candidate is the simplest) is tried as the bound: proved, it is the
    answer where a replayed step attains it, a bracket where one comes within
    :func:`_tolerance` (:func:`_tighten`); proved but not tight, or violated, the next width
    is tried (from the value the counterexample reaches)."""
    from movemo.verify import simulate

    cond, e = prop.body, prop.target
    val, _inputs = found
    for width in SIMPLE_WIDTHS:
        if budget.left() <= 0:
            return None
        top = val + width * max(abs(val), Fraction(1))
        c = _simplest(val, top)
        if c == val:  # (the value reached was the candidate already: the simplest above it)
            c = _simplest(val + (top - val) / 1000, top)
        bound = _imply(cond, _cmp("<=" if sign > 0 else ">=", e, c * sign))
        r = _decide(model, Property("A[]", bound, f"A[] {to_text(bound)}"), options, lemmas,
                    budget.capped(budget.left() / 3))
        if r.verdict == Verdict.PROVED:
            out = _tighten(model, prop, options, lemmas, budget, None, sign, c * sign, True, options.depth,
                           f"simulation + {r.engine}")
            if out.verdict in (Verdict.PROVED, Verdict.UNREACHABLE) or out.model_error is not None:
                return out
            continue  # a bound, not tight: a narrower width from the same value
        if r.verdict != Verdict.VIOLATED or r.trace is None:
            return None
        higher = simulate.exact_end_value(model, cond, objective, [st.signal_dict() for st in r.trace.steps])
        if higher is None:
            return None
        val = max(val, higher)
    return None


def _simplest(lo: Fraction, hi: Fraction) -> Fraction:
    """The rational of least denominator in ``[lo, hi]`` (``lo <= hi``; the Stern-Brocot
    walk, by continued fractions)."""
    fl = lo.numerator // lo.denominator
    if Fraction(fl) == lo:
        return lo
    if fl + 1 <= hi:
        return Fraction(fl + 1)
    # lo and hi share the integer part fl: recurse on the reciprocals of the fractional parts
    return fl + 1 / _simplest(1 / (hi - fl), 1 / (lo - fl))


def _inexact_extreme(model, cond, objective, max_depth, seconds, seed) -> tuple[Fraction, list[dict]] | None:
    """The largest value of the objective that runs of the exact semantics reach, where it
    depends on ``sqrt``, ``exp``, ... (the 60-digit rational, not a value: only
    :func:`_run_bracket` uses it, to bracket it). :func:`movemo.verify.simulate.extreme`
    keeps exact values only."""
    import random
    import time

    from movemo.verify import simulate, witness

    t_end = time.monotonic() + seconds
    pools = simulate.input_pools(model, cond, time.monotonic() + seconds * 0.3)
    best: tuple[Fraction, list[dict]] | None = None
    for inputs, it in simulate._runs(model, pools, max_depth, t_end, random.Random(seed)):
        if it is None:  # (the end of a run)
            continue
        try:
            v = it.evaluate(objective) if it.evaluate(cond) else None
        except witness.UNDEFINED:
            continue
        if isinstance(v, (int, Fraction)) and not isinstance(v, bool) and (best is None or v > best[0]):
            best = (Fraction(v), [dict(x) for x in inputs])
    return best


#: scipy's bounded local searches, in turn: a quasi-Newton one (smooth extremes inside a
#: range: ``cos`` at -1), then the simplex (kinks and guards' boundaries)
POLISH_METHODS = (("L-BFGS-B", (("maxfun", 400), ("ftol", 1e-16), ("gtol", 1e-14))),
                  ("Nelder-Mead", (("maxfev", 400), ("xatol", 1e-13), ("fatol", 1e-16))))


def _polish(model: Model, cond: Expr, objective: Expr, best: tuple[Fraction, list[dict]],
            seconds: float) -> tuple[Fraction, list[dict]]:
    """The run ``best`` (its value, its inputs) with its last step's inputs moved by a
    bounded local search (scipy's bounded local searches, :data:`POLISH_METHODS`) where that
    raises the objective. It only proposes inputs: the value returned is the exact
    semantics' (60-digit) value of the run's last step, and
    :func:`_run_bracket` and :func:`_run_near` replay the run (and a proof bounds every step)
    before anything is reported.
    A bracket needs a run within :func:`_tolerance` of the extreme (1e-9 relative),
    which random runs on a grid of 1000 steps seldom come near (7000252: ``cos(s2 / (s1 +
    0.5 + 1e-9))`` is -1 at ``s2 = π (0.5 + 1e-9)`` only)."""
    import time

    import numpy as np
    from scipy.optimize import minimize  # type: ignore[import-untyped]

    from movemo.verify import simulate
    _v0, inputs = best
    elements = [el for el in model.signal_elements if el.lo < el.hi]
    if not inputs or not elements or seconds <= 0:
        return best
    t_end = time.monotonic() + seconds
    last = inputs[-1]
    top: list[tuple[Fraction, list[dict]]] = [best]

    class _Out(Exception):
        pass

    def run_at(x) -> list[dict]:
        sv = dict(last)
        for el, xi in zip(elements, x):
            sv[el.key] = min(max(Fraction(float(xi)), el.lo), el.hi)
        return inputs[:-1] + [sv]

    it = witness.exact_interpreter(model)
    for sv in inputs[:-1]:  # the prefix is replayed once; each trial is one step from its state
        r, _why = witness.step_or_error(it, sv)
        if r is None or witness.env_violations(r):
            return best
    before = it.state()

    def last_value(sv: dict) -> Fraction | None:
        it.set_state(before)
        r, _why = witness.step_or_error(it, sv)
        if r is None or witness.env_violations(r):
            return None
        return simulate.objective_value(it, cond, objective)

    def loss(x) -> float:
        if time.monotonic() >= t_end:
            raise _Out
        trial = run_at(x)
        got = last_value(trial[-1])
        if got is None:  # an input the environment refuses, an undefined step, φ false: no value
            return math.inf
        if got > top[0][0]:
            top[0] = (got, trial)
        try:
            return -float(got)
        except OverflowError:
            return -math.inf if got > 0 else math.inf

    box = [(float(el.lo), float(el.hi)) for el in elements]
    for method, opts in POLISH_METHODS:  # each from the best point so far
        x0 = np.array([float(top[0][1][-1][el.key]) for el in elements])
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # (scipy's notes on a non-smooth objective)
                minimize(loss, x0, method=method, bounds=box, options=dict(opts))
        except _Out:
            break
        except (ArithmeticError, ValueError):
            continue
    return top[0]


def _run_bracket(model, prop, options, lemmas, budget, sign, objective, val, inputs, share: float = 0.5
                 ) -> QueryResult | None:
    """A run (``inputs``, replayed: its last step has the objective above ``val``) reaches a
    value that depends on ``sqrt``, ``exp``, ... (no exact rational): bracket it. The bound
    ``v`` just above the run's value (by :func:`_tolerance`) is proved for every step,
    and a witness replayed from the same inputs reaches the lower end: ``proved`` with
    ``bracket`` (:func:`_bracket`'s meaning), unless a run reaches an undefined step
    (:func:`_undefined_step` raises :class:`_ModelError`). None where either fails or the
    bracket is wider than the tolerance."""
    from movemo.verify import simulate

    cond, e = prop.body, prop.target
    approx = simulate._end_value(model, cond, objective, inputs)
    if approx is None or budget.left() <= 0:
        return None
    # the simplest rational just above it: a bound of 90 digits (the 60-digit value plus the
    # tolerance) slows the proof down (7000577: k-induction timed out on one)
    top = _simplest(approx + _tolerance(approx) / 2, approx + _tolerance(approx))
    bound = _imply(cond, _cmp("<=" if sign > 0 else ">=", e, top * sign))
    r = _decide(model, Property("A[]", bound, f"A[] {to_text(bound)}"), options, lemmas,
                budget.capped(budget.left() * share))
    if r.verdict != Verdict.PROVED:
        return None
    a = min(_reached(model, cond, objective, inputs, val), top)
    if top - a > 2 * _tolerance(top):
        return None
    goal = _and(cond, _cmp(">=" if sign > 0 else "<=", e, a * sign))
    w = witness.replay(model, goal, "E<>", inputs)
    if not w.ok:
        return None  # (the run reaches a, by the exact semantics; a witness check that disagrees: no answer)
    trace = witness.to_trace(model, f"E<> {to_text(goal)}", w.steps)
    # a run to an undefined step is the answer still (SPEC 6), as before an unknown: the bound's
    # proof does not meet it (2000469: ``exp(1/1000) ** 2 - x ** (-2)`` at x = 0); raises _ModelError
    _undefined_step(model, prop, options, lemmas, budget)
    return _bracketed(prop, budget, f"simulation + {r.engine} (bracket)", sign, top * sign, a * sign, trace)


NEAR_TOP_SHARE = 1 / 3  # of the time left, for the witness search of a bracket under the interval bound


def _near_interval_top(model, prop, options, lemmas, budget, sign, value: Fraction, top: Fraction | None
                       ) -> QueryResult | None:
    """The candidate ``value`` (an optimum of the over-approximated unrollings, of the
    objective ``sign * e``) lies within :func:`_tolerance` below ``top``, the interval analysis' bound of the
    objective at every step (:func:`_interval_top`): ``top`` is then a proved bound with no
    solver call (8000623: ``cos(s3 * exp(3) * s0)`` with ``s0 <= 2e-9`` is at most 1, and
    its k-induction timed out on the 40-digit candidate of the over-approximated ``cos``),
    and a replayed step within the tolerance of it is a bracket (:func:`_bracket`, its
    witness search capped at :data:`NEAR_TOP_SHARE`). None where ``top`` is farther, or no
    witness is found, and in ``float64`` (the analysis is over the reals: a rounded sum may
    pass its bound by an ulp)."""
    if top is None or not 0 <= top - value <= _tolerance(top) or budget.left() <= 0 or \
            options.semantics == "float64":
        return None
    return _bracket(model, prop, options, lemmas, budget.capped(budget.left() * NEAR_TOP_SHARE), sign,
                    top * sign, "intervals")


def _reachable_locations(auto) -> list[str]:
    """The locations of ``auto`` that a path of its edges leads to from the initial one
    (guards ignored, but for a literal ``false``): no step is in another one (8000623:
    ``l2``'s reward ``1e6`` has no edge leading to it, while ``l0``'s ``cos(...)`` is at
    most 1), so their rewards bound nothing."""
    seen, todo = [auto.initial], [auto.initial]
    while todo:
        here = todo.pop()
        for edge in auto.edges_from(here):
            if isinstance(edge.guard, BoolLit) and not edge.guard.value:
                continue
            if edge.target not in seen:
                seen.append(edge.target)
                todo.append(edge.target)
    return seen


def _interval_top(model: Model, objective: Expr) -> Fraction | None:
    """An upper bound of ``objective`` at every reachable step, from the interval analysis of
    :mod:`movemo.verify.invariants` (variable and clock intervals, signal ranges, each
    location's reward); None when it finds none. A value a run reaches that equals it is
    the supremum, with no solver call."""
    from movemo.verify.invariants import _Interval, intervals

    class Rewards(_Interval):
        def walk_AutoReward(self, n):
            auto = self.model.automaton(n.automaton)
            bs = [self.walk(auto.location(name).reward) for name in _reachable_locations(auto)]
            lo = None if any(b[0] is None for b in bs) else min(b[0] for b in bs)
            hi = None if any(b[1] is None for b in bs) else max(b[1] for b in bs)
            return (lo, hi)

        def walk_TotalReward(self, n):
            return self.walk(self.model.reward)

    try:
        return Rewards(model, intervals(model)).walk(objective)[1]
    except (ArithmeticError, ValueError, TypeError, KeyError, StopIteration):  # an interval it cannot form
        return None


def _condition_reach(model: Model, prop: Property, options: VerifyOptions, lemmas: Lemmas,
                     budget: Budget) -> QueryResult:
    """``E<> φ`` for a ``sup{φ}`` whose φ held at no explored step: ``unreachable`` proves
    the set of steps empty (no value to report), a deeper witness says where to explore."""
    cond = prop.body
    return _decide(model, Property("E<>", cond, f"E<> {to_text(cond)}"), options, lemmas,
                   budget.capped(budget.left() * 2 / 3))


def _unproved(prop, budget, sign, v, attained, why) -> QueryResult:
    word = "sup" if sign > 0 else "inf"
    rel = ">=" if sign > 0 else "<="
    reached = "reached" if attained else "approached"
    return _result(prop, Verdict.UNKNOWN, "optimize", budget, f"{word} {rel} {_fmt_below(v, sign)} ({reached}); {why}")


def _fmt_below(v: Fraction, sign: int) -> str:
    """:func:`_fmt` of ``v`` on its safe side: not above it where ``sign`` is 1 (a value
    reached: ``sup >= ...``; 7000444's ``2 - 2**-28`` is not ``sup >= 2``), not below it
    where ``sign`` is -1 (``inf <= ...`` reached, ``sup <= ...`` proved)."""
    text = _fmt(v)
    try:
        shown = Fraction(text)
    except ValueError:
        return text
    if (shown - v) * sign <= 0:
        return text
    ctx = decimal.Context(prec=7, rounding=decimal.ROUND_FLOOR if sign > 0 else decimal.ROUND_CEILING)
    return str(ctx.divide(decimal.Decimal(v.numerator), decimal.Decimal(v.denominator)))


LEMMA_DENOMINATOR = 10 ** 20  # an optimum's denominator beyond this: of the transcendental lemmas' constants


def _tighten(model, prop, options, lemmas, budget, ex, sign, v, attained, depth, engine) -> QueryResult:
    word = "sup" if sign > 0 else "inf"
    if attained and ex is not None and ex.u.approximated and v.denominator > LEMMA_DENOMINATOR:
        # a value of the 40-digit bounds of exp, cos, ... (7000184: ``exp(s2)`` at ``s2 = -5``):
        # no step has it exactly, and the solver's witnesses of it go through the over-
        # approximation (a spurious one took 11 s); a run at the point brackets it
        ran = _bracket_by_runs(model, prop, options, budget, sign, v, engine)
        if ran is not None:
            return ran
    if attained:
        op = ">=" if sign > 0 else "<="
        goal = _and(prop.body, _cmp(op, prop.target, v))
        w = _decide(model, Property("E<>", goal, f"E<> {to_text(goal)}"),
                           dataclasses.replace(options, depth=max(depth, 1)), lemmas, budget)
        if w.verdict == Verdict.REACHABLE:
            return _result(prop, Verdict.PROVED, f"optimize + {engine}", budget, trace=w.trace, value=v,
                           attained=True)
        closer = _closer(model, prop, options, lemmas, budget, sign, v, engine, w.verdict == Verdict.UNREACHABLE)
        if closer is not None:
            return closer
        return _result(prop, Verdict.UNKNOWN, "optimize", budget,
                       f"{word} {'<=' if sign > 0 else '>='} {_fmt_below(v, -sign)} proved; no replayed step "
                       f"attains it ({w.reason or w.verdict.value})")
    if ex.tight(depth, v * sign, budget):
        return _result(prop, Verdict.PROVED, f"optimize + {engine}", budget, value=v, attained=False,
                       details={"tight": f"approached at step {depth}, never reached"})
    closer = _closer(model, prop, options, lemmas, budget, sign, v, engine, True)
    if closer is not None:
        return closer
    return _result(prop, Verdict.UNKNOWN, "optimize", budget,
                   f"{word} {'<' if sign > 0 else '>'} {_fmt_below(v, -sign)} proved, but not shown tight")


BRACKET_REL = Fraction(1, 10 ** 9)  # a bracket this narrow (relative; or 1 ulp of float64) is an answer
MPMATH_MARGIN = Fraction(1, 10 ** 40)  # relative: far beyond the error of the exact semantics' 60-digit values


def _closer(model, prop, options, lemmas, budget, sign, v, engine, empty_possible) -> QueryResult | None:
    """``v`` bounds every step (proved) but no step was shown to reach it: the set of steps
    may be empty (``E<> φ`` unreachable: the answer is ``unreachable``, as for a φ that
    never holds), or the value is irrational (``sqrt(7)``) or approached but not reached
    (a supremum of an open set), where a replayed step within :func:`_tolerance` of ``v``
    makes it a bracket (:func:`_bracket`). None when neither is shown."""
    if empty_possible and budget.left() > 0:
        empty = _condition_reach(model, prop, options, lemmas, budget)
        if empty.verdict == Verdict.UNREACHABLE:
            return _result(prop, Verdict.UNREACHABLE, f"{empty.engine} (E<> φ)", budget,
                           "φ holds at no reachable step: the bound of an empty set")
    if budget.left() <= 0:
        return None
    return _bracket(model, prop, options, lemmas, budget, sign, v, engine)


def _tolerance(v: Fraction) -> Fraction:
    """How far below a proved ``sup`` (above an ``inf``) a reached value may be for the two
    to be an answer: half of :data:`BRACKET_REL` of ``v``, or one float64 ulp where that is
    more (rounded outward to float64, the bracket stays within :data:`BRACKET_REL`, or 3 ulps)."""
    try:
        f = float(v)
    except OverflowError:  # beyond float64 (exp(exp(6.6)) over the reals): relative only
        f = math.inf
    ulp = Fraction(math.ulp(f)) if math.isfinite(f) else Fraction(0)
    return max(abs(v) * BRACKET_REL / 2, ulp)  # (half: the ends are then rounded outward to float64)


def _text(v: Fraction) -> str:
    """``repr`` of the float64 number ``v`` (the bracket ends are float64 numbers where they
    can be), or 17 significant digits of a value beyond float64's range."""
    try:
        return repr(float(v))
    except OverflowError:
        return f"{decimal.Decimal(v.numerator) / decimal.Decimal(v.denominator):.16e}"


def _bracket(model, prop, options, lemmas, budget, sign, v, engine) -> QueryResult | None:
    """``v`` is proved for every step; a witness of ``E<> φ && e >= v - tolerance`` (``<=
    v + tolerance`` for inf), replayed by the reference semantics like every trace, reaches
    a value ``a`` near it: the value lies between ``a`` and ``v`` (``proved`` with
    ``bracket``, no ``value``: neither end is claimed to be it). ``a`` is the exact value at
    the witness' last step where it is rational; where it depends on ``sqrt``, ``exp``, ...
    (60-digit rationals in the exact semantics) the lower of two precisions' values less a
    margin, never below what the witness checked. Both ends are then rounded outward to
    float64 numbers (:func:`_bracketed`). The witness is first sought among runs of the
    exact semantics (:func:`_bracket_by_runs`), then by the solver."""
    near = v - sign * _tolerance(v)
    goal = _and(prop.body, _cmp(">=" if sign > 0 else "<=", prop.target, near))
    objective = prop.target if sign > 0 else Unary("-", prop.target, ty=prop.target.ty)
    ran = _bracket_by_runs(model, prop, options, budget, sign, v, engine)
    if ran is not None:
        return ran
    w = _decide(model, Property("E<>", goal, f"E<> {to_text(goal)}"), options, lemmas, budget)
    if w.verdict != Verdict.REACHABLE or w.trace is None:
        return None
    a = _reached(model, prop.body, objective, [st.signal_dict() for st in w.trace.steps], near * sign)
    a = min(a, v * sign) * sign  # the witness reaches a; nothing goes beyond v (proved)
    return _bracketed(prop, budget, f"optimize + {engine} (bracket)", sign, v, a, w.trace)


def _bracket_by_runs(model, prop, options, budget, sign, v, engine) -> QueryResult | None:
    """:func:`_bracket`'s witness from runs (:func:`_run_near`), with no solver call: the
    bracket where the polished run replays within :func:`_tolerance` of the proved ``v``;
    None otherwise."""
    near = v - sign * _tolerance(v)
    goal = _and(prop.body, _cmp(">=" if sign > 0 else "<=", prop.target, near))
    objective = prop.target if sign > 0 else Unary("-", prop.target, ty=prop.target.ty)
    ran = _run_near(model, prop, options, budget, objective)
    if ran is None or ran[0] < near * sign:
        return None
    w = witness.replay(model, goal, "E<>", ran[1])
    if not w.ok:  # (undecided at 60 digits, or a replay that disagrees: the solver's search decides)
        return None
    trace = witness.to_trace(model, f"E<> {to_text(goal)}", w.steps)
    a = _reached(model, prop.body, objective, [st.signal_dict() for st in trace.steps], near * sign)
    a = min(a, v * sign) * sign
    return _bracketed(prop, budget, f"optimize + {engine} + simulation (bracket)", sign, v, a, trace)


NEAR_SECONDS = 1.5  # [s] at most, of simulated (and polished) runs looking for a step near a proved bound


def _run_near(model: Model, prop: Property, options: VerifyOptions, budget: Budget, objective: Expr
              ) -> tuple[Fraction, list[dict]] | None:
    """The highest run the exact semantics reaches (:func:`_inexact_extreme`), polished
    (:func:`_polish`): its objective value (60 digits) and its inputs; None where no run
    has φ. Tried before the solver's witness search: near a bound of ``cos``, ``exp``, ...
    the solver's witnesses go through the over-approximation and seldom replay
    (7000252: ``cos`` is -1 at ``π (0.5 + 1e-9)`` only, and each BMC witness is spurious),
    while a run polished by the exact semantics comes within 1e-12 of it. Only a proof
    and a replay (:func:`_bracket`, :func:`_run_bracket`) make it an answer."""
    seconds = min(NEAR_SECONDS, budget.left() / 4)
    if options.semantics == "float64" or seconds <= 0.05:
        return None
    memo, key = _MEMO.get(), (to_text(prop.body), to_text(objective), options.depth, options.seed)
    if memo is not None and key in memo.near and memo.near[key][1] >= seconds:
        return memo.near[key][0]  # (a search with at least this much time found it)
    found = _inexact_extreme(model, prop.body, objective, 2 * options.depth, seconds / 2, options.seed)
    ran = None if found is None else _polish(model, prop.body, objective, found, seconds / 2)
    if memo is not None:
        memo.near[key] = (ran, seconds)
    return ran


def _bracketed(prop, budget, engine, sign, proved: Fraction, reached: Fraction, trace) -> QueryResult:
    """The bracket result: ``proved`` bounds every step, ``trace`` reaches ``reached``; both
    ends rounded outward to float64 numbers (so the JSON numbers are the exact ends, and
    the bracket still holds the value), where they are in float64's range."""
    word = "sup" if sign > 0 else "inf"
    lo, hi = (_to_float(reached, -1), _to_float(proved, 1)) if sign > 0 else \
        (_to_float(proved, -1), _to_float(reached, 1))
    bound, reach = (_text(hi), f"{_text(lo)} or more") if sign > 0 else (_text(lo), f"{_text(hi)} or less")
    return _result(prop, Verdict.PROVED, engine, budget, trace=trace, bracket=(lo, hi),
                   reason=f"{word} in [{_text(lo)}, {_text(hi)}]: {bound} bounds every step, the trace "
                          f"reaches {reach}")


def _to_float(v: Fraction, direction: int) -> Fraction:
    """The float64 number nearest ``v`` on the side ``direction`` (-1 below, 1 above), as
    a Fraction; ``v`` itself beyond float64's range."""
    try:
        f = float(v)
    except OverflowError:
        return v
    if not math.isfinite(f):
        return v
    if (Fraction(f) - v) * direction < 0:
        f = math.nextafter(f, math.inf * direction)
    return Fraction(f)


def _reached(model, cond, objective, inputs, floor: Fraction) -> Fraction:
    """The objective at the end of ``inputs`` (a replayed witness of ``objective >= floor``),
    as a value known not to be above the real one, and at least ``floor``."""
    from movemo.semantics import ExactOps
    from movemo.verify import simulate

    exact = simulate.exact_end_value(model, cond, objective, inputs)
    if exact is not None:
        return max(exact, floor)
    digits = ExactOps.DIGITS
    values: list[Fraction] = []
    for extra in (0, 30):
        ExactOps.DIGITS = digits + extra
        try:
            got = simulate._end_value(model, cond, objective, inputs)
        finally:
            ExactOps.DIGITS = digits
        if got is None:
            return floor
        values.append(got)
    low = min(values) - abs(values[0] - values[1]) - abs(values[0]) * MPMATH_MARGIN
    return max(low, floor)


def _fmt(v: Fraction) -> str:
    if v.denominator == 1:
        return str(v.numerator)
    try:
        return f"{float(v):.6g}"
    except OverflowError:
        return f"{decimal.Decimal(v.numerator) / decimal.Decimal(v.denominator):.5e}"


# ---------------------------------------------------------------- sup = +inf: pumping
PUMP_SECONDS = 3.0   # [s] at most, of the search for a pumping certificate before an ``unknown``
PUMP_SETTLE = 2      # repetitions of the input run before the state the proof starts from
PUMP_SHOWN = 3       # repetitions the trace shows after those
PUMP_TRIES = 8       # inputs of one run tried as the repeated one (its last ones first)
PUMP_CHECK_MS = 1500  # [ms] per Z3 check of a certificate
PUMP_EARLY_SECONDS = 0.3  # [s] of simulated runs for the first look, before Optimize


def _pump_bound(model: Model, prop: Property, options: VerifyOptions, budget: Budget, sign: int,
                objective: Expr, runs: list[list[dict]] | None = None, sim_seconds: float = RUN_SECONDS
                ) -> QueryResult | None:
    """``sup = +inf`` (``inf = -inf``) by a pumping certificate, or None.

    A clock no edge resets grows by ``dt`` every step (SPEC 3), and an objective that
    grows with it has no bound: no ``A[] e <= v`` is ever proved, and each counterexample
    only goes deeper (8000056's reward through a clock, 8000303's "kept growing with the
    depth"). Runs the query met (the highest simulated run, the bounds' counterexamples)
    are cut after one of their inputs ``u``; ``u`` is then repeated. From the exact state
    ``S`` after the cut and :data:`PUMP_SETTLE` repetitions (so ``prev`` reads ``u`` from
    there on; the reference semantics checked each step's environment, which with ``u``
    and ``prev = u`` is the same at every later repetition), write ``S_t`` for ``S`` with
    every clock that ``u``'s step does not reset raised by ``t`` (and every real variable
    with no ``range`` that the step changes by a constant ``d``, by ``d t / dt``: ``r = r + 1``
    on a self-loop). :func:`_pump_proof`
    proves with Z3, for a symbolic ``t >= 0``: the step from ``S_t`` with ``u`` takes the
    same edges, leads to ``S_{t+dt}`` (locations, the other variables and clocks
    unchanged), evaluates no division by zero, and at ``S_{t+dt}`` φ holds and
    ``e >= a t + b`` with ``a > 0``. By induction over the repetitions every ``S_{n dt}``
    is reachable, so ``e`` passes every bound at a reachable step where φ holds: the
    supremum is ``+inf``, not attained. Over the reals only: in float64 a clock stops
    growing once ``dt`` is below half its ulp.

    ``runs``: only these (a bound's counterexample, tried as the search goes on: cheap,
    no simulation); None: the highest simulated run (``sim_seconds`` of runs) and every
    counterexample so far."""
    e = prop.target
    if options.semantics == "float64" or model.dt <= 0 or budget.left() <= 0.05 or e is None:
        return None
    from movemo.verify import simulate

    seconds = min(PUMP_SECONDS, budget.left())
    inner = budget.capped(seconds)
    if runs is None:
        runs = []
        memo = _MEMO.get()
        if memo is not None:  # the counterexamples of the bounds tried: each went higher than the last
            for r, _had in memo.decided.values():
                if r.verdict == Verdict.VIOLATED and r.trace is not None and r.trace.steps:
                    runs.append([st.signal_dict() for st in r.trace.steps])
        runs.sort(key=len, reverse=True)
        found = simulate.extreme(model, prop.body, objective, 2 * options.depth,
                                 min(sim_seconds, inner.left() / 3), seed=options.seed)
        if found is not None:
            runs.insert(0, found[1])
    for inputs in runs:
        tried: list[dict] = []
        for i in range(len(inputs) - 1, -1, -1):
            if inner.left() <= 0 or len(tried) >= PUMP_TRIES:
                break
            if inputs[i] in tried:
                continue
            tried.append(inputs[i])
            got = _pump_at(model, prop, sign, objective, inputs[:i + 1], inputs[i], inner)
            if got is not None:
                trace, pump = got
                word = "sup = +inf" if sign > 0 else "inf = -inf"
                rel = ">=" if sign > 0 else "<="
                line = (f"{_fmt(pump.floor)} + {_fmt(pump.rise)} j" if sign > 0
                        else f"{_fmt(-pump.floor)} - {_fmt(pump.rise)} j")
                return dataclasses.replace(
                    _result(prop, Verdict.PROVED, "pumping", budget, trace=trace,
                            reason=f"{word}: from step {pump.start} one input repeated; at its j-th "
                                   f"repetition {to_text(e)} {rel} {line}, for every j",
                            attained=False, details={"certificate": pump.to_json()}),
                    unbounded=pump)
    return None


def _pump_at(model: Model, prop: Property, sign: int, objective: Expr, prefix: list[dict], u: dict,
             budget: Budget):
    """The certificate of :func:`_pump_bound` for ``prefix`` then ``u`` repeated: ``(trace, Pump)``
    or None. The exact run gives ``S``, the clocks ``u`` leaves growing and the candidate
    ``a``, ``b``; :func:`_pump_proof` is the proof; the trace is the prefix and
    ``PUMP_SETTLE + PUMP_SHOWN`` repetitions, replayed by the reference semantics."""
    from movemo.semantics import Interpreter
    from movemo.verify.results import Pump

    it = Interpreter(model, exact=True)
    flat = it.normalize_signals(u)
    if not all(isinstance(v, (int, Fraction)) and not isinstance(v, bool) for v in flat.values()):
        return None
    results = []
    try:
        for sv in prefix + [u] * PUMP_SETTLE:
            r, _why = witness.step_or_error(it, sv)
            if r is None or witness.env_violations(r):
                return None
            results.append(r)
        state = it.state()
        after = []
        for _ in range(2):
            r, _why = witness.step_or_error(it, u)
            if r is None or witness.env_violations(r):
                return None
            if not it.evaluate(prop.body):
                return None
            after.append((r, it.evaluate(objective)))
    except witness.UNDEFINED:
        return None
    locs, vars_, clocks = dict(state.locations), dict(state.variables), dict(state.clocks)
    first = after[0][0]
    if first.locations != locs:
        return None
    if not all(isinstance(v, (bool, int, Fraction)) for v in list(vars_.values()) + list(clocks.values())):
        return None
    growing = []
    for c in model.clocks:
        if first.clocks[c] == clocks[c] + model.dt:
            growing.append(c)
        elif first.clocks[c] != clocks[c]:
            return None
    rates: dict[str, Fraction] = {}  # real variables (no range to leave) that change by a constant: per step
    for v in model.variables:
        if first.variables[v.name] != vars_[v.name]:
            if v.type != REAL or v.range is not None:
                return None
            rates[v.name] = Fraction(first.variables[v.name] - vars_[v.name])
    if not growing and not rates:
        return None
    try:
        v1, v2 = (Fraction(float(v)) for _r, v in after)
    except (TypeError, ValueError, OverflowError):
        return None
    if not v2 > v1:
        return None
    rise = Fraction((v2 - v1) / 2).limit_denominator(10 ** 6)
    if rise <= 0:
        return None
    rise = min(rise, (v2 - v1) / 2)
    slope = rise / model.dt
    floor = Fraction(math.floor(v1)) - 1
    edges = dict(first.fired)
    if not _pump_proof(model, prop, objective, locs, vars_, clocks, growing, rates, flat, edges, slope, floor,
                       budget):
        return None
    shown = prefix + [u] * (PUMP_SETTLE + PUMP_SHOWN)
    w = witness.replay(model, BoolLit(False), "E<>", shown)
    if w.undecided or w.error_step is not None or w.env_step is not None or len(w.steps) != len(shown):
        return None
    from movemo.verify import simulate

    # the trace's query, as every bound's: φ and the value its last step reaches (φ alone
    # where that value is irrational)
    end = simulate.exact_end_value(model, prop.body, objective, shown)
    e = prop.target
    assert e is not None  # the parser gives every sup/inf its expression
    goal = prop.body if end is None else _and(prop.body, _cmp(">=" if sign > 0 else "<=", e, end * sign))
    trace = witness.to_trace(model, f"E<> {to_text(goal)}", w.steps)
    pump = Pump(sign, len(prefix) + PUMP_SETTLE + 1, tuple(sorted(flat.items())), rise, floor,
                tuple(sorted(edges.items())))
    return trace, pump


def _pump_proof(model: Model, prop: Property, objective: Expr, locs: dict, vars_: dict, clocks: dict,
                growing: list[str], rates: dict[str, Fraction], sig: dict, edges: dict, slope: Fraction,
                floor: Fraction, budget: Budget) -> bool:
    """For every real ``t >= 0``: the step from ``S_t`` (``clocks`` with ``growing`` raised by
    ``t``, each variable of ``rates`` by its rate times ``t / dt``; ``prev`` = ``sig``) with
    the inputs ``sig`` fires ``edges``, leads to ``S_{t+dt}``,
    divides by no zero, and there φ holds and the objective is ``>= slope * t + floor``:
    the negation is unsat (Z3, over the reals; an over-approximated ``sqrt``, ``exp``, ...
    only weakens the facts, so unsat stays a proof). The facts are first shown satisfiable
    (at ``t = 0``), so that no inconsistent encoding proves it vacuously."""
    enc = Encoder(model, implied=False)
    t = z3.Real(enc._name("pump!t"))

    def const(v):
        if isinstance(v, bool):
            return z3.BoolVal(v)
        if isinstance(v, int):
            return z3.IntVal(v)
        return q(Fraction(v))

    ivars = {v.name: v for v in model.variables}
    pre_vars = {n: (z3.IntVal(int(x)) if ivars[n].type == INT and not isinstance(x, bool) else const(x))
                for n, x in vars_.items()}
    for n, d in rates.items():
        pre_vars[n] = pre_vars[n] + q(d / model.dt) * t
    pre_clocks = {c: (q(clocks[c]) + t if c in growing else q(clocks[c])) for c in enc.clocks}
    sig_t = {el.key: q(sig[el.key]) for el in enc.elements}
    pre = StateVars({a.name: z3.IntVal(enc.loc_index[a.name][locs[a.name]]) for a in enc.automata},
                    {v.name: pre_vars[v.name] for v in enc.variables}, pre_clocks, dict(sig_t), True)
    try:
        st = enc.step(pre, PUMP_SETTLE + 1, sig_t)
        c = enc.holds(prop.body, st)
        e = enc.holds(objective, st)
    except (KeyError, z3.Z3Exception):
        return False
    dt = q(model.dt)
    same = [st.post.locs[a] == pre.locs[a] for a in pre.locs]
    same += [st.post.vars[n] == (pre.vars[n] + q(rates[n]) if n in rates else pre.vars[n]) for n in pre.vars]
    same += [st.post.clocks[k] == (pre.clocks[k] + dt if k in growing else pre.clocks[k]) for k in pre.clocks]
    same += [st.fired[a] == (-1 if edges.get(a) is None else edges[a]) for a in st.fired]
    defined = [z3.Not(d.condition) for d in st.divisions if d.undefined]
    goal = z3.And(*same, *defined, c, e >= q(slope) * t + q(floor))
    s = z3.Solver()
    s.set("timeout", max(1, min(PUMP_CHECK_MS, budget.ms())))
    s.add(*st.constraints, t >= 0)
    s.push()
    s.add(t == 0)
    if s.check() != z3.sat:
        return False
    s.pop()
    s.add(z3.Not(goal))
    return s.check() == z3.unsat
