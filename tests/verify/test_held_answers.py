"""A query's held model error is its answer even when its worker is killed
(movemo.verify.runner._send_held, movemo.verify.engines._hold_model_error).

Fuzz seed 15000829: ``A[] (abs(5) != (reward / trackPos))`` divides by ``trackPos``,
which is 0 on step 1 of some run. The search that looks for such an error while BMC goes
on looked at the model's operations only, so the query's own division was found only by
the last search, in the final moments of the budget; under load the worker was killed
first, and the fuzz run counted a missed model error (``unknown (timeout (20 s))``). The
search now looks at the query's operations too, and the worker sends what it holds to the
parent as soon as it has it: a Z3 check that overran its timeout by 17 s (as one did
there, after the error was held at 2.8 s) no longer costs the answer.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

from movemo.lang.properties import Property
from movemo.verify import runner
from movemo.verify.results import QueryResult, Verdict

HELD = QueryResult("A[] x > 0", 1, Verdict.UNKNOWN, "bmc", 0.5, "model error: m.q:1:1: division by zero at step 1",
                   None, None, (), model_error="m.q:1:1: division by zero at step 1")
PROP = Property("A[]", None, "A[] x > 0")  # type: ignore[arg-type]


def _timeout(task, why):
    return QueryResult("A[] x > 0", 1, Verdict.UNKNOWN, "-", 1.0, why, None, None)


def _holds_then_hangs(task):
    runner._Worker.prop = PROP if task == "held" else None
    runner._send_held(PROP, HELD)   # a part's (not the task's own query) is not sent
    time.sleep(30)                  # a Z3 check that does not look at its timeout


def test_a_killed_worker_answers_with_the_model_error_it_held():
    t0 = time.monotonic()
    res = runner.run_tasks(["held", "part"], _holds_then_hangs, lambda t: 1.0, 2, None, _timeout)
    assert time.monotonic() - t0 < 10
    assert res["held"].model_error == HELD.model_error and res["held"].reason == HELD.reason
    assert 0.5 <= res["held"].seconds <= 1.0        # the time it ran, at most its timeout
    assert res["part"].model_error is None and res["part"].reason == "timeout"


MODEL = Path(__file__).parent / "models_long_run" / "fuzz_15000829.yaml"  # the fuzz run's model, as generated


def test_the_query_division_by_zero_is_found_while_bmc_goes_on(tmp_path):
    (tmp_path / "m.yaml").write_text(MODEL.read_text())
    (tmp_path / "m.q").write_text("A[] (abs(5) != (reward / trackPos))\n")
    out = subprocess.run([sys.executable, "-m", "movemo", "verify", str(tmp_path / "m.yaml"), str(tmp_path / "m.q"),
                          "--json", "--depth", "15", "--timeout", "8", "--jobs", "1", "--no-sanity"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2, out.stderr
    (r,) = json.loads(out.stdout)["results"]
    assert r["verdict"] == "unknown"
    assert "division by zero in the property at step 1" in r["model_error"], r
    assert "m.q:1:1: " in r["model_error"]
