"""Values beyond float64's range over the reals (fuzz seed 5 run: a crash in ``sup``).

``reward: exp(A0.reward)`` with ``A0.reward = exp(prev(speedX) - ...)`` and ``speedX`` up
to 200 is finite over the reals but far beyond float64 (``exp(exp(6.6))`` is about
1e319): the bracket tolerance and the texts of the bounds took ``float()`` of it and
``movemo verify`` stopped with ``OverflowError`` (an ``InternalError`` traceback); the
sanity check's exp-overflow trace replayed a step the exact semantics refuses (exp of
an argument past 4096 bits). Every such value now prints, and the overflow is the model
error with its run.
"""

from __future__ import annotations

from fractions import Fraction

from movemo.fuzz import oracles
from movemo.lang.expr import REAL, Num, to_text
from movemo.lang.loader import loads_model
from movemo.lang.properties import parse_property
from movemo.verify import VerifyOptions, bounds, verify_properties
from movemo.verify.results import QueryResult, Verdict

SHRUNK = """movemo: 1
name: fuzz
signals:
  trackPos: {range: [0, 1], typical: 1}
  speedX: {range: [0, 200], typical: 0}
automata:
  A0:
    initial: l2
    locations:
      l2: {reward: "exp((prev((speedX + 1e-9)) - ite((trackPos <= 0), trackPos, tanh(0.33333333333333333333))))"}
reward: "exp(A0.reward)"
"""

HUGE = Fraction(10) ** 400 + Fraction(1, 3)


def test_the_shrunk_model_gives_verdicts_and_the_overflow_error():
    model = loads_model(SHRUNK, "model.yaml")
    out: list = []
    [r] = verify_properties(model, [parse_property("sup: reward", model)],
                            VerifyOptions(depth=4, timeout=10.0, jobs=1), sanity=True, sanity_out=out)
    assert isinstance(r, QueryResult) and r.verdict in tuple(Verdict)
    r.to_json()  # writable
    errs = [f for f in out if f.severity == "error"]
    assert errs and "exp overflows float64" in errs[0].message and "in the combined reward" in errs[0].message
    assert oracles.check_error_trace(model, dict(errs[0].data)["trace"]) == []


def test_texts_and_json_of_values_beyond_float64():
    assert bounds._tolerance(HUGE) == HUGE * bounds.BRACKET_REL / 2
    assert bounds._text(HUGE) == "1.0000000000000000e+400"
    assert bounds._fmt(HUGE).endswith("e+400")
    assert "/" in to_text(Num(HUGE, ty=REAL))  # exact, as a fraction (no float64 text of it exists)
    r = QueryResult("sup: reward", 1, Verdict.PROVED, "x", 0.0, value=HUGE, bracket=(HUGE, HUGE + 1))
    j = r.to_json()
    assert j["value"] in (None, int(HUGE)) and len(j["bracket"]) == 2
