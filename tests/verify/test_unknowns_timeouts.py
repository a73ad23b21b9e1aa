"""``A[]``/``E<>`` queries of the last long fuzz run that timed out (issue 11, item 5):
the engines' order of work, on the generated model of the run (kept as a file under
``models_long_run``) and, for soundness, on generated models."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from movemo import loads_model
from movemo.errors import MovemoError
from movemo.fuzz.generator import model_specs
from movemo.lang.loader import load_model
from movemo.lang.model import Model
from movemo.lang.properties import parse_property
from movemo.semantics import Interpreter
from movemo.verify import engines, witness
from movemo.verify.engines import Budget, Lemmas, check_property
from movemo.verify.results import QueryResult, Verdict, VerifyOptions

OPTS = VerifyOptions(depth=15, timeout=20.0, jobs=1)
MODELS = Path(__file__).parent / "models_long_run"


def generated(seed: int) -> Model:
    """The long run's model of ``seed`` (``generate_model(seed, LONG_CONFIG)``, kept as a file)."""
    return load_model(MODELS / f"fuzz_{seed}.yaml")


def replays(model: Model, query: str, r: QueryResult) -> bool:
    """The trace of a ``reachable``/``violated`` result, run by the exact reference semantics."""
    assert r.trace is not None
    prop = parse_property(query, model)
    flat = Interpreter(model, exact=True).normalize_signals
    inputs = [flat(s.signal_dict()) for s in r.trace.steps]
    return witness.replay(model, prop.body, prop.kind, inputs).ok


def test_e_witness_of_a_nonlinear_model_comes_from_the_simulation_before_k_induction(monkeypatch):
    """Fuzz seed 4000384: ``E<> reward <= 1000`` holds on every defined run, but BMC's
    depth-1 models are spurious (cos, sin, sqrt) and k-induction's satisfiable checks
    took 5 s before the simulation was asked (11.5 s in all, 20 s timeouts in the long
    run); the simulation finds a run in well under a second."""
    def no_kind0(*a, **k):
        raise AssertionError("k-induction ran before the simulation")

    monkeypatch.setattr(engines, "_kind0", no_kind0)
    model = generated(4000384)
    query = "E<> reward <= 1000"
    r = check_property(model, parse_property(query, model), OPTS, Lemmas(), Budget(OPTS.timeout))
    assert r.verdict == Verdict.REACHABLE, r
    assert replays(model, query, r)


def test_e_query_without_witness_still_reaches_k_induction():
    """The early simulation finds nothing where there is nothing: ``unreachable`` still
    comes from k-induction (a witness is never invented)."""
    model = loads_model("""movemo: 1
signals: {x: [0, 1]}
automata:
  A:
    initial: a
    locations: {a: {reward: "sin(x)"}}
""", "m.yaml")
    r = check_property(model, parse_property("E<> reward > 0.9", model), OPTS, Lemmas(), Budget(OPTS.timeout))
    assert r.verdict == Verdict.UNREACHABLE, r
    assert r.engine == "k-induction"


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(model_specs(), st.sampled_from(["E<> reward <= 0", "E<> reward > 0.45", "E<> reward != 0.5"]))
def test_e_witnesses_on_generated_models_replay(spec, query):
    try:
        model = loads_model(spec.yaml(), "fuzz.yaml")
    except MovemoError:
        return
    try:
        prop = parse_property(query, model)
    except MovemoError:
        return
    r = check_property(model, prop, OPTS, Lemmas(), Budget(1.5))
    if r.verdict == Verdict.REACHABLE:
        assert replays(model, query, r), (spec.yaml(), r)
    else:
        assert r.verdict in (Verdict.UNREACHABLE, Verdict.UNKNOWN), r


# -- a model error found while a hard query runs: held, the answer where nothing else is ----
INVERSE = """movemo: 1
signals: {x: [0, 1]}
automata:
  A:
    initial: a
    locations: {a: {reward: "1 / x"}}
"""


def test_held_model_error_is_the_answer_once_the_engines_time_is_spent(monkeypatch):
    """Fuzz seed 4000343: BMC checks overran Z3's soft limit until the worker was killed,
    and the model error was never given. Where it is held, the engines get at most
    ``ERROR_HELD_MORE`` more (here none: BMC does not run at all)."""
    calls = []
    monkeypatch.setattr(engines, "ERROR_AFTER", 0.0)
    monkeypatch.setattr(engines, "ERROR_HELD_MORE", 0.0)
    monkeypatch.setattr(engines._BMC, "step", lambda self, budget=None: calls.append(1))
    model = loads_model(INVERSE, "m.yaml")
    opts = VerifyOptions(depth=15, timeout=20.0, jobs=1, engine="bmc")
    r = check_property(model, parse_property("A[] reward >= 1", model), opts, Lemmas(), Budget(opts.timeout))
    assert r.model_error is not None and "division by zero" in r.model_error, r
    assert r.verdict == Verdict.UNKNOWN and not calls
    assert r.error_trace is not None and len(r.error_trace.steps) == 1


def test_held_model_error_leaves_a_violation_of_the_defined_runs_first(monkeypatch):
    monkeypatch.setattr(engines, "ERROR_AFTER", 0.0)
    model = loads_model(INVERSE, "m.yaml")
    opts = VerifyOptions(depth=15, timeout=20.0, jobs=1, engine="bmc")
    r = check_property(model, parse_property("A[] reward < 10", model), opts, Lemmas(), Budget(opts.timeout))
    assert r.verdict == Verdict.VIOLATED, r
    assert replays(model, "A[] reward < 10", r)


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(model_specs(), st.sampled_from(["A[] reward >= 0", "A[] reward != 0.5", "E<> reward > 1"]))
def test_held_model_errors_on_generated_models_are_reached_by_their_run(spec, query):
    try:
        model = loads_model(spec.yaml(), "fuzz.yaml")
        prop = parse_property(query, model)
    except MovemoError:
        return
    old = engines.ERROR_AFTER
    engines.ERROR_AFTER = 0.0  # every query looks for one (hypothesis: no monkeypatch fixture per example)
    try:
        r = check_property(model, prop, OPTS, Lemmas(), Budget(2.0))
    finally:
        engines.ERROR_AFTER = old
    if r.model_error is not None:
        assert r.error_trace is not None
        flat = Interpreter(model, exact=True).normalize_signals
        inputs = [flat(s.signal_dict()) for s in r.error_trace.steps]
        assert witness.first_error(model, inputs) == len(inputs), (spec.yaml(), r)
    elif r.verdict in (Verdict.VIOLATED, Verdict.REACHABLE):
        assert replays(model, query, r), (spec.yaml(), r)


# -- --> : the model error its safety query met ---------------------------------------------
def test_leads_to_answers_the_model_error_of_its_safety_query_where_the_lassos_decide_nothing(monkeypatch):
    """Fuzz seeds 4000112 and 4000558 (``reward == -0.1 --> false``): the safety query
    ``A[] φ => ψ`` found the model's division by zero, the lasso search ran out of time,
    and the answer was ``unknown``."""
    from movemo.verify import liveness

    model = loads_model(INVERSE, "m.yaml")
    opts = VerifyOptions(depth=3, timeout=20.0, jobs=1, engine="bmc")
    seen = {}

    def lassos(*args, **kw):
        budget = args[11]
        seen["left"] = budget.left()
        return QueryResult(args[1].text, args[1].line, Verdict.UNKNOWN, "lasso-bmc", 0.0, "timeout")

    monkeypatch.setattr(liveness, "_search", lassos)
    prop = parse_property("reward < 1 --> false", model)
    r = liveness.check_liveness(model, prop, opts, Lemmas(), Budget(opts.timeout))
    assert r.model_error is not None and "division by zero" in r.model_error, r
    assert r.query == prop.text and r.error_trace is not None and r.error_trace.query == prop.text
    assert seen["left"] <= liveness.ERROR_HELD_SHARE * opts.timeout + 0.01  # time left to give it


def test_leads_to_verdict_of_the_lassos_comes_before_the_model_error(monkeypatch):
    from movemo.verify import liveness

    model = loads_model(INVERSE, "m.yaml")
    opts = VerifyOptions(depth=3, timeout=20.0, jobs=1, engine="bmc")
    monkeypatch.setattr(liveness, "_search", lambda *a, **k: QueryResult(a[1].text, a[1].line, Verdict.PROVED,
                                                                         "ranking", 0.0))
    r = liveness.check_liveness(model, parse_property("reward < 1 --> false", model), opts, Lemmas(),
                                Budget(opts.timeout))
    assert r.verdict == Verdict.PROVED and r.model_error is None


if __name__ == "__main__":  # pragma: no cover
    pytest.main([__file__, "-q"])
