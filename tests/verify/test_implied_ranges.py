"""Signal ranges implied by the assumptions (issue 11; movemo.verify.implied).

Fuzz seed 7000075: ``exp(speedX)`` with speedX declared [0, 200], and the assumption
``abs(speedX) <= (-trackPos)``, trackPos in [-3, 3], which keeps speedX in [0, 3]. The
closed bound of exp started from the declared range (exp(200)), so ``A[] reward < 1000``
ended ``unknown`` (spurious counterexamples that never converged). The encoder now notes
the implied range on its step inputs (reals only).

Soundness: every point that meets the declared ranges and the assumptions in the exact
reference semantics lies inside the implied ranges (probed at the ends of both ranges,
just beyond the implied ends, at points Z3 finds, on generated models and hand-written
ones). Seeds 7000341 and 7000702 (an ``assume`` equating a signal and exp of a rational
argument): no rational input meets them, so no trace can show the violation a real run
has; the verdict must stay ``unknown`` (never ``proved``).
"""

from __future__ import annotations

import random
from fractions import Fraction

import z3
from hypothesis import HealthCheck, given, settings

from movemo import loads_model
from movemo.errors import MovemoError
from movemo.fuzz.generator import LONG_CONFIG, generate_model, model_specs
from movemo.lang.model import Model
from movemo.semantics import evaluate
from movemo.trace import Step
from movemo.verify import VerifyOptions
from movemo.verify.encode import Encoder, value_of
from movemo.verify.implied import implied_ranges
from movemo.verify.testing import answer, assert_verdict
from movemo.verify.witness import UNDEFINED

OPTS = VerifyOptions(depth=15, timeout=20.0, jobs=1)
DELTAS = (Fraction(1, 10 ** 9), Fraction(1, 1000), Fraction(1, 2), Fraction(1))

SPEED = """movemo: 1
name: speed
signals:
  trackPos: [-3, 3]
  speedX: [0, 200]
assume:
  - "(abs(speedX) <= (-trackPos))"
  - "speedX - prev(speedX) <= 101"
automata:
  A0:
    initial: l0
    locations:
      l0: {reward: "exp(speedX) + sqrt(speedX)"}
"""


def _holds(model: Model, now: dict, prev: dict) -> bool | None:
    """Whether every assumption holds at ``now`` (prev values ``prev``), exactly; None
    where one is undefined there."""
    st = Step(1, dict(now), {}, {}, {}, {})
    try:
        return all(bool(evaluate(model, a, st, prev, exact=True)) for a in model.assumptions)
    except UNDEFINED:
        return None


def _inside(model: Model, ranges, now: dict) -> bool:
    return all(lo <= now[k] <= hi for k, (lo, hi) in ranges.items())


def _z3_point(model: Model) -> dict[str, Fraction] | None:
    """A point Z3 finds for the ranges and the assumptions (over-approximated where
    transcendental: it need not meet them exactly; the probe checks)."""
    enc = Encoder(model, tag="probe", implied=False)
    sig = enc.inputs(1)
    s = z3.Solver()
    s.set("timeout", 500)
    s.add(enc.environment(sig, sig))
    if s.check() != z3.sat:
        return None
    m = s.model()
    return {el.key: value_of(m.eval(sig[el.key], model_completion=True)) for el in enc.elements}


def _candidates(model: Model, ranges, rng: random.Random) -> dict[str, list[Fraction]]:
    """Per element: the declared ends, the implied ends and values just beyond them, a
    random value (all inside the declared range)."""
    out = {}
    for el in model.signal_elements:
        vals = {el.lo, el.hi, el.lo + (el.hi - el.lo) * Fraction(rng.randrange(1001), 1000)}
        if el.key in ranges:
            lo, hi = ranges[el.key]
            vals |= {lo, hi, *(lo - d for d in DELTAS), *(hi + d for d in DELTAS)}
        out[el.key] = sorted(v for v in vals if el.lo <= v <= el.hi)
    return out


def check_sound(model: Model, ranges, seed: int = 0, probes: int = 300) -> int:
    """Probe points: each that meets the assumptions must lie inside ``ranges``. Returns
    how many probes met them (so a test can see it probed something)."""
    rng = random.Random(seed)
    cand = _candidates(model, ranges, rng)
    keys = [el.key for el in model.signal_elements]
    bases = [p for p in [_z3_point(model)] if p is not None]
    met = 0
    for i in range(probes):
        if bases and i % 2:
            now = dict(bases[0])
            k = keys[i % len(keys)]
            now[k] = rng.choice(cand[k])  # one element moved, off Z3's point
        else:
            now = {k: rng.choice(cand[k]) for k in keys}
        prev = {k: rng.choice(cand[k]) for k in keys} if i % 3 else dict(now)
        ok = _holds(model, now, prev)
        if ok:
            met += 1
            assert _inside(model, ranges, now), (model.assumption_texts, ranges, now, prev)
    return met


# -- the regression (fuzz seed 7000075) ---------------------------------------------------
def test_speed_range_is_implied():
    m = loads_model(SPEED)
    r = implied_ranges(m, range(len(m.assumptions)))
    assert r == {"speedX": (Fraction(0), Fraction(3)), "trackPos": (Fraction(-3), Fraction(0))}
    assert check_sound(m, r) > 0


def test_speed_reward_bound_is_proved():
    m = loads_model(SPEED)
    assert_verdict(m, "A[] A0.reward < 1000", "proved", OPTS)
    # the bound is tight: exp(3) + sqrt(3) = 21.82 is reached, 22 is not
    assert_verdict(m, "E<> A0.reward > 21.8", "reachable", OPTS)
    assert_verdict(m, "E<> A0.reward > 22", "unreachable", OPTS)


def test_strict_bounds_and_prev_stay_sound():
    """A strict bound's end (Optimize's ``3 - epsilon``) is proved and kept; a bound
    through prev(...) narrows nothing (the previous value is free)."""
    m = loads_model("""movemo: 1
name: strict
signals:
  x: [-10, 10]
  y: [-10, 10]
  z: [0, 5]
assume:
  - "x < 3"
  - "y > -2 || y > 5"
  - "z <= prev(z) + 1"
automata:
  A:
    initial: l0
    locations:
      l0: {reward: "x"}
""")
    r = implied_ranges(m, (0, 1, 2))
    assert r == {"x": (Fraction(-10), Fraction(3)), "y": (Fraction(-2), Fraction(10))}
    assert check_sound(m, r) > 0


def test_float64_and_opt_out_use_declared_ranges():
    """float64 assumptions may hold where the real ones do not; a solver asserting the
    step constraints under the declared ranges alone opts out."""
    m = loads_model(SPEED)
    assert Encoder(m).implied
    assert Encoder(m, float64=True).implied == {}
    assert Encoder(m, implied=False).implied == {}
    enc = Encoder(m, implied=False)
    lo, hi = enc.interval(enc.inputs(1)["speedX"]) or (None, None)
    assert (lo, hi) == (Fraction(0), Fraction(200))


def test_undefined_assumption_still_found():
    """The search for undefined assumptions asserts the step under the declared ranges
    only: s0 >= 0.5 implies s0 in [0.5, 1]; noted on the step input, the reward's
    exp(s0 + 0) got the closed bound [1.64, e], which (through exp's monotonicity) hid the
    sqrt of exp(s0) - 1.5 < 0 at s0 < 0.4, where the reference semantics evaluates it too
    (the search found nothing with ``implied=True`` there)."""
    from movemo.verify.sanity import run_sanity_checks

    m = loads_model("""movemo: 1
name: a
signals:
  s0: [-1, 1]
assume:
  - "s0 >= 0.5"
  - "sqrt(exp(s0) - 1.5) >= 0"
automata:
  A1:
    initial: l0
    locations:
      l0: {reward: "exp(s0 + 0)"}
""", "a.yaml")
    assert implied_ranges(m, (0, 1)) == {"s0": (Fraction(1, 2), Fraction(1))}
    errs = [f.message for f in run_sanity_checks(m, timeout=10.0, depth=3) if f.severity == "error"]
    assert any("sqrt of a negative number in the assumption" in e for e in errs), errs


# -- the spurious class of seeds 7000341 and 7000702 ----------------------------------------
EXP_EQ = """movemo: 1
name: expeq
signals:
  s0: [-1e9, 1e9]
  s1: [0, 1]
assume:
  - "(s1 != 0)"
  - "(s0 == exp(clamp(s0, -20, 5)))"
automata:
  A1:
    initial: l0
    locations:
      l0: {reward: "s1"}
"""


def test_exp_equation_range_is_sound():
    """s0 == exp(clamp(s0, -20, 5)) holds only at s0 = e^5 (irrational): the implied range
    must contain it, and no rational input meets the assumption."""
    m = loads_model(EXP_EQ)
    r = implied_ranges(m, range(len(m.assumptions)))
    lo, hi = r["s0"]
    assert lo <= Fraction(148413159102576603421, 10 ** 18) <= hi  # e^5 = 148.41315910257660342...
    assert check_sound(m, r) == 0


def test_exp_equation_is_never_proved():
    """A real run exists (s0 = e^5, s1 in (0, 1]) and violates the query, but no trace with
    rational signals shows it: unknown, never proved."""
    r = answer(loads_model(EXP_EQ), "A[] A1.reward < -1", OPTS)
    assert r.verdict.value in ("unknown", "violated"), r


# -- generated models ---------------------------------------------------------------------
@settings(max_examples=25, deadline=None, suppress_health_check=list(HealthCheck))
@given(model_specs())
def test_implied_ranges_sound_on_generated_models(spec):
    try:
        m = loads_model(spec.yaml())
    except MovemoError:
        return  # the generator writes some invalid models on purpose (the loader's tests)
    r = implied_ranges(m, range(len(m.assumptions)))
    if not m.assumptions:
        assert r == {}
    for k, (lo, hi) in r.items():
        el = next(e for e in m.signal_elements if e.key == k)
        assert el.lo <= lo <= hi <= el.hi
    check_sound(m, r, probes=60)


def test_implied_ranges_sound_on_long_run_models():
    """Seeded models of the long run's configuration whose assumptions narrow a range."""
    narrowed = 0
    for seed in (23, 26, 27, 7000075):
        m = loads_model(generate_model(seed, LONG_CONFIG).yaml())
        r = implied_ranges(m, range(len(m.assumptions)))
        narrowed += bool(r)
        check_sound(m, r, seed=seed, probes=120)
    assert narrowed >= 3
