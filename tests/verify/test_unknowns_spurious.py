"""Spurious counterexamples through over-approximated functions (issue 11, item 5):
classes of the last long fuzz run that ended ``unknown`` with a cheap, sound answer.

- ``clamp`` around an unbounded term: the ``If`` of the desugared clamp used to join both
  branches' intervals, so ``exp(clamp(r, -1, 1))`` looked unbounded and BMC kept finding
  exp values no real run has. Intervals are now path-sensitive (``Encoder._bounds``).
- A function of a defined symbol (``sin(A0.reward + A0.reward)``, a clock's ``exp``): the
  symbol now carries its definition's interval in the reals too, so ``_closed_bound``
  gives sin(10) rather than [-1, 1].
- cos and sin of an argument whose interval is known: the values at its ends and the
  extremes inside (``transcend.periodic_values``), not only the Taylor lemmas.
- exp's refinement at a spurious point: the tangent there (valid everywhere) beside the
  point fact.
- A goal met over rational inputs only where a transcendental function is rational
  (``x * exp(w) == 0.45`` needs ``w == 0``): BMC retries under ``a == 0`` assumptions
  (``Encoder.exact_points``) and replays the model it gets.

Each class: a small hand-written model, the generated model of the run (seed in the
name, its YAML as the run wrote it), and for the intervals a property test on random
terms (every point's value lies in the interval)."""

# ruff: noqa: E501  (the generated models' YAML, as the run wrote it)
from __future__ import annotations

from fractions import Fraction

import mpmath
import z3
from hypothesis import given, settings
from hypothesis import strategies as st

from movemo import loads_model
from movemo.lang.build import ModelBuilder
from movemo.verify import VerifyOptions, transcend
from movemo.verify.encode import Encoder, q, value_of
from movemo.verify.testing import answer, assert_verdict

OPTS = VerifyOptions(depth=15, timeout=20.0, jobs=1)
# sup/inf brackets take seconds (6-10 s for 4000572 on an idle machine): room, so that load alone fails none
ROOMY = VerifyOptions(depth=15, timeout=60.0, jobs=1)


def bracket_around(r, true):
    """``r`` is a proved bracket holding the value ``true()`` (computed at 50 digits)."""
    assert r.verdict.value == "proved" and r.bracket is not None, r
    lo, hi = r.bracket
    with mpmath.workdps(50):
        assert mpmath.mpf(lo.numerator) / lo.denominator <= true() <= mpmath.mpf(hi.numerator) / hi.denominator
    return lo, hi


# -- path-sensitive intervals -----------------------------------------------------------
def clamped_exp():
    """r drifts without bound (r += v); the reward exp(clamp(r, -1, 1)) stays in [1/e, e]."""
    b = ModelBuilder("clamped_exp")
    b.signal("v", -3, 3)
    b.variable("r", "real", 0)
    a = b.automaton("A", "s")
    a.location("s", reward="exp(clamp(r, -1, 1))")
    a.edge("s", "s", do=["r = r + v"])
    return b.build()


def test_clamp_bounds_exp_of_an_unbounded_term():
    assert_verdict(clamped_exp(), "E<> reward >= 3", "unreachable", OPTS)
    assert_verdict(clamped_exp(), "E<> reward >= 2.7", "reachable", OPTS)  # e = 2.718...: the bound is tight


def test_clamp_interval_of_a_free_symbol():
    enc = Encoder(clamped_exp())
    x = z3.Real("x")
    inner = z3.If(q(Fraction(-1)) > x, q(Fraction(-1)), x)  # min(max(x, -1), 1) as walk_Call builds it
    assert enc.interval(z3.If(q(Fraction(1)) < inner, q(Fraction(1)), inner)) == (Fraction(-1), Fraction(1))
    assert enc.interval(inner) is None  # [-1, inf): no interval
    assert enc.interval(z3.If(x > 2, x - 2, 2 - x) * 3) is None  # |x - 2| * 3: unbounded above


def test_dead_branch_adds_nothing():
    enc = Encoder(clamped_exp())
    x = z3.Real("x")
    enc.note_interval(x, Fraction(0), Fraction(1))
    assert enc.interval(z3.If(x > 5, q(Fraction(100)), x + 1)) == (Fraction(1), Fraction(2))
    assert enc.interval(z3.If(z3.Not(x <= 5), q(Fraction(100)), x + 1)) == (Fraction(1), Fraction(2))


CONSTS = st.fractions(min_value=-4, max_value=4, max_denominator=4)


def terms(x, y):
    """Random real terms over x, y: +, -, *, If on comparisons with constants (and with
    each other), nested, as the encoder builds them for clamp/min/max/abs."""
    leaf = st.one_of(st.just(x), st.just(y), CONSTS.map(q))
    cmp = st.sampled_from(["<", "<=", ">", ">=", "=="])

    def extend(sub):
        def ite(args):
            op, lhs, c, flip, a, b = args
            cond = {"<": lhs < c, "<=": lhs <= c, ">": lhs > c, ">=": lhs >= c, "==": lhs == c}[op]
            if flip:
                cond = z3.Not(cond)
            return z3.If(cond, a, b)
        return st.one_of(
            st.tuples(sub, sub).map(lambda p: p[0] + p[1]),
            st.tuples(sub, sub).map(lambda p: p[0] - p[1]),
            st.tuples(sub, CONSTS).map(lambda p: p[0] * q(p[1])),
            st.tuples(sub, sub).map(lambda p: p[0] * p[1]),
            st.tuples(cmp, sub, st.one_of(CONSTS.map(q), sub), st.booleans(), sub, sub).map(ite),
        )
    return st.recursive(leaf, extend, max_leaves=8)


X, Y = z3.Real("x"), z3.Real("y")


@settings(max_examples=60, deadline=None)
@given(terms(X, Y), st.lists(st.tuples(CONSTS, CONSTS), min_size=1, max_size=6),
       st.booleans())
def test_interval_holds_every_value(t, points, bounded_x):
    """Sound: wherever x (and y) take values (x within its noted interval when it has
    one), the term's value lies in the interval the encoder gives."""
    enc = Encoder(clamped_exp())
    if bounded_x:
        enc.note_interval(X, Fraction(-1), Fraction(2))
    iv = enc.interval(t)
    if iv is None:
        return
    for vx, vy in points:
        if bounded_x and not -1 <= vx <= 2:
            continue
        v = value_of(z3.simplify(z3.substitute(t, (X, q(vx)), (Y, q(vy)))))
        assert iv[0] <= v <= iv[1], (t, vx, vy, iv, v)


# -- a defined symbol carries its value's interval (a reward read by another automaton) -----
def sin_of_reward():
    """A pays 5; B pays sin(A.reward + A.reward) + x, x in [0, 0.45]: sup 5 + sin(10) + 0.45
    (irrational, attained at x = 0.45), which needs A.reward's interval [5, 5] at sin."""
    b = ModelBuilder("sin_of_reward")
    b.signal("x", 0, 0.45)
    a = b.automaton("A", "s")
    a.location("s", reward="5")
    a.edge("s", "s")
    c = b.automaton("B", "s")
    c.location("s", reward="sin(A.reward + A.reward) + x")
    c.edge("s", "s")
    return b.build()


def test_sup_through_a_reward_symbol_is_bracketed():
    r = answer(sin_of_reward(), "sup: reward", ROOMY)
    lo, hi = bracket_around(r, lambda: 5 + mpmath.sin(10) + mpmath.mpf(45) / 100)
    assert hi - lo <= Fraction(1, 10 ** 9)


def test_defined_symbol_gets_the_interval_in_reals():
    enc = Encoder(sin_of_reward())
    enc.unroll(1)
    (_, y), = enc._trans_args["sin"]
    iv = enc.interval(y)
    assert iv is not None and iv[1] - iv[0] < Fraction(1, 10 ** 30)


# -- cos and sin on a known argument interval ---------------------------------------------
@settings(max_examples=80, deadline=None)
@given(st.sampled_from(["cos", "sin"]), st.fractions(min_value=-40, max_value=40, max_denominator=100),
       st.fractions(min_value=0, max_value=10, max_denominator=100),
       st.lists(st.fractions(min_value=0, max_value=1, max_denominator=97), min_size=1, max_size=8))
def test_periodic_values_bound_every_point(fn, lo, width, ts):
    """The hull of :func:`transcend.periodic_values` holds fn at every point of the interval."""
    hi = lo + width
    got = transcend.periodic_values(fn, lo, hi)
    assert got is not None
    with mpmath.workdps(50):
        for t in ts + [Fraction(0), Fraction(1)]:
            p = lo + t * width
            v = getattr(mpmath, fn)(mpmath.mpf(p.numerator) / p.denominator)
            assert got[0] - Fraction(1, 10 ** 40) <= Fraction(mpmath.nstr(v, 45)) <= got[-1] + Fraction(1, 10 ** 40)


def test_periodic_values_tight_between_extremes():
    lo, hi = Fraction(-5, 2), Fraction(-5, 2) + Fraction(1, 10 ** 9)
    got = transcend.periodic_values("cos", lo, hi)
    assert got is not None and got[-1] - got[0] < Fraction(1, 10 ** 9)
    around_zero = transcend.periodic_values("cos", Fraction(-1), Fraction(1))
    assert around_zero is not None and around_zero[-1] == 1  # the maximum at 0 inside
    assert transcend.periodic_values("sin", Fraction(0), Fraction(100)) is None  # many periods


def cos_near_pi():
    """reward exp(cos(x - 2.5)), x in [0, 1e-9]: sup exp(cos(1e-9 - 2.5)), irrational, attained."""
    b = ModelBuilder("cos_near_pi")
    b.signal("x", 0, 1e-9)
    a = b.automaton("A", "s")
    a.location("s", reward="exp(cos(x - 2.5))")
    a.edge("s", "s")
    return b.build()


def test_sup_of_exp_of_cos_is_bracketed():
    r = answer(cos_near_pi(), "sup: reward", ROOMY)
    bracket_around(r, lambda: mpmath.exp(mpmath.cos(mpmath.mpf(1) / 10 ** 9 - mpmath.mpf(5) / 2)))


# -- exp's refinement near a spurious point ------------------------------------------------
@settings(max_examples=60, deadline=None)
@given(st.one_of(st.fractions(min_value=-20, max_value=20, max_denominator=1000),
                 st.fractions(min_value=-2000, max_value=-90, max_denominator=10)),
       st.fractions(min_value=-400, max_value=30, max_denominator=1000))
def test_exp_local_bound_holds_everywhere(a0, p):
    """The point fact and the tangent at ``a0`` hold at every argument ``p`` for exp's
    true value (60 digits, bracketed to 1e-50 relative both ways); far below 0 too, where
    exp(a0) is smaller than the facts' absolute eps."""
    a, y = z3.Real("a"), z3.Real("y")
    fact = transcend.local_bound("exp", a, y, a0)
    with mpmath.workdps(60):
        v = Fraction(mpmath.nstr(mpmath.exp(mpmath.mpf(p.numerator) / p.denominator), 58))
    tol = v / 10 ** 50
    for yv in (v - tol, v + tol):
        assert z3.is_true(z3.simplify(z3.substitute(fact, (a, q(p)), (y, q(yv))))), (a0, p, yv)


def test_exp_tangent_is_tight_at_its_point():
    """The tangent excludes values far below exp near a0 (the point fact alone did not)."""
    a, y = z3.Real("a"), z3.Real("y")
    s = z3.Solver()
    s.add(transcend.local_bound("exp", a, y, Fraction(1)), a == q(Fraction(1001, 1000)), y <= 2)
    assert s.check() == z3.unsat


# -- rational points of transcendental functions -----------------------------------------
def scaled_exp():
    """reward = clamp(x, 0, 1) * exp(w): 0.45 over rational inputs only at w == 0."""
    b = ModelBuilder("scaled_exp")
    b.signal("x", -2, 2)
    b.signal("w", -3, 3)
    a = b.automaton("A", "s")
    a.location("s", reward="clamp(x, 0, 1) * exp(w)")
    a.edge("s", "s")
    return b.build()


def test_exp_goal_met_at_its_rational_point():
    r = assert_verdict(scaled_exp(), "E<> reward == 0.45", "reachable", OPTS)
    assert r.trace.steps[-1].signal_dict()["w"] == 0


def test_exact_points_skip_constant_arguments():
    b = ModelBuilder("const_exp")
    b.signal("w", -3, 3)
    a = b.automaton("A", "s")
    a.location("s", reward="exp(0.1) + sin(w)")
    a.edge("s", "s")
    enc = Encoder(b.build())
    u = enc.unroll(1)
    s = z3.Solver()
    s.add(u.steps[0].constraints)
    assert s.check() == z3.sat
    pts = enc.exact_points(s.model())
    assert len(pts) <= 1 and all("0.1" not in str(p) and "1/10" not in str(p) for p in pts)


# -- the generated models of the long run (seed 4, LONG_CONFIG) --------------------------
FUZZ_4000021 = """movemo: 1
name: fuzz
dt: 0.05
constants:
  K0: 0.44999999999999999999
  K1: 1
  K2: 0.1
signals:
  s0: {range: [0, 0.45], typical: 0}
  v: {shape: 1, range: [-3, 3], typical: [-3]}
assume:
  - "(s0 <= K0)"
variables:
  n0: {type: int, init: 5, range: [-1000000, 1000000]}
functions:
  "p0": "(s0 != 0.45)"
automata:
  A0:
    initial: l0
    locations:
      l0: {}
    edges:
      - {from: l0, to: l0, when: "(s0 != K1)"}
      - {from: l0, to: l0, when: "(clamp((1 - 100), -5, 5) <= (prev(s0) + s0))", do: ["n0 = abs(3)", "n0 = clamp((0 + 2), -1000000, 1000000)"]}
      - {from: l0, to: l0, when: "(p0 || p0)", do: ["n0 = clamp(clamp(((-3) - 100), -5, 5), -1000000, 1000000)"]}
  A1:
    initial: l2
    locations:
      l0: {reward: "n0"}
      l1: {reward: "(s0 / 1e-9)"}
      l2: {reward: "exp(clamp(clamp(max(max(0.5), clamp(A0.reward, 0.5, 10), v[0]), (-1), 1), -20, 5))"}
    edges:
      - {from: l1, to: l0, when: "(2 >= ((-K1) + abs(s0)))"}
      - {from: l0, to: l1, when: "((not A2.l0) and true)"}
  A2:
    initial: l1
    locations:
      l0: {reward: "n0"}
      l1: {reward: "ite(false, exp(clamp(s0, -20, 5)), n0)"}
      l2: {reward: "min(clamp(100, -5, 5), 3)"}
    edges:
      - {from: l2, to: l1, when: "(s0 > 0.15)"}
  A3:
    initial: l2
    locations:
      l0: {reward: "K1"}
      l1: {reward: "s0"}
      l2: {reward: "(((sqrt(abs(A0.reward)) + s0) + 1e-9) * 0.3)"}
      l3: {reward: "(ite(p0, prev(s0), clamp((n0 * v[0]), 2, 2)) / 3)"}
reward: {weights: {A0: 0.1, A1: 0.5, A2: -2, A3: 0.44999999999999999999}}
"""

FUZZ_4000307 = """movemo: 1
name: fuzz
dt: 0.05
signals:
  s0: [0, 1e12]
  v: {shape: 3, range: [-3, 3], typical: [-3, 3, -3]}
assume:
  - "(s0 <= 999999999999.999999999)"
variables:
  r0: {type: real, init: 0.1}
  b1: {type: bool, init: false}
  r2: {type: real, init: 1}
automata:
  A0:
    initial: l1
    locations:
      l0: {reward: "v[1]"}
      l1: {reward: "(clamp(abs((s0 + v[0])), 0, 1) * max(exp(clamp(v[1], -20, 5))))"}
    edges:
      - {from: l0, to: l0, when: "(s0 > 500000000000)", do: ["r2 = s0", "r0 = exp(clamp(r0, -20, 5))"]}
      - {from: l0, to: l1, when: "(0 < (((v[1] < 1000000000000) || (s0 > s0)) ? sqrt(abs(s0)) : clamp(v[2], 0, 1)))", do: ["r2 = s0"]}
      - {from: l0, to: l0, when: "false", do: ["r2 = abs(s0)"]}
  A1:
    initial: l0
    locations:
      l0: {reward: ".5"}
      l1: {reward: "v[1]"}
    edges:
      - {from: l1, to: l0, when: "b1"}
      - {from: l1, to: l0}
  A2:
    initial: l0
    locations:
      l0: {reward: "((A1.reward + A1.reward) + 1e-9)", invariant: "((v[1] < (1000000000000/3)) and ((s0 != 500000000000) || (prev((-123.456)) != s0)))"}
    edges:
      - {from: l0, to: l0}
      - {from: l0, to: l0, when: "false", do: ["b1 = (A2.l0 and A2.l0)", "b1 = (s0 > 0)"]}
reward: {weights: {A0: 0}}
"""


FUZZ_4000282 = """movemo: 1
name: fuzz
dt: 1
constants:
  K0: -2.5
signals:
  s0: [0.1, 0.1]
  s1: ["-1/3", "1/3"]
  s2: [-0.44999999999999999999, 0.45]
  s3: [-1, 1]
assume:
  - "prev(s1) <= s1"
variables:
  r0: {type: real, init: 1e-9}
  r1: {type: real, init: 0}
  r2: {type: real, init: 0}
clocks: [c0, c1]
automata:
  A0:
    initial: l0
    locations:
      l0: {reward: "5"}
    edges:
      - {from: l0, to: l0, when: "(((s3 + s3) <= (-2)) || ((r1 * prev(s1)) != clamp(10, -5, 5)))"}
  A1:
    initial: l0
    locations:
      l0: {reward: "(sin((A0.reward + A0.reward)) + (A0.l0 ? s2 : (s1 / clamp(s2, (-0.1), 2))))"}
      l1: {reward: "s3"}
      l2: {reward: "abs(ite(((s1 > (-1/9)) || (s1 <= s3)), 100, 0))", invariant: "(s2 <= s3)"}
    edges:
      - {from: l2, to: l0, when: "true"}
      - {from: l2, to: l1, when: "(s1 > K0)", do: ["r2 = (s2 - cos(K0))", "r1 = sqrt(abs(0.3))"]}
      - {from: l0, to: l0, when: "(r0 != (-1))", do: ["r1 = sqrt(abs((0 + s1)))"]}
      - {from: l0, to: l0, when: "(s3 == K0)"}
      - {from: l1, to: l1, when: "(ite(A1.l2, (-K0), ((s3 == 0.999999999) ? s1 : s1)) == (-1e-9))", do: ["c1 = 1"]}
      - {from: l2, to: l2, when: "((((s1 > (-7/30)) ? s3 : s2) != (-0.44999999999999999999)) || true)", do: ["r1 = min(cos(prev(s0)), abs(0.2))"]}
      - {from: l1, to: l2, when: "((ite((0 <= s2), s1, s3) / (abs((s2 + K0)) + 0.5)) < clamp(s1, 0.5, 10))", do: ["r1 = s2"]}
reward: sum
"""

FUZZ_4000481 = """movemo: 1
name: fuzz
dt: 2
signals:
  s0: {range: [-1, 1], typical: 1}
  s1: [-1, 1]
assume:
  - "s1 <= s0 || s0 <= 1"
variables:
  r0: {type: real, init: -0.5, range: [-1, 5]}
  r1: {type: real, init: -0.5}
  b2: {type: bool, init: false}
  r3: {type: real, init: 1}
clocks: [c0]
automata:
  A0:
    initial: l2
    locations:
      l0: {reward: "s1"}
      l1: {reward: "((clamp(((s0 != 0) ? r1 : s0), 2, 2) > ((2.5e1 >= (-0.9)) ? exp(clamp((-1e6), -20, 5)) : (1 / 2))) ? s0 : (s0 + .5))"}
      l2: {reward: "prev((s1 + 1e-9))"}
      l3: {reward: "(exp(s1) - abs((((r0) ** 3) / (prev(sqrt(abs(s1))) * 0.5))))"}
    edges:
      - {from: l0, to: l2, when: "(!(A0.l3 and A0.l0))", do: ["c0 = 1", "r0 = clamp((s0 - sin(prev(s0))), -1, 5)"]}
      - {from: l3, to: l1, when: "((not ((s0 == 0.999999999) || (s1 < 0.999999999))) and ((s1 * s1) != 1))", do: ["r0 = s1", "c0 = 1"]}
      - {from: l0, to: l2, when: "false"}
  A1:
    initial: l0
    locations:
      l0: {}
      l1: {reward: "10"}
    edges:
      - {from: l1, to: l0, when: "false"}
      - {from: l0, to: l0, when: "b2", do: ["r1 = s0", "c0 = c0 - 0.1"]}
      - {from: l1, to: l0, when: "(A1.l1 || (s0 < 1))", do: ["r1 = s1", "c0 = 0"]}
  A2:
    initial: l2
    locations:
      l0: {reward: "s1", invariant: "A0.l1"}
      l1: {reward: "exp(clamp((r3 - exp(((2 <= r1) ? prev((s1 + s0)) : c0))), -20, 5))"}
      l2: {reward: "(exp(clamp(abs(s0), -20, 5)) + 1e-9)"}
      l3: {reward: "prev(s0)"}
    edges:
      - {from: l2, to: l0, when: "(not ((s0 <= r1) or ((s1 + s0) <= (-2))))", do: ["b2 = true", "r3 = tanh(s0)"]}
reward: sum
"""


def test_generated_4000282_sin_of_a_constant_reward():
    model = loads_model(FUZZ_4000282, "fuzz_4000282.yaml")
    r = answer(model, "sup: reward", ROOMY)
    # A1 leaves l2 at once: 5 + sin(10) + max(s2)
    bracket_around(r, lambda: 5 + mpmath.sin(10) + mpmath.mpf(45) / 100)


def test_generated_4000481_reward_of_an_unbounded_clock():
    model = loads_model(FUZZ_4000481, "fuzz_4000481.yaml")
    assert_verdict(model, "A[] A2.reward <= 10", "proved", OPTS)  # A2 never leaves l2: exp(|s0|) <= e


FUZZ_4000572 = """movemo: 1
name: fuzz
dt: "1/3"
constants:
  K0: "0.1 + 1e-9"
  K1: 1e6
  K2: "0.1 + 1e-9"
signals:
  s0: [-100, -0.5]
  s1: [1e-9, 2e-9]
variables:
  b0: {type: bool, init: true}
  r1: {type: real, init: -0.5}
  b2: {type: bool, init: false}
clocks: [c0]
functions:
  "g0(a, b)": "(s1 - clamp(K2, 0.5, 1))"
automata:
  A0:
    initial: l1
    locations:
      l0: {reward: "(((-0.09999999999999999999) + s1) - sqrt(((-s1) + s1)))"}
      l1: {reward: "(-3)"}
      l2: {}
    edges:
      - {from: l2, to: l1, when: "true", do: ["c0 = c0 - 0.1", "r1 = clamp(s1, 0, 2)"]}
      - {from: l2, to: l1, when: "(b2 or ((s1 != 0.100000001) || (c0 != 7.)))"}
      - {from: l0, to: l2, when: "(s1 == 0.000000001)"}
      - {from: l2, to: l2, when: "(s0 >= K1)", do: ["c0 = 0", "r1 = s0"]}
      - {from: l2, to: l2, when: "A1.l0", do: ["r1 = sqrt(K1)", "r1 = s0"]}
  A1:
    initial: l0
    locations:
      l0: {reward: "exp(cos(((-2) + g0(s0, K1))))", invariant: "((not (A0.reward != 0.100000001)) && false)"}
      l1: {reward: "c0"}
    edges:
      - {from: l1, to: l1, when: "(((s0 != (-50.25)) || (prev(K0) < 0.000000001)) or (s0 <= K2))", do: ["c0 = 0"]}
      - {from: l0, to: l0, when: "b0", do: ["c0 = c0 - 0.1", "c0 = 1"]}
      - {from: l0, to: l1, when: "((s0 > (-401/6)) and true)"}
  A2:
    initial: l2
    locations:
      l0: {reward: "A0.reward"}
      l1: {reward: "r1"}
      l2: {reward: "K0"}
    edges:
      - {from: l1, to: l0, when: "(A0.l2 || (not (s0 != K2)))", do: ["b2 = true", "b0 = (s1 == 0.000000001)"]}
      - {from: l1, to: l0, when: "true"}
      - {from: l2, to: l1, when: "b2", do: ["b0 = false", "c0 = c0 - 0.1"]}
      - {from: l1, to: l2, when: "(s0 < K0)"}
reward: {weights: {A0: 0.1, A1: 3, A2: 0.44999999999999999999}}
"""


def test_generated_4000572_exp_of_cos_of_a_signal():
    model = loads_model(FUZZ_4000572, "fuzz_4000572.yaml")
    r = answer(model, "sup: A1.reward", ROOMY)
    # A1 stays in l0 (b0 stays true): exp(cos(s1 - 2.5)), s1 <= 2e-9
    bracket_around(r, lambda: mpmath.exp(mpmath.cos(2 * mpmath.mpf(1) / 10 ** 9 - mpmath.mpf(5) / 2)))


def test_generated_4000021_clamp_of_reward():
    model = loads_model(FUZZ_4000021, "fuzz_4000021.yaml")
    assert_verdict(model, "E<> reward >= 0.3", "unreachable", OPTS)


def test_generated_4000307_exp_at_zero():
    model = loads_model(FUZZ_4000307, "fuzz_4000307.yaml")
    assert_verdict(model, "E<> A0.reward == 0.45", "reachable", OPTS)
