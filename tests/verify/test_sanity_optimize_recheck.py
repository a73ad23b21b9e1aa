"""A reward range from Z3's Optimize is a proved bound only once the solver proves it.

On a nonlinear cone Optimize can answer ``sat`` with a value that is no optimum: fuzz seed
8000352 (the 60-minute run of 0301b23) printed "the reward of A0 lies in [-1.00039e+09, 12]"
and "[..., 6.7e+08]", where trackPos = 1 gives 1e9 at step 1. The value is now rechecked
(``term > v`` must be unsat) before it is reported; otherwise the bisection, which only
moves on proofs, bounds the reward.
"""

from __future__ import annotations

from pathlib import Path

import z3

from movemo.lang.loader import load_model
from movemo.lang.properties import loads_properties
from movemo.verify import sanity
from movemo.verify.engines import check_property
from movemo.verify.results import VerifyOptions
from movemo.verify.runner import derive_lemmas

MODEL = Path(__file__).parent / "models_long_run" / "fuzz_8000352.yaml"


def _a0_range(model, lemmas):
    found = sanity.run_sanity_checks(model, timeout=20.0, lemmas=lemmas, parts=("rewards",))
    return next(dict(f.data)["range"] for f in found if f.kind == "reward-range" and dict(f.data)["automaton"] == "A0")


def test_an_optimum_optimize_made_up_is_not_reported(monkeypatch):
    model = load_model(MODEL)

    class _Wrong(z3.Optimize):  # an optimiser that stops at 12 (as Optimize did on this cone)
        def maximize(self, t):
            self._t = t
            return self

        minimize = maximize

        def check(self, *a):
            return z3.sat

        def value(self):
            return z3.RealVal(12)

    monkeypatch.setattr(sanity.z3, "Optimize", _Wrong)
    lo, hi = _a0_range(model, derive_lemmas(model))
    assert hi >= 999999999 and lo <= -1000394545  # trackPos = 1 (-1) at step 1: about +1e9 (-1e9 - 394546)


def test_the_fuzz_sequence_gives_a_range_that_holds():
    """The sequence of the fuzz run: a query answered by simulation, then the reward ranges."""
    model = load_model(MODEL)
    lemmas = derive_lemmas(model)
    (p,) = loads_properties("E<> c0 >= 0.45\n", model, "q.q")
    assert check_property(model, p, VerifyOptions(depth=15, timeout=20, jobs=1), lemmas).verdict.value == "reachable"
    lo, hi = _a0_range(model, lemmas)
    assert hi >= 999999999 and lo <= -1000394545
