"""Sanity parts with budgets (issue 11, fuzz seeds 4000172 and 4000460).

The model errors of SPEC 6 (division by zero, sqrt of a negative number, exp
overflow) are a sanity part of their own, ``errors``: a ``structure`` part that runs
out of time (seed 4000172: its locations and edges took past its limit) no longer
hides a reachable division by zero. A part that runs past its budget is killed and
says so; an ``errors`` part killed that way still gets a short search of the exact
semantics, whose run (if any) is an error with its trace.

The overruns are planted (a check made to sleep in the forked worker): they end at the
part's hard limit, whatever the machine's load.
"""

from __future__ import annotations

import time

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from movemo.fuzz import oracles
from movemo.fuzz.generator import LONG_CONFIG, generate_model
from movemo.lang.build import ModelBuilder
from movemo.lang.loader import loads_model
from movemo.lang.properties import parse_property
from movemo.verify import VerifyOptions, sanity, verify_properties
from movemo.verify.sanity import Finding, ordered, run_sanity_checks, unfinished

FAST = VerifyOptions(depth=4, timeout=1.0, jobs=1)


def _step2_division():
    """``1 / (2 - n)`` with ``n`` counting steps: undefined at step 2, not before."""
    b = ModelBuilder("div2", source="div2.yaml")
    b.signal("x", 0, 1)
    b.variable("n", "int", 0)
    a = b.automaton("A", "s")
    a.location("s", reward="1 / (2 - n) + x")
    a.edge("s", "s", do=["n = n + 1"])
    return b.build()


def _sleep(*_a, **_k):
    time.sleep(60)
    raise AssertionError("not killed")


def _verify(model, query="A[] x <= 1", options=FAST):
    out: list = []
    rs = verify_properties(model, [parse_property(query, model)], options, sanity=True, sanity_out=out)
    return rs, out


def _division_errors(model, findings):
    errs = [f for f in findings if f.kind == "division-by-zero" and f.severity == "error"]
    for f in errs:  # each comes with the run that reaches it (SPEC 6)
        assert oracles.check_error_trace(model, dict(f.data)["trace"]) == [], f
    return errs


def test_structure_overrun_does_not_hide_a_division(monkeypatch):
    """Seed 4000172's shape: the structure part runs past its limit; the division by zero
    at step 2 is still an error, from the errors part, and the cut part says so."""
    monkeypatch.setattr(sanity, "_locations_and_edges", _sleep)
    m = _step2_division()
    rs, out = _verify(m)
    assert rs[0].verdict.value == "proved"
    msgs = [f.message for f in out]
    assert "div2.yaml: sanity checks (structure) did not finish: timeout" in msgs, msgs
    [err] = _division_errors(m, out)
    assert "reached at step 2" in err.message, err


def test_errors_overrun_still_reports_the_division(monkeypatch):
    """The errors part itself killed at its limit: a warning that says so, and the
    exact-semantics search finds the division anyway (a real run, with its trace)."""
    monkeypatch.setattr(sanity, "_divisions", _sleep)
    m = _step2_division()
    _, out = _verify(m)
    msgs = [f.message for f in out]
    assert "div2.yaml: sanity checks (errors) did not finish: timeout" in msgs, msgs
    [err] = _division_errors(m, out)
    assert "by a run of the exact semantics" in err.message and dict(err.data)["step"] == 2, err


def test_every_part_ends_at_its_budget_and_says_so(monkeypatch):
    """All three parts stuck: each is killed at its limit and reported; the run ends."""
    for name in ("_locations_and_edges", "_divisions", "_reward_ranges"):
        monkeypatch.setattr(sanity, name, _sleep)
    b = ModelBuilder("stuck", source="stuck.yaml")
    b.signal("x", 0, 1)
    b.automaton("A", "s").location("s", reward="x")
    rs, out = _verify(b.build(), options=VerifyOptions(depth=2, timeout=0.5, jobs=1))
    assert rs[0].verdict.value in ("proved", "unknown")  # (unknown only past 0.5 s on a loaded machine)
    assert [f.message for f in out] == [f"stuck.yaml: sanity checks ({p}) did not finish: timeout"
                                        for p in ("errors", "structure", "rewards")]


def test_unfinished_under_a_deadline_only_says_so():
    """Under a deadline (which holds end to end) no search is added after it."""
    m = _step2_division()
    assert [f.message for f in unfinished(m, "errors", "deadline")] == [
        "div2.yaml: sanity checks (errors) did not finish: deadline"]
    assert len(unfinished(m, "errors", "timeout")) == 2


def test_errors_part_alone_finds_the_division():
    m = _step2_division()
    fs = run_sanity_checks(m, timeout=10, parts=("errors",))
    assert {f.kind for f in fs} == {"division-by-zero"}
    [err] = _division_errors(m, fs)
    assert "reached at step 2" in err.message


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(c=st.fractions(min_value=-2.5, max_value=3, max_denominator=7),
       where=st.sampled_from(["reward", "guard", "update"]))
def test_generated_divisions_need_no_structure_part(c, where):
    """``1 / (x - c)`` (reachable) in a reward, a guard or an update: the errors part
    alone reports it as an error whose run replays to the undefined step."""
    bad = f"1 / (x - ({c.numerator} / {c.denominator}))"
    b = ModelBuilder("gen_err")
    b.signal("x", -3, 3)
    b.variable("r", "real", 0)
    a = b.automaton("A", "s")
    a.location("s", reward=bad if where == "reward" else "r")
    a.edge("s", "s", when=f"{bad} > 0" if where == "guard" else "true", do=[f"r = {bad}"] if where == "update" else [])
    m = b.build()
    assert len(_division_errors(m, run_sanity_checks(m, timeout=10, parts=("errors",)))) == 1


def test_fuzz_seed_4000172_division_without_the_structure_part():
    """The long run's model: its division by zero is found by the errors part alone."""
    spec = generate_model(4000172, LONG_CONFIG)
    m = loads_model(spec.yaml(), "m.yaml")
    errs = _division_errors(m, run_sanity_checks(m, timeout=4, parts=("errors",)))
    assert errs and all(f.message.startswith("m.yaml:") for f in errs)


_KINDS = ("assume", "unreachable-location", "dead-edge", "overlapping-guards", "range", "invariant",
          "float-band", "sanity")


@given(structure=st.lists(st.sampled_from(_KINDS), max_size=8), errors=st.integers(0, 3),
       rewards=st.integers(0, 3))
def test_ordered_keeps_the_historical_order(structure, errors, rewards):
    """Structure findings up to the overlaps, then the model errors, then the rest of the
    structure, then the reward ranges; within a part the part's own order."""
    def f(kind, i):
        return Finding("warning", kind, f"{kind} {i}", "m.yaml")

    s = [f(k, i) for i, k in enumerate(structure)]
    e = [f("division-by-zero", i) for i in range(errors)]
    r = [f("reward-range", i) for i in range(rewards)]
    out = ordered({"rewards": r, "errors": e, "structure": s})
    head = [x for x in s if x.kind in sanity._BEFORE_ERRORS]
    assert out == head + e + [x for x in s if x not in head] + r
    assert ordered({"structure": s}) == head + [x for x in s if x not in head]
