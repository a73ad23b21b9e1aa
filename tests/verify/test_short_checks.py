"""Short solver checks run without Z3's Gröbner, Horner and tangent-lemma heuristics
(movemo.verify.engines._check).

Under a check with assumptions, the two heuristics of Z3's nonlinear arithmetic do not
look at the timeout: on fuzz seed 10000217 (products of ``(s0 / s0) ** 4``) three 1 s
tries of k = 0 took 9.2, 9.3 and 6.6 s, a 0.5 s search for an undefined step 10.3 s and
a 2 s k = 0 over the defined steps 16 s, so ``A[] !A0.l0``, violated at step 1, ended
``unknown (timeout)`` before BMC began. With the lemma terms built before the fork (the
runner's way), the 2 s k = 0 over the defined steps still took 11.2 s with Gröbner and
Horner off, in tangent lemmas that did not look at the fired timeout: the CI run of
e364354 then ran the second query of the test below out of its 20 s.
"""

from __future__ import annotations

import time
from pathlib import Path

from movemo.lang.loader import load_model
from movemo.lang.properties import loads_properties
from movemo.verify import engines
from movemo.verify.engines import Budget
from movemo.verify.results import VerifyOptions
from movemo.verify.runner import verify_properties

MODELS = Path(__file__).parent / "models_long_run"


class _Solver:
    """What ``_check`` asks of a solver: ``set`` and ``check`` (recorded)."""

    def __init__(self, takes: float = 0.0):
        self.params: dict = {}
        self.takes = takes

    def set(self, name, value):
        self.params[name] = value

    def check(self, *assumptions):
        time.sleep(self.takes)
        return "unknown"


def test_a_short_check_runs_without_the_two_heuristics_and_a_long_one_with_them():
    s = _Solver()
    engines._check(s, Budget(1.0))
    assert s.params["smt.arith.nl.grobner"] is False and s.params["smt.arith.nl.horner"] is False
    assert s.params["smt.arith.nl.tangents"] is False
    assert s.params["timeout"] <= 1000
    engines._check(s, Budget(10.0))
    assert s.params["smt.arith.nl.grobner"] is True and s.params["smt.arith.nl.horner"] is True
    assert s.params["smt.arith.nl.tangents"] is True


def test_a_solver_that_ran_past_its_timeout_runs_without_them_from_then_on(monkeypatch):
    monkeypatch.setattr(engines, "GROBNER_OVERRUN", 0.0)
    s = _Solver(takes=0.05)
    engines._check(s, Budget(0.001))   # 1 ms asked, 50 ms taken: an overrun
    s.takes = 0.0
    engines._check(s, Budget(10.0))
    assert s.params["smt.arith.nl.grobner"] is False and s.params["smt.arith.nl.horner"] is False
    assert s.params["smt.arith.nl.tangents"] is False


def test_a_check_over_the_defined_steps_ends_near_its_timeout_with_the_lemma_terms_built_first(monkeypatch):
    """The runner's order (lemmas, their terms built in this process, then the query):
    every solver check of ``A[] !A0.l0`` ends within 3 s of its timeout (one took 9.2 s
    past its 2 s with tangent lemmas on; 0.1 s without), and the query is violated."""
    from movemo.verify import runner
    from movemo.verify.invariants import prepare_lemma_terms

    model = load_model(MODELS / "fuzz_10000217.yaml")
    (prop,) = loads_properties("A[] !A0.l0\n", model, "q.q")
    options = VerifyOptions(depth=15, timeout=20.0, jobs=1)
    lemmas = runner.derive_lemmas(model, timeout=runner.lemma_seconds(model, options),
                                  meanwhile=lambda: prepare_lemma_terms(model))
    overruns: list[float] = []
    check = engines._check

    def timed(solver, budget, *assumptions):
        ms = budget.ms()
        t0 = time.monotonic()
        res = check(solver, budget, *assumptions)
        overruns.append(time.monotonic() - t0 - ms / 1000)
        return res

    monkeypatch.setattr(engines, "_check", timed)
    res = runner._check(model, prop, options, lemmas, Budget(options.timeout))
    assert res.verdict.value == "violated", res.reason
    assert overruns and max(overruns) < 3.0, overruns


def test_a_violation_at_step_1_is_found_where_the_heuristics_ran_past_every_timeout():
    model = load_model(MODELS / "fuzz_10000217.yaml")
    props = loads_properties("A[] !A0.l0\nE<> A3.l2 imply reward > 0.5\n", model, "q.q")
    res = verify_properties(model, props, VerifyOptions(depth=15, timeout=20.0, jobs=1))
    assert [r.verdict.value for r in res] == ["violated", "reachable"], [r.reason for r in res]
