"""Runs of the simulation with their next step solved (movemo.verify.shoot), and the
quick falsification of an ``A[]`` query whose k = 0 check is hard
(movemo.verify.engines._falsify_hard).

A goal deep in a run that needs one exact input at its end is out of reach of BMC (15
steps) and of random inputs alike: ``reward != 9.123456789`` with a reward ``c + x`` at
``dt = 0.2`` is violated only from step 41 on, and only where ``x`` is exactly
``9.123456789 - c``. Fuzz seed 15000571 has the same shape (``A0.reward != 10``, violated
at step 43 with ``s1 = 0.4 - 1e-9``); fuzz seed 15000213's ``A[] !A2.l0`` is violated at
step 2, but k = 0's checks took 19.5 s of its 20 (each ran seconds past its timeout) before
BMC began. Everything found this way is replayed in the exact semantics like every trace.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from fractions import Fraction
from pathlib import Path

from movemo import load_model, loads_model
from movemo.lang.properties import parse_property
from movemo.verify import simulate, witness
from movemo.verify.engines import Budget, Lemmas, _Search
from movemo.verify.results import VerifyOptions
from movemo.verify.shoot import Shooter

MODELS = Path(__file__).parent / "models_long_run"

DEEP_EQUAL = """\
movemo: 1
name: deep_equal
dt: 0.2
signals:
  x: [0, 1]
clocks: [c]
automata:
  A:
    initial: l0
    locations:
      l0: {reward: "c + x"}
"""


def _shooter(model, query: str, max_depth: int = 45):
    prop = parse_property(query, model)
    search = _Search(model, prop, VerifyOptions(), Lemmas(), Budget(60))
    search.full_budget = search.budget
    pools = simulate.input_pools(model, prop.body, time.monotonic() + 2)
    return prop, Shooter(search, pools, max_depth)


def test_a_run_s_solved_next_step_meets_an_exact_goal_deep_in_the_run():
    model = loads_model(DEEP_EQUAL, "m.yaml")
    prop, sh = _shooter(model, "A[] reward != 9.123456789")
    found = sh.run(20.0, done=15)
    assert found is not None and 41 <= len(found) <= 45
    r = witness.replay(model, prop.body, prop.kind, witness.complete_inputs(model, found))
    assert r.ok and not r.undecided
    last = r.steps[-1]
    assert last.clocks["c"] + last.signals["x"] == Fraction("9.123456789")
    assert sh.checks >= 1


def test_states_before_bmc_s_depth_are_not_asked():
    model = loads_model(DEEP_EQUAL, "m.yaml")
    _, sh = _shooter(model, "A[] reward != 1.5", max_depth=12)  # met at step 8 at the latest
    assert sh.run(1.0, done=13) is None and sh.checks == 0  # (a run of 12 steps: states 1 to 12)


def test_fuzz_15000571_is_found_from_a_run_s_state():
    model = load_model(str(MODELS / "fuzz_15000571.yaml"))
    prop, sh = _shooter(model, "A[] A0.reward != 10")
    found = sh.run(30.0, done=15)
    assert found is not None
    r = witness.replay(model, prop.body, prop.kind, witness.complete_inputs(model, found))
    assert r.ok and not r.undecided and len(r.steps) in (43, 44)


def _verify(model: Path, query: str, tmp_path, timeout: int = 20) -> dict:
    q = tmp_path / "m.q"
    q.write_text(query + "\n")
    out = subprocess.run([sys.executable, "-m", "movemo", "verify", str(model), str(q), "--json", "--depth", "15",
                          "--timeout", str(timeout), "--jobs", "1", "--no-sanity"],
                         capture_output=True, text=True, timeout=120)
    assert "Traceback" not in out.stderr, out.stderr
    (r,) = json.loads(out.stdout)["results"]
    return r


def test_verify_finds_the_deep_exact_violation(tmp_path):
    (tmp_path / "m.yaml").write_text(DEEP_EQUAL)
    r = _verify(tmp_path / "m.yaml", "A[] reward != 9.123456789", tmp_path, timeout=10)
    assert r["verdict"] == "violated", r
    assert 41 <= len(r["trace"]["steps"]) <= 45


def test_a_hard_k0_check_lets_the_runs_find_a_step_2_violation_first(tmp_path):
    r = _verify(MODELS / "fuzz_15000213.yaml", "A[] !A2.l0", tmp_path)
    assert r["verdict"] == "violated", r
    assert len(r["trace"]["steps"]) <= 3
