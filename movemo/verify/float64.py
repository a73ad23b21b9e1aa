"""Confirming a float64 candidate: the float reference semantics on float64 inputs.

The float64 encoding (:class:`movemo.verify.encode.Encoder` with ``float64=True``) is
an over-approximation of the monitor: its proofs hold for the monitor, but a model of
it (a candidate counterexample or witness) may use a rounding the monitor does not
make, or signal values that are not float64 numbers. A candidate is therefore only
believed once the float reference semantics (:class:`movemo.semantics.Interpreter`,
float mode, which the compiled monitor matches bit for bit) shows it on float64
inputs:

1. every signal value becomes its nearest float64 (clamped to the monitor's range
   check ``[float(lo), float(hi)]``); replayed: the goal met there is a trace;
2. else a ``nextafter`` search: each signal of each step in turn (the last step
   first) is moved by 1, 2, 3, 4, 8, ... ulps (:data:`ULP_STEPS`) to either side,
   alone, and replayed from the state before that step, until the goal is met or the
   budget is spent.

An unconfirmed candidate is never a verdict: the query answers ``unknown (rounding:
...)`` with the width of the band it could not resolve (:func:`band_text`).
"""

from __future__ import annotations

import math
import struct
import time
from fractions import Fraction
from typing import Any

from movemo.lang import expr as ex
from movemo.lang.expr import At, AutoReward, Binary, BoolLit, Call, Clock, ExprWalker, Ite, Num, Pow, Signal, Unary, Var
from movemo.lang.model import Model
from movemo.semantics import Interpreter, StepResult
from movemo.verify.witness import UNDEFINED, Replay, env_violations, goal_met

__all__ = ["nearest_inputs", "replay_float", "confirm", "ULP_STEPS", "step_ulps", "band_text", "reward_bounds"]

#: how far (in ulps, to either side) the search moves one signal value
ULP_STEPS = (1, 2, 3, 4, 8, 16, 64, 256, 4096, 1 << 20)
CONFIRM_BUDGET = 0.5  # [s] default time for the nextafter search of one candidate


def _ordinal(x: float) -> int:
    """The position of ``x`` among the float64 numbers (0.0 and -0.0 are both 0)."""
    b = struct.unpack("<q", struct.pack("<d", x))[0]
    return b if b >= 0 else -(b & 0x7FFF_FFFF_FFFF_FFFF)


def _from_ordinal(n: int) -> float:
    bits = n if n >= 0 else (-n) | (1 << 63)
    return float(struct.unpack("<d", struct.pack("<Q", bits & 0xFFFF_FFFF_FFFF_FFFF))[0])


def step_ulps(x: float, k: int) -> float:
    """``x`` moved by ``k`` float64 numbers (``nextafter`` applied ``|k|`` times)."""
    return _from_ordinal(_ordinal(x) + k)


def _ranges(model: Model) -> dict[str, tuple[float, float]]:
    return {el.key: (float(el.lo), float(el.hi)) for el in model.signal_elements}


def _nearest(v: Any, lo: float, hi: float) -> float:
    try:
        f = float(v)
    except OverflowError:
        f = math.inf if v > 0 else -math.inf
    return min(max(f, lo), hi)


def nearest_inputs(model: Model, inputs: list[dict]) -> list[dict[str, float]]:
    """The nearest float64 value of every (flat) signal value, within the float range."""
    rng = _ranges(model)
    return [{k: _nearest(v, *rng[k]) if k in rng else float(v) for k, v in sv.items()} for sv in inputs]


def _run(it: Interpreter, model: Model, body, kind: str, inputs: list[dict], start: int,
         out: list[StepResult]) -> Replay:
    """Steps ``start..`` of ``inputs`` on ``it`` (float mode), cut at the first goal step."""
    for n in range(start, len(inputs)):
        try:
            r = it.step(inputs[n])
        except UNDEFINED as e:
            return Replay(False, out, f"step {n + 1}: {e}", error_step=n + 1)
        out.append(r)
        env = env_violations(r)
        if env:
            return Replay(False, out, f"step {n + 1}: {env[0]}", env_step=n + 1)
        try:
            if goal_met(model, body, kind, out, it):
                return Replay(True, out)
        except UNDEFINED as e:
            return Replay(False, out, f"step {n + 1}: the property is undefined ({e})")
        except OverflowError as e:
            return Replay(False, out, f"step {n + 1}: {e}")
    return Replay(False, out, "the property is not " + ("violated" if kind == "A[]" else "met")
                  + " in the float64 replay")


def replay_float(model: Model, body, kind: str, inputs: list[dict]) -> Replay:
    """Run float64 ``inputs`` through the float reference semantics (the monitor's)."""
    return _run(Interpreter(model), model, body, kind, inputs, 0, [])


def confirm(model: Model, body, kind: str, inputs: list[dict], keys: set[str] | None = None,
            budget: float = CONFIRM_BUDGET) -> tuple[list[dict[str, float]] | None, Replay]:
    """Float64 inputs near ``inputs`` (exact values) on which the monitor meets the goal
    (``A[]``: the body false; ``E<>``: true) at the last step, or None; with the replay
    of the inputs found (or of the nearest floats)."""
    base = nearest_inputs(model, inputs)
    r = replay_float(model, body, kind, base)
    if r.ok:
        return base[:len(r.steps)], r
    t_end = time.monotonic() + budget
    rng = _ranges(model)
    it = Interpreter(model)
    states = []  # the state before each step of the base run (as far as it goes)
    for sv in base:
        states.append(it.state())
        try:
            it.step(sv)
        except UNDEFINED:
            break
    todo = [k for k in (sorted(keys) if keys is not None else sorted(rng)) if k in rng]
    for n in reversed(range(len(states))):
        for key in todo:
            for k in ULP_STEPS:
                for sign in (-1, 1):
                    if time.monotonic() > t_end:
                        return None, r
                    lo, hi = rng[key]
                    x = step_ulps(base[n][key], sign * k)
                    if not lo <= x <= hi or math.isnan(x):
                        continue
                    trial = [dict(sv) for sv in base]
                    trial[n][key] = x
                    it.set_state(states[n])
                    got = _run(it, model, body, kind, trial, n, [])
                    if got.ok:
                        full = replay_float(model, body, kind, trial)
                        if full.ok:  # (the prefix was replayed before: the same steps)
                            return trial[:len(full.steps)], full
    return None, r


def band_text(model: Model, body) -> str:
    """The float64 band the property's comparisons may be decided in differently: the
    width :func:`movemo.verify.float_error.comparison_band` bounds from the signal ranges
    (``unbounded`` where a state value or an unbounded error is involved)."""
    from movemo.verify.float_error import Bound, comparison_band

    ranges = {el.key: Bound(Fraction(float(el.lo)), Fraction(float(el.hi)), Fraction(0))
              for el in model.signal_elements}
    band = comparison_band(body, ranges)
    if band is None:
        return "a comparison within its rounding band"
    if band == 0:
        return "a guard or reward within its rounding band"
    return f"a comparison within {float(band):.3g} of its boundary"


# -- per-location reward bounds in float64 ---------------------------------------------------
Interval = tuple[Fraction, Fraction]


def _fl(v: Fraction) -> Fraction:
    return Fraction(float(v))


class _FloatIntervals(ExprWalker):
    """Interval arithmetic of the float64 evaluation: each operation's exact result on
    operands in their intervals lies in the exact result interval, and rounding to nearest
    is monotone, so the float64 result lies in that interval's ends rounded to float64.
    None: unbounded (or not a number)."""

    def __init__(self, signals: dict[str, Interval], names: dict[str, Interval]):
        self.signals, self.names = signals, names

    def walk_Num(self, n: Num):
        try:
            v = _fl(n.value)
        except OverflowError:
            return None
        return (v, v)

    def walk_BoolLit(self, n: BoolLit):
        return None

    def walk_Signal(self, n: Signal):
        return self.signals.get(n.key)

    def walk_Var(self, n: Var):
        return self.names.get(n.name)

    def walk_Clock(self, n: Clock):
        return self.names.get(n.name)

    def walk_At(self, n: At):
        return None

    def walk_AutoReward(self, n: AutoReward):
        return None

    def walk_TotalReward(self, n: ex.TotalReward):
        return None

    def walk_Unary(self, n: Unary):
        a = self.walk(n.arg)
        return None if a is None or n.op == "!" else (-a[1], -a[0])

    @staticmethod
    def _round(vals: list[Fraction]) -> Interval | None:
        try:
            return (_fl(min(vals)), _fl(max(vals)))
        except OverflowError:
            return None

    def walk_Binary(self, n: Binary):
        if n.op not in ("+", "-", "*", "/"):
            return None
        a, b = self.walk(n.left), self.walk(n.right)
        if a is None or b is None:
            return None
        if n.op == "+":
            return self._round([a[0] + b[0], a[1] + b[1]])
        if n.op == "-":
            return self._round([a[0] - b[1], a[1] - b[0]])
        if n.op == "*":
            return self._round([x * y for x in a for y in b])
        if b[0] <= 0 <= b[1]:
            return None
        return self._round([x / y for x in a for y in b])

    def walk_Pow(self, n: Pow):
        if n.exponent == 0:
            return (Fraction(1), Fraction(1))
        x = self.walk(n.base)
        acc = x
        for _ in range(n.exponent - 1):
            if acc is None or x is None:
                return None
            acc = self._round([p * r for p in acc for r in x])
        return acc

    def walk_Ite(self, n: Ite):
        t, o = self.walk(n.then), self.walk(n.other)
        return None if t is None or o is None else (min(t[0], o[0]), max(t[1], o[1]))

    def walk_Call(self, n: Call):
        args = [self.walk(a) for a in n.args]
        if any(a is None for a in args):
            return (Fraction(-1), Fraction(1)) if n.fn in ("cos", "sin", "tanh") else None
        ivs = [a for a in args if a is not None]
        if n.fn == "abs":
            lo, hi = ivs[0]
            return (Fraction(0) if lo <= 0 <= hi else min(abs(lo), abs(hi)), max(abs(lo), abs(hi)))
        if n.fn == "min":
            return (min(ivs[0][0], ivs[1][0]), min(ivs[0][1], ivs[1][1]))
        if n.fn == "max":
            return (max(ivs[0][0], ivs[1][0]), max(ivs[0][1], ivs[1][1]))
        if n.fn in ("cos", "sin", "tanh"):  # libm keeps them in [-1, 1] (see the encoder)
            return (Fraction(-1), Fraction(1))
        return None  # exp, sqrt: not needed for the reward bounds


def reward_bounds(model: Model, lemmas) -> dict[tuple[str, int], Interval]:
    """``(automaton, location index) -> [lo, hi]``: where the automaton is in that location
    after a step, its float64 reward lies in ``[lo, hi]``.

    The float64 interval arithmetic of :class:`_FloatIntervals` over the location's
    reward, on the box the float64 lemmas imply there (signals from the ``locfact``
    lemmas, whose comparisons are with float64 constants, so the box ends are taken as
    float64 values; variables and clocks from the range lemmas). Valid at every step
    from a lemma state (the lemmas are jointly inductive), hence at every reachable step.
    """
    from movemo.verify.compose import _location_boxes

    if getattr(lemmas, "semantics", "reals") != "float64":
        return {}
    declared = {el.key: (_fl(el.lo), _fl(el.hi)) for el in model.signal_elements}
    names = [a.name for a in model.automata]
    boxes = _location_boxes(model, lemmas, names)
    out: dict[tuple[str, int], Interval] = {}
    for a in model.automata:
        for i, loc in enumerate(a.locations):
            box = boxes.get((a.name, loc.name))
            if box is None or loc.reward is None:
                continue
            sig = dict(declared)
            for key, (lo, hi) in box.signals.items():
                old = sig.get(key)
                if old is None:
                    continue
                sig[key] = (old[0] if lo is None else max(old[0], _fl(lo)),
                            old[1] if hi is None else min(old[1], _fl(hi)))
            nam = {k: (_fl(lo), _fl(hi)) for k, (lo, hi) in box.names.items() if lo is not None and hi is not None}
            if any(lo > hi for lo, hi in sig.values()):
                continue  # the lemmas exclude the location
            iv = _FloatIntervals(sig, nam).walk(loc.reward)
            if iv is not None:
                out[(a.name, i)] = iv
    return out
