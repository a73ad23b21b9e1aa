"""A query whose own expression is undefined at a reachable step (issue 11, fuzz seed 4000406).

``A[] prev(sqrt(s1)) <= K0`` with ``s1`` in ``[-5, -1]`` is undefined at every step: BMC
excludes the steps where the property is undefined, so it found nothing at any depth
and the query ended ``unknown (no violation up to depth 15)``. SPEC 6 makes a
reachable division by zero (sqrt of a negative number) an error of the model or the
property file: it is now the answer, at the query's position, with a run whose every
step is defined and on whose last post-state the query cannot be evaluated. As for the
model's own errors, the defined runs come first: a query violated at a defined step
stays ``violated``.
"""

from __future__ import annotations

import dataclasses

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from movemo.errors import SourcePos
from movemo.fuzz import oracles
from movemo.fuzz.generator import LONG_CONFIG, generate_model
from movemo.lang.build import ModelBuilder
from movemo.lang.loader import loads_model
from movemo.lang.properties import parse_property
from movemo.verify import VerifyOptions, verify_property
from movemo.verify.results import Verdict

FAST = VerifyOptions(depth=4, timeout=5.0, jobs=1)


def _model():
    b = ModelBuilder("uq", source="uq.yaml")
    b.signal("x", -5, -1)
    b.signal("y", 0, 1)
    a = b.automaton("A", "l0")
    a.location("l0", reward="1")
    return b.build()


def _check(model, text: str, line: int = 1):
    prop = parse_property(text, model, SourcePos("uq.q", line, 1))
    return prop, verify_property(model, prop, FAST)


@pytest.mark.parametrize("text", ["A[] sqrt(x) <= 3", "A[] prev(sqrt(x)) <= 3", "E<> sqrt(x) >= 0"])
def test_an_undefined_query_is_an_error_of_the_property_file(text):
    model = _model()
    prop, r = _check(model, text, line=7)
    assert r.verdict is Verdict.UNKNOWN and r.model_error is not None, r
    assert r.model_error.startswith("uq.q:7:1: ") and "in the property at step 1" in r.model_error, r.model_error
    trace = r.to_json()["error_trace"]
    assert len(trace["steps"]) == 1 and trace["steps"][0]["locations"] == {"A": "l0"}  # the step is defined
    assert oracles.check_error_trace(model, trace, prop.body) == []


def test_the_oracle_refuses_a_query_error_trace_on_which_the_query_is_defined():
    model = _model()
    _, r = _check(model, "A[] sqrt(x) <= 3")
    trace = r.to_json()["error_trace"]
    defined = parse_property("A[] sqrt(-x) <= 3", model)
    assert oracles.check_error_trace(model, trace, defined.body) != []
    assert oracles.check_error_trace(model, trace) != []  # the model alone is defined there


def test_a_violation_at_a_defined_step_comes_first():
    model = _model()
    _, r = _check(model, "A[] 1 / y <= 3")  # undefined at y = 0, violated at y = 0.3
    assert r.verdict is Verdict.VIOLATED and r.model_error is None


def test_fuzz_seed_4000406():
    spec = generate_model(4000406, LONG_CONFIG)
    model = loads_model(spec.yaml(), "model.yaml")
    prop = parse_property("A[] (prev(sqrt(s1)) <= K0)", model, SourcePos("model.q", 3, 1))
    r = verify_property(model, prop, VerifyOptions(depth=6, timeout=10.0, jobs=1))
    assert r.model_error is not None and r.model_error.startswith("model.q:3:1: sqrt of a negative number"), r
    assert oracles.check_error_trace(model, r.to_json()["error_trace"], prop.body) == []


@settings(max_examples=6, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(st.integers(0, 10_000))
def test_generated_models_with_a_query_undefined_everywhere(seed):
    """``sqrt`` of a signal pushed below its range: undefined wherever the model is
    defined, so the answer is an error (the property's, or the model's where no first
    step is defined) whose trace the oracle accepts. (Without the ``assume`` list: an
    environment no input meets has no run, and the query is proved on none.)"""
    spec = dataclasses.replace(generate_model(seed, LONG_CONFIG), assume=())
    model = loads_model(spec.yaml(), "model.yaml")
    sig = next(s for s in model.signals if not s.shape)
    prop = parse_property(f"A[] sqrt({sig.name} - ({sig.hi}) - 1) <= 1", model, SourcePos("model.q", 1, 1))
    r = verify_property(model, prop, FAST)
    assert r.verdict is Verdict.UNKNOWN and r.model_error is not None, (seed, r)
    trace = r.to_json()["error_trace"]
    assert oracles.check_error_trace(model, trace, prop.body) == [], (seed, r.model_error)
