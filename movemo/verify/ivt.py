"""Witnesses at irrational points, certified by the intermediate value theorem.

A solver's candidate for ``A[] reward != 0.5`` with ``reward = sin(x)`` sits at
``x = asin(0.5)``: irrational, so no trace of rationals replays it, yet the violation
is certain. This module certifies such a run without naming the point (SPEC 5's
``"exists"``): at the last step K, one scalar signal ``s`` ranges over ``[lo, hi]``
(rationals), the other inputs fixed, and one equality atom ``E`` (``a == b`` or
``a != b`` of the model or property text) is taken as ``a == b``. The certificate holds when

(a) the exact semantics run on the *segment* (``s`` a :class:`movemo.balls.Ball` that
    encloses every point of ``[lo, hi]``) decides every other comparison, every divisor,
    every ``sqrt`` argument, the ranges and ``assume`` the same way for every point;
(b) with ``E`` true the goal (``!body`` for A[], ``body`` for E<>) holds on the segment,
    and steps 1..K-1 do not meet it (as a replay requires);
(c) ``a - b`` at ``s = lo`` and at ``s = hi`` has decided, opposite signs.

Every operation between two decisions is continuous where the segment decides its
domain (+ - * and integer powers, ``/`` with a divisor ball away from 0, ``sqrt`` of a
positive ball, ``exp cos sin tanh``, ``abs``; ``min``/``max`` are decided comparisons),
so ``h(s) = a - b`` at ``E`` is continuous on ``[lo, hi]``: it has a root ``s*`` in
``(lo, hi)``, where ``E`` is true and every other decision is the segment's, so the run
at ``s*`` violates (meets) the query. ``E`` is identified by its node (object identity),
and it must be evaluated exactly once at step K: two evaluations would be two functions
of ``s`` with no common root.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import time
from collections.abc import Iterator
from fractions import Fraction
from typing import Any

from movemo.balls import Ball, CheckedExactOps, Undecided, centers
from movemo.lang import expr as ex
from movemo.lang.model import Model
from movemo.semantics import EXP_EXACT_MAX, Interpreter, StepResult, _Eval
from movemo.trace import Exists, Trace, trace_of

__all__ = ["find", "check", "certified_steps", "trace", "atoms", "FIND_BUDGET", "WIDTH"]

#: [s] what :func:`find` may spend on one spurious candidate
FIND_BUDGET = 1.0
#: the certified segment's width, relative to the signal's range, and at most ABS_WIDTH
#: times the magnitude of its end (at least 1): a ball wider than 2^-20 is refused
#: (movemo.balls.MAX_RADIUS), and a range of [-1e9, 1e9] made 2^-40 of it 1.8e-3 (fuzz
#: seed 11000032: an ``assume`` that holds only at ``s1 = exp(2) - 1e-9``)
WIDTH = Fraction(1, 2 ** 40)
ABS_WIDTH = Fraction(1, 2 ** 40)
#: points scanned over the signal's range (besides the candidate's own value)
SCAN = 16

# where the semantics is undefined (SPEC 3) or a ball cannot decide: no certificate
_REFUSED = (Undecided, ZeroDivisionError, ValueError, ArithmeticError)


class _SegmentOps(CheckedExactOps):
    """:class:`CheckedExactOps` made safe for wide balls: ``exp`` refuses arguments near
    the limit where the exact semantics stands in a fixed tiny value (exact at a point,
    not on a ball). (A divisor ball keeps its radius: :meth:`CheckedExactOps.div`.)"""

    @classmethod
    def fn(cls, name: str, x):
        r = x.radius if isinstance(x, Ball) else Fraction(0)
        if name == "exp" and abs(Fraction(x)) + r >= EXP_EXACT_MAX:
            raise Undecided("an exp argument near the limit of the exact evaluation")
        return super().fn(name, x)


class _Reached(Exception):
    """The atom was evaluated at a point run: its ``a - b`` is recorded, the rest is not needed."""


class _AtomEval(_Eval):
    """The reference evaluator, except at the atom while ``armed``: it records ``a - b``
    and takes the atom as ``a == b`` (used only here: the ordinary evaluator is unchanged)."""

    def __init__(self, ops, env: Interpreter):
        super().__init__(ops, env)
        self.atom: ex.Binary | None = None
        self.armed = False
        self.stop = False
        self.seen: list[Any] = []

    def walk_Binary(self, n: ex.Binary):
        if n is self.atom and self.armed:
            a, b = self.walk(n.left), self.walk(n.right)
            if isinstance(a, bool) or isinstance(b, bool):
                raise ValueError("the atom compares truth values")
            self.seen.append(a - b)
            if self.stop:
                raise _Reached
            return n.op == "=="
        return super().walk_Binary(n)


class _Run(Interpreter):
    def __init__(self, model: Model):
        super().__init__(model, exact=True, ops=_SegmentOps)
        self.atom_eval = _AtomEval(self.ops, self)
        self._eval = self.atom_eval


def _trees(model: Model, body: ex.Expr) -> Iterator[ex.Expr]:
    """Every tree a step and the goal evaluate (the property's first: its atoms are the likely ones)."""
    yield body
    prog = model.program
    yield prog.combined.expr
    for item in prog.rewards.items:
        yield from item.by_location
    for sw in prog.automata:
        for case in sw.cases:
            for e in case.edges:
                yield e.guard
                for u in e.updates:
                    yield u.expr
    for inv in prog.invariants:
        yield inv.expr
    yield from model.assumptions


def atoms(model: Model, body: ex.Expr) -> list[tuple[str, ex.Binary]]:
    """The equality atoms (``==``, ``!=``) of the model and the desugared ``body`` whose
    text names one node only (a certificate names its atom by text), in :func:`_trees` order."""
    by_text: dict[str, dict[int, ex.Binary]] = {}
    order: list[str] = []
    for tree in _trees(model, body):
        for n in ex.iter_nodes(tree):
            if isinstance(n, ex.Binary) and n.op in ("==", "!="):
                text = ex.to_text(n)
                if text not in by_text:
                    by_text[text] = {}
                    order.append(text)
                by_text[text][id(n)] = n
    return [(t, next(iter(by_text[t].values()))) for t in order if len(by_text[t]) == 1]


def _goal(it: _Run, body: ex.Expr, kind: str) -> bool:
    v = bool(it._eval.walk(body))
    return (not v) if kind == "A[]" else v


def _env_broken(r: StepResult) -> bool:
    return any(v.startswith(("signal ", "assumption")) for v in r.violations)


def _plain(r: StepResult) -> StepResult:
    """The record with every ball as its center (what a trace holds)."""
    return dataclasses.replace(r, signals=centers(r.signals), variables=centers(r.variables),
                               clocks=centers(r.clocks), rewards=centers(r.rewards))


def _prefix(it: _Run, body: ex.Expr, kind: str, inputs: list[dict]) -> tuple[str | None, list[StepResult]]:
    """Steps 1..K-1 at their (rational) inputs: decided, inside the environment, goal not met."""
    it.reset()
    it.atom_eval.armed = False
    out: list[StepResult] = []
    for n, sv in enumerate(inputs, 1):
        try:
            r = it.step(sv)
            if _env_broken(r):
                return f"step {n}: {r.violations[0]}", out
            if _goal(it, body, kind):
                return f"step {n} already meets the goal", out
        except _REFUSED as e:
            return f"step {n}: {e}", out
        out.append(_plain(r))
    return None, out


def _point(it: _Run, state, sv: dict, key: str, v: Fraction, body: ex.Expr) -> Any:
    """``a - b`` at the atom in step K (or in the goal after it) with ``key = v`` (None:
    the atom is not reached there)."""
    it.set_state(state)
    it.atom_eval.armed, it.atom_eval.stop, it.atom_eval.seen = True, True, []
    try:
        it.step({**sv, key: v})
        it._eval.walk(body)
    except _Reached:
        return it.atom_eval.seen[0]
    except _REFUSED:
        return None
    finally:
        it.atom_eval.armed = it.atom_eval.stop = False
    return None


def _sign(d: Any) -> int:
    if isinstance(d, Ball):
        return d._sign(0)
    return (d > 0) - (d < 0)


def _certify(model: Model, body: ex.Expr, kind: str, inputs: list[dict], cert: Exists,
             it: _Run | None = None, prefix: tuple[str | None, list[StepResult]] | None = None
             ) -> tuple[str | None, list[StepResult]]:
    """(a)-(c) of the module docstring: ``(None, steps)`` (the run, step K at the midpoint
    with the atom true), or ``(reason, [])``."""
    k, key, lo, hi = cert.k, cert.signal, cert.lo, cert.hi
    if k != len(inputs) or k < 1:
        return f"the certificate is for step {k}, the run has {len(inputs)} steps", []
    el = next((e for e in model.signal_elements if e.key == key), None)
    if el is None:
        return f"no scalar signal {key!r}", []
    if not lo < hi:
        return f"the interval ({lo}, {hi}) is empty", []
    mid = (lo + hi) / 2
    if Fraction(inputs[k - 1].get(key, mid)) != mid:
        return f"step {k}'s {key} is not the midpoint of ({lo}, {hi})", []
    body_d = ex.desugar(body)
    node = dict(atoms(model, body_d)).get(cert.atom)
    if node is None:
        return f"no equality atom {cert.atom!r} named by its text alone", []
    if it is None:
        it = _Run(model)
    reason, steps = prefix if prefix is not None else _prefix(it, body_d, kind, inputs[:k - 1])
    if reason is not None:
        return reason, []
    state = it.state()
    sv = dict(inputs[k - 1])
    ev = it.atom_eval
    ev.atom = node
    ev.armed, ev.stop, ev.seen = True, False, []
    try:
        r = it.step({**sv, key: Ball(mid, (hi - lo) / 2)})
        if _env_broken(r):
            return f"step {k} on the segment: {r.violations[0]}", []
        met = _goal(it, body_d, kind)
    except _REFUSED as e:
        return f"step {k} on the segment is not decided: {e}", []
    finally:
        ev.armed = False
    if len(ev.seen) != 1:
        return f"the atom is evaluated {len(ev.seen)} times at step {k}, not once", []
    if not met:
        return f"the goal does not hold on the segment with {cert.atom} taken as true", []
    signs = []
    for v in (lo, hi):
        d = _point(it, state, sv, key, v, body_d)
        try:
            signs.append(0 if d is None else _sign(d))
        except Undecided:
            signs.append(0)
    if signs[0] == 0 or signs[0] != -signs[1]:
        return f"{cert.atom} has no decided sign change between {key} = {lo} and {hi}", []
    return None, steps + [_plain(r)]


def certified_steps(model: Model, body: ex.Expr, kind: str, inputs: list[dict], cert: Exists
                    ) -> tuple[str | None, list[StepResult]]:
    """:func:`check` with the run it certifies: ``(None, steps)`` (step K at the midpoint,
    the atom true: what the trace records), or ``(reason, [])``."""
    return _certify(model, body, kind, inputs, cert)


def check(model: Model, body: ex.Expr, kind: str, inputs: list[dict], cert: Exists) -> str | None:
    """The certificate check alone: None when ``cert`` certifies the run ``inputs`` (step K's
    ``cert.signal`` recorded at the midpoint), else the reason."""
    return _certify(model, body, kind, inputs, cert)[0]


def trace(model: Model, query: str, body: ex.Expr, kind: str, inputs: list[dict], cert: Exists) -> Trace:
    """The SPEC 5 trace of a certified run (step K at the midpoint, the atom true)."""
    reason, steps = _certify(model, body, kind, inputs, cert)
    if reason is not None:
        raise ValueError(f"not a certificate: {reason}")
    return dataclasses.replace(trace_of(model, query, steps), exists=cert)


def _scan_points(v0: Fraction, lo: Fraction, hi: Fraction) -> list[Fraction]:
    """A grid over ``[lo, hi]``, the small integers in it (where functions such as exp and
    sin have rational values), and the candidate's value with two neighbours."""
    pts = {lo + (hi - lo) * i / SCAN for i in range(SCAN + 1)}
    pts.update(Fraction(n) for n in range(-4, 5) if lo <= n <= hi)
    if lo <= v0 <= hi:
        pts.add(v0)
        for d in (Fraction(1, 10 ** 6), Fraction(1, 10 ** 3)):  # the solver's point may be a hair off
            pts.update(p for p in (v0 - d * (hi - lo), v0 + d * (hi - lo)) if lo <= p <= hi)
    return sorted(pts)


def _with(inputs: list[dict], last: dict, key: str, v: Fraction) -> list[dict]:
    out = [dict(s) for s in inputs[:-1]] + [dict(last)]
    out[-1][key] = v
    return out


def _simplest(p: Fraction, q: Fraction) -> Fraction:
    """The rational with the smallest denominator in ``[p, q]`` (continued fractions): a
    root at 9/20 is hit exactly where bisection's dyadic points never are."""
    if p <= 0 <= q:
        return Fraction(0)
    if q < 0:
        return -_simplest(-q, -p)
    fl = math.floor(p)
    if fl == p or fl + 1 <= q:
        return Fraction(fl if fl == p else fl + 1)
    return fl + 1 / _simplest(1 / (q - fl), 1 / (p - fl))


def find(model: Model, body: ex.Expr, kind: str, inputs: list[dict], keys: set[str] | None = None,
         budget: float = FIND_BUDGET) -> tuple[list[dict], Exists | None] | None:
    """Look for a witness near a spurious candidate ``inputs`` (per-step flat signal dicts
    of rationals): ``(inputs, None)`` where the scan met a rational point at which the atom
    holds exactly and the run replays (:func:`movemo.verify.witness.replay`: an ordinary
    trace, preferred), else ``(inputs with step K's signal at the segment's midpoint, cert)``.

    For each equality atom and each scalar signal (those of ``keys`` first), ``a - b`` at
    the atom is scanned over the signal's range at step K; a sign change is bisected with
    rationals to a segment of relative width :data:`WIDTH`, and the segment is certified
    (:func:`check`). Spends at most about ``budget`` seconds."""
    from movemo.verify import witness

    deadline = time.monotonic() + budget
    if not inputs:
        return None
    k = len(inputs)
    body_d = ex.desugar(body)
    it = _Run(model)
    prefix = _prefix(it, body_d, kind, [dict(s) for s in inputs[:k - 1]])
    if prefix[0] is not None:
        return None
    state = it.state()
    elements = [e for e in model.signal_elements if e.lo < e.hi]
    elements.sort(key=lambda e: keys is None or e.key not in keys)
    # (step K's other signals stay the candidate's: the engine's exact points look for
    # rational points where exp, sin, ... are rational, before this is asked)
    first = dict(inputs[k - 1])

    def h(node: ex.Binary, sv: dict, key: str, v: Fraction) -> Fraction | None:
        it.atom_eval.atom = node
        d = _point(it, state, sv, key, v, body_d)
        return None if d is None else Fraction(d)

    def rational(sv: dict, key: str, v: Fraction) -> list[dict] | None:
        out = _with(inputs, sv, key, v)
        return out if witness.replay(model, body, kind, out).ok else None

    def segment(node: ex.Binary, sv: dict, key: str, p: Fraction, q: Fraction, width: Fraction
                ) -> tuple[Fraction, Fraction] | None:
        """``[p, q]`` (a sign change of the atom's ``a - b``) bisected to ``width``."""
        dp = h(node, sv, key, p)
        while q - p > width and dp is not None:
            if time.monotonic() > deadline:
                return None
            m = (p + q) / 2
            dm = h(node, sv, key, m)
            if dm is None or dm == 0:
                return None
            if (dm > 0) == (dp > 0):
                p, dp = m, dm
            else:
                q = m
        return (p, q) if dp is not None else None

    for text, node in atoms(model, body_d):
        for el in elements:
            # the candidate's value on a short grid (a solver's algebraic point has long digits)
            grid = (el.hi - el.lo) / 2 ** 30
            v0 = el.lo + round((Fraction(first.get(el.key, el.lo)) - el.lo) / grid) * grid
            values: list[tuple[Fraction, Fraction]] = []
            for p in _scan_points(v0, el.lo, el.hi):
                if time.monotonic() > deadline:
                    return None
                d = h(node, first, el.key, p)
                if d == 0 and (hit := rational(first, el.key, p)) is not None:
                    return hit, None  # a rational point after all: an ordinary trace
                if d is not None and d != 0:
                    values.append((p, d))
            # each sign change, nearest the candidate first: bisected, then its simplest
            # rational (a root at 9/20 is hit exactly), then the segment certified
            pairs = [(p, q) for (p, dp), (q, dq) in itertools.pairwise(values) if (dp > 0) != (dq > 0)]
            pairs.sort(key=lambda pq: min(abs(pq[0] - v0), abs(pq[1] - v0)))
            for p, q in pairs:
                width = min((el.hi - el.lo) * WIDTH, ABS_WIDTH * max(Fraction(1), abs(p), abs(q)))
                seg = segment(node, first, el.key, p, q, width)
                if seg is None:
                    continue
                p, q = seg
                c = _simplest(p, q)
                if h(node, first, el.key, c) == 0 and (hit := rational(first, el.key, c)) is not None:
                    return hit, None
                cert = Exists(k, el.key, p, q, text)
                out = _with(inputs, first, el.key, (p + q) / 2)
                it.set_state(state)
                if _certify(model, body, kind, out, cert, it, (None, prefix[1]))[0] is None:
                    return out, cert
    return None
