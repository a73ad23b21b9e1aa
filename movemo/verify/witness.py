"""From a Z3 model to a trace a person can read, checked by the reference semantics.

1. The solver's inputs (only the cone's signals) are completed with plain values for
   the other signals (kept inside their ranges and ``assume``).
2. The whole sequence is replayed through ``Interpreter(model, exact=True)``: the
   trace's locations, variables, clocks and rewards are the *replay's*, so what is
   shown is what the model does. If the replay does not show the violation (or the
   witness) the answer is not believed: over-approximated terms make it
   ``unknown (spurious counterexample)``; otherwise it is a verifier bug
   (:class:`InternalError`). A replay that stops where the model is undefined (a
   division by zero on a legal input) is SPEC 6's model error, with the run that
   reaches it (:func:`error_trace`, located by :func:`locate_error`).
3. Nicening: inputs are greedily rounded to small, round numbers while the replay
   still shows the violation (Optimize returned unknown on nonlinear cases; NOTES).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import z3

from movemo.lang.model import Model
from movemo.semantics import Interpreter, StepResult
from movemo.trace import trace_of
from movemo.verify.results import Trace, TraceStep

__all__ = ["Replay", "replay", "complete_inputs", "nicen", "to_trace", "goal_met", "first_error",
           "locate_error", "error_trace", "step_or_error", "shorten", "env_violations", "query_error",
           "locate_query_error", "query_error_trace"]


def exact_interpreter(model: Model) -> Interpreter:
    """The reference semantics in exact mode (rationals; mpmath for cos, sin, ...)."""
    return Interpreter(model, exact=True)


def goal_met(model: Model, body, kind: str, results: list[StepResult], it: Interpreter) -> bool:
    """A[]: the body is false at the last step; E<>: true at the last step."""
    v = bool(it.evaluate(body))
    return (not v) if kind == "A[]" else v


@dataclass
class Replay:
    ok: bool                  # the trace shows what it should
    steps: list[StepResult]
    reason: str = ""
    error_step: int | None = None  # the model is undefined here (division by zero, sqrt of a negative)
    env_step: int | None = None    # the inputs break the environment here (a range, an assumption)
    undecided: bool = False        # a comparison the 60-digit cos, sin, ... cannot decide over the reals


# what the reference semantics raises where the model is undefined (SPEC 3: a model error)
UNDEFINED = (ZeroDivisionError, ValueError)


def env_violations(r: StepResult) -> list[str]:
    """What of the step's input the environment may not deliver (ranges, ``assume``)."""
    return [v for v in r.violations if v.startswith(("signal ", "assumption"))]


def _environment_ok(it: Interpreter) -> bool:
    """After a step raised: were its signals a legal input (ranges and ``assume``)?

    Only then is the failure the model's: the environment may deliver those values.
    An assumption that is itself undefined there counts as the model's error too.
    """
    try:
        return not it._check_environment(it._signals_now)
    except UNDEFINED:
        return True


def step_or_error(it: Interpreter, sv: dict) -> tuple[StepResult | None, str | None]:
    """One exact step: ``(result, None)``, or ``(None, why)`` where the model is undefined
    on a legal input, or ``(None, "")`` where the step raised on an illegal one."""
    try:
        return it.step(sv), None
    except UNDEFINED as e:
        return None, (str(e) if _environment_ok(it) else "")


def replay(model: Model, body, kind: str, inputs: list[dict]) -> Replay:
    """Run ``inputs`` through the exact reference semantics; cut at the first goal step.

    Values computed through ``cos sin tanh sqrt exp`` carry their error bound
    (:mod:`movemo.balls`): a comparison the 60-digit evaluation cannot decide over the
    reals ends the replay with ``undecided`` (the trace shows nothing over the reals).

    A step where the model is undefined (a model error, not a spurious trace) is
    reported in ``error_step``.
    """
    from movemo.balls import CheckedExactOps, Undecided, centers

    it = Interpreter(model, exact=True, ops=CheckedExactOps)
    out: list[StepResult] = []
    for n, sv in enumerate(inputs, 1):
        try:
            r, why = step_or_error(it, sv)
        except Undecided as e:
            return Replay(False, out, f"step {n}: not decided over the reals ({e})", undecided=True)
        if r is None:
            if why:
                return Replay(False, out, f"step {n}: {why}", error_step=n)
            return Replay(False, out, f"step {n}: the signals are outside the environment", env_step=n)
        # the record keeps the 60-digit values (the same as the unchecked replay's)
        plain = centers(r.variables), centers(r.clocks), centers(r.rewards)
        if any(a is not b for a, b in zip(plain, (r.variables, r.clocks, r.rewards))):  # (no == on balls)
            r = dataclasses.replace(r, variables=plain[0], clocks=plain[1], rewards=plain[2])
        out.append(r)
        env = env_violations(r)
        if env:
            return Replay(False, out, f"step {n}: {env[0]}", env_step=n)
        try:
            met = goal_met(model, body, kind, out, it)
        except UNDEFINED as e:
            return Replay(False, out, f"step {n}: the property is undefined ({e})")
        except Undecided as e:
            return Replay(False, out, f"step {n}: the property is not decided over the reals ({e})", undecided=True)
        if met:
            return Replay(True, out)
    return Replay(False, out, "the property is not " + ("violated" if kind == "A[]" else "met") + " in the replay")


def first_error(model: Model, inputs: list[dict]) -> int | None:
    """The first step at which the model is undefined on these (legal) inputs, if any."""
    it = exact_interpreter(model)
    for n, sv in enumerate(inputs, 1):
        r, why = step_or_error(it, sv)
        if r is None:
            return n if why else None
        if env_violations(r):
            return None
    return None


def locate_error(model: Model, inputs: list[dict], n: int, timeout: float = 2.0) -> tuple[Any, str]:
    """Where the model is undefined at step ``n`` of ``inputs``: ``(pos, what)``.

    The encoder records every division, sqrt and exp with its position and the
    condition under which the reference semantics evaluates it at a bad argument;
    with the inputs fixed, the first such condition that holds is the culprit.
    """
    from movemo.verify.encode import Encoder

    enc = Encoder(model, tag="locate", implied=False)  # the error may be in an assumption: it need not hold
    u = enc.unroll(n)
    s = z3.Solver()
    s.set("timeout", max(1, int(timeout * 1000)))
    s.add(u.constraints)
    s.add(enc.fix_inputs(u, inputs[:n]))
    for st in u.steps[:-1]:
        s.add([z3.Not(d.condition) for d in st.divisions if d.undefined])
    for d in u.steps[-1].divisions:
        if d.undefined and s.check(d.condition) == z3.sat:
            return d.pos, d.what
    # exact exp of an argument too large to hold is refused too (it overflowed float64 long before)
    for d in u.steps[-1].divisions:
        if d.kind == "exp" and s.check(d.condition) == z3.sat:
            return d.pos, d.what
    return None, "division by zero or sqrt of a negative number"


def error_trace(model: Model, query: str, inputs: list[dict], n: int) -> Trace:
    """The steps before the undefined step ``n``, and step ``n`` with its signals only
    (the model has no post-state there)."""
    it = exact_interpreter(model)
    steps = [it.step(sv) for sv in inputs[:n - 1]]
    trace = to_trace(model, query, steps)
    flat = it.normalize_signals(inputs[n - 1])
    last = TraceStep(n, {k: Fraction(v) for k, v in flat.items()}, {}, {}, {}, {})
    return Trace(trace.model, trace.query, trace.steps + (last,))


def query_error(model: Model, body, inputs: list[dict]) -> int | None:
    """The first step of these (legal) inputs at which the model is defined but the
    query's own expression ``body`` is not (``sqrt(x)`` of a negative signal, a division by
    a reward that is 0): SPEC 6's error in the property file."""
    it = exact_interpreter(model)
    for n, sv in enumerate(inputs, 1):
        r, _ = step_or_error(it, sv)
        if r is None or env_violations(r):
            return None
        try:
            it.evaluate(body)
        except UNDEFINED:
            return n
    return None


def locate_query_error(model: Model, body, inputs: list[dict], n: int, timeout: float = 2.0) -> tuple[Any, str]:
    """Where the query ``body`` is undefined at step ``n`` of ``inputs``: ``(pos, what)``
    (as :func:`locate_error`, with the query's operations in place of the model's)."""
    from movemo.verify.encode import Encoder

    enc = Encoder(model, tag="locate")
    u = enc.unroll(n)
    st = u.steps[-1]
    before = len(st.divisions)
    enc.holds(body, st)
    s = z3.Solver()
    s.set("timeout", max(1, int(timeout * 1000)))
    s.add(u.constraints)
    s.add(enc.take_side_facts())
    s.add(enc.fix_inputs(u, inputs[:n]))
    for d in st.divisions[before:]:
        if d.undefined and s.check(d.condition) == z3.sat:
            return d.pos, d.what
    return None, "division by zero or sqrt of a negative number in the property"


def query_error_trace(model: Model, query: str, inputs: list[dict], n: int) -> Trace:
    """The ``n`` steps of a run whose last post-state the query cannot be evaluated on
    (every step is defined: the model has its post-state there)."""
    it = exact_interpreter(model)
    return to_trace(model, query, [it.step(sv) for sv in inputs[:n]])


def _default(lo: Fraction, hi: Fraction, typical: Fraction | None = None) -> Fraction:
    if typical is not None:
        return typical
    if lo <= 0 <= hi:
        return Fraction(0)
    return lo if abs(lo) <= abs(hi) else hi


def complete_inputs(model: Model, found: list[dict[str, Fraction]]) -> list[dict[str, Fraction]]:
    """Flat inputs for every signal element: found values, plain values for the others.

    If the plain values break an assumption, Z3 picks values meeting the environment
    with the found ones fixed.
    """
    full = [{el.key: st.get(el.key, _default(el.lo, el.hi, el.typical)) for el in model.signal_elements}
            for st in found]
    done = _complete_environment(model, found, full)
    if first_error(model, done) is not None:
        return _complete_defined(model, found) or done
    return done


def _complete_environment(model: Model, found: list[dict[str, Fraction]], full: list[dict],
                          timeout: float = 2.0) -> list[dict]:
    """``full`` if it meets the environment, else values from Z3 that do (found ones fixed)."""
    it = exact_interpreter(model)
    ok = True
    for sv in full:
        r, why = step_or_error(it, sv)
        if r is None:
            ok = why != ""  # undefined on a legal input: the environment is not the problem
            break
        if env_violations(r):
            ok = False
            break
    if ok:
        return full
    from movemo.verify.encode import Encoder, q, value_of

    enc = Encoder(model, tag="complete")
    s = z3.Solver()
    s.set("timeout", max(1, int(timeout * 1000)))
    syms: list = []
    for k, st in enumerate(found, 1):
        sig = enc.inputs(k)
        prev = sig if k == 1 else syms[-1]
        s.add(enc.environment(sig, prev))
        for key, v in st.items():
            s.add(sig[key] == q(v))
        syms.append(sig)
    if s.check() != z3.sat:
        return full
    m = s.model()
    return [{key: value_of(m.eval(t, model_completion=True)) for key, t in sig.items()} for sig in syms]


def _complete_defined(model: Model, found: list[dict[str, Fraction]], timeout: float = 2.0):
    """Inputs extending ``found`` on which the WHOLE model is defined at every step.

    Needed when the plain values make an automaton outside the query's cone divide by
    zero (``1 / y`` with ``y = 0``): Z3 picks the other signals with the model encoded
    and every division kept away from zero. None if it finds none in time.
    """
    from movemo.verify.encode import Encoder, q, value_of

    enc = Encoder(model, tag="complete")
    u = enc.unroll(len(found))
    s = z3.Solver()
    s.set("timeout", max(1, int(timeout * 1000)))
    s.add(u.constraints)
    s.add(u.environment)
    for st, vals in zip(u.steps, found):
        s.add([z3.Not(d.condition) for d in st.divisions if d.undefined])
        s.add([st.sig[key] == q(v) for key, v in vals.items()])
    if s.check() != z3.sat:
        return None
    m = s.model()
    return [{key: value_of(m.eval(t, model_completion=True)) for key, t in st.sig.items()} for st in u.steps]


def _round_candidates(v: Fraction, lo: Fraction, hi: Fraction, typical: Fraction | None = None) -> list[Fraction]:
    out = [] if typical is None else [typical]
    if lo <= 0 <= hi and 0 not in out:
        out.append(Fraction(0))
    for digits in range(7):
        scale = Fraction(10) ** digits
        r = Fraction(round(v * scale)) / scale
        for c in (r, r + 1 / scale, r - 1 / scale):
            if lo <= c <= hi and c not in out:
                out.append(c)
    return out


def _suffix_ok(model: Model, body, kind: str, it: Interpreter, state, inputs: list[dict], n: int) -> bool:
    """From ``state`` (before step n+1), steps n.. of ``inputs`` meet the goal at the last one only."""
    from movemo.balls import Undecided

    it.set_state(state)
    last = len(inputs) - 1
    try:
        for i in range(n, len(inputs)):
            r, _ = step_or_error(it, inputs[i])
            if r is None or env_violations(r):
                return False
            try:
                if goal_met(model, body, kind, [], it):
                    return i == last
            except UNDEFINED:
                return False
    except Undecided:  # not shown over the reals (see replay): not a nicer trace
        return False
    return False


def nicen(model: Model, body, kind: str, inputs: list[dict], keys: set[str], budget: float = 0.25) -> list[dict]:
    """Greedy rounding of ``keys`` at every step while the replay keeps the goal.

    Step by step, from a snapshot of the state before the step: a trial re-runs only
    the suffix of the trace. Trials are judged as :func:`replay` judges (comparisons
    decided over the reals): a rounded input that meets the goal only at 60 digits is
    not taken (fuzz seed 7000215: ``A0.reward >= v`` with ``v`` the 60-digit value
    of the reward at the rounded input).
    """
    from movemo.balls import CheckedExactOps, Undecided

    t_end = time.monotonic() + budget
    inputs = [dict(x) for x in inputs]
    bounds = {el.key: (el.lo, el.hi, el.typical) for el in model.signal_elements}
    it = Interpreter(model, exact=True, ops=CheckedExactOps)
    state = it.state()
    for n in range(len(inputs)):
        for key in sorted(keys):
            v = inputs[n][key]
            if v.denominator == 1 and abs(v) < 1000 and bounds[key][2] in (None, v):
                continue
            for c in _round_candidates(v, *bounds[key]):
                if time.monotonic() > t_end:
                    return inputs
                if c == v:
                    break
                trial = dict(inputs[n])
                trial[key] = c
                candidate = inputs[:n] + [trial] + inputs[n + 1:]
                if _suffix_ok(model, body, kind, it, state, candidate, n):
                    inputs = candidate
                    break
        it.set_state(state)
        try:
            if step_or_error(it, inputs[n])[0] is None:
                return inputs  # cannot happen for a replayed trace; never crash over cosmetics
        except Undecided:
            return inputs
        state = it.state()
    return inputs


def shorten(model: Model, body, kind: str, inputs: list[dict], budget: float = 0.25) -> list[dict]:
    """Drop steps while the replay still meets the goal (a simulated run is long: it
    waits and wanders). Chunks first, halving down to single steps, within ``budget``."""
    t_end = time.monotonic() + budget
    size = max(1, len(inputs) // 2)
    while True:
        i = 0
        while i < len(inputs) and len(inputs) > 1:
            if time.monotonic() > t_end:
                return inputs
            trial = inputs[:i] + inputs[i + size:]
            r = replay(model, body, kind, trial) if trial else None
            if r is not None and r.ok:
                inputs = trial[:len(r.steps)]
            else:
                i += size
        if size == 1:
            return inputs
        size = max(1, size // 2)


def repair(model: Model, body, kind: str, inputs: list[dict], keys: set[str]) -> list[dict] | None:
    """Try to turn a spurious solver trace into a real one by rounding its inputs.

    The solver's values sit where the over-approximation is loose; round values (e.g.
    an angle of 0) are often where the real functions agree with it.
    """
    bounds = {el.key: (el.lo, el.hi) for el in model.signal_elements}
    for digits in range(7):
        scale = Fraction(10) ** digits
        trial = [dict(x) for x in inputs]
        for st in trial:
            for key in keys:
                lo, hi = bounds[key]
                st[key] = min(max(Fraction(round(st[key] * scale)) / scale, lo), hi)
        if replay(model, body, kind, trial).ok:
            return trial
    # solvers return models on the boundary of the violation; the real functions may
    # put it a hair on the other side: nudge one input at a time into the interior
    for rel in (Fraction(1, 10 ** 9), Fraction(1, 10 ** 6), Fraction(1, 10 ** 4), Fraction(1, 10 ** 3),
                Fraction(1, 100)):
        for n in range(len(inputs)):
            for key in sorted(keys):
                lo, hi = bounds[key]
                for sign in (1, -1):
                    c = inputs[n][key] + sign * rel * (hi - lo)
                    if not lo <= c <= hi:
                        continue
                    trial = [dict(x) for x in inputs]
                    trial[n][key] = c
                    if replay(model, body, kind, trial).ok:
                        return trial
    for n in range(len(inputs)):
        for key in sorted(keys):
            lo, hi = bounds[key]
            for c in [lo, hi] + _round_candidates(inputs[n][key], lo, hi)[:6]:
                trial = [dict(x) for x in inputs]
                trial[n][key] = c
                if replay(model, body, kind, trial).ok:
                    return trial
    return None


def to_trace(model: Model, query: str, steps: list[StepResult]) -> Trace:
    """The replayed steps as a SPEC-5 trace (exact values; :func:`movemo.trace.trace_of`)."""
    return trace_of(model, query, steps)
