"""The C kernel (``path="c"``): build, cache, fallback, errors, state, libm semantics.

Equivalence with the reference on shipped and random models is in
``test_equivalence.py``; the policies on every path in ``test_policies_and_floats.py``.
"""

from __future__ import annotations

import math
import os
import pickle
import warnings
from pathlib import Path

import numpy as np
import pytest

import movemo.monitor.ccode as cc
import movemo.monitor.runtime as rt
from movemo.lang.build import ModelBuilder
from movemo.monitor import NonFiniteReward, compile_model
from movemo.monitor.libm import NUMPY_MATCHES_LIBM, VECTOR_FUNCTIONS, libm_function
from movemo.semantics import FloatOps, Interpreter

ROOT = Path(__file__).resolve().parents[2]
needs_cc = pytest.mark.skipif(cc.find_compiler() is None, reason="no C compiler")


def _model(reward: str, guard: str = "true", lo=-1, hi=1):
    b = ModelBuilder("cpath")
    b.signal("x", lo, hi)
    b.variable("v", "real", 0)
    a = b.automaton("A", "s")
    a.location("s", reward=reward)
    a.location("t", reward="v")
    a.edge("s", "t", when=guard, do=["v = x"])
    a.edge("t", "s", when="x < 0")
    return b.build()


def _rows(n, seed=0):
    return np.random.default_rng(seed).uniform(-0.9, 0.9, size=(n, 1))


# ----------------------------------------------------------------- build and cache
@needs_cc
def test_source_is_generated_from_the_tree_with_exact_hex_literals(torcs_model):
    src = cc.c_source(torcs_model)
    assert "0x1.999999999999ap-3" in src          # dt = 0.2, exactly float(Fraction(1, 5))
    assert "fmin(" not in src and "fmax(" not in src
    for name in ("trackPos", "speedX", "Speed", "Opponent"):  # no model names reach the compiler
        assert name not in src
    mon = compile_model(torcs_model, 3, path="c")
    assert mon.path == "c" and mon._backend.source == src


@needs_cc
def test_compiled_once_and_cached_by_source_hash(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setattr(cc, "_LOADED", {})
    model = _model("x * 3 + 0.125")
    compile_model(model, 2, path="c").step(_rows(2))
    built = sorted((tmp_path / "movemo").glob("monitor-*.so"))
    assert len(built) == 1 and not list((tmp_path / "movemo").glob("*.c"))
    # a new process (empty in-memory table) loads the cached library: no compiler run
    monkeypatch.setattr(cc, "_LOADED", {})
    monkeypatch.setattr(cc.subprocess, "run", lambda *a, **k: pytest.fail("recompiled"))
    mon = compile_model(model, 2, path="c")
    assert mon.path == "c" and mon._backend.kernel.path == built[0]
    # the same source in this process: one library object
    assert compile_model(model, 5, path="c")._backend.kernel is mon._backend.kernel


@needs_cc
def test_cache_keeps_the_most_recently_used_kernels(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setattr(cc, "_LOADED", {})
    monkeypatch.setattr(cc, "CACHE_MAX", 2)
    models = [_model(f"x * 3 + {k}") for k in range(3)]
    paths = []
    for k, m in enumerate(models[:2]):
        paths.append(compile_model(m, 2, path="c")._backend.kernel.path)
        os.utime(paths[-1], (1000.0 + k, 1000.0 + k))  # distinct, old use times
    # a new process uses the first (older) kernel again: it becomes the most recent
    monkeypatch.setattr(cc, "_LOADED", {})
    assert compile_model(models[0], 2, path="c")._backend.kernel.path == paths[0]
    # a third model is built: the cache holds 2, so the least recently used (model 1) goes
    third = compile_model(models[2], 2, path="c")._backend.kernel.path
    left = set((tmp_path / "movemo").glob("monitor-*.so"))
    assert left == {paths[0], third}
    # a kernel pruned behind a process's back is built again, not an error
    monkeypatch.setattr(cc, "_LOADED", {})
    paths[0].unlink()
    mon = compile_model(models[0], 2, path="c")
    assert mon._backend.kernel.path.exists() and mon.step(_rows(2)).shape == (2,)
    assert cc.prune_cache(tmp_path / "movemo", keep=0) == 2


def test_no_compiler_falls_back_to_numpy_with_one_warning(monkeypatch, torcs_model):
    monkeypatch.setattr(cc.shutil, "which", lambda name: None)
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setattr(cc, "_LOADED", {})
    monkeypatch.setattr(rt, "_warned_no_c", [])
    assert cc.find_compiler() is None
    assert compile_model(torcs_model, 100).path == "vector"       # auto: numpy above 48 envs
    assert compile_model(torcs_model, 10).path == "scalar"
    with pytest.warns(RuntimeWarning, match="no C kernel"):
        mon = compile_model(torcs_model, 3, path="c")
    assert mon.path == "vector"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        compile_model(torcs_model, 3, path="c")                     # warned once per process
    rows = np.repeat(_good_row(torcs_model)[None], 3, axis=0)
    ref = Interpreter(torcs_model).step(dict(zip([e.key for e in torcs_model.signal_elements], rows[0])))
    assert mon.step(rows).tolist() == [ref.rewards["reward"]] * 3


@needs_cc
def test_compile_error_falls_back(monkeypatch, torcs_model):
    monkeypatch.setattr(cc, "_LOADED", {})
    monkeypatch.setattr(rt, "_warned_no_c", [])
    monkeypatch.setattr(cc, "CFLAGS", ("-no-such-flag-movemo",))
    monkeypatch.setattr(rt, "c_source", lambda m: cc.c_source(m) + "\n/* variant */\n")
    with pytest.warns(RuntimeWarning, match="failed"):
        assert compile_model(torcs_model, 100).path == "vector"


def _good_row(model):
    lo = np.array([float(e.lo) for e in model.signal_elements])
    hi = np.array([float(e.hi) for e in model.signal_elements])
    row = (lo + hi) / 2
    row[[e.key for e in model.signal_elements].index("damage")] = 0.0
    return row


# ----------------------------------------------------------------- model errors
@needs_cc
@pytest.mark.parametrize("reward,exc", [("1 / x", ZeroDivisionError), ("x ** -2", ZeroDivisionError),
                                        ("sqrt(x)", ValueError)])
def test_taken_errors_raise_like_the_reference(reward, exc):
    model = _model(reward, guard="false")
    with pytest.raises(exc):
        Interpreter(model).step({"x": 0.0 if exc is ZeroDivisionError else -0.5})
    mon = compile_model(model, 3, path="c")
    rows = np.array([[0.5], [0.0 if exc is ZeroDivisionError else -0.5], [0.25]])
    before = mon.get_state()
    with pytest.raises(exc, match="env 1"):
        mon.step(rows)
    after = mon.get_state()
    assert after["k"].tolist() == [1, 0, 0]                  # env 0 stepped, env 1 not written
    assert np.array_equal(before["var:v"], after["var:v"])


@needs_cc
def test_division_by_zero_in_a_guard_is_reported():
    """The numpy path cannot see it (inf/NaN compare false); the C path raises like the reference."""
    model = _model("0", guard="1 / x > 2")
    with pytest.raises(ZeroDivisionError):
        Interpreter(model).step({"x": 0.0})
    with pytest.raises(ZeroDivisionError):
        compile_model(model, 2, path="c").step(np.array([[0.1], [0.0]]))
    r = compile_model(model, 2, path="c").step(np.array([[0.1], [0.9]]))  # 1/0.1 > 2: fired
    assert r.tolist() == [0.1, 0.0]


@needs_cc
def test_untaken_errors_are_silent_and_nonfinite_reward_raises():
    model = _model("ite(x > 0, 1 / x, sqrt(-x))", guard="false")
    mon = compile_model(model, 2, path="c")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = mon.step(np.array([[0.5], [-0.25]]))
    assert r.tolist() == [2.0, 0.5] and mon.rewards["A"].tolist() == [2.0, 0.5]
    big = _model("exp(x * 1000)", guard="false")
    with pytest.raises(NonFiniteReward, match="env 1"):
        compile_model(big, 2, path="c").step(np.array([[0.5], [0.9]]))


@needs_cc
@pytest.mark.parametrize("edit", ["variable", "clock"])
def test_known_steps_check_compares_variables_and_clocks(tmp_path, monkeypatch, edit):
    """A kernel whose rewards and locations are right but whose state is not is refused."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    b = ModelBuilder("hidden")
    b.signal("x", -1, 1)
    b.variable("v", "real", 0)
    b.clock("c")
    a = b.automaton("A", "s")
    a.location("s", reward="x")
    a.edge("s", "s", do=["v = x + 1", "c = 0"])  # v and c are read by nothing
    model = b.build()
    src = cc.c_source(model)
    good = "v0 = (s[0] + (0x1.0000000000000p+0));" if edit == "variable" else "c0 = (0x0.0p+0);"
    assert good in src
    bad = src.replace(good, good.replace("p+0", "p+1") if edit == "variable" else "c0 = (0x1.0p+0);")
    rt.check_known_steps(model, cc.load_kernel(src))           # the model's own kernel passes
    with pytest.raises(cc.CCompileError, match="differ from the scalar path"):
        rt.check_known_steps(model, cc.load_kernel(bad))


# ----------------------------------------------------------------- state
@needs_cc
def test_state_round_trip_and_pickle_on_c_path(torcs_model):
    rng = np.random.default_rng(11)
    lo = np.array([float(e.lo) for e in torcs_model.signal_elements])
    hi = np.array([float(e.hi) for e in torcs_model.signal_elements])
    rows = rng.uniform(lo, hi, size=(60, 6, len(lo)))
    rows[:, :, [e.key for e in torcs_model.signal_elements].index("damage")] = 0.0
    a = compile_model(torcs_model, 6, path="c")
    for k in range(30):
        a.step(rows[k])
    a.reset([2])
    s = a.get_state()
    b = compile_model(torcs_model, 6, path="c")
    b.set_state(s)
    c = compile_model(torcs_model, 6, path="scalar")   # the state is the same on every path
    c.set_state(s)
    d = pickle.loads(pickle.dumps(a))
    for k in range(30, 60):
        want = a.step(rows[k])
        for m in (b, c, d):
            assert m.step(rows[k]).view(np.int64).tolist() == want.view(np.int64).tolist()
    for i in range(6):
        assert b.episode_stats(i) == a.episode_stats(i) == c.episode_stats(i)
    sa, sb = a.get_state(), b.get_state()
    assert sa.keys() == sb.keys() and all(np.array_equal(sa[k], sb[k]) for k in sa)


# ----------------------------------------------------------------- libm semantics
EDGE = [0.0, -0.0, 5e-324, 1e-300, 0.5, 1.0, -1.0, math.pi, 1e22, 1e300, 709.0, 710.0, -746.0,
        19.0, -19.0, math.inf, -math.inf, math.nan]


@pytest.mark.parametrize("fn", ["cos", "sin", "tanh", "exp", "sqrt"])
def test_float_ops_are_libm(fn):
    """FloatOps.fn is Python's math (the C library), with libm's value where math raises."""
    xs = EDGE + np.random.default_rng(1).uniform(-20, 20, 500).tolist()
    for x in xs:
        if fn == "sqrt" and x < 0:
            with pytest.raises(ValueError):
                FloatOps.fn(fn, x)
            continue
        got, want = FloatOps.fn(fn, x), libm_function(fn)(x)
        assert got == want or (math.isnan(got) and math.isnan(want)), (fn, x)
        if not math.isinf(x) and not (fn == "exp" and x > 709.8):
            assert got == getattr(math, fn)(x) or math.isnan(got)
    assert FloatOps.fn("exp", 1000.0) == math.inf and math.isnan(FloatOps.fn("cos", math.inf))


@pytest.mark.parametrize("fn", ["cos", "sin", "tanh", "exp", "sqrt"])
def test_vector_functions_equal_libm_bit_for_bit(fn):
    x = np.concatenate([np.array(EDGE), np.random.default_rng(2).uniform(-30, 30, 3000)])
    if fn == "sqrt":
        x = np.abs(x)
    with np.errstate(all="ignore"):
        got = np.asarray(VECTOR_FUNCTIONS[fn](x), dtype=np.float64)
    want = np.array([libm_function(fn)(v) for v in x.tolist()])
    assert ((got.view(np.int64) == want.view(np.int64)) | (np.isnan(got) & np.isnan(want))).all()
    if fn in ("tanh", "exp"):
        assert fn not in NUMPY_MATCHES_LIBM   # never numpy's SIMD versions


@needs_cc
@pytest.mark.parametrize("fn", ["cos", "sin", "tanh", "exp"])
def test_c_transcendentals_equal_python_math(fn):
    model = _model(f"{fn}(x * 7)", guard="false", lo=-3, hi=3)
    xs = np.concatenate([[0.0, -0.0, 1e-300, 0.5, -3.0, 3.0], np.random.default_rng(3).uniform(-3, 3, 2000)])
    got = compile_model(model, len(xs), path="c").step(xs[:, None])
    want = np.array([getattr(math, fn)(x * 7) for x in xs.tolist()])
    assert (got.view(np.int64) == want.view(np.int64)).all()


@needs_cc
def test_auto_path_uses_c_above_threshold(torcs_model):
    assert compile_model(torcs_model, rt.SCALAR_MAX_ENVS).path == "scalar"
    assert compile_model(torcs_model, rt.SCALAR_MAX_ENVS + 1).path == "c"
    assert compile_model(torcs_model, 5000).path == "c"



@needs_cc
@pytest.mark.parametrize("bad_env", [5, 1030, 1499])
def test_model_error_counts_the_changes_of_the_envs_before_it(bad_env):
    """A model error mid-block: the envs before it stepped, and their location changes
    are counted as the scalar path counts them. (The kernel's sub-block start was named
    like the first clock, ``c0``: the error path counted from the clock's value, missing
    changes or reading past the copy of the old locations.)"""
    b = ModelBuilder("clocked")
    b.signal("x", -1, 1)
    b.clock("t")
    a = b.automaton("A", "s")
    a.location("s", reward="t")
    a.location("u", reward="1")
    a.edge("s", "u", when="1 / x > 1.5")  # a division by a signal: the error path
    a.edge("u", "s", when="x < 0")
    model = b.build()
    n = 1500
    mons = [compile_model(model, n, path=p) for p in ("c", "scalar")]
    xs = np.where(np.arange(n) % 3 == 0, 0.5, -0.5)[:, None]
    for step in range(5):  # the clock reaches 5 (as a long: a sub-block start of 5)
        for mon in mons:
            mon.step(xs if step % 2 == 0 else -xs)
    rows = -xs  # env 0 (in u) changes location before the error
    rows[bad_env] = 0.0
    for mon in mons:
        with pytest.raises(ZeroDivisionError):
            mon.step(rows)
    sc, ss = (m.get_state() for m in mons)
    assert sc.keys() == ss.keys()
    for key in sc.keys() - {"prev"}:  # the model reads no prev(): C keeps none
        assert np.array_equal(sc[key], ss[key]), key
    assert [mons[0].episode_stats(i) for i in (0, bad_env - 1)] == \
        [mons[1].episode_stats(i) for i in (0, bad_env - 1)]
