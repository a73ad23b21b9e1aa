"""Replay a trace through the reference semantics (reals and float64) and the monitor.

A counterexample from the verifier is a claim about the *real-number* semantics.
What matters for training is whether the float64 monitor, which issues the rewards,
shows the same violation. :func:`replay_trace` runs the trace's signals through

1. the reference interpreter over the rationals (``exact``), which must reproduce
   the trace's locations, variables and rewards;
2. the reference interpreter in float64 (``float64``), the meaning the monitor
   must match bit for bit;
3. the compiled monitor (or, where it is unavailable, the float64 interpreter, said
   plainly in :attr:`ReplayResult.monitor_kind`),

and judges the query's body after every step. For ``A[] φ`` a *hit* is a step with
``φ`` false (the violation); for ``E<> φ`` a step with ``φ`` true (the witness).
:attr:`ReplayResult.float_diff` says, step by step, where the reals and float64 differ
on the float64 inputs the monitor is fed (:mod:`movemo.replay.float_diff`: locations,
guards, rewards, variables, checks), or that they do not.

A trace may end where the model is undefined (a division by zero, sqrt of a
negative number: ``movemo verify --json`` reports such runs, whose last step has
signals only). The replay stops at the first step where any execution raises, keeps
the defined steps, and reports the error with the model position of the expression
(status ``model-error``); such a trace needs no query.

A *lasso* (``"loop_start": k``, from ``A<>``/``E[]``/``-->`` and ``movemo farm``) claims
that steps ``k..n`` repeat for ever. The replay checks the claim exactly
(:func:`movemo.verify.liveness.check_lasso_inputs`: the state after step n is
equivalent to the one after step k-1 under the documented loop rule, and the formulas
hold as the kind requires), sums the combined reward over the loop, and runs the loop
:data:`LOOP_ROUNDS` more times through the monitor, which must repeat the first round
(locations and rewards of the automata in the query's cone). A loop that does not close
makes the status ``loop-open`` (not reproduced), whatever the steps show.
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

from movemo.errors import TraceError
from movemo.lang.model import Model
from movemo.lang.properties import Property, parse_property
from movemo.replay.float_diff import FloatDiff, float_diff
from movemo.replay.runner import MonitorRunner
from movemo.replay.traces import TraceDoc, as_trace_doc, exact_signals, float_signals
from movemo.semantics import Interpreter, StepResult, evaluate
from movemo.trace import section_json

__all__ = ["ReplayResult", "StepReplay", "replay_trace", "resolve_property", "is_hit",
           "values_close", "REWARD_RTOL", "EXACT_FLOAT_RTOL", "Status", "slug", "unroll_lasso", "LOOP_ROUNDS",
           "shown_rounds", "hit_meaning"]

#: Relative tolerance between a reward recorded in a trace (a float rounded from the
#: solver's rational) and a float64 replay: rounding the signals and each operation
#: in float64 moves a reward by a few ulps, far below this.
REWARD_RTOL = 1e-9
#: Relative tolerance between the exact and the float64 reference semantics on the
#: same trace: float64 rounding of a reward expression stays many orders below it.
EXACT_FLOAT_RTOL = 1e-6


class Status:
    """How a replay ended (string constants, so JSON stays plain)."""

    REPRODUCED = "reproduced"          # exact and float64 (and monitor) show the hit
    FLOAT_GAP = "float-gap"            # the reals show it, float64 does not
    FLOAT_ONLY = "float-only"          # float64 shows it, the reals do not
    NOT_REPRODUCED = "not-reproduced"  # neither shows it (model changed, or a bad trace)
    MODEL_ERROR = "model-error"        # the model is undefined at a step of the trace
    LOOP_OPEN = "loop-open"            # a lasso whose loop does not close (or breaks its formula)


#: extra rounds of a lasso's loop run through the monitor after the trace
LOOP_ROUNDS = 2
#: a lasso is shown (plot, GIF) with at least this many rounds of its loop, and with
#: more rounds of a short loop, up to about :data:`SHOWN_STEPS` steps of loop
SHOWN_ROUNDS, SHOWN_STEPS, MAX_SHOWN_ROUNDS = 3, 12, 12


def shown_rounds(loop_length: int) -> int:
    """How many rounds of a loop the plot and the GIF show (a 1-step loop: 12 frames)."""
    return min(MAX_SHOWN_ROUNDS, max(SHOWN_ROUNDS, -(-SHOWN_STEPS // loop_length)))


#: what the reference semantics raises where the model is undefined (SPEC 3: a model error)
UNDEFINED = (ZeroDivisionError, ValueError)
#: stands in for the query of a trace that names none but ends in a model error
NO_QUERY = "A[] true"


@dataclass(frozen=True)
class StepReplay:
    """One step of a replay: the trace's record and the three executions."""

    k: int
    signals: dict[str, float]
    trace: dict[str, Any]
    exact: dict[str, Any]
    float64: dict[str, Any]
    monitor: dict[str, Any]
    disagreements: tuple[str, ...] = ()

    def to_json(self) -> dict:
        return dataclasses.asdict(self) | {"disagreements": list(self.disagreements)}


@dataclass(frozen=True)
class ReplayResult:
    """What a trace replay found; :meth:`to_json` is the ``replay.json`` core."""

    model: str
    query: str
    kind: str                       # "A[]" | "E<>"
    steps: tuple[StepReplay, ...]
    exact_hit: int | None           # first step whose post-state violates/witnesses
    float_hit: int | None
    monitor_hit: int | None
    status: str
    message: str
    monitor_kind: str
    dt: float = 1.0
    notes: tuple[str, ...] = field(default=())
    model_error: str | None = None  # ``file:line:col: ...`` where the model is undefined
    error_step: int | None = None   # the trace step at which it is (not in ``steps``)
    error_in: str | None = None     # "model", or "query" (the query's own division, sqrt, ...)
    lasso: dict | None = None       # a lasso's loop check (see the module docstring)
    float_diff: FloatDiff | None = None  # where the reals and float64 differ on the trace's inputs

    @property
    def reproduced(self) -> bool:
        """True when the float64 semantics (the monitor's) shows the violation/witness
        (and, for a lasso, its loop closes)."""
        closes = self.lasso is None or self.lasso["closes"]
        return self.float_hit is not None and self.monitor_hit is not None and closes

    @property
    def disagreements(self) -> list[str]:
        return [f"step {s.k}: {d}" for s in self.steps for d in s.disagreements]

    def to_json(self) -> dict:
        return {"model": self.model, "query": self.query, "kind": self.kind,
                "hit_meaning": hit_meaning(self.kind),
                "status": self.status, "reproduced": self.reproduced,
                "message": self.message, "exact_hit": self.exact_hit,
                "float_hit": self.float_hit, "monitor_hit": self.monitor_hit,
                "monitor_kind": self.monitor_kind, "dt": self.dt,
                "disagreements": self.disagreements, "notes": list(self.notes),
                "model_error": self.model_error, "error_step": self.error_step, "error_in": self.error_in,
                "lasso": self.lasso,
                "float_diff": None if self.float_diff is None else self.float_diff.to_json(),
                "steps": [s.to_json() for s in self.steps]}


def resolve_property(model: Model, doc: TraceDoc, query: str | None) -> Property:
    """The query to judge: ``query`` if given, else the trace's own."""
    text = query if query is not None else doc.query
    if not text and ends_undefined(doc):
        text = NO_QUERY  # the run of a model error (verify's sanity trace): nothing to judge
    if not text:
        raise TraceError(f"{doc.source}: the trace names no query; pass --query \"A[] ...\"")
    return parse_property(text, model)


def ends_undefined(doc: TraceDoc) -> bool:
    """Whether the trace's last step has signals only: the verifier's mark of a step at
    which the model is undefined (it has no post-state)."""
    if not doc.steps:
        return False
    last = doc.steps[-1]
    return not (last.locations or last.variables or last.clocks or last.rewards)


def is_hit(prop: Property, value: bool) -> bool:
    """Whether the body's value at a step is what the trace is meant to show."""
    return (not value) if prop.kind in ("A[]", "A<>") else bool(value)  # A<>: a lasso step without φ


def hit_meaning(kind: str) -> str:
    """What a trace of this query kind shows: a counterexample (``A[]``, ``A<>``, ``-->``) or a
    witness (``E<>``, ``E[]``; a bound's trace reaches its value)."""
    return "violation" if kind in ("A[]", "A<>", "-->") else "witness"


def values_close(a: Any, b: Any, rtol: float = REWARD_RTOL) -> bool:
    """Numbers equal up to ``rtol`` (relative, absolute near 0); others by ``==``."""
    if isinstance(a, bool) or isinstance(b, bool) or not _is_num(a) or not _is_num(b):
        return a == b
    fa, fb = _plain(a), _plain(b)
    return math.isclose(fa, fb, rel_tol=rtol, abs_tol=rtol)


def _is_num(v: Any) -> bool:
    try:
        float(v)
        return True
    except OverflowError:  # an exact number past float64 (see _plain)
        return True
    except (TypeError, ValueError):
        return False


def _plain(v: Any) -> Any:
    """JSON value of an interpreter value (Fractions as floats). An exact value past
    float64's largest (an int variable multiplied by 100 at every step of a 200-step
    trace, fuzz seed 14000673) is the infinity of its sign, as rounding it gives;
    replay.json writes it ``"inf"`` like the float run's own."""
    if isinstance(v, bool):
        return v
    if isinstance(v, (int, float)) or hasattr(v, "numerator"):
        try:
            return float(v)
        except OverflowError:
            return math.inf if v > 0 else -math.inf
    return v


class QueryUndefined(Exception):
    """The query's own expression is undefined on a step the model is defined on (its
    division by zero, ``sqrt`` of a negative number): SPEC 6's error in the property file."""


class _Execution:
    """One interpreter plus property judging (``prev`` refers to the step before)."""

    def __init__(self, model: Model, prop: Property, exact: bool):
        self.model, self.prop, self.exact = model, prop, exact
        self.interp = Interpreter(model, exact=exact)
        self._prev: dict | None = None

    def step(self, flat: dict) -> tuple[StepResult, bool]:
        r = self.interp.step(flat)
        try:
            value = bool(evaluate(self.model, self.prop.body, r, self._prev or r.signals,
                                  exact=self.exact))
        except UNDEFINED as e:
            raise QueryUndefined(str(e)) from e
        self._prev = r.signals
        return r, value

    def judge(self, r: StepResult, prev: dict | None) -> bool:
        return bool(evaluate(self.model, self.prop.body, r, prev or r.signals, exact=False))


def _state_json(r: StepResult, value: bool, prop: Property) -> dict:
    return {"locations": dict(r.locations),
            "variables": {k: _plain(v) for k, v in r.variables.items()},
            "clocks": {k: _plain(v) for k, v in r.clocks.items()},
            "rewards": {k: _plain(v) for k, v in r.rewards.items()},
            "property": value, "hit": is_hit(prop, value),
            "violations": list(r.violations)}


def _compare(label: str, recorded: dict, got: dict, numeric: bool) -> list[str]:
    out = []
    for key, want in recorded.items():
        if key.endswith("_exact") or key not in got:
            continue
        have = got[key]
        ok = values_close(want, have) if numeric else want == have
        if not ok:
            shown = _plain(want) if isinstance(want, Fraction) else want  # as the JSON number reads
            out.append(f"{label} {key}: trace {shown!r}, replay {have!r}")
    return out


def replay_trace(doc: TraceDoc, model: Model, query: str | None = None,
                 monitor: MonitorRunner | None = None, compare_float: bool = True) -> ReplayResult:
    """Re-execute ``doc`` step by step; see the module docstring.

    Args:
        doc: the checked trace.
        model: the model to replay on (the trace's, or a changed one to see a fix).
        query: the query to judge instead of the trace's own.
        monitor: a runner to reuse (its state is reset).
        compare_float: also say where the reals and float64 differ on the trace's
            float64 inputs (:func:`~movemo.replay.float_diff.float_diff`, in
            :attr:`ReplayResult.float_diff`); it costs one more exact run.
    """
    prop = resolve_property(model, doc, query)
    exact, flt = _Execution(model, prop, True), _Execution(model, prop, False)
    monitor = monitor or MonitorRunner(model)
    monitor.reset()
    steps, prev_float, inputs, error, exact_rewards = [], None, [], None, []
    query_error = False
    reals_hit = None  # the step float64 is undefined at, where the reals (defined there) show the hit
    for ts in doc.steps:
        flat = float_signals(ts, model)
        inputs.append(exact_signals(ts, model))
        try:
            re_, ve = exact.step(inputs[-1])
        except QueryUndefined as e:
            error, query_error = (ts.k, f"{_query_place(prop, doc)}: the query is undefined ({e}) at step {ts.k}"), True
            break
        except UNDEFINED as e:
            error = _located_error(model, doc, inputs, ts, e, "")
            break
        try:
            rf, vf = flt.step(flat)
        except QueryUndefined as e:
            why = f"the query is undefined ({e}) in float64 (defined over the reals)"
            error, query_error = (ts.k, f"{_query_place(prop, doc)}: {why} at step {ts.k}"), True
            reals_hit = ts.k if is_hit(prop, ve) else None
            break
        except UNDEFINED as e:  # float64 only: rounding made a divisor 0 (the reals are defined)
            error = _located_error(model, doc, inputs, ts, e, " in float64 (defined over the reals)")
            reals_hit = ts.k if is_hit(prop, ve) else None
            break
        try:
            mon_locs, mon_rewards = monitor.step(flat)
        except (FloatingPointError, *UNDEFINED) as e:  # the monitor refuses an inf/NaN reward
            error = (ts.k, _non_finite(model, doc, ts, rf, e))
            break
        exact_rewards.append(re_.rewards["reward"])
        mon_state = dataclasses.replace(rf, locations=mon_locs, rewards=mon_rewards)
        vm = flt.judge(mon_state, prev_float)
        prev_float = rf.signals
        steps.append(_step_replay(ts, flat, prop, re_, ve, rf, vf, mon_locs, mon_rewards, vm,
                                  monitor.compiled))
    result = _conclude(model, prop, doc, steps, monitor)
    if doc.exists is not None and error is None and len(inputs) == len(doc.steps):
        result = _with_exists(result, model, prop, doc, inputs)
    if compare_float:
        result = dataclasses.replace(result, float_diff=float_diff(model, [float_signals(ts, model)
                                                                           for ts in doc.steps]))
    if doc.loop_start is not None and error is None:
        return _with_lasso(result, model, prop, doc, inputs, steps, exact_rewards, monitor)
    if error is None:
        return result
    k, message = error
    text = f"the {'query' if query_error else 'model'} is undefined at step {k} of the trace: {message}"
    if steps and prop.text != NO_QUERY:
        text += f"; the query on steps 1..{k - 1}: {result.message}"
    if result.exact_hit is None and reals_hit is not None:
        # (fuzz seed 17000354: A[] false, violated at step 1 over the reals, where float64
        # rounds a constant so that the other branch of an ite divides by zero)
        text += f"; over the reals, defined there, the {hit_meaning(prop.kind)} holds at step {reals_hit}"
        result = dataclasses.replace(result, exact_hit=reals_hit)
    return dataclasses.replace(result, status=Status.MODEL_ERROR, model_error=message, error_step=k,
                               error_in="query" if query_error else "model",
                               message=text)


def _with_lasso(result: ReplayResult, model: Model, prop: Property, doc: TraceDoc, inputs: list[dict],
                steps: list[StepReplay], exact_rewards: list, monitor: MonitorRunner) -> ReplayResult:
    """``result`` with the lasso's loop checked (exactly), summed and repeated on the monitor."""
    from movemo.verify.liveness import check_lasso, check_lasso_inputs, lasso_rule

    k, n = _loop_start(doc), len(doc.steps)
    problem = check_lasso_inputs(model, prop, inputs, k)
    # the loop's reward repeats for ever only if the reward's automata loop too (a farming lasso)
    reward_problem = None if problem is not None else check_lasso(
        model, lasso_rule(model, prop, with_reward=True), inputs, k, lambda per_step, k: None, {})[0]
    loop_reward = sum(exact_rewards[k - 1:], Fraction(0))
    repeats = problem is None and reward_problem is None
    info = {"loop_start": k, "loop_length": n - k + 1, "closes": problem is None, "problem": problem,
            "checked_by": "exact reference semantics (movemo.verify.liveness.check_lasso)",
            "reward_loops": None if problem is not None else reward_problem is None,
            "loop_reward": _plain(loop_reward) if repeats else None,
            "loop_reward_exact": str(loop_reward) if repeats else None,
            "reward_problem": reward_problem,
            "monitor_rounds": 0, "monitor_repeats": None, "monitor_difference": None}
    if problem is None:
        cone = lasso_rule(model, prop, with_reward=reward_problem is None).cone.automata
        # where the reward need not repeat (a clock it reads keeps growing), the monitor's
        # rounds are compared on locations only
        rounds, diff = _monitor_rounds(model, doc, steps[k - 1:], cone, monitor, rewards=reward_problem is None)
        info.update(monitor_rounds=rounds, monitor_repeats=diff is None, monitor_difference=diff)
        paid = (f"sums to {_plain(loop_reward):.6g}" if repeats else
                f"but the reward does not repeat with it ({reward_problem})")
        msg = (f"{result.message}; the loop (steps {k}..{n}) closes (exact), {paid}, "
               f"and the monitor " + ("repeats it" if diff is None else f"does NOT repeat it ({diff})")
               + f" over {rounds} more round(s)")
        return dataclasses.replace(result, lasso=info, message=msg)
    msg = (f"the trace claims that steps {k}..{n} repeat for ever, but the exact replay says: {problem} "
           f"(the steps themselves: {result.message})")
    return dataclasses.replace(result, lasso=info, status=Status.LOOP_OPEN, message=msg)


def _monitor_rounds(model: Model, doc: TraceDoc, first: list[StepReplay], cone, monitor: MonitorRunner,
                    rewards: bool = True) -> tuple[int, str | None]:
    """Run the loop :data:`LOOP_ROUNDS` more times on the monitor (it is at the end of the
    trace); the first difference from the first round in the cone's locations or (with
    ``rewards``) rewards."""
    loop = doc.steps[_loop_start(doc) - 1:]
    for r in range(LOOP_ROUNDS):
        for ts, was in zip(loop, first):
            try:
                locs, paid = monitor.step(float_signals(ts, model))
            except (FloatingPointError, *UNDEFINED) as e:
                return r + 1, f"round {r + 2}, step {ts.k}: {e}"
            for a in sorted(cone):
                if locs[a] != was.monitor["locations"][a]:
                    return r + 1, (f"round {r + 2}, step {ts.k}: {a} in {locs[a]}, first round "
                                   f"{was.monitor['locations'][a]}")
                if rewards and not values_close(paid[a], was.monitor["rewards"][a]):
                    return r + 1, (f"round {r + 2}, step {ts.k}: {a}.reward {paid[a]!r}, first round "
                                   f"{was.monitor['rewards'][a]!r}")
    return LOOP_ROUNDS, None


def _loop_start(doc: TraceDoc) -> int:
    """The lasso's first repeated step (the callers replay lassos only)."""
    if doc.loop_start is None:
        raise ValueError(f"{doc.source}: not a lasso (no \"loop_start\")")
    return doc.loop_start


def unroll_lasso(doc: TraceDoc, model: Model, rounds: int | None = None) -> TraceDoc:
    """A finite trace: the lasso's prefix and ``rounds`` (default :func:`shown_rounds`) rounds of its loop, every step
    re-run through the exact semantics (so clocks and variables are the run's own), for
    the plot and the GIF. The trace's own records are not copied."""
    from movemo.replay.traces import MAX_STEPS  # (looked up here: tests lower it)
    from movemo.verify.witness import exact_interpreter, to_trace

    k = _loop_start(doc)
    length = len(doc.steps) - k + 1
    rounds = shown_rounds(length) if rounds is None else rounds
    rounds = max(1, min(rounds, (MAX_STEPS - (k - 1)) // length))  # a trace's step limit holds
    inputs = [exact_signals(ts, model) for ts in doc.steps]
    inputs += [sv for _ in range(rounds - 1) for sv in inputs[k - 1:]]
    it = exact_interpreter(model)
    trace = to_trace(model, doc.query, [it.step(sv) for sv in inputs])
    return as_trace_doc(trace.to_json(), model, f"{doc.source} (unrolled, {rounds} rounds)")


def _non_finite(model: Model, doc: TraceDoc, ts, rf: StepResult, e: Exception) -> str:
    """Where the float64 reward is infinite or NaN (an exp overflow): the location's reward."""
    for a in model.automata:
        v = rf.rewards.get(a.name)
        if v is not None and not math.isfinite(v):
            loc = a.location(rf.locations[a.name])
            return f"{loc.pos}: the reward of {a.name}.{loc.name} is {v} in float64 at step {ts.k} ({e})"
    return f"{doc.source}: steps[{ts.k - 1}]: {e} at step {ts.k}"


def _query_place(prop: Property, doc: TraceDoc) -> str:
    """The query's file position where it came from a property file, else the trace's query."""
    if prop.pos is not None and not prop.pos.file.startswith("<"):
        return str(prop.pos)
    return f"{doc.source}: query"


def _with_exists(result: ReplayResult, model: Model, prop: Property, doc: TraceDoc,
                 inputs: list[dict]) -> ReplayResult:
    """A trace whose last step stands for an irrational point (SPEC 5's ``"exists"``): the
    steps were replayed at the midpoint; the hit over the reals is the certificate's,
    checked here (:func:`movemo.verify.ivt.check`), not the midpoint's."""
    from movemo.verify import ivt

    ex_ = doc.exists
    assert ex_ is not None
    why = ivt.check(model, prop.body, prop.kind, inputs, ex_)
    if why is not None:
        refused = f"the trace's \"exists\" certificate is refused: {why}"
        return dataclasses.replace(result, notes=(*result.notes, refused))
    what = hit_meaning(prop.kind)
    f, m = result.float_hit, result.monitor_hit
    status = Status.REPRODUCED if f is not None and m is not None else Status.FLOAT_GAP
    msg = (f"the {what} holds over the reals at step {ex_.k} {ex_.text()}, not at the midpoint "
           f"the steps replay (float64 {'step ' + str(f) if f else 'never'}, monitor "
           f"{'step ' + str(m) if m else 'never'} at the midpoint)")
    note = (f"step {ex_.k} records the midpoint's values with {ex_.atom} taken as an equality: "
            "they may differ from the midpoint's own")
    return dataclasses.replace(result, exact_hit=ex_.k, status=status, message=msg, notes=(*result.notes, note))


def _located_error(model: Model, doc: TraceDoc, inputs: list[dict], ts, e: Exception,
                   how: str) -> tuple[int, str]:
    """``(k, "file:line:col: what at step k")``: the expression the model is undefined in.

    The verifier's locator (the same one ``movemo verify`` uses) finds the division,
    sqrt or exp whose argument is bad at this step; where it cannot (float64 only, or
    the solver gave up), the trace's place and the interpreter's message are given."""
    from movemo.verify.witness import locate_error

    pos = None
    if not how:
        try:
            pos, what = locate_error(model, inputs, ts.k)
        except Exception:  # noqa: BLE001  the locator is a courtesy: the error itself is certain
            pos = None
    if pos is None:
        return ts.k, f"{doc.source}: steps[{ts.k - 1}]: {e}{how} at step {ts.k}"
    return ts.k, f"{pos}: {what}{how} at step {ts.k}"


def _step_replay(ts, flat, prop, re_, ve, rf, vf, mon_locs, mon_rewards, vm, compiled
                 ) -> StepReplay:
    exact_json, float_json = _state_json(re_, ve, prop), _state_json(rf, vf, prop)
    monitor_json = {"locations": mon_locs, "rewards": mon_rewards, "property": vm,
                    "hit": is_hit(prop, vm)}
    trace_json = {part: section_json(ts, part) for part in ("locations", "variables", "clocks", "rewards")}
    dis = []
    dis += _compare("exact location", ts.locations, re_.locations, numeric=False)
    dis += _compare("exact variable", ts.variables, exact_json["variables"], numeric=True)
    dis += _compare("exact reward", ts.rewards, exact_json["rewards"], numeric=True)
    dis += _compare("monitor location", ts.locations, mon_locs, numeric=False)
    dis += _compare("monitor reward", ts.rewards, mon_rewards, numeric=True)
    # In the same locations the two reference semantics differ only by rounding;
    # more is a bug in one of them. (Different locations, a signal on a guard's
    # edge, are the real-vs-float gap, reported with the status.)
    loc_diff = [f"exact vs float64 location {a}: {re_.locations[a]} vs {l}"
                for a, l in rf.locations.items() if re_.locations.get(a) != l]
    dis += loc_diff
    if not loc_diff:
        dis += [f"exact vs float64 reward {k}: {exact_json['rewards'][k]!r} vs {v!r}"
                for k, v in float_json["rewards"].items()
                if not values_close(exact_json["rewards"].get(k), v, EXACT_FLOAT_RTOL)]
    if compiled:
        # The monitor's contract is bit-for-bit agreement with the float64 semantics.
        dis += [f"monitor vs float64 {k}: {mon_rewards.get(k)!r} != {v!r}"
                for k, v in float_json["rewards"].items() if mon_rewards.get(k) != v]
        dis += [f"monitor vs float64 location {a}: {mon_locs.get(a)} != {l}"
                for a, l in rf.locations.items() if mon_locs.get(a) != l]
    return StepReplay(ts.k, flat, trace_json, exact_json, float_json, monitor_json, tuple(dis))


def _first_hit(steps: list[StepReplay], which: str) -> int | None:
    return next((s.k for s in steps if getattr(s, which)["hit"]), None)


def _conclude(model: Model, prop: Property, doc: TraceDoc, steps: list[StepReplay],
              monitor: MonitorRunner) -> ReplayResult:
    e, f, m = (_first_hit(steps, w) for w in ("exact", "float64", "monitor"))
    what = hit_meaning(prop.kind)
    if prop.text == NO_QUERY and not doc.query and ends_undefined(doc):
        what = "model error"
    if e is not None and f is not None and m is not None:
        status = Status.REPRODUCED
        msg = f"the {what} reproduces: reals at step {e}, float64 at step {f}, monitor at step {m}"
    elif e is not None:
        status = Status.FLOAT_GAP
        msg = (f"the {what} holds over the reals (step {e}) but NOT in float64"
               f" ({'float64 step ' + str(f) if f else 'float64 never'},"
               f" {'monitor step ' + str(m) if m else 'monitor never'}): the trace lies within"
               " the real-vs-float gap (docs/replay.md), so the monitor would not show it")
    elif f is not None:
        status = Status.FLOAT_ONLY
        msg = (f"the {what} shows in float64 (step {f}) but not in the exact reference"
               " semantics: a rounding effect the real-number proof cannot see, or, where"
               " an 'exact vs float64 reward' disagreement is listed, a bug in one of"
               " the two semantics")
    else:
        status = Status.NOT_REPRODUCED
        msg = (f"the model error of this trace does not occur on model {model.name}: every step is "
               "defined" if what == "model error" else
               f"the {what} does not reproduce on model {model.name}: the query holds on"
               " every step of this trace" if prop.kind == "A[]" else
               f"the {what} does not reproduce on model {model.name}: no step satisfies it")
    notes = []
    if not monitor.compiled:
        notes.append(f"monitor column: {monitor.kind}")
    if doc.model and doc.model != model.name:
        notes.append(f"trace was recorded on model {doc.model!r}, replayed on {model.name!r}")
    if prop.kind in ("A<>", "E[]", "-->") and doc.loop_start is None:
        notes.append(f"a finite trace is no evidence for {prop.kind} (its evidence is a lasso, with "
                     "\"loop_start\"); its steps are judged one by one")
    return ReplayResult(model.name, prop.text, prop.kind, tuple(steps), e, f, m, status, msg,
                        monitor.kind, float(model.dt), tuple(notes))


def slug(text: str, limit: int = 40) -> str:
    """A file-name friendly form of a query (``A[] x > 1`` -> ``A-x-1``)."""
    s = re.sub(r"[^A-Za-z0-9]+", "-", text).strip("-")
    return (s[:limit].rstrip("-") or "query")
