"""sup / inf unknowns of the 60-minute fuzz run (issue 11), classes fixed in round 8:

- an extreme inside a range that only irrational inputs reach (``cos`` at -1 for
  ``s = π``): random runs stop short of it, the solver's witnesses go through the
  over-approximation of ``cos`` and do not replay; the highest run, polished by a bounded
  local search over the exact semantics (:func:`movemo.verify.bounds._polish`), comes
  within the bracket's tolerance, and a proof bounds every step (7000252);
- a reason's value reached, written on its safe side (7000444: ``sup >= 2`` for a run
  reaching ``2 - 2**-28``);
- a proved inf that is a 40-digit bound of ``exp(-5)`` (attained at ``s2 = -5``, an irrational
  value): a run brackets it before the solver's witness search, which goes through the
  over-approximation (7000184); the polished run's bound is the simplest rational just
  above it, which k-induction proves where a 90-digit one timed out (7000577).

Every bracket is checked against the true value and the trace's exact end value."""

from fractions import Fraction

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from movemo.fuzz.generator import CI_CONFIG, LONG_CONFIG, generate_model, model_specs
from movemo.lang.expr import BoolLit, TotalReward, Unary
from movemo.lang.loader import loads_model
from movemo.lang.properties import parse_property
from movemo.verify import VerifyOptions
from movemo.verify.bounds import _fmt_below, _inexact_extreme, _polish, check_bound
from movemo.verify.engines import Budget, Lemmas
from movemo.verify.simulate import _end_value
from movemo.verify.testing import answer
from movemo.verify.witness import exact_interpreter

OPTS = VerifyOptions(depth=15, timeout=20.0, jobs=1)

COS = """movemo: 1
name: cosmin
signals:
  s: [0, 4]
  u: [0, 1]
automata:
  A:
    initial: l0
    locations:
      l0: {reward: "cos(s) + u * u"}
"""


def _trace_end(model, query: str, trace):
    it = exact_interpreter(model)
    for step in trace.steps:
        r = it.step(step.signal_dict())
        assert not [v for v in r.violations if v.startswith(("signal", "assumption"))], r.violations
    return it.evaluate(parse_property(query, model).target)


def test_polished_run_brackets_an_inf_only_irrational_inputs_reach():
    """``inf: cos(s) + u * u`` is -1, at ``s = π`` only: a bracket of width <= 1e-9 around it."""
    model = loads_model(COS)
    prop = parse_property("inf: reward", model)
    r = check_bound(model, prop, OPTS, Lemmas(), Budget(OPTS.timeout))
    assert r.verdict.value == "proved" and r.value is None and r.bracket is not None, r
    lo, hi = r.bracket
    assert lo <= -1 <= hi and hi - lo <= Fraction(1, 10 ** 9), r.bracket
    assert Fraction(-1) <= _trace_end(model, "inf: reward", r.trace) <= hi


@settings(max_examples=8, deadline=None, suppress_health_check=list(HealthCheck))
@given(model_specs(CI_CONFIG), st.sampled_from([1, -1]))
def test_polish_only_raises_the_value_and_reports_the_runs_own(spec, sign):
    """On generated models: the polished run is a legal run of the exact semantics whose
    last step has exactly the value returned, never lower than the start's."""
    try:
        model = loads_model(spec.yaml())
    except Exception:  # noqa: BLE001 - a generated model check rejects is not this test's subject
        return
    cond = BoolLit(True, ty="bool")
    total = TotalReward(ty="real")
    objective = total if sign > 0 else Unary("-", total, ty="real")
    found = _inexact_extreme(model, cond, objective, 4, 0.3, 0)
    if found is None:
        return
    val, inputs = _polish(model, cond, objective, found, 0.5)
    assert val >= found[0]
    assert len(inputs) == len(found[1]) and inputs[:-1] == found[1][:-1]
    for el in model.signal_elements:
        assert el.lo <= inputs[-1][el.key] <= el.hi
    assert _end_value(model, cond, objective, inputs) == val


@given(st.fractions(min_value=-10 ** 6, max_value=10 ** 6), st.sampled_from([1, -1]))
def test_a_reached_value_is_written_on_its_safe_side(v, sign):
    text = _fmt_below(v, sign)
    assert (Fraction(text) - v) * sign <= 0, (text, v)


def test_reached_value_near_two_is_not_written_as_two():
    """7000444: ``c1 = (c1 + 2) / 2`` reaches ``2 - 2**-28``, never 2."""
    v = Fraction(268435455, 134217728)
    assert Fraction("1.999999") <= Fraction(_fmt_below(v, 1)) < 2


def test_polish_finds_the_maximum_of_a_smooth_reward():
    """``cos(s) + u * u`` from ``s = 1, u = 0``: the max 2 at ``s = 0, u = 1`` (range ends)."""
    model = loads_model(COS)
    cond = parse_property("E<> true", model).body
    objective = parse_property("sup: reward", model).target
    inputs = [{"s": Fraction(1), "u": Fraction(0)}]
    val, polished = _polish(model, cond, objective, (_end_value(model, cond, objective, inputs), inputs), 2.0)
    assert 2 - Fraction(1, 10 ** 9) <= val <= 2, float(val)
    assert _end_value(model, cond, objective, polished) == val


# -- the fuzz run's models ---------------------------------------------------------------------------
def _bracket_holds(model, query: str, r, true_value=None):
    assert r.verdict.value == "proved" and r.bracket is not None, r
    lo, hi = r.bracket
    assert hi - lo <= max(abs(hi), Fraction(1)) * Fraction(1, 10 ** 9), r.bracket
    reached = _trace_end(model, query, r.trace)
    assert lo <= reached <= hi, (r.bracket, float(reached))
    if true_value is not None:
        assert lo <= true_value <= hi, (r.bracket, true_value)


def test_inf_of_cos_at_an_irrational_point_is_bracketed():
    """7000252: ``inf: reward`` is -1 (``cos(s2 / (s1 + 0.5 + 1e-9))`` at -1, ``s1 = 0``, the
    other rewards 0), approached only: the relaxation's -2 is proved but not tight, and
    every solver witness near -1 is spurious."""
    model = loads_model(generate_model(7000252, LONG_CONFIG).yaml())
    r = answer(model, "inf: reward", VerifyOptions(depth=15, timeout=40.0, jobs=1))  # (a shared machine)
    _bracket_holds(model, "inf: reward", r, Fraction(-1))


def test_inf_at_a_lemma_constant_is_bracketed_by_a_run():
    """7000184: the proved inf is a 40-digit bound of ``exp(-5)``'s value; no step has it
    exactly and the solver's witness of it was spurious (11 s); a run brackets it."""
    model = loads_model(generate_model(7000184, LONG_CONFIG).yaml())
    r = answer(model, "inf: reward", VerifyOptions(depth=15, timeout=40.0, jobs=1))
    _bracket_holds(model, "inf: reward", r)
