"""Query round trips found by the long fuzz run (benchmarks/fuzz.py)."""

from fractions import Fraction

import pytest

from movemo.errors import MovemoError
from movemo.lang.properties import loads_properties
from movemo.uppaal import export_model, imports_uppaal
from tests.uppaal.test_query_kinds import _real_model


@pytest.mark.parametrize("query", ["inf{false}: 0", "sup{false}: (v + 1)"])
def test_a_literally_false_condition_round_trips(query):
    # before: "the condition of inf holds in no post-step state" (the check meant for
    # conditions that name in-between environment locations caught a literal false too)
    m = _real_model()
    props = loads_properties(query + "\n", m, "q.q")
    res = export_model(m, props, {"*": Fraction(1, 4)})
    back = imports_uppaal(res.xml, "r.xml")
    back_props = loads_properties(back.properties, back.model)
    assert [(p.kind, p.body, p.target) for p in back_props] == [(props[0].kind, props[0].body, props[0].target)]


def test_a_condition_on_an_in_between_state_is_still_refused():
    m = _real_model()
    res = export_model(m, loads_properties("sup: v\n", m, "q.q"), {"*": Fraction(1, 4)})
    with pytest.raises(MovemoError, match="no post-step state"):
        imports_uppaal(res.xml, "r.xml", "sup{Environment.Sampled}: v\n", "q.q")


def test_a_literal_false_condition_of_a_hand_written_query_is_kept():
    # the check for in-between environment locations works on the translated trees: a
    # condition that is false without naming the environment is no such location
    m = _real_model()
    res = export_model(m, loads_properties("sup: v\n", m, "q.q"), {"*": Fraction(1, 4)})
    back = imports_uppaal(res.xml, "r.xml", "sup{false}: v\ninf{Environment.Idle && false}: v\n", "q.q")
    props = loads_properties(back.properties, back.model)
    assert [(p.kind, p.text) for p in props] == [("sup", "sup{false}: v"), ("inf", "inf{false}: v")]
