"""Helpers for tests of the verifier (and of code built on it): answers and trace checks."""

from __future__ import annotations

from movemo.lang.build import ModelBuilder
from movemo.lang.properties import parse_property
from movemo.verify import VerifyOptions, verify_properties
from movemo.verify.witness import exact_interpreter

FAST = VerifyOptions(depth=30, timeout=20.0, jobs=1)


def answer(model, query: str, options: VerifyOptions = FAST):
    """The QueryResult of one query (through the worker processes, like the CLI)."""
    return verify_properties(model, [parse_property(query, model)], options)[0]


def assert_replays(model, result) -> None:
    """The trace shows what its verdict claims, in the exact reference semantics."""
    prop = parse_property(result.query, model)
    if result.trace.exists is not None:  # the last step stands for an irrational point (SPEC 5)
        from movemo.trace import exact_signals
        from movemo.verify import ivt

        inputs = [exact_signals(s, model) for s in result.trace.steps]
        why = ivt.check(model, prop.body, prop.kind, inputs, result.trace.exists)
        assert why is None, (result.query, why)
        return
    it = exact_interpreter(model)
    for step in result.trace.steps:
        r = it.step(step.signal_dict())
        assert not [v for v in r.violations if v.startswith(("signal", "assumption"))], r.violations
        assert r.locations == dict(step.locations)
    value = bool(it.evaluate(prop.body))
    assert value == (prop.kind == "E<>"), (result.query, value)


def assert_verdict(model, query: str, verdict: str, options: VerifyOptions = FAST):
    """Answer ``query`` and check the verdict; traces are checked by :func:`assert_replays`."""
    r = answer(model, query, options)
    assert r.verdict.value == verdict, (query, r)
    if r.trace is not None:
        assert_replays(model, r)
    return r


def counter_model():
    """x counts steps, y accumulates x: y never decreases (needs an invariant, not k-induction)."""
    b = ModelBuilder("counter")
    b.signal("u", -1, 1)
    b.variable("x", "int", 0)
    b.variable("y", "int", 0)
    a = b.automaton("Count", "s")
    a.location("s", reward="y")
    a.edge("s", "s", do=["x = x + 1", "y = y + x"])
    return b.build()
