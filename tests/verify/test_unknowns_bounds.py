"""sup / inf that used to end ``unknown`` although the answer is cheap (issue 11, item 5):
an irrational value (``sup: sqrt(7)``) and a supremum approached but not reached through
transcendental terms are answered with a proved bracket (SPEC 4.1): ``hi`` bounds every
step (checked here by exact runs that try to go beyond it), a replayed trace reaches ``lo``
(checked by replaying it), and the bracket is within 1e-9 relative."""

import math
from fractions import Fraction

import mpmath
from hypothesis import given, settings
from hypothesis import strategies as st

from movemo.lang.build import ModelBuilder
from movemo.lang.properties import parse_property
from movemo.semantics import Interpreter
from movemo.verify import VerifyOptions
from movemo.verify.bounds import BRACKET_REL
from movemo.verify.testing import answer

OPTS = VerifyOptions(depth=8, timeout=20.0, jobs=1)


def one_location(name: str, reward: str, signals: dict, assume: str | None = None):
    """One automaton in one location paying ``reward``, over ``signals`` (name -> (lo, hi))."""
    b = ModelBuilder(name)
    for sig, (lo, hi) in signals.items():
        b.signal(sig, lo, hi)
    if assume is not None:
        b.assume(assume)
    a = b.automaton("A", "s")
    a.location("s", reward=reward)
    a.edge("s", "s")
    return b.build()


def encloses(lo: Fraction, exact, hi: Fraction) -> bool:
    """``lo <= exact <= hi`` with ``exact`` an mpmath number (compared in the current precision)."""
    return mpmath.mpf(lo.numerator) / lo.denominator <= exact <= mpmath.mpf(hi.numerator) / hi.denominator


def plain():
    """One automaton with reward x over x in [0, 1]: no model error, every step reachable."""
    return one_location("plain", "x", {"x": (0, 1)})


def open_top():
    """v = x on steps where x < 1 (and exp(x) > 0, which keeps Optimize off the exact path),
    else 0: sup 1 is approached, never attained."""
    b = ModelBuilder("open_top")
    b.signal("x", 0, 1)
    b.variable("v", "real", 0)
    a = b.automaton("A", "s")
    a.location("s", reward="v")
    a.edge("s", "s", when="x < 1 && exp(x) > 0", do=["v = x"])
    a.edge("s", "s", do=["v = 0"])
    return b.build()


def end_value(model, trace, query: str) -> Fraction:
    """The target's exact value at the trace's last step (the trace replays, φ holds there)."""
    p = parse_property(query, model)
    assert p.target is not None
    it = Interpreter(model, exact=True)
    for s in trace.steps:
        r = it.step(s.signal_dict())
        assert not [v for v in r.violations if v.startswith(("signal", "assumption"))], r.violations
    assert it.evaluate(p.body)
    return Fraction(it.evaluate(p.target))


def check_bracket(model, query: str, r, true_value: Fraction | None = None) -> tuple[Fraction, Fraction]:
    assert r.verdict.value == "proved", r
    assert r.value is None and r.bracket is not None, r  # neither end is claimed to be the value
    lo, hi = r.bracket
    proved_end = hi if query.startswith("sup") else lo
    assert lo <= hi and hi - lo <= max(max(abs(hi), abs(lo)) * BRACKET_REL, 3 * Fraction(math.ulp(float(proved_end))))
    assert Fraction(float(lo)) == lo and Fraction(float(hi)) == hi  # float64 ends: the JSON numbers are exact
    j = r.to_json()
    assert j["bracket_exact"] == [str(lo), str(hi)] and "value" not in j
    reached = end_value(model, r.trace, query)
    if query.startswith("sup"):
        assert reached >= lo
    else:
        assert reached <= hi
    if true_value is not None:
        assert lo <= true_value <= hi
    return lo, hi


def test_sqrt_of_a_constant_is_a_tight_bracket():
    """sup: sqrt(7) is irrational: a bracket far narrower than a float64 ulp around it."""
    m = plain()
    r = answer(m, "sup: sqrt(7)", OPTS)
    lo, hi = check_bracket(m, "sup: sqrt(7)", r)
    root = mpmath.mpf(7) ** mpmath.mpf("0.5")
    with mpmath.workdps(80):
        assert encloses(lo, mpmath.sqrt(7), hi)
    assert float(lo) <= float(root) <= float(hi)
    assert "sup in [" in r.reason


def test_open_supremum_through_a_transcendental_guard():
    """sup 1 of an open set with exp in the cone: no exact tightness proof, a bracket [a, 1]."""
    m = open_top()
    r = answer(m, "sup: reward", OPTS)
    lo, hi = check_bracket(m, "sup: reward", r, Fraction(1))
    assert hi == 1 and lo < 1


@settings(max_examples=4, deadline=None)
@given(st.sampled_from(["sqrt", "exp", "tanh"]), st.fractions(Fraction(1, 10), Fraction(5), max_denominator=20),
       st.sampled_from(["sup", "inf"]))
def test_generated_closed_transcendental_targets(fn, c, kind):
    """A closed expression fn(c) (generated): its value lies in the bracket (mpmath at 80 digits)."""
    m = plain()
    query = f"{kind}: {fn}({c.numerator}/{c.denominator})"
    r = answer(m, query, OPTS)
    with mpmath.workdps(80):
        exact = getattr(mpmath, fn)(mpmath.mpf(c.numerator) / c.denominator)
        if r.value is not None:  # a rational value (sqrt(4)): exactly it, attained
            assert r.verdict.value == "proved" and r.attained
            assert mpmath.mpf(r.value.numerator) / r.value.denominator == exact
            return
        lo, hi = check_bracket(m, query, r)
        assert encloses(lo, exact, hi)


def ratio():
    """reward = prev(a) / a with a in (0.15, 0.45] (an assumption): sup 3 as a -> 0.15 after
    a = 0.45, approached, never reached; Optimize gives up on the division and runs only climb
    towards 3 (the class of fuzz seed 2000129): the simplest rational above them is proved."""
    return one_location("ratio", "prev(a) / a", {"a": (0, 0.45)}, assume="a > 0.15")


def test_open_supremum_of_a_ratio_is_bracketed_at_the_simple_bound():
    m = ratio()
    r = answer(m, "sup: reward", OPTS)
    _lo, hi = check_bracket(m, "sup: reward", r, Fraction(3))
    assert hi == 3


def closed_exp():
    """inf of exp(sqrt(1e-9) + 1e-9) + x * x / (abs(x) + 0.5): the closed exp term is irrational
    (the class of fuzz seed 2000126, where only its 40-digit encoding makes a proof possible)."""
    return one_location("closed_exp", "exp(sqrt(1e-9) + 1e-9) + x * x / (abs(x) + 0.5)", {"x": (-1, 1)})


def test_inf_of_a_closed_transcendental_term_is_bracketed():
    m = closed_exp()
    r = answer(m, "inf: reward", OPTS)
    with mpmath.workdps(80):
        exact = mpmath.exp(mpmath.sqrt(mpmath.mpf(10) ** -9) + mpmath.mpf(10) ** -9)
        lo, hi = check_bracket(m, "inf: reward", r)
        assert encloses(lo, exact, hi)


def exp_end():
    """sup of exp(s) + t over s in [0, 0.3], t in [0, 1/2]: attained at the range ends, irrational
    (the class of fuzz seed 2000157: exp of a signal is bounded by its range's ends)."""
    return one_location("exp_end", "exp(s) + t", {"s": (0, 0.3), "t": (0, 0.5)})


def test_sup_of_exp_at_a_range_end_is_bracketed():
    m = exp_end()
    r = answer(m, "sup: reward", OPTS)
    with mpmath.workdps(80):
        exact = mpmath.exp(mpmath.mpf(3) / 10) + mpmath.mpf(1) / 2
        lo, hi = check_bracket(m, "sup: reward", r)
        assert encloses(lo, exact, hi)


def test_a_bound_over_runs_that_all_divide_by_zero_is_the_model_error():
    """Every run divides by zero at step 1 (x is always 0; fuzz seeds 2000018, 2000182): the
    proved bound is attained by no step, and the answer is the model error (exit 2), not a
    bound and not ``unknown (sup <= ... proved; no replayed step attains it)``."""
    m = one_location("zero", "1 / x", {"x": (0, 0)})
    r = answer(m, "sup: sqrt(7)", OPTS)
    assert r.model_error is not None and "division by zero" in r.model_error, r
    assert r.value is None and r.bracket is None


def test_gave_up_with_a_reachable_division_is_the_model_error():
    """exp(1/1000) ** 2 - x ** (-2) over x in [0, 0.3] (fuzz seed 2000469): Optimize gives up and
    no run value is exact; x = 0 divides by zero at step 1: that model error is the answer."""
    m = one_location("gave_up", "exp(1/1000) ** 2 - x ** (-2)", {"x": (0, 0.3)})
    r = answer(m, "sup: reward", OPTS)
    assert r.model_error is not None and "division by zero" in r.model_error, r
