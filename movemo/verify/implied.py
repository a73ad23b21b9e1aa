"""Signal ranges implied by the assumptions (reals only).

A declared range can be far wider than what the assumptions allow: with ``speedX`` in
[0, 200] and ``abs(speedX) <= -trackPos``, ``trackPos`` in [-3, 3], speedX never leaves
[0, 3]. The encoder's closed bounds of ``exp``, ``cos``, ... start from the intervals of
the step inputs; from the declared range ``exp(speedX)`` is bounded by ``exp(200)`` only,
no proof goes through and the refinement of the transcendental lemmas does not converge
(fuzz seed 7000075, ``A[] A0.reward < 1000``).

:func:`implied_ranges` derives, for each signal element an assumption set reads on the
current step, the range that the declared ranges AND those assumptions imply, with the
``prev(...)`` values left free reals (so the range holds at every step, whatever came
before). Each side is a candidate from ``Optimize`` on the linear relaxation of the
assumptions (``Encoder(linear=True)``: nonlinear terms and transcendentals become fresh
reals bound by lemmas valid for every input, a superset of the real assumptions), then
proved by an ``unsat`` check of ``x > hi`` (``x < lo``) on the same facts; a side that is
not proved keeps its declared bound. The results are cached per model and assumption set:
encoders are built many times per query.

Soundness: a range here holds only where the assumptions hold. Facts derived from it are
valid only in a solver that asserts the step's environment (:meth:`Encoder.environment`)
with its constraints; a solver that asserts the constraints under the declared ranges only
(the search for undefined assumptions) builds its encoder with ``implied=False``. In
float64 the monitor's assumptions are checked in float64, which may hold where the real
ones do not: the encoder uses these ranges only over the reals.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from fractions import Fraction
from typing import Any

import z3

from movemo.lang.expr import reads
from movemo.lang.model import Model
from movemo.verify.cone import Cone

__all__ = ["implied_ranges", "IMPLIED_TIMEOUT_MS"]

IMPLIED_TIMEOUT_MS = 300  # per Optimize call and per check: linear, small (one step's assumptions)
_CACHE_SIZE = 64
_CACHE: dict[tuple[int, tuple[int, ...]], tuple[Model, dict[str, tuple[Fraction, Fraction]]]] = {}


def implied_ranges(model: Model, assumptions: Sequence[int]) -> Mapping[str, tuple[Fraction, Fraction]]:
    """``key -> (lo, hi)`` for the signal elements whose range the assumptions with these
    indices (into ``model.assumptions``) provably narrow; elements they do not narrow are
    left out. Cached per model object and index set (the model is kept with its entry, so
    a reused ``id`` cannot give another model's ranges)."""
    idx = tuple(sorted(set(assumptions)))
    key = (id(model), idx)
    hit = _CACHE.get(key)
    if hit is not None and hit[0] is model:
        return hit[1]
    if len(_CACHE) >= _CACHE_SIZE:
        _CACHE.clear()
    try:
        out = _derive(model, idx) if idx else {}
    except z3.Z3Exception:  # a solver failure claims nothing: the declared ranges stay
        out = {}
    _CACHE[key] = (model, out)
    return out


def _derive(model: Model, idx: tuple[int, ...]) -> dict[str, tuple[Fraction, Fraction]]:
    from movemo.verify.encode import Encoder

    r = reads(*(model.assumptions[i] for i in idx))
    cone = Cone(frozenset(), frozenset(), frozenset(), r.all_signals, idx, r.prev_signals)
    enc = Encoder(model, cone, linear=True, tag="implied", implied=False)
    sig = enc.inputs(1)
    prev = {el.key: enc.fresh(f"prev.{el.key}") for el in enc.elements}  # free: any earlier step
    terms, st = enc.assumption_terms(sig, prev)
    facts = [*enc.ranges(sig), *terms, *st.constraints]
    s = z3.Solver()
    s.set("timeout", IMPLIED_TIMEOUT_MS)
    s.add(facts)
    if s.check() != z3.sat:
        return {}  # no input meets them (sanity reports it), or not known: claim nothing
    out = {}
    for el in enc.elements:
        if el.key not in r.signals:
            continue  # read under prev only: the assumptions do not constrain its current value
        x = sig[el.key]
        lo = _side(facts, s, x, el.lo, lower=True)
        hi = _side(facts, s, x, el.hi, lower=False)
        if lo <= hi and (lo, hi) != (el.lo, el.hi):
            out[el.key] = (lo, hi)
    return out


def _side(facts: list, s: z3.Solver, x: Any, declared: Fraction, lower: bool) -> Fraction:
    """The proved bound of ``x`` on one side, or ``declared`` where none tighter is proved."""
    if s.check(x <= z3.RealVal(declared) if lower else x >= z3.RealVal(declared)) != z3.unsat:
        return declared  # the declared end is met (most assumptions narrow nothing): no Optimize
    o = z3.Optimize()
    o.set("timeout", IMPLIED_TIMEOUT_MS)
    o.add(facts)
    h = o.minimize(x) if lower else o.maximize(x)
    if o.check() != z3.sat:
        return declared
    c = _rational(h.value())
    if c is None or (c <= declared if lower else c >= declared):
        return declared
    if s.check(x < z3.RealVal(c) if lower else x > z3.RealVal(c)) != z3.unsat:
        return declared  # not proved (a timeout, or an optimum Optimize got wrong): unused
    return c


def _rational(v: Any) -> Fraction | None:
    """``v`` as a Fraction: an optimum, or the end of a strict bound that Optimize writes
    with an infinitesimal (``3 + -1*epsilon`` for ``x < 3``: the end 3, which the
    ``unsat`` check then proves); None where unbounded (``oo``)."""
    v = z3.simplify(v)
    if _number(v):
        return _fraction(v)
    if z3.is_add(v):
        nums = [c for c in v.children() if _number(c)]
        rest = [c.sexpr() for c in v.children() if not _number(c)]
        if len(nums) == 1 and rest and all("epsilon" in t and "oo" not in t for t in rest):
            return _fraction(nums[0])
    return None


def _number(v: Any) -> bool:
    return bool(z3.is_rational_value(v) or z3.is_int_value(v))


def _fraction(v: Any) -> Fraction:
    if z3.is_int_value(v):
        return Fraction(v.as_long())
    return Fraction(v.numerator_as_long(), v.denominator_as_long())
