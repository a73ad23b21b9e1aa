"""Every location but the initial one is a ``=> false`` lemma candidate, and every variable's
initial value a bound (movemo.verify.invariants._all_candidates); Houdini keeps those that
are jointly inductive.

The interval analysis alone names a location unentered only where the intervals rule out
every edge into it. Where an edge's guard needs more than intervals (``abs(x * prev(x)) >
abs(min(n, 2))`` with ``n`` at -1: false, but not to the intervals of ``prev``) or where a
variable's wider interval comes only from updates in the location itself, the location and
the variable's initial value are invariant together, and neither was a candidate: fuzz seed
21000061's ``A[] !A3.l3`` ended ``unknown (no violation up to depth 15)``.
"""

from __future__ import annotations

from pathlib import Path

from movemo import load_model, loads_model
from movemo.lang.properties import parse_property
from movemo.verify.invariants import candidates, houdini
from movemo.verify.results import Verdict, VerifyOptions
from movemo.verify.runner import verify_property

STAYS = """\
movemo: 1
name: stays
signals: {x: [0, 1]}
variables: {n: {type: int, init: -1}}
automata:
  B:
    initial: a
    locations: {a: {reward: "x"}, b: {reward: "1 + x"}}
    edges:
      - {from: a, to: b, when: "abs(x * prev(x)) > abs(min(n, 2))"}
      - {from: b, to: b, do: ["n = n + 5"]}
"""

LEAVES = STAYS.replace("abs(min(n, 2))", "abs(min(n, 2)) - 0.5")  # x = 1 (prev(x) is x at step 1): b at step 1

OPTS = VerifyOptions(timeout=10, depth=15, jobs=1)


def _kept(model) -> set[str]:
    cands = candidates(model)
    return {cands[i].text for i in houdini(model)}


def test_a_location_and_an_initial_value_invariant_together_are_kept_and_prove():
    model = loads_model(STAYS, "m.yaml")
    assert {"B.b => false", "n <= -1", "n >= -1"} <= _kept(model)
    for query in ("A[] !B.b", "A[] reward <= 1"):
        r = verify_property(model, parse_property(query, model), OPTS)
        assert r.verdict is Verdict.PROVED, (query, r.reason)


def test_where_the_location_is_entered_the_candidates_are_dropped():
    model = loads_model(LEAVES, "m.yaml")
    kept = _kept(model)
    assert "B.b => false" not in kept and "n <= -1" not in kept
    r = verify_property(model, parse_property("A[] !B.b", model), OPTS)
    assert r.verdict is Verdict.VIOLATED and len(r.trace.steps) == 1


def test_fuzz_21000061():
    model = load_model(str(Path(__file__).parent / "models_long_run" / "fuzz_21000061.yaml"))
    r = verify_property(model, parse_property("A[] !A3.l3", model), OPTS)
    assert r.verdict is Verdict.PROVED, r.reason
