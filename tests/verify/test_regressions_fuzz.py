"""Regressions found by the long fuzz run (benchmarks/fuzz.py), one test per class."""

from __future__ import annotations

from fractions import Fraction

import pytest

from movemo import loads_model
from movemo.lang.properties import parse_property
from movemo.verify.engines import Budget, Lemmas, check_property
from movemo.verify.results import Verdict, VerifyOptions

OPTS = VerifyOptions(depth=4, timeout=20.0, jobs=1)


def ask(text: str, query: str):
    model = loads_model(text, "m.yaml")
    prop = parse_property(query, model)
    return check_property(model, prop, OPTS, Lemmas(), Budget(OPTS.timeout))


@pytest.mark.parametrize("assume", ["s0 == sin(v[0])", "s0 == cos(v[0]) - 0.8", "s0 == exp(v[0]) - 1"])
def test_candidate_breaking_a_transcendental_assumption_is_spurious_not_a_crash(assume):
    # A rational s0 equals sin(v) only for an irrational v: every candidate the solver
    # finds through the bounds of sin breaks the real assumption; before, an
    # InternalError ("trace ... does not replay: assumption violated").
    text = ("movemo: 1\nsignals:\n  s0: [0.1, 0.3]\n  v: {shape: 1, range: [0, 0.45]}\n"
            f"assume: [\"{assume}\"]\n"
            "automata:\n  A0:\n    initial: l0\n    locations: {l0: {reward: '0'}}\n")
    r = ask(text, "A[] false")
    assert r.verdict in (Verdict.UNKNOWN, Verdict.VIOLATED)
    if r.verdict is Verdict.UNKNOWN:
        assert "spurious" in r.reason


SIN_DIVISOR = """movemo: 1
signals:
  s1: [-3, 3]
automata:
  A:
    initial: l0
    locations:
      l0: {reward: "0"}
      l1: {reward: "sin((s1 <= 0.33) ? s1 : s1 ** 3) ** (-2)"}
    edges:
      - {from: l0, to: l1}
"""


def test_a_division_error_claim_comes_with_a_run_that_divides_by_zero():
    # before: the solver's case through the bounds of sin (s1 = 3, where sin(27) != 0)
    # was attached as the "run that reaches" the division by zero, which it did not
    from movemo.semantics import Interpreter
    from movemo.verify.sanity import run_sanity_checks
    from tests.verify.test_regressions_issue11 import exact_signals

    model = loads_model(SIN_DIVISOR, "m.yaml")
    [f] = [f for f in run_sanity_checks(model, timeout=20) if f.kind == "division-by-zero"]
    if f.severity != "error":
        assert "may happen" in f.message or "not excluded" in f.message
        return
    steps = dict(f.data)["trace"]["steps"]
    it = Interpreter(model, exact=True)
    for s in steps[:-1]:
        it.step(exact_signals(s))
    with pytest.raises((ZeroDivisionError, ValueError)):
        it.step(exact_signals(steps[-1]))


def test_exact_values_too_long_to_write_keep_their_float(tmp_path):
    # exp(10000) over the reals has 4,343 digits: Python refuses to print it, and the
    # trace reader accepts at most EXACT_DIGITS per side; before, a ValueError traceback
    import json
    import subprocess
    import sys

    (tmp_path / "m.yaml").write_text("movemo: 1\nsignals: {x: [0, 10000]}\nvariables: {v: {type: real, init: 0}}\n"
                                     "automata:\n  A:\n    initial: s\n    locations: {s: {reward: 1}}\n"
                                     "    edges:\n      - {from: s, to: s, do: [\"v = exp(x)\"]}\n")
    (tmp_path / "p.q").write_text("E<> v > 1e300\n")
    out = subprocess.run([sys.executable, "-m", "movemo", "verify", str(tmp_path / "m.yaml"), str(tmp_path / "p.q"),
                          "--json"], capture_output=True, text=True, timeout=300)
    assert "Traceback" not in out.stderr, out.stderr
    doc = json.loads(out.stdout)
    assert out.returncode == 2  # exp overflows float64: a model error
    assert any(f["kind"] == "exp-overflow" and f["severity"] == "error" for f in doc["sanity"])


def test_trace_writer_never_writes_more_digits_than_the_reader_takes():
    from fractions import Fraction

    from movemo.verify.results import EXACT_DIGITS, _put

    out: dict = {}
    _put(out, "r", Fraction(3 ** 5000, 7))
    assert "r_exact" not in out and out["r"] is None
    _put(out, "s", Fraction(1, 3))
    assert out["s_exact"] == "1/3"
    big = Fraction(10 ** (EXACT_DIGITS - 1) + 1, 3)
    _put(out, "t", big)
    assert Fraction(out["t_exact"]) == big


def test_sqrt_of_a_negative_number_in_an_invariant_is_a_model_error():
    # the reference semantics evaluates every current location's invariant after the
    # step; before, the sanity checks' scan skipped invariants (exit 0, a warning only)
    from movemo.verify.sanity import run_sanity_checks

    model = loads_model("movemo: 1\nsignals: {x: [-100, -0.5]}\nautomata:\n  A:\n    initial: s\n"
                        "    locations: {s: {reward: 1, invariant: \"sqrt(x) <= 3\"}}\n", "m.yaml")
    errors = [f for f in run_sanity_checks(model, timeout=20) if f.severity == "error"]
    assert errors and "the invariant of A.s" in errors[0].message
    assert errors[0].message.startswith("m.yaml:")


def test_exact_exp_of_a_huge_argument_is_refused_at_once():

    from movemo.semantics import Interpreter

    model = loads_model("movemo: 1\nsignals: {x: [0, 1e12]}\nautomata:\n  A:\n    initial: s\n"
                        "    locations: {s: {reward: 0}, t: {reward: 1}}\n"
                        "    edges:\n      - {from: s, to: t, when: \"exp(x) > 1e300\"}\n", "m.yaml")
    with pytest.raises(ValueError, match="exp overflow"):
        Interpreter(model, exact=True).step({"x": 10 ** 12})
    assert Interpreter(model, exact=True).step({"x": 2000}).locations == {"A": "t"}


def test_interval_of_a_division_by_an_empty_interval_is_unbounded():
    # (run60, seed 1000323) a variable whose interval is empty (lo > hi: no state reaches
    # it) as a divisor: `1 / b[1]` divided by zero inside the interval analysis
    from fractions import Fraction

    from movemo.verify.invariants import INF, _Interval

    model = loads_model("movemo: 1\nsignals: {x: [1, 2]}\nvariables: {v: {type: real, init: 1}}\n"
                        "automata:\n  A:\n    initial: s\n    locations: {s: {reward: \"x / v\"}}\n", "m.yaml")
    reward = model.automata[0].locations[0].reward
    assert _Interval(model, {"v": (Fraction(5), Fraction(0))}).walk(reward) == (INF, INF)
    assert _Interval(model, {"v": (Fraction(1), Fraction(2))}).walk(reward) == (Fraction(1, 2), Fraction(2))


def test_a_lasso_into_a_division_by_zero_is_no_crash():
    # (run60, seed 1000415) the lasso search found a loop whose exact replay divides by
    # zero: an InternalError before; runs that divide by zero are no infinite runs
    from movemo.verify.runner import verify_property

    model = loads_model("movemo: 1\nsignals: {s0: [-1, 1]}\nautomata:\n  A:\n    initial: s\n"
                        "    locations: {s: {reward: \"1 / s0\"}}\n", "m.yaml")
    r = verify_property(model, parse_property("A<> s0 + s0 > 0", model), OPTS)
    assert r.verdict in (Verdict.VIOLATED, Verdict.UNKNOWN)
    if r.verdict is Verdict.VIOLATED:
        assert r.trace is not None and r.trace.loop_start is not None
        assert all(st.signal_dict()["s0"] != 0 for st in r.trace.steps)


def test_check_property_refuses_the_kinds_it_does_not_decide():
    text = "movemo: 1\nsignals: {x: [0, 1]}\nautomata:\n  A:\n    initial: s\n    locations: {s: {reward: 0}}\n"
    for q in ("A<> x > 0", "E[] x > 0", "x > 0 --> x < 1", "sup: x"):
        with pytest.raises(ValueError, match="decides A"):
            ask(text, q)


def test_no_point_fact_for_exp_of_a_huge_argument():
    # (run60, seed 1000298) refining exp at a solver point of 1e4 built a 4,300-digit
    # rational literal: ValueError inside Z3's RealVal
    from fractions import Fraction

    import z3

    from movemo.verify.transcend import local_bound

    a, y = z3.Reals("a y")
    assert z3.is_true(local_bound("exp", a, y, Fraction(10 ** 4)))
    assert not z3.is_true(local_bound("exp", a, y, Fraction(3)))


def test_solver_rationals_of_thousands_of_digits_convert():
    # (run60, seed 1000194) a reward-range bisection read a 5,160-digit rational from
    # Z3's model: Python's 4,300-digit int/str limit raised ValueError
    from fractions import Fraction

    import z3

    from movemo.verify.encode import value_of

    big = 7 ** 6000  # 5,071 digits
    assert value_of(z3.simplify(z3.RealVal(big) / 3)) == Fraction(big, 3)


def test_exact_exp_of_a_hugely_negative_argument_is_tiny_and_positive():
    # (run60, seed 1000221) exp(-1e12) made Fraction(2) ** -1.4e12: the search hung
    from movemo.semantics import EXP_EXACT_TINY, ExactOps

    assert ExactOps.fn("exp", Fraction(-10 ** 12)) == EXP_EXACT_TINY > 0
    assert 0 < ExactOps.fn("exp", Fraction(-2000)) < Fraction(1, 2 ** 2000)


REUSED_ID = """movemo: 1
name: fuzz
signals:
  v: {shape: 2, range: [0, 1e-6]}
automata:
  A2:
    initial: l0
    locations:
      l0: {reward: "(v[1] / 1e-9)"}
    edges:
      - {from: l0, to: l0, when: "(sqrt((2 + v[0])) == (1/3))"}
"""


def test_an_interval_is_never_read_under_a_reused_term_id():
    """Seed 3000005, shrunk: the encoder's interval cache was keyed by Z3 term ids, which Z3
    hands to new terms once a term is freed; ``2 + v[0]`` got the [0, 2e-6] of another term,
    its sqrt a bound near 0, and the false ``A[] A2.reward < 10`` (v[1] = 1e-6 pays 1000) was
    printed ``proved``. Through the runner (Houdini, shared bases), as the fuzzer ran it."""
    from movemo.verify.runner import verify_properties

    model = loads_model(REUSED_ID, "m.yaml")
    props = [parse_property(q, model) for q in ("A[] A2.reward < 10", "A[] A2.reward <= 1000",
                                                "E<> A2.reward > 999")]
    # (which terms are freed when depends on the run: both of these showed the false proof)
    [alone] = verify_properties(model, props[:1], VerifyOptions(depth=15, timeout=20.0, jobs=1))
    assert alone.verdict == Verdict.VIOLATED
    got = [r.verdict for r in verify_properties(model, props, VerifyOptions(depth=15, timeout=20.0, jobs=2))]
    assert got == [Verdict.VIOLATED, Verdict.PROVED, Verdict.REACHABLE]


def test_sqrt_of_a_square_is_exact_and_its_inputs_are_found():
    """Seed 3000054: the assumption ``sqrt(abs(s0)) == K0`` (K0 = 0.1 + 1e-9) holds for
    s0 = ±K0², but the exact semantics computed sqrt to 60 binary digits, never exactly
    K0, and every candidate was `spurious`; now a rational square has its exact root and
    the refinement asserts sqrt's definition y * y == a."""
    from movemo.semantics import ExactOps

    k = Fraction(100000001, 10 ** 9)
    assert ExactOps.fn("sqrt", k * k) == k and ExactOps.fn("sqrt", Fraction(2)) ** 2 != 2  # (irrational: 60 digits)
    text = ("movemo: 1\nconstants: {K0: \"0.1 + 1e-9\"}\nsignals:\n  s0: [-0.45, 0.45]\n  s2: [1e-9, 2e-9]\n"
            "assume: [\"sqrt(abs(s0)) == K0\"]\n"
            "automata:\n  A0:\n    initial: l0\n    locations: {l0: {reward: 's0'}}\n")
    r = ask(text, "E<> s2 != 1/750000000")
    assert r.verdict is Verdict.REACHABLE, r.reason
    assert abs(Fraction(r.trace.steps[0].signals["s0"])) == k * k
