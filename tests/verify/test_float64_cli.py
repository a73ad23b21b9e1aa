"""``movemo verify --semantics reals|float64|both``: the flag, the JSON and the table."""

import json

from click.testing import CliRunner

from movemo.cli import cli
from tests.verify.test_float64 import ABSORB, LANE

QUERY = "A[] Lane.Inside imply Lane.reward > 0\n"


def _files(tmp_path, model: str, query: str) -> tuple[str, str]:
    m, q = tmp_path / "m.yaml", tmp_path / "p.q"
    m.write_text(model)
    q.write_text(query)
    return str(m), str(q)


def run(*args):
    return CliRunner().invoke(cli, ["verify", *args, "--no-sanity", "--timeout", "20", "--jobs", "1"])


def test_both_json_carries_both_verdicts(tmp_path):
    m, q = _files(tmp_path, LANE, QUERY)
    r = run(m, q, "--semantics", "both", "--json")
    assert r.exit_code == 1, r.output  # violated in float64
    res = json.loads(r.output)["results"][0]
    assert res["semantics"] == "float64" and res["verdict"] == "violated"
    assert res["reals"]["semantics"] == "reals" and res["reals"]["verdict"] == "proved" and res["differs"] is True
    assert abs(res["trace"]["steps"][0]["signals"]["tp"]) == 0.44999999999999996


def test_float64_table_prints_every_digit_and_reals_stays_the_default(tmp_path):
    m, q = _files(tmp_path, LANE, QUERY)
    r = run(m, q, "--semantics", "float64")
    assert r.exit_code == 1, r.output
    assert "0.44999999999999996" in r.output and "(float64)" in r.output
    r = run(m, q, "--json")
    assert r.exit_code == 0, r.output
    assert json.loads(r.output)["results"][0]["semantics"] == "reals"


def test_both_exit_status_counts_the_reals_verdict_too(tmp_path):
    m, q = _files(tmp_path, ABSORB, "A[] A.reward == 1\n")
    r = run(m, q, "--semantics", "both")
    assert r.exit_code == 1, r.output  # proved in float64, violated over the reals
    assert "1 differ between reals and float64" in r.output


def test_bad_semantics_is_a_usage_error(tmp_path):
    m, q = _files(tmp_path, LANE, QUERY)
    r = run(m, q, "--semantics", "double")
    assert r.exit_code == 2 and "Traceback" not in r.output
