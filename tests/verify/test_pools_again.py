"""The simulation's input pools, cut short by the early try's deadline, are built again
once by a later try (movemo.verify.simulate.Pools.complete, movemo.verify.engines._simulate).

Fuzz seed 15000580: ``E<> c1 >= 100`` needs a run of 1,001 steps under the assumption
``s0 == 199.999999999``. The pools were built by the early 0.5 s try, whose deadline (0.15 s)
ended before the encoding of one step did, so they held no input that meets the assumption;
every later try reused them, and the query ended ``unknown (no witness up to depth 15)``
although the runs find the witness in 0.6 s from pools built with time.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

from movemo import load_model
from movemo.lang.properties import parse_property
from movemo.verify import simulate

MODEL = Path(__file__).parent / "models_long_run" / "fuzz_15000580.yaml"


def test_pools_cut_by_their_deadline_say_so_and_refill_in_place():
    model = load_model(str(MODEL))
    prop = parse_property("E<> c1 >= 100", model)
    cut = simulate.input_pools(model, prop.body, time.monotonic() + 0.01)
    assert not cut.complete and cut.vectors == []
    full = simulate.input_pools(model, prop.body, time.monotonic() + 5.0)
    assert full.complete and full.vectors
    assert all(v["s0"] == simulate.Fraction(199999999999, 10 ** 9) for v in full.vectors)
    values = cut.values
    cut.refill(full)
    assert cut.values is values and cut.complete and cut.vectors == full.vectors


def test_a_witness_that_needs_the_assumption_s_input_is_found(tmp_path):
    q = tmp_path / "m.q"
    q.write_text("E<> c1 >= 100\n")
    out = subprocess.run([sys.executable, "-m", "movemo", "verify", str(MODEL), str(q), "--json", "--depth", "15",
                          "--timeout", "10", "--jobs", "1", "--no-sanity"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    (r,) = json.loads(out.stdout)["results"]
    assert r["verdict"] == "reachable", r
    assert r["engine"] == "simulation" and len(r["trace"]["steps"]) == 1001
