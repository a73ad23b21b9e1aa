"""Witnesses at irrational points, certified by the intermediate value theorem (movemo/verify/ivt.py).

``A[] reward != 2`` with ``reward = x * x`` is violated only at ``x = sqrt(2)``: no trace
of rationals replays it. A trace may instead carry SPEC 5's ``"exists"``: a segment of
``x`` on which every decision but one equality is constant and across which the two
sides of that equality change sign.
"""

from __future__ import annotations

import dataclasses
import json
from fractions import Fraction

import mpmath
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from movemo.errors import TraceError
from movemo.fuzz import oracles
from movemo.lang.loader import loads_model
from movemo.lang.properties import loads_properties
from movemo.replay import as_trace_doc, replay_trace
from movemo.trace import Exists, read_trace
from movemo.verify import ivt, witness
from movemo.verify.results import VerifyOptions
from movemo.verify.testing import answer

OPTS = VerifyOptions(depth=4, timeout=20.0, jobs=1)


def _model(reward: str, lo: str = "0", hi: str = "2"):
    return loads_model(f"""movemo: 1
name: t
signals: {{x: [{lo}, {hi}]}}
automata:
  A:
    initial: s0
    locations:
      s0: {{reward: "{reward}"}}
reward: sum
""", "t.yaml")


TWO_STEP = loads_model("""movemo: 1
name: two
signals: {x: [0, 2]}
automata:
  A:
    initial: s0
    locations:
      s0: {reward: "0"}
      s1: {reward: "0"}
      s2: {reward: "x * x"}
    edges:
      - {from: s0, to: s1, when: "x > 1"}
      - {from: s1, to: s2}
reward: sum
""", "two.yaml")


def _prop(model, q: str):
    (p,) = loads_properties(q + "\n", model, "p.q")
    return p


def _certified(model, q: str, verdict: str):
    r = answer(model, q, OPTS)
    assert r.verdict.value == verdict, r
    assert r.trace is not None and r.trace.exists is not None, r
    doc = r.to_json()
    assert oracles.check_trace_json(model, _prop(model, q), doc) == []
    return r


def test_sqrt2_violation_is_certified():
    r = _certified(_model("x * x"), "A[] reward != 2", "violated")
    ex_ = r.trace.exists
    assert ex_.signal == "x"
    assert ex_.lo ** 2 < 2 < ex_.hi ** 2
    assert "intermediate value theorem" in dict(r.details)["exists"]


def test_sin_witness_is_reachable():
    r = _certified(_model("sin(x)"), "E<> reward == 0.5", "reachable")
    ex_ = r.trace.exists
    assert mpmath.sin(mpmath.mpf(ex_.lo.numerator) / ex_.lo.denominator) < 0.5
    assert mpmath.sin(mpmath.mpf(ex_.hi.numerator) / ex_.hi.denominator) > 0.5


def test_two_steps_equality_after_a_guard():
    r = _certified(TWO_STEP, "E<> A.s2 && reward == 2", "reachable")
    assert r.trace.exists.k == len(r.trace.steps) == 2
    assert r.trace.steps[0].signals["x"] > 1


def test_no_root_stays_proved():
    m = _model("x * x")
    assert answer(m, "A[] reward != 5", OPTS).verdict.value == "proved"
    p = _prop(m, "A[] reward != 5")
    assert ivt.find(m, p.body, p.kind, [{"x": Fraction(2)}], {"x"}) is None


def test_a_jump_over_the_value_is_not_a_root():
    m = _model("ite(x < 1.41421356, 0, 4)")
    p = _prop(m, "A[] reward != 2")
    assert ivt.find(m, p.body, p.kind, [{"x": Fraction(141421356, 10 ** 8)}], {"x"}) is None
    lo, hi = Fraction(141421355, 10 ** 8), Fraction(141421357, 10 ** 8)
    why = ivt.check(m, p.body, p.kind, [{"x": (lo + hi) / 2}], Exists(1, "x", lo, hi, "reward != 2"))
    assert why is not None and "not decided" in why


def test_corrupted_certificates_are_refused():
    m = _model("x * x")
    p = _prop(m, "A[] reward != 2")
    inputs, cert = ivt.find(m, p.body, p.kind, [{"x": Fraction(7, 5)}], {"x"})
    assert ivt.check(m, p.body, p.kind, inputs, cert) is None
    bad = [dataclasses.replace(cert, lo=cert.lo + 1, hi=cert.hi + Fraction(1, 2)),   # no sign change
           dataclasses.replace(cert, lo=Fraction(1)),                                # not the midpoint
           dataclasses.replace(cert, atom="reward != 3"),                            # no such atom
           dataclasses.replace(cert, signal="y")]
    for c in bad:
        mid = [{"x": (c.lo + c.hi) / 2}] if c.signal == "x" and c.lo != 1 else inputs
        assert ivt.check(m, p.body, p.kind, mid, c) is not None, c
    # the fuzz oracle reports a wrong certificate as a problem
    doc = ivt.trace(m, p.text, p.body, p.kind, inputs, cert).to_json()
    shifted = json.loads(json.dumps(doc))
    shifted["exists"]["lo"], shifted["exists"]["hi"] = "1", "6/5"
    shifted["steps"][0]["signals"] = {"x": 1.1}
    problems = oracles.check_trace_json(m, p, {"verdict": "violated", "trace": shifted})
    assert problems and "refused" in problems[0]


@pytest.mark.parametrize("field,value,msg", [
    ("k", 2, "last step"), ("signal", "y", "scalar signal"), ("lo", "9/4", "below hi"),
    ("atom", "", "equality"), ("lo", "1" * 5000 + "/3", "digits"), ("extra", 1, "unknown field")])
def test_bad_exists_fields_are_trace_errors(field, value, msg):
    m = _model("x * x")
    p = _prop(m, "A[] reward != 2")
    inputs, cert = ivt.find(m, p.body, p.kind, [{"x": Fraction(7, 5)}], {"x"})
    doc = ivt.trace(m, p.text, p.body, p.kind, inputs, cert).to_json()
    doc["exists"][field] = value
    with pytest.raises(TraceError, match=msg):
        read_trace(doc, m)


def test_trace_json_round_trip_and_replay():
    m = _model("x * x")
    p = _prop(m, "A[] reward != 2")
    inputs, cert = ivt.find(m, p.body, p.kind, [{"x": Fraction(7, 5)}], {"x"})
    tr = ivt.trace(m, p.text, p.body, p.kind, inputs, cert)
    back = read_trace(json.loads(json.dumps(tr.to_json())), m)
    assert back.exists == cert and back.steps == tr.steps
    res = replay_trace(as_trace_doc(tr.to_json(), m), m)
    assert res.exact_hit == 1 and "intermediate value theorem" in res.message
    assert oracles.replay_problems(m, tr.to_json()) == []


def test_a_ball_divisor_keeps_its_radius():
    """``1 / (exp(w) * exp(-w))`` is 1 over the reals: its 60-digit value must not witness ``!= 1``."""
    m = loads_model("""movemo: 1
name: ident
signals: {w: [-2, 2]}
automata:
  A:
    initial: s0
    locations:
      s0: {reward: "exp(w) * exp(-w)"}
reward: sum
""", "i.yaml")
    p = _prop(m, "E<> 1 / reward != 1")
    r = witness.replay(m, p.body, p.kind, [{"w": Fraction(1, 3)}])
    assert not r.ok and r.undecided


def _mp(v: Fraction):
    return mpmath.mpf(v.numerator) / v.denominator


def _assert_root_inside(f, cert: Exists):
    """A root of ``f`` in (lo, hi), at 50 digits: the sign change is real."""
    with mpmath.workdps(50):
        lo, hi = _mp(cert.lo), _mp(cert.hi)
        assert f(lo) * f(hi) < 0
        root = mpmath.findroot(f, (lo, hi), solver="bisect")
        assert lo < root < hi and abs(f(root)) < mpmath.mpf(10) ** -30


@settings(max_examples=20, deadline=None)
@given(st.integers(-3, 3), st.integers(-3, 3), st.integers(-4, 4), st.fractions(-2, 2, max_denominator=50))
def test_polynomial_certificates_hold(a, b, c, x0):
    m = _model(f"{a} * x * x * x + {b} * x + {c}", "-2", "2")
    p = _prop(m, "E<> reward == 0.3")
    got = ivt.find(m, p.body, p.kind, [{"x": x0}], {"x"}, budget=0.5)
    if got is not None and got[1] is None:  # a rational root: an ordinary trace
        assert witness.replay(m, p.body, p.kind, got[0]).ok
    elif got is not None:
        _assert_root_inside(lambda s: a * s ** 3 + b * s + c - mpmath.mpf("0.3"), got[1])


@settings(max_examples=20, deadline=None)
@given(st.fractions(-3, 3, max_denominator=8), st.fractions(-2, 2, max_denominator=8),
       st.fractions(-1, 1, max_denominator=16), st.fractions(-2, 2, max_denominator=50))
def test_sine_certificates_hold(a, b, c, x0):
    m = _model(f"sin({a} * x + {b})", "-2", "2")
    p = _prop(m, f"A[] reward != {c}")
    got = ivt.find(m, p.body, p.kind, [{"x": x0}], {"x"}, budget=0.5)
    if got is not None and got[1] is None:
        assert witness.replay(m, p.body, p.kind, got[0]).ok
    elif got is not None:
        _assert_root_inside(lambda s: mpmath.sin(_mp(a) * s + _mp(b)) - _mp(c), got[1])


def test_an_equality_in_a_guard_is_certified():
    m = loads_model("""movemo: 1
name: g
signals: {x: [0, 2]}
variables:
  v: {type: real, init: 0}
automata:
  A:
    initial: s0
    locations:
      s0: {reward: "0"}
      s1: {reward: "v"}
    edges:
      - {from: s0, to: s1, when: "x * x == 2", do: ["v = x"]}
reward: sum
""", "g.yaml")
    p = _prop(m, "E<> A.s1")
    inputs, cert = ivt.find(m, p.body, p.kind, [{"x": Fraction(7, 5)}], {"x"})
    assert cert.atom == "x * x == 2"
    tr = ivt.trace(m, p.text, p.body, p.kind, inputs, cert)
    assert tr.steps[-1].locations == {"A": "s1"}  # the edge taken as at the root
    doc = {"verdict": "reachable", "trace": tr.to_json()}
    assert oracles.check_trace_json(m, p, doc) == []


def test_two_equalities_at_once_stay_unknown():
    """``x * z == 2 && x == z`` holds only at x = z = sqrt(2): one atom taken as true
    leaves the other undecided on the segment, so no certificate: unknown, as before."""
    m = loads_model("""movemo: 1
name: t
signals: {x: [0, 2], z: [0, 2]}
automata:
  A:
    initial: s0
    locations:
      s0: {reward: "x * z"}
reward: sum
""", "t.yaml")
    r = answer(m, "E<> reward == 2 && x == z", VerifyOptions(depth=2, timeout=10.0, jobs=1))
    assert r.verdict.value == "unknown" and "spurious" in r.reason


def test_assert_replays_reads_a_certified_trace():
    from movemo.verify.testing import assert_verdict

    assert_verdict(_model("x * x"), "A[] reward != 2", "violated", OPTS)
