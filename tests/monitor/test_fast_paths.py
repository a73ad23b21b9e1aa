"""The fast paths of issue 15: the fused scalar step at N = 1 and the branchless C kernel.

The scalar path at N = 1 runs one generated closure per environment with the signal
check fused in (:mod:`movemo.monitor.scalar`); the C kernel takes an automaton's next
location and a location's reward from tables of eagerly evaluated expressions, with
``min``/``max`` as ``minsd``/``maxsd`` and ``?:`` as a bit select, and counts location
changes after each block (:mod:`movemo.monitor.ccode`). These tests aim at what those
rewrites could get wrong: NaN and signed zeros through ``min``/``max`` and ``?:``, the
guard priority in a table, eager evaluation next to operations that must stay lazy,
the statistics, and the "nothing changed" promise of a refused step.
"""

from __future__ import annotations

import itertools
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from movemo.lang.build import ModelBuilder
from movemo.monitor import SignalViolation, compile_model
from movemo.monitor.ccode import c_source, eager_ok, find_compiler
from movemo.monitor.scalar import compile_scalar, may_raise
from movemo.semantics import Interpreter

needs_cc = pytest.mark.skipif(find_compiler() is None, reason="no C compiler")
ZEROS_AND_HALVES = (-0.0, 0.0, 0.5, -0.5, 1.0, -1.0)
#: inf - inf for x != 0: a NaN computed inside the model (signals cannot be NaN)
NAN_IF_X = "(x * 1e308 * 10 - x * 1e308 * 10)"


def nan_and_zero_model():
    """min/max/ite on signed zeros and on a NaN, in guards (table path) and rewards."""
    b = ModelBuilder("nan_zero")
    b.signal("x", -1, 1)
    b.signal("y", -1, 1)
    a = b.automaton("A", "p")
    a.location("p", reward="min(x, y)")
    a.location("q", reward="max(x, y)")
    a.location("r", reward="(x < y ? max(y, x) : min(y, x)) + abs(x)")
    # priority: the first enabled edge wins although later ones are enabled too
    a.edge("p", "q", when=f"max({NAN_IF_X}, y) > 0")   # NaN kept: false
    a.edge("p", "r", when=f"max(y, {NAN_IF_X}) >= 0")  # NaN dropped: y >= 0
    a.edge("q", "r", when=f"min({NAN_IF_X}, y) <= 0 || y > 0.25")
    a.edge("q", "p", when="x >= 0 && y >= 0")
    a.edge("r", "p", when=f"(x > 0 ? min(y, {NAN_IF_X}) : y) < 0.75")
    return b.build()


def assert_same_as_reference(model, rows: np.ndarray, path: str) -> None:
    mon = compile_model(model, n_envs=rows.shape[1], path=path)
    assert mon.path == path
    refs = [Interpreter(model) for _ in range(rows.shape[1])]
    keys = [e.key for e in model.signal_elements]
    for k, block in enumerate(rows):
        total = mon.step(block)
        for i, ref in enumerate(refs):
            want = ref.step(dict(zip(keys, block[i].tolist())))
            where = (path, k, i)
            assert np.float64(total[i]).view(np.int64) == np.float64(want.rewards["reward"]).view(np.int64), where
            for a in model.automata:
                assert a.location_names[int(mon.locations[a.name][i])] == want.locations[a.name], where
                assert (np.float64(mon.rewards[a.name][i]).view(np.int64)
                        == np.float64(want.rewards[a.name]).view(np.int64)), (where, a.name)


@pytest.mark.parametrize("path", ["scalar", pytest.param("c", marks=needs_cc)])
def test_nan_and_signed_zeros_through_min_max_and_ite(path):
    model = nan_and_zero_model()
    src = c_source(model)
    # the branchless forms are the ones tested
    assert "static const int8_t NX0[" in src and "const double rr[" in src and "mv_fsel" in src
    pairs = list(itertools.product(ZEROS_AND_HALVES, repeat=2))
    rows = np.array([[pairs[(k * 7 + i) % len(pairs)] for i in range(5)] for k in range(3 * len(pairs))])
    assert_same_as_reference(model, rows, path)


def lazy_model():
    """A division and a root that fail for some inputs, guarded by a condition: the
    automaton stays a ``switch`` (no eager evaluation) and the scalar step commits late."""
    b = ModelBuilder("lazy")
    b.signal("x", -1, 1)
    a = b.automaton("A", "s")
    a.location("s", reward="1")
    a.location("t", reward="x > 0 ? sqrt(x) : 0")
    a.edge("s", "t", when="x != 0 && 1 / x > 1.5")
    a.edge("t", "s", when="x <= 0")
    return b.build()


def test_eager_evaluation_only_where_harmless():
    model = lazy_model()
    src = c_source(model)
    assert "const int32_t nx[" not in src and " NX0[" not in src and "const double rr[" not in src and "mv_div" in src
    assert may_raise(model) and not may_raise(nan_and_zero_model())
    assert not eager_ok(*[e.guard for e in model.automata[0].edges])


@pytest.mark.parametrize("path", ["scalar", pytest.param("c", marks=needs_cc)])
def test_lazy_operations_stay_lazy(path):
    xs = (0.0, -0.0, 0.5, 0.75, -0.5, 1.0, 0.1)
    rows = np.array([[[xs[(k + i) % len(xs)]] for i in range(3)] for k in range(40)])
    assert_same_as_reference(lazy_model(), rows, path)


@settings(max_examples=25, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(steps=st.lists(st.tuples(st.floats(-1, 1), st.floats(-1, 1)), min_size=1, max_size=30),
       resets=st.sets(st.integers(0, 29)))
def test_fused_scalar_statistics_match_the_unfused_ones(steps, resets):
    """N = 1 (check fused into the step) and N = 2 (checked first, then stepped) keep
    the same state and episode statistics as the C kernel, resets included."""
    model = nan_and_zero_model()
    one = compile_model(model, 1, path="scalar")
    two = compile_model(model, 2, path="scalar")
    paths = [one, two]
    if find_compiler() is not None:
        paths.append(compile_model(model, 2, path="c"))
    for k, row in enumerate(steps):
        if k in resets:
            for m in paths:
                m.reset([0])
        one.step(np.array([row]))
        for m in paths[1:]:
            m.step(np.array([row, row]))
    want = one.episode_stats(0)
    s1 = one.get_state()
    for m in paths[1:]:
        assert m.episode_stats(0) == want
        s = m.get_state()
        for key, v in s1.items():  # (no prev: the C path keeps only the columns read under prev)
            assert key == "prev" or np.array_equal(np.asarray(s[key])[:1], np.asarray(v)), key


def test_refused_step_changes_nothing_at_n1():
    model = lazy_model()
    mon = compile_model(model, 1, path="scalar", policy="raise")
    mon.step(np.array([[0.5]]))
    before = mon.get_state()
    with pytest.raises(SignalViolation):
        mon.step(np.array([[3.0]]))
    after = mon.get_state()
    assert all(np.array_equal(before[k], after[k]) for k in before)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        clip = compile_model(model, 1, path="scalar", policy="clip")
        clip.step(np.array([[3.0]]))          # clipped to 1.0: 1 / 1 = 1 is not > 1.5
    assert clip.violations == {"x": 1} and clip.location_names(0) == {"A": "s"}


def test_the_generated_scalar_source_holds_no_model_text():
    """Names are generated (``_s0``, ``_L0``, ...), numbers repr'd floats: the automaton,
    location and signal names of the model never reach compile()."""
    b = ModelBuilder("names")
    b.signal("zzsignal", -1, 1)
    a = b.automaton("Qqautomaton", "wwlocation")
    a.location("wwlocation", reward="zzsignal * 0.1")
    a.location("vvlocation", reward="0")
    a.edge("wwlocation", "vvlocation", when="zzsignal > 0.3")
    src = compile_scalar(b.build()).source
    for name in ("zzsignal", "Qqautomaton", "wwlocation", "vvlocation", "names"):
        assert name not in src
