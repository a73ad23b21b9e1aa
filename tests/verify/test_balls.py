"""Replays decide comparisons over the reals, not at 60 digits (movemo/balls.py).

``exp(w) * exp(-w) == 1`` is false at 60 digits for every rational ``w != 0`` and true
over the reals: a trace whose violation rests on it is no counterexample. The replay
that confirms traces carries an error bound on every value computed through ``cos sin
tanh sqrt exp`` and refuses to decide what the bound does not.
"""

from __future__ import annotations

import dataclasses
from fractions import Fraction

import mpmath
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from movemo.balls import Ball, CheckedExactOps, Undecided
from movemo.lang.expr import Num
from movemo.lang.loader import loads_model
from movemo.lang.properties import loads_properties
from movemo.verify import verify_properties, witness
from movemo.verify.results import Verdict, VerifyOptions

MODEL = """movemo: 1
name: ident
signals: {w: [-2, 2]}
automata:
  A:
    initial: s0
    locations:
      s0: {reward: "exp(w) * exp(-w)"}
reward: sum
"""


def _model():
    return loads_model(MODEL, "ident.yaml")


def test_an_identity_is_not_violated_by_its_60_digit_rounding():
    m = _model()
    inputs = [{"w": Fraction(1, 3)}]
    for q in ("A[] reward == 1", "A[] cos(w) ** 2 + sin(w) ** 2 == 1", "A[] tanh(w) != tanh(w) + 0"):
        (p,) = loads_properties(q + "\n", m, "p.q")
        r = witness.replay(m, p.body, p.kind, inputs)
        assert not r.ok and r.undecided, (q, r.reason)


def test_a_comparison_the_bound_decides_still_replays():
    m = _model()
    for q, ok in (("E<> exp(w) > 1.395", True), ("E<> exp(w) < 1.395", False), ("A[] reward <= 1.5", False)):
        (p,) = loads_properties(q + "\n", m, "p.q")
        r = witness.replay(m, p.body, p.kind, [{"w": Fraction(1, 3)}])
        assert r.ok == ok and not r.undecided, (q, r.reason)


def test_exact_arguments_stay_exact():
    assert CheckedExactOps.fn("exp", Fraction(0)) == 1 and not isinstance(CheckedExactOps.fn("exp", Fraction(0)), Ball)
    assert CheckedExactOps.fn("sqrt", Fraction(9, 4)) == Fraction(3, 2)
    assert isinstance(CheckedExactOps.fn("sqrt", Fraction(2)), Ball)


def test_verify_answers_unknown_not_violated_for_identities():
    m = _model()
    props = loads_properties("A[] reward == 1\nA[] cos(w) ** 2 + sin(w) ** 2 == 1\nE<> exp(w) > 7\n", m, "p.q")
    res = verify_properties(m, props, VerifyOptions(depth=3, timeout=10.0, jobs=1))
    verdicts = [r.verdict for r in res]
    assert verdicts[:2] == [Verdict.UNKNOWN, Verdict.UNKNOWN], [r.reason for r in res]
    assert verdicts[2] == Verdict.REACHABLE


def _real(name: str, x: Fraction) -> mpmath.mpf:
    with mpmath.workdps(150):
        return getattr(mpmath, name)(mpmath.mpf(x.numerator) / x.denominator)


def _inside(b, real) -> bool:
    c, r = Fraction(b.numerator, b.denominator), getattr(b, "radius", Fraction(0))
    with mpmath.workdps(150):
        lo = mpmath.mpf((c - r).numerator) / (c - r).denominator
        hi = mpmath.mpf((c + r).numerator) / (c + r).denominator
        slack = mpmath.mpf(10) ** -140 * max(1, abs(real))  # (the 150-digit reference rounds 5/17 too)
        return lo - slack <= real <= hi + slack


rationals = st.fractions(min_value=-3, max_value=3, max_denominator=1000).filter(lambda f: f != 0)


@settings(max_examples=150, deadline=None)
@given(name=st.sampled_from(["exp", "cos", "sin", "tanh", "sqrt"]), x=rationals, y=rationals,
       op=st.sampled_from(["+", "-", "*", "/", "fn"]))
def test_balls_enclose_the_real_values(name, x, y, op):
    """Every ball holds the real value of what it stands for (checked at 150 digits)."""
    if name == "sqrt":
        x = abs(x)
    fx = CheckedExactOps.fn(name, x)
    assert _inside(fx, _real(name, x))
    with mpmath.workdps(150):
        rx, ry = _real(name, x), mpmath.mpf(y.numerator) / y.denominator
        try:
            if op == "+":
                got, real = fx + y, rx + ry
            elif op == "-":
                got, real = y - fx, ry - rx
            elif op == "*":
                got, real = fx * y * fx, rx * ry * rx
            elif op == "/":
                got, real = y / fx, ry / rx
            else:  # a function of a ball: the error bound goes through it
                arg = fx if name != "exp" else fx - 1
                got, real = CheckedExactOps.fn("sin", arg), mpmath.sin(rx if name != "exp" else rx - 1)
        except Undecided:
            return
    assert _inside(got, real)


def test_undecided_comparisons_raise():
    b = CheckedExactOps.fn("exp", Fraction(1, 3)) * CheckedExactOps.fn("exp", Fraction(-1, 3))
    with pytest.raises(Undecided):
        _ = b == 1
    with pytest.raises(Undecided):
        _ = b <= 1
    assert b > Fraction(999, 1000) and b != 2 and not (b < Fraction(1, 2))
    with pytest.raises(Undecided):
        _ = 1 / (b - 1)


def test_nicen_keeps_only_inputs_the_replay_decides():
    """Rounding an input must not land where the goal holds only at 60 digits: ``reward >=
    v`` with ``v`` the 60-digit value at ``w = 1`` holds at ``w = 1.0000001`` over the reals,
    but at ``w = 1`` only by rounding (fuzz seed 7000215 crashed with "nicened trace does
    not replay")."""
    from movemo.semantics import ExactOps

    text = MODEL.replace('"exp(w) * exp(-w)"', '"100 + exp(w)"')
    m = loads_model(text, "e.yaml")
    v = 100 + ExactOps.fn("exp", Fraction(1))
    (p0,) = loads_properties("E<> reward >= 0\n", m, "p.q")
    body = dataclasses.replace(p0.body, right=Num(v, ty="real"))  # (a literal that long is refused)
    p = dataclasses.replace(p0, body=body)
    inputs = [{"w": Fraction(10000001, 10000000)}]
    assert witness.replay(m, p.body, p.kind, inputs).ok
    nice = witness.nicen(m, p.body, p.kind, inputs, {"w"}, budget=5.0)
    r = witness.replay(m, p.body, p.kind, nice)
    assert r.ok, (nice, r.reason)
    assert nice[0]["w"] != 1
