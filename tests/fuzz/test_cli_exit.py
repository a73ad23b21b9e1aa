"""The harness's expected exit status of ``movemo verify --json`` (movemo.fuzz.harness.expected_exit).

Fuzz seed 16000140 (shrunk): ``A[] ((s3 / prev(s1)) < 0)`` with ``s1`` always 0 is the
property's division by zero (SPEC 6: exit 2). The harness expected 3 (an ``unknown``
verdict) since it read only the sanity findings, and reported a CLI problem where the
command was right; it showed only where the command ran without the sanity checks.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from movemo.fuzz.harness import expected_exit

MODEL = Path(__file__).parent / "models" / "query_error_16000140.yaml"


def test_a_query_model_error_expects_exit_2_and_the_command_gives_it(tmp_path):
    q = tmp_path / "m.q"
    q.write_text("A[] ((s3 / prev(s1)) < 0)\n")
    p = subprocess.run([sys.executable, "-m", "movemo", "verify", str(MODEL), str(q), "--json", "--jobs", "1",
                        "--timeout", "5", "--no-sanity"], capture_output=True, text=True, timeout=120)
    doc = json.loads(p.stdout)
    assert doc["results"][0]["verdict"] == "unknown" and "division by zero" in doc["results"][0]["model_error"]
    assert p.returncode == 2 == expected_exit(doc)


def test_the_other_statuses():
    assert expected_exit({"results": [{"verdict": "proved"}]}) == 0
    assert expected_exit({"results": [{"verdict": "proved"}, {"verdict": "unknown"}]}) == 3
    assert expected_exit({"results": [{"verdict": "unknown"}, {"verdict": "unreachable"}]}) == 1
    assert expected_exit({"results": [{"verdict": "violated"}], "sanity": [{"severity": "error"}]}) == 2
    assert expected_exit({"results": [{"verdict": "proved"}], "sanity": [{"severity": "warning"}]}) == 0
