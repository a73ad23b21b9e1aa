"""Every verdict kind on small models with known answers; every trace is replayed."""

import pytest

from movemo import load_model
from movemo.lang.build import ModelBuilder
from movemo.lang.properties import parse_property
from movemo.verify import Verdict, VerifyOptions, verify_properties
from movemo.verify.testing import FAST, answer, assert_replays, assert_verdict, counter_model

ROOT = __import__("pathlib").Path(__file__).resolve().parents[2]


def fig1():
    return load_model(ROOT / "models" / "fig1.yaml")


@pytest.mark.parametrize("query, verdict", [
    ("A[] reward == 1 || reward == -1", "proved"),
    ("A[] x > 20 imply reward < 0", "proved"),
    ("A[] r == 1", "violated"),
    ("A[] x <= 20 imply reward == 1", "proved"),
    ("E<> reward == -1", "reachable"),
    ("E<> reward == 0 && Reward.s0", "unreachable"),
])
def test_fig1(query, verdict):
    assert_verdict(fig1(), query, verdict)


def test_invariant_stronger_than_k_induction():
    """y accumulates x >= 1: y >= 0 is not k-inductive for any k without a derived bound."""
    m = counter_model()
    r = assert_verdict(m, "A[] y >= 0 && reward >= 0", "proved")
    assert r.engine in ("k-induction", "pdr")
    # without lemmas, k-induction alone cannot do it (a pre-state with x = -1000 breaks it)
    from movemo.verify.engines import Budget, Lemmas, check_property
    p = parse_property("A[] y >= 0", m)
    r2 = check_property(m, p, VerifyOptions(depth=5, timeout=10, engine="kind"), Lemmas(), Budget(10))
    assert r2.verdict == Verdict.UNKNOWN


def test_pdr_proves_what_induction_without_lemmas_cannot():
    """Spacer finds the invariant itself (no lemmas given)."""
    from movemo.verify.engines import Budget, Lemmas, check_property
    b = ModelBuilder("mono")
    b.signal("u", 0, 1)
    b.variable("y", "real", 0)
    a = b.automaton("A", "s")
    a.location("s", reward="y")
    a.edge("s", "s", do=["y = y + u"])
    m = b.build()
    p = parse_property("A[] reward >= 0", m)
    r = check_property(m, p, VerifyOptions(depth=3, timeout=10, engine="pdr"), Lemmas(), Budget(10))
    assert r.verdict == Verdict.PROVED and r.engine == "pdr"


def test_deep_counterexample():
    """A counter reaching 25: the violation first appears at step 25."""
    b = ModelBuilder("deep")
    b.signal("u", 0, 1)
    b.variable("c", "int", 0)
    a = b.automaton("C", "s")
    a.location("s", reward="c")
    a.edge("s", "s", do=["c = c + 1"])
    m = b.build()
    r = assert_verdict(m, "A[] c < 25", "violated")
    assert len(r.trace.steps) == 25
    # past the BMC depth bound the simulation still finds it (it can only find real runs)
    r = assert_verdict(m, "A[] c < 25", "violated", VerifyOptions(depth=10, timeout=20, jobs=1))
    assert r.engine == "simulation" and len(r.trace.steps) == 25


def sliver_model():
    b = ModelBuilder("sliver")
    b.signal("trackPos", -1, 1)
    a = b.automaton("R", "s")
    a.location("s", reward="ite(trackPos > 0.4999 && trackPos < 0.5, -1, 1)")
    return b.build()


def test_violation_in_a_sliver():
    r = assert_verdict(sliver_model(), "A[] reward >= 0", "violated")
    tp = dict(r.trace.steps[0].signals)["trackPos"]
    assert 0.4999 < tp < 0.5
    assert len(str(float(tp))) <= 8  # nicened: 0.49995, not a 20-digit rational


def cos_model():
    b = ModelBuilder("heading")
    b.signal("speedX", -100, 300)
    b.signal("angle", -3.1416, 3.1416)
    a = b.automaton("R", "s")
    a.location("s", reward="speedX * cos(angle)")
    return b.build()


def test_proof_needs_a_cos_bound():
    m = cos_model()
    assert_verdict(m, "A[] (speedX > 0 && abs(angle) < 1) imply speedX * cos(angle) > 0", "proved")
    assert_verdict(m, "A[] (speedX > 0 && abs(angle) < 1) imply reward > 0", "proved")


def test_cos_counterexample_replays():
    assert_verdict(cos_model(), "A[] speedX > 0 imply reward > 0", "violated")


def test_reachable_and_unreachable():
    b = ModelBuilder("reach")
    b.signal("x", 0, 10)
    b.variable("n", "int", 0)
    a = b.automaton("A", "idle")
    a.location("idle")
    a.location("busy", reward=1)
    a.location("dead", reward=-1)
    a.edge("idle", "busy", when="x > 5", do=["n = n + 1"])
    a.edge("busy", "idle", when="x <= 5")
    a.edge("busy", "dead", when="x > 20")
    m = b.build()
    r = assert_verdict(m, "E<> A.busy && n >= 2", "reachable")
    assert len(r.trace.steps) == 3
    r = assert_verdict(m, "E<> A.dead", "unreachable")
    assert r.engine in ("k-induction", "pdr")


def test_timeout_is_unknown():
    b = ModelBuilder("hard")
    b.signal("x", -3, 3)
    b.signal("y", -3, 3)
    b.signal("z", -3, 3)
    a = b.automaton("A", "s")
    a.location("s", reward="x * y * z - x * x * y + z * z * z * x")
    m = b.build()
    r = answer(m, "A[] sin(x) * sin(y) + cos(x * y * z) * sin(z * x) < 1.99", VerifyOptions(timeout=0.2, jobs=1))
    assert r.verdict == Verdict.UNKNOWN
    assert r.reason


def test_spurious_counterexample_is_certified():
    """exp(y) == 1.2 with y = x - x*x needs y = ln 1.2, met only at an irrational x: the
    solver finds it through the over-approximated exp and no rational input replays it;
    the violation is certified by the intermediate value theorem (movemo/verify/ivt.py;
    it was unknown before: tests/verify/test_ivt.py has a goal that stays unknown).
    (exp(y) <= 2 was this test's query: y's interval is [-1, 1], but the Padé bounds of
    exp in y itself now prove it.)"""
    b = ModelBuilder("spurious")
    b.signal("x", 0, 1)
    b.variable("y", "real", 0)
    a = b.automaton("A", "s")
    a.location("s", reward="exp(y)")
    a.edge("s", "s", do=["y = x - x * x"])
    m = b.build()
    r = answer(m, "A[] reward != 1.2")
    assert r.verdict == Verdict.VIOLATED, r
    assert r.trace.exists is not None and r.trace.exists.atom == "reward != 1.2"
    assert answer(m, "A[] reward <= 2").verdict == Verdict.PROVED


def test_results_keep_file_order_and_json_shape():
    m = fig1()
    props = [parse_property(q, m) for q in ("A[] r == 1", "A[] reward == 1 || reward == -1")]
    rs = verify_properties(m, props, FAST)
    assert [r.verdict.value for r in rs] == ["violated", "proved"]
    j = rs[0].to_json()
    assert set(j) >= {"query", "line", "verdict", "engine", "seconds", "trace"}
    assert j["trace"]["movemo_trace"] == 1 and j["trace"]["steps"][0]["k"] == 1
    assert_replays(m, rs[0])


def test_verdicts_are_ordered():
    assert sorted([Verdict.PROVED, Verdict.UNKNOWN, Verdict.VIOLATED])[0] == Verdict.VIOLATED
    assert Verdict("proved").satisfied and Verdict("unreachable").failed


def test_substituted_lemma_terms_are_the_direct_ones():
    """The fast path of candidate_terms (one translation per process, then z3.substitute)
    gives exactly the terms a direct translation gives, on every cone and state shape."""
    from movemo.lang.properties import load_properties
    from movemo.verify.cone import cone_of
    from movemo.verify.encode import Encoder
    from movemo.verify.invariants import candidate_terms, candidates

    m = load_model(ROOT / "models" / "torcs.yaml")
    cands = candidates(m)
    checked = 0
    for p in load_properties(ROOT / "properties" / "torcs.q", m)[::4]:
        enc = Encoder(m, cone_of(m, [p.body]), tag="t")
        fit = [c for c in cands if c.fits(enc)]
        pre = enc.arbitrary_state("s")
        for s in (pre, enc.step(pre, 1).post, enc.initial_state()):
            fast = candidate_terms(enc, fit, s)
            slow = [c.term(enc, s) for c in fit]
            assert len(fast) == len(slow)
            for c, a, b in zip(fit, fast, slow):
                assert a.eq(b), c.text
                checked += 1
    assert checked > 500


def test_scheduler_prefers_a_cone_the_worker_has_encoded():
    from collections import deque

    from movemo.verify.runner import _pick

    class S:
        def __init__(self, keys):
            self.keys = set(keys)

    a, b = S({"c1"}), S({"c2"})
    key = {0: "c2", 1: "c1", 2: "c3", 3: None}.get
    pending = deque([0, 1, 2, 3])
    assert _pick(pending, a, [a, b], key) == 1       # its own cone first
    assert _pick(pending, a, [a, b], key) == 2       # then a cone nobody has
    assert _pick(pending, b, [a, b], key) == 0
    assert _pick(pending, a, [a, b], key) == 3
    assert not pending
    assert _pick(deque([5, 6]), a, [a], None) == 5   # no keys: file order


def test_expensive_queries_are_scheduled_first():
    from movemo.lang.properties import load_properties
    from movemo.verify.cone import cone_of
    from movemo.verify.runner import _by_cost

    m = load_model(ROOT / "models" / "torcs.yaml")
    ps = load_properties(ROOT / "properties" / "torcs.q", m)
    order = _by_cost(ps, [cone_of(m, [p.body]) for p in ps])
    assert sorted(order) == list(range(len(ps)))
    n_e = sum(p.kind == "E<>" for p in ps)
    assert all(ps[i].kind == "E<>" for i in order[:n_e])


def test_short_tries_that_time_out_fall_back_to_the_full_budget(monkeypatch):
    """Every seed first gets a short try; when all of them time out (here: 1 ms), the
    second round with the time left still proves the query."""
    import movemo.verify.engines as engines
    from movemo.lang.properties import load_properties
    from movemo.verify.engines import Budget, check_property
    from movemo.verify.runner import derive_lemmas

    m = load_model(ROOT / "models" / "torcs.yaml")
    p = next(q for q in load_properties(ROOT / "properties" / "torcs.q", m) if q.text.startswith("A[] reward >= -8"))
    lemmas = derive_lemmas(m)
    monkeypatch.setattr(engines, "SHORT_TRY", 1e-6)
    monkeypatch.setattr(engines, "_BASES", {})
    tries = []
    real = engines._check

    def spy(solver, budget, *a):
        res = real(solver, budget, *a)
        tries.append(res)
        return res

    monkeypatch.setattr(engines, "_check", spy)
    r = check_property(m, p, VerifyOptions(timeout=30), lemmas, Budget(30))
    assert r.verdict == Verdict.PROVED and r.engine == "k-induction"
    assert tries[-1] == __import__("z3").unsat


def test_short_witness_is_found_before_k_induction(monkeypatch):
    """E<> with a one-step witness: BMC depth 1 answers first, k-induction is not run;
    an unreachable E<> is still proved by k-induction after the probe."""
    import movemo.verify.engines as engines
    from movemo.verify.engines import Budget, Lemmas, check_property
    from movemo.verify.invariants import candidates, houdini

    m = fig1()
    lemmas = Lemmas(tuple(candidates(m)), houdini(m))
    calls = []
    real = engines._kind0
    monkeypatch.setattr(engines, "_kind0", lambda s, **kw: calls.append(s.prop.text) or real(s, **kw))
    r = check_property(m, parse_property("E<> reward == -1", m), VerifyOptions(timeout=10), lemmas, Budget(10))
    assert r.verdict == Verdict.REACHABLE and r.engine == "bmc" and len(r.trace.steps) == 1
    assert calls == []
    r = check_property(m, parse_property("E<> reward == 0 && Reward.s0", m), VerifyOptions(timeout=10), lemmas,
                       Budget(10))
    assert r.verdict == Verdict.UNREACHABLE and r.engine == "k-induction"
    assert len(calls) == 1
