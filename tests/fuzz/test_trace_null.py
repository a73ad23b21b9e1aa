"""The harness's trace oracle and a value the trace writes as null
(movemo.fuzz.oracles.check_trace_json, movemo.trace.json_number).

Fuzz seed 19000779 (shrunk): ``r1 = r1 / 1e-9 + 1e-9`` at every step is past float64's
largest after 35 steps and too long to write exactly soon after; the 1,001-step trace of
``A[] c0 <= 100`` records it as null, as the trace format says. The oracle compared that
null with the exact value through ``Fraction(None)`` and the run counted a crash.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from movemo import load_model
from movemo.fuzz.oracles import check_trace_json
from movemo.lang.properties import parse_property

MODEL = Path(__file__).parent / "models" / "huge_variable_19000779.yaml"


def test_a_null_too_large_to_write_is_no_problem_and_a_wrong_value_still_is(tmp_path):
    q = tmp_path / "m.q"
    q.write_text("A[] c0 <= 100\n")
    p = subprocess.run([sys.executable, "-m", "movemo", "verify", str(MODEL), str(q), "--json", "--jobs", "1",
                        "--no-sanity"], capture_output=True, text=True, timeout=120)
    (r,) = json.loads(p.stdout)["results"]
    assert r["verdict"] == "violated" and r["trace"]["steps"][-1]["variables"]["r1"] is None
    model = load_model(str(MODEL))
    prop = parse_property("A[] c0 <= 100", model)
    assert check_trace_json(model, prop, r) == []
    r["trace"]["steps"][0]["variables"]["r1"] = None  # 1e9 + 1e-9 at step 1: it fits, null is wrong there
    assert any("variable r1" in x for x in check_trace_json(model, prop, r))
