"""``sup = +inf`` / ``inf = -inf`` by a pumping certificate (issue 11: 8000303's
``sup{φ}: reward`` "kept growing with the depth" through a clock no edge resets).

The certificate (movemo.verify.bounds._pump_bound): a replayed prefix, then one input
repeated; Z3 proves for a symbolic ``t >= 0`` that the step from the state with the
growing clocks raised by ``t`` takes the same edges, leads to the same state with those
clocks ``dt`` higher, and raises the objective linearly. The fuzz oracle replays 1,000
more repetitions with the reference semantics alone. Every claim here is checked that
way, and a guard that stops the growth must make the certificate fail."""

from fractions import Fraction

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from movemo.fuzz import oracles
from movemo.lang.expr import Unary
from movemo.lang.loader import loads_model
from movemo.lang.properties import parse_property
from movemo.verify import VerifyOptions, bounds
from movemo.verify.bounds import check_bound
from movemo.verify.engines import Budget, Lemmas
from movemo.verify.results import Verdict
from movemo.verify.witness import exact_interpreter


def _model(reward: str = "c0", edges: str = "[]", dt: str = '"1/2"', extra: str = "") -> str:
    return f"""movemo: 1
name: pump
dt: {dt}
signals:
  s0: [0, 1]
clocks: [c0]
automata:
  A:
    initial: l0
    locations:
      l0: {{reward: "{reward}"}}
      l1: {{reward: "0"}}
    edges: {edges}
{extra}"""


NEVER_RESET = _model()
# every input meets c0 >= 5 in the end: the clock is reset there, the sup is 4.5 (attained)
RESET_AT_5 = _model(edges='\n      - {from: l0, to: l0, when: "c0 >= 5", do: ["c0 = 0"]}')
# the growth stops at c0 = 100: l1's reward is 0 (the sup is 100, at step 200: no +inf)
STOP_AT_100 = _model(edges='\n      - {from: l0, to: l1, when: "c0 > 100"}')

OPTS = VerifyOptions(depth=15, timeout=8.0, jobs=1)


def _check(text: str, query: str, timeout: float = 8.0):
    m = loads_model(text)
    p = parse_property(query, m)
    opts = VerifyOptions(depth=15, timeout=timeout, jobs=1)
    return m, p, check_bound(m, p, opts, Lemmas(), Budget(timeout))


def _objective(p):
    return p.target if p.kind == "sup" else Unary("-", p.target, ty=p.target.ty)


def test_clock_never_reset_sup_is_plus_inf():
    m, p, r = _check(NEVER_RESET, "sup: reward")
    assert r.verdict == Verdict.PROVED and r.unbounded is not None, r
    assert r.value is None and r.attained is False and r.verdict.satisfied
    j = r.to_json()
    assert j["value"] is None and j["value_exact"] == "+inf" and j["attained"] is False
    assert j["unbounded"]["rise_exact"] and Fraction(j["unbounded"]["rise_exact"]) > 0
    assert oracles.check_unbounded_trace(m, p, j["trace"], j["unbounded"]) == []


def test_inf_of_minus_clock_is_minus_inf():
    m, p, r = _check(NEVER_RESET, "inf: -c0")
    assert r.verdict == Verdict.PROVED and r.unbounded is not None and r.unbounded.sign == -1, r
    j = r.to_json()
    assert j["value_exact"] == "-inf"
    assert oracles.check_unbounded_trace(m, p, j["trace"], j["unbounded"]) == []


def test_condition_sup_is_plus_inf():
    m, p, r = _check(NEVER_RESET, "sup{c0 >= 1}: 2 * c0 + s0")
    assert r.verdict == Verdict.PROVED and r.unbounded is not None, r
    assert oracles.check_unbounded_trace(m, p, r.trace.to_json(), r.unbounded.to_json()) == []


def test_variable_raised_on_a_self_loop_is_plus_inf():
    text = _model(reward="r", edges='\n      - {from: l0, to: l0, when: "s0 >= 0", do: ["r = r + 1"]}',
                  extra="variables:\n  r: {type: real, init: 0}\n")
    m, p, r = _check(text, "sup: reward")
    assert r.verdict == Verdict.PROVED and r.unbounded is not None, r
    assert oracles.check_unbounded_trace(m, p, r.trace.to_json(), r.unbounded.to_json()) == []


def test_variable_with_a_range_is_not_pumped():
    """A range is a claim about every step: a variable that leaves it is not pumped."""
    text = _model(reward="r", edges='\n      - {from: l0, to: l0, when: "s0 >= 0", do: ["r = r + 1"]}',
                  extra="variables:\n  r: {type: real, init: 0, range: [0, 1000]}\n")
    m = loads_model(text)
    p = parse_property("sup: reward", m)
    u = {"s0": Fraction(0)}
    assert bounds._pump_at(m, p, 1, _objective(p), [u], u, Budget(5)) is None


def test_reset_clock_gives_finite_sup():
    _m, _p, r = _check(RESET_AT_5, "sup: reward")
    assert r.unbounded is None
    assert r.verdict == Verdict.PROVED and r.value == Fraction(9, 2), r


def test_guard_that_stops_the_growth_is_not_plus_inf():
    m = loads_model(STOP_AT_100)
    p = parse_property("sup: reward", m)
    u = {"s0": Fraction(0)}
    # the state after 3 steps pumps for 197 more, then the edge to l1 changes the step at c0 = 100
    assert bounds._pump_at(m, p, 1, _objective(p), [u, u, u], u, Budget(5)) is None
    _m, _p, r = _check(STOP_AT_100, "sup: reward", timeout=4.0)
    assert r.unbounded is None and r.value in (None, Fraction(100)), r


def test_float64_is_never_plus_inf():
    m = loads_model(NEVER_RESET)
    p = parse_property("sup: reward", m)
    opts = VerifyOptions(depth=15, timeout=4.0, jobs=1, semantics="float64")
    assert bounds._pump_bound(m, p, opts, Budget(4), 1, _objective(p)) is None


def test_oracle_rejects_a_wrong_certificate():
    m, p, r = _check(NEVER_RESET, "sup: reward")
    j = r.to_json()
    too_steep = dict(j["unbounded"], rise_exact="1", rise=1)  # c0 rises by 1/2 per step only
    assert oracles.check_unbounded_trace(m, p, j["trace"], too_steep)
    too_high = dict(j["unbounded"], floor_exact="1000", floor=1000)
    assert oracles.check_unbounded_trace(m, p, j["trace"], too_high)
    m2 = loads_model(STOP_AT_100)
    p2 = parse_property("sup: reward", m2)
    # the same certificate on the model whose growth stops: 1,000 more steps meet the edge to l1
    assert oracles.check_unbounded_trace(m2, p2, j["trace"], j["unbounded"])


GUARDS = st.sampled_from(["c0 >= {k}", "c0 <= {k}", "c0 > {k}", "s0 > 0.5", "false", "c0 * s0 >= {k}"])
REWARDS = st.sampled_from(["c0", "2 * c0 + s0", "-c0", "min(c0, {k})", "c0 * c0", "max(c0, 3) - 1", "0 * c0",
                           "c0 - 2 * c0"])


@settings(max_examples=25, deadline=None, suppress_health_check=list(HealthCheck))
@given(guard=GUARDS, reward=REWARDS, k=st.sampled_from([3, 50, 2000]), reset=st.booleans(),
       to_l1=st.booleans(), dt=st.sampled_from(['"1/10"', '"1/2"', "1"]),
       u=st.sampled_from([Fraction(0), Fraction(1, 4), Fraction(1)]), kind=st.sampled_from(["sup", "inf"]))
def test_every_certificate_pumps_for_10000_steps(guard, reward, k, reset, to_l1, dt, u, kind):
    """Whenever a certificate is found, 10,000 repetitions of its input take its edges and
    move the objective by its rise each: past any bound M one picks (here: the rise times
    10,000 beyond the first value)."""
    do = ', do: ["c0 = 0"]' if reset else ""
    edges = (f'\n      - {{from: l0, to: {"l1" if to_l1 else "l0"}, when: "{guard.format(k=k)}"{do}}}'
             '\n      - {from: l1, to: l0, when: "s0 > 0.9"}')
    m = loads_model(_model(reward=reward.format(k=k), edges=edges, dt=dt))
    p = parse_property(f"{kind}: reward", m)
    sign = 1 if kind == "sup" else -1
    got = bounds._pump_at(m, p, sign, _objective(p), [{"s0": u}], {"s0": u}, Budget(5))
    if got is None:
        return
    trace, pump = got
    assert oracles.check_unbounded_trace(m, p, trace.to_json(), pump.to_json(), steps=10_000) == []
    it = exact_interpreter(m)
    values = []
    for step in trace.steps:
        it.step(step.signal_dict())
        values.append(it.evaluate(p.target) * sign)
    big_m = values[pump.start - 1] + pump.rise * 5_000  # the M picked: 10,000 repetitions pass it
    for _ in range(10_000):
        it.step({"s0": u})
    end = it.evaluate(p.target) * sign
    assert end >= pump.floor + pump.rise * (len(trace.steps) + 10_000 - pump.start)
    assert end > big_m
