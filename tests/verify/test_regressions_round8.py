"""Crashes of the 61-minute fuzz run of 0301b23, on their shrunk models."""

from __future__ import annotations

from pathlib import Path

from movemo.lang.loader import load_model
from movemo.lang.properties import loads_properties
from movemo.verify.results import VerifyOptions
from movemo.verify.runner import verify_properties
from movemo.verify.sanity import run_sanity_checks

MODELS = Path(__file__).parent / "models_long_run"


def test_a_reward_read_through_an_int_variable_gets_its_closed_bounds_per_branch():
    """Seed 8000289: ``exp(ite(..., prev(min(s1)), cos(A7.reward)))`` with A7's reward
    ``abs(n1)`` (an int variable): the per-branch bound substituted a real leaf for an int
    symbol and Z3 refused ("mismatching sorts"), an InternalError. Such a leaf now gets no
    fact (sound, only looser)."""
    model = load_model(MODELS / "fuzz_8000289.yaml")
    props = loads_properties("A[] true\nA[] A8.reward < 1000\n", model, "q.q")
    res = verify_properties(model, props, VerifyOptions(depth=5, timeout=10.0, jobs=1))
    assert [r.verdict.value for r in res] == ["proved", "proved"], res
    found = run_sanity_checks(model, timeout=10.0, depth=3)
    assert not [f for f in found if f.severity == "error"], found
