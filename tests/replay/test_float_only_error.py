"""A trace whose last step is defined over the reals but not in float64: the replay still
shows the reals' hit (movemo.replay.replay.replay_trace).

Fuzz seed 17000354 (shrunk): ``(s0 < K0) ? 0 : (s1 ** -1 + ...)`` with ``s0 = 0.1`` and
``K0 = 0.1000000000000000000001``: over the reals ``s0 < K0`` and the reward is 0, in float64
``K0`` is 0.1, so the other branch divides by ``s1 = 0``. The verifier's trace for ``A[] false``
(violated at step 1 over the reals) replayed as a model error with no hit at all: the
float64 error ended the replay before the reals' step was counted.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from movemo import load_model
from movemo.lang.properties import parse_property
from movemo.replay import as_trace_doc, replay_trace
from movemo.replay.replay import Status
from movemo.verify.results import Verdict, VerifyOptions
from movemo.verify.runner import verify_property

MODEL = Path(__file__).parent / "models" / "float_only_error_17000354.yaml"


def test_the_reals_hit_is_shown_where_float64_is_undefined():
    model = load_model(str(MODEL))
    r = verify_property(model, parse_property("A[] false", model), VerifyOptions(timeout=10, jobs=1))
    assert r.verdict is Verdict.VIOLATED and len(r.trace.steps) == 1
    res = replay_trace(as_trace_doc(r.trace.to_json(), model), model)
    assert res.status == Status.MODEL_ERROR and res.error_step == 1
    assert res.exact_hit == 1
    assert "in float64 (defined over the reals)" in res.message and "violation holds at step 1" in res.message


def test_movemo_replay_writes_its_files_with_the_hit(tmp_path):
    q = tmp_path / "m.q"
    q.write_text("A[] false\n")
    v = subprocess.run([sys.executable, "-m", "movemo", "verify", str(MODEL), str(q), "--json", "--jobs", "1",
                        "--no-sanity"], capture_output=True, text=True, timeout=120)
    (tmp_path / "v.json").write_text(v.stdout)
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-m", "movemo", "replay", str(tmp_path / "v.json"), "--model", str(MODEL),
                        "-o", str(out)], capture_output=True, text=True, timeout=120)
    assert "Traceback" not in p.stderr, p.stderr
    assert (out / "plot.png").is_file()
    doc = json.loads((out / "replay.json").read_text())
    assert doc["summary"]["exact_hit"] == 1 == doc["replay"]["exact_hit"], doc["summary"]["message"]
