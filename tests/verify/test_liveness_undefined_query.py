"""A liveness query that divides by a signal which can be 0 (fuzz run, seed 2000008).

The solver reads ``x / 0`` as any value, so it can offer a lasso through the point where
the query is undefined; the exact replay then raised ``ZeroDivisionError`` out of the
verifier (a traceback). Such a lasso shows nothing: the answer is a verdict (here
``unknown`` or a lasso elsewhere), never a crash, and never a lasso through the
undefined step."""

from __future__ import annotations

from fractions import Fraction

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from movemo import loads_model
from movemo.lang.properties import parse_property
from movemo.verify.engines import Budget, Lemmas
from movemo.verify.liveness import check_liveness
from movemo.verify.results import Verdict, VerifyOptions

MODEL = """movemo: 1
signals:
  v: {shape: 2, range: [LO, 0.45]}
automata:
  A0:
    initial: l1
    locations:
      l1: {reward: "1"}
"""


@settings(max_examples=3, deadline=None, suppress_health_check=list(HealthCheck))
@given(st.sampled_from(["-0.44999999999999999999", "-1", "0"]),
       st.sampled_from(["A<> (0 < (reward / v[1]))", "E[] (0 < (reward / v[1]))", "A<> reward / v[0] > 3"]))
def test_a_liveness_query_undefined_at_some_input_gets_a_verdict(lo, query):
    model = loads_model(MODEL.replace("LO", lo), "m.yaml")
    prop = parse_property(query, model)
    r = check_liveness(model, prop, VerifyOptions(depth=6, timeout=10.0, jobs=1), Lemmas(), Budget(10.0))
    assert r.verdict in (Verdict.PROVED, Verdict.VIOLATED, Verdict.REACHABLE, Verdict.UNREACHABLE,
                         Verdict.UNKNOWN)
    if r.trace is not None:  # a lasso never steps where the query divides by zero
        key = "v[1]" if "v[1]" in query else "v[0]"
        for s in r.trace.steps:
            assert Fraction(s.signals[key]) != 0  # flat keys: "v[1]"
