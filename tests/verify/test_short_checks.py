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

import json
import subprocess
import sys
import time
from pathlib import Path

from movemo.verify import engines
from movemo.verify.engines import Budget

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


#: run in a fresh interpreter (as ``movemo verify`` is): on this model Z3's time depends
#: on the terms made before in the process (the order of their ids). In the whole
#: suite's process the query below once took its whole 20 s where a fresh process takes 3.
_DEFINED_STEPS = """
import json, sys, time
from movemo.lang.loader import load_model
from movemo.lang.properties import loads_properties
from movemo.verify import engines, runner
from movemo.verify.engines import Budget
from movemo.verify.invariants import prepare_lemma_terms
from movemo.verify.results import VerifyOptions

model = load_model(sys.argv[1])
(prop,) = loads_properties("A[] !A0.l0\\n", model, "q.q")
options = VerifyOptions(depth=15, timeout=20.0, jobs=1)
lemmas = runner.derive_lemmas(model, timeout=runner.lemma_seconds(model, options),
                              meanwhile=lambda: prepare_lemma_terms(model))
overruns = []
check = engines._check

def timed(solver, budget, *assumptions):
    ms = budget.ms()
    t0 = time.monotonic()
    res = check(solver, budget, *assumptions)
    overruns.append(time.monotonic() - t0 - ms / 1000)
    return res

engines._check = timed
res = runner._check(model, prop, options, lemmas, Budget(options.timeout))
print(json.dumps({"verdict": res.verdict.value, "reason": res.reason, "overruns": overruns}))
"""


def test_a_check_over_the_defined_steps_ends_near_its_timeout_with_the_lemma_terms_built_first():
    """The runner's order (lemmas, their terms built in this process, then the query):
    every solver check of ``A[] !A0.l0`` ends within 3 s of its timeout (one took 9.2 s
    past its 2 s with tangent lemmas on; 0.1 s without), and the query is violated."""
    out = subprocess.run([sys.executable, "-c", _DEFINED_STEPS, str(MODELS / "fuzz_10000217.yaml")],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["overruns"] and max(got["overruns"]) < 3.0, got
    assert got["verdict"] == "violated", got


def test_a_violation_at_step_1_is_found_where_the_heuristics_ran_past_every_timeout(tmp_path):
    """``movemo verify`` on both queries (a fresh process: see _DEFINED_STEPS)."""
    (tmp_path / "q.q").write_text("A[] !A0.l0\nE<> A3.l2 imply reward > 0.5\n")
    out = subprocess.run([sys.executable, "-m", "movemo", "verify", str(MODELS / "fuzz_10000217.yaml"),
                          str(tmp_path / "q.q"), "--json", "--depth", "15", "--timeout", "20", "--jobs", "1",
                          "--no-sanity"], capture_output=True, text=True, timeout=300)
    assert out.returncode in (0, 1), out.stderr
    got = json.loads(out.stdout)
    assert [r["verdict"] for r in got["results"]] == ["violated", "reachable"], got
