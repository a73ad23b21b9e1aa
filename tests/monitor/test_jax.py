"""The JAX monitor (movemo.monitor.jaxgen) computes what the reference semantics computes.

Every comparison runs the monitor the way it is used: ``jax.jit`` of ``jax.vmap`` over
environments of a ``jax.lax.scan`` over steps (one compilation per model), with resets
(:meth:`JaxMonitor.reset`) inside the scan. The reference is
:class:`movemo.semantics.Interpreter` in float64 with two measured differences taken
out of the comparison, so that everything else must agree bit for bit:

- ``cos sin tanh exp`` are XLA's in the JAX monitor, libm's in the reference: the
  watched reference (:class:`WatchOps`) evaluates them with XLA too (one jitted call per
  value), and :func:`test_transcendental_ulps_within_the_stated_bounds` bounds XLA
  against libm separately (``ULP_BOUNDS``);
- XLA's CPU runtime flushes subnormal numbers to zero: where a subnormal value occurs
  in the reference (a signal, a constant, any result), that environment's comparison
  stops (counted, and the shipped models must be compared on most steps).

Errors: where the reference raises (division by zero, ``sqrt`` of a negative number),
the JAX state has the matching error bit, is the state before the step, and the step's
rewards are 0; where the reference's combined reward is not finite, ``ERR_NONFINITE``
and the state of the step.
"""

from __future__ import annotations

import math
import random
import warnings
from pathlib import Path

import numpy as np
import pytest

jax = pytest.importorskip("jax")
jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
from hypothesis import HealthCheck, Phase, given, note, reject, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import movemo  # noqa: E402
from movemo.errors import MovemoError  # noqa: E402
from movemo.fuzz.generator import CI_CONFIG, model_specs  # noqa: E402
from movemo.lang.loader import loads_model  # noqa: E402
from movemo.monitor import NonFiniteReward, SignalViolation, compile_model  # noqa: E402
from movemo.monitor.jaxgen import (  # noqa: E402
    ERR_ASSUME,
    ERR_DIV,
    ERR_NONFINITE,
    ERR_RANGE,
    ERR_SIGNAL,
    ERR_SQRT,
    ULP_BOUNDS,
    JaxFloat64Error,
    JaxMonitor,
)
from movemo.semantics import FloatOps, Interpreter  # noqa: E402
from tests.monitor.rows import STEPS, assumptions_may_fail, signal_rows  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
TINY = 2.2250738585072014e-308  # the smallest normal float64

SETTINGS = settings(max_examples=10, deadline=None, derandomize=True, database=None,
                    phases=(Phase.explicit, Phase.generate), suppress_health_check=list(HealthCheck))


# ----------------------------------------------------------------- the watched reference
class Watch:
    """What the reference met on the current step: a subnormal value."""

    subnormal = False


def _w(v):
    if v is NotImplemented:
        return v
    if 0 < abs(v) < TINY:
        Watch.subnormal = True
    return _Watched(v)


class _Watched(float):
    """A float64 whose arithmetic results are watched for subnormals (same values)."""

    def __add__(self, o):
        return _w(float.__add__(self, o))

    def __radd__(self, o):
        return _w(float.__radd__(self, o))

    def __sub__(self, o):
        return _w(float.__sub__(self, o))

    def __rsub__(self, o):
        return _w(float.__rsub__(self, o))

    def __mul__(self, o):
        return _w(float.__mul__(self, o))

    def __rmul__(self, o):
        return _w(float.__rmul__(self, o))

    def __truediv__(self, o):
        return _w(float.__truediv__(self, o))

    def __rtruediv__(self, o):
        return _w(float.__rtruediv__(self, o))

    def __neg__(self):
        return _Watched(float.__neg__(self))

    def __abs__(self):
        return _Watched(float.__abs__(self))


_XLA = {fn: jax.jit(getattr(jnp, fn)) for fn in ("cos", "sin", "tanh", "exp", "sqrt")}


class WatchOps(FloatOps):
    """FloatOps with XLA's transcendental functions, every value watched for subnormals."""

    @staticmethod
    def num(v):
        return _w(float(v))

    @staticmethod
    def signal(v):
        return _w(float(v))

    @staticmethod
    def fn(name, x):
        if name == "sqrt" and x < 0:
            raise ValueError(f"sqrt of a negative number ({x})")
        return _w(float(_XLA[name](jnp.float64(float(x)))))


def watched(model) -> Interpreter:
    it = Interpreter(model)
    it.ops = it._eval.ops = WatchOps
    it.reset()
    return it


# ----------------------------------------------------------------- running both
def bits(x) -> int:
    return int(np.float64(x).view(np.int64))


def same_float(a, b) -> bool:
    return bits(a) == bits(b) or (math.isnan(a) and math.isnan(b))


def run_jax(mon: JaxMonitor, rows: np.ndarray, resets: np.ndarray):
    """jit(vmap(scan(step))): per step the state and the rewards, as numpy (steps, envs, ...)."""
    def env_run(state, env_rows, env_resets):
        def body(s, xs):
            row, r = xs
            s, rewards = mon.step(mon.reset(s, r), row)
            return s, (s, rewards)
        return jax.lax.scan(body, state, (env_rows, env_resets))[1]

    run = jax.jit(jax.vmap(env_run, in_axes=(0, 1, 1), out_axes=1))
    states, rewards = run(mon.init(rows.shape[1]), jnp.asarray(rows), jnp.asarray(resets))
    return jax.tree.map(np.asarray, states), np.asarray(rewards)


def env_state(states, k: int, i: int):
    return jax.tree.map(lambda x: x[k, i], states)


def assert_same_state(mon: JaxMonitor, got, want, where) -> None:
    """One environment's JAX state holds the reference's post-step values, bit for bit."""
    model = mon.model
    assert mon.location_names(got) == dict(want.locations), where
    values = mon.variables(got)
    for v in model.variables:
        if v.type == "bool":
            assert values[v.name] == bool(want.variables[v.name]), (where, v.name)
        else:
            assert same_float(values[v.name], want.variables[v.name]), (where, v.name, values[v.name])
    for j, c in enumerate(model.clocks):
        assert same_float(got.clocks[j], want.clocks[c]), (where, c)


def frozen(before, after) -> bool:
    keys = ("locations", "reals", "bools", "clocks", "prev", "fresh", "k")
    return all(np.asarray(getattr(before, f)).tobytes() == np.asarray(getattr(after, f)).tobytes() for f in keys)


def compare(model, rows: np.ndarray, resets: set, policy: str = "warn") -> tuple[int, int]:
    """Step the JAX monitor and one watched reference per environment; returns (env-steps
    compared, env-steps in all)."""
    mon = compile_model(model, policy=policy, backend="jax")
    n_steps, n_envs = rows.shape[:2]
    mask = np.zeros((n_steps, n_envs), dtype=bool)
    for k, i in resets:
        mask[k, i] = True
    states, rewards = run_jax(mon, rows, mask)
    keys = [e.key for e in model.signal_elements]
    compared = 0
    for i in range(n_envs):
        ref = watched(model)
        before = mon.init()
        for k in range(n_steps):
            where = f"env={i} step={k}"
            if mask[k, i]:
                ref.reset()
                before = mon.reset(before, True)
            got = env_state(states, k, i)
            Watch.subnormal = False
            try:
                want = ref.step(dict(zip(keys, rows[k, i].tolist())))
            except ZeroDivisionError:
                if not Watch.subnormal:
                    assert got.error & ERR_DIV, where
                    assert frozen(before, got) and not rewards[k, i].any(), where
                break
            except ValueError:
                if not Watch.subnormal:
                    assert got.error & ERR_SQRT, where
                    assert frozen(before, got) and not rewards[k, i].any(), where
                break
            if Watch.subnormal:
                break  # XLA flushes subnormals to zero: no claim from here on
            assert not got.error & (ERR_DIV | ERR_SQRT | ERR_SIGNAL), (where, int(got.error))
            wr = [want.rewards[a] for a in mon.names] + [want.rewards["reward"]]
            for j, w in enumerate(wr):
                assert same_float(rewards[k, i, j], w), (where, j, rewards[k, i, j], w)
            assert_same_state(mon, got, want, where)
            compared += 1
            if not math.isfinite(want.rewards["reward"]):
                assert got.error & ERR_NONFINITE, where
                break
            assert not got.error & ERR_NONFINITE, where
            before = got
    return compared, n_steps * n_envs


# ----------------------------------------------------------------- generated models
@st.composite
def cases(draw):
    spec = draw(model_specs(CI_CONFIG))
    try:
        model = loads_model(spec.yaml(), "generated.yaml")
    except MovemoError:
        reject()
    if assumptions_may_fail(model):
        reject()
    note(f"model:\n{spec.yaml()}")
    n_envs = draw(st.integers(1, 3))
    rng = random.Random(draw(st.integers(0, 2 ** 32 - 1)))
    resets = {(rng.randrange(1, STEPS), rng.randrange(n_envs)) for _ in range(2)}
    return model, signal_rows(model, n_envs, rng), resets


@SETTINGS
@given(case=cases())
def test_generated_models_match_the_reference_bit_for_bit(case):
    model, rows, resets = case
    compare(model, rows, resets)


# ----------------------------------------------------------------- shipped models
def walk_rows(model, n_envs: int, n_steps: int, seed: int) -> np.ndarray:
    """Per-env random walks inside the declared ranges (locations persist and change)."""
    rng = np.random.default_rng(seed)
    els = model.signal_elements
    lo = np.array([float(e.lo) for e in els])
    hi = np.array([float(e.hi) for e in els])
    x = rng.uniform(lo, hi, size=(n_envs, len(els)))
    keys = [e.key for e in els]
    if "trackPos" in keys:
        x[:, keys.index("trackPos")] = rng.uniform(-1.2, 1.2, n_envs)
    out = np.empty((n_steps, n_envs, len(els)))
    for k in range(n_steps):
        x += rng.normal(0, 0.05, x.shape) * (hi - lo)
        np.clip(x, lo, hi, out=x)
        out[k] = x
    if "damage" in keys:  # `assume: damage >= prev(damage)`: non-decreasing
        j = keys.index("damage")
        out[:, :, j] = np.minimum(np.maximum.accumulate(out[:, :, j], axis=0), hi[j])
    return out


@pytest.mark.parametrize("name", ["fig1", "brf", "torcs"])
def test_shipped_models_match_the_reference_bit_for_bit(name):
    model = movemo.load_model(ROOT / "models" / f"{name}.yaml")
    rows = walk_rows(model, 6, 30, seed=7)
    compared, total = compare(model, rows, {(10, 1), (20, 4)})
    assert compared >= 0.9 * total, (compared, total)


def test_fig1_matches_the_scalar_monitor(fig1_model):
    """The scalar monitor (libm, no transcendental functions in fig1) gives the same bits."""
    rows = np.random.default_rng(1).uniform(0, 40, (40, 5, 1))
    rows[::7] = 20.0  # on the guard's constant
    mon = compile_model(fig1_model, backend="jax")
    _states, rewards = run_jax(mon, rows, np.zeros((40, 5), dtype=bool))
    scalar = compile_model(fig1_model, n_envs=5, path="scalar")
    for k in range(40):
        want = scalar.step(rows[k])
        assert np.array_equal(rewards[k, :, -1].view(np.int64), want.view(np.int64)), k


# ----------------------------------------------------------------- arithmetic, aimed at
ARITH = ("x + y", "x - y", "x * y", "x / y", "x * y + z", "x * y - z", "z - x * y", "x / 3 + z",
         "x + 0", "0 - x", "(x + 1e16) + 1", "(x * 3) * 7.1", "abs(x) - abs(y)", "min(x, y) + max(y, z)",
         "x < y ? x * z : y / 10", "sqrt(abs(x)) * y", "x ** 3 - y * y", "-x * y + z * 0.1")


def test_arithmetic_bit_for_bit():
    """Each expression where XLA would rewrite or fuse (``x / c``, ``x + 0``, ``a * b + c``,
    constant reassociation, min/max ties) gives the reference's bits on aimed values: one
    variable per expression, all in one model (one compilation)."""
    names = [f"v{i}" for i in range(len(ARITH))]
    variables = ", ".join(f"{v}: {{type: real, init: 0}}" for v in names)
    updates = ", ".join(f'"{v} = {e}"' for v, e in zip(names, ARITH))
    text = f"""
movemo: 1
signals: {{x: [-1e6, 1e6], y: [-1e6, 1e6], z: [-1e6, 1e6]}}
variables: {{{variables}}}
automata:
  A:
    initial: s
    locations: {{s: {{reward: {" + ".join(names)}}}}}
    edges:
      - {{from: s, to: s, when: "y != 0", do: [{updates}]}}
"""
    model = loads_model(text, "arith.yaml")
    rng = np.random.default_rng(5)
    special = np.array([0.0, -0.0, 1.0, -1.0, 3.0, 0.1, 1e6, -1e6, 1e-3, 7.1, 1e5 + 0.5])
    rows = rng.uniform(-1e3, 1e3, (STEPS, 16, 3))
    picks = rng.random(rows.shape) < 0.3
    rows[picks] = rng.choice(special, picks.sum())
    compared, total = compare(model, rows, set())
    assert compared == total


# ----------------------------------------------------------------- transcendental functions
def ulps(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance in units in the last place (ordered bit patterns); NaN == NaN counts 0."""
    ia, ib = a.view(np.int64), b.view(np.int64)
    ia = np.where(ia < 0, np.int64(-2 ** 63) - ia, ia)
    ib = np.where(ib < 0, np.int64(-2 ** 63) - ib, ib)
    d = np.abs(ia - ib)
    return np.where(np.isnan(a) & np.isnan(b), 0, d)


def transcendental_inputs(fn: str, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    edge = [0.0, -0.0, 1.0, -1.0, 0.5, np.pi, -np.pi, np.pi / 2, 1e-8, 20.0, -19.06, 709.7, 710.0, -745.0, 1e5]
    if fn in ("cos", "sin"):
        parts = [rng.uniform(-10, 10, n), rng.uniform(-1e5, 1e5, n // 4)]
    elif fn == "tanh":
        parts = [rng.uniform(-1, 1, n), rng.uniform(-25, 25, n)]
    elif fn == "exp":
        parts = [rng.uniform(-700, 709, n), rng.uniform(-1, 1, n)]
    else:
        parts = [np.exp(rng.uniform(-700, 700, n)), rng.uniform(0, 100, n)]
        edge = [abs(e) for e in edge]
    return np.concatenate([np.asarray(edge), *parts])


def libm(fn: str, x: float) -> float:
    try:
        return getattr(math, fn)(x)
    except OverflowError:
        return math.inf


def measure_ulps(fn: str, n: int = 4000, seed: int = 0) -> tuple[int, int]:
    """(largest ulp difference of the JAX monitor's ``fn`` from libm, values compared),
    subnormal inputs and results left out (flushed to zero by XLA's CPU runtime)."""
    x = transcendental_inputs(fn, n, seed)
    model = loads_model(f"""
movemo: 1
signals: {{x: [-1e6, 1e6]}}
automata:
  A:
    initial: s
    locations: {{s: {{reward: {fn}(x)}}}}
""", "fn.yaml")
    mon = compile_model(model, backend="jax")
    step = jax.jit(jax.vmap(mon.step))
    _, rewards = step(mon.init(len(x)), jnp.asarray(x)[:, None])
    got = np.asarray(rewards)[:, -1]
    want = np.array([libm(fn, v) for v in x.tolist()])
    keep = ~(((np.abs(want) < TINY) & (want != 0)) | ((np.abs(x) < TINY) & (x != 0)))
    return int(ulps(got[keep], want[keep]).max()), int(keep.sum())


@pytest.mark.parametrize("fn", sorted(ULP_BOUNDS))
def test_transcendental_ulps_within_the_stated_bounds(fn):
    worst, n = measure_ulps(fn)
    assert n > 4000
    assert worst <= ULP_BOUNDS[fn], f"{fn}: {worst} ulps from libm (bound {ULP_BOUNDS[fn]})"


def test_ulps_measure_differences():
    """The ulp measure sees a one-bit difference (so the bound test can fail)."""
    a = np.array([1.0, -2.0, 0.0])
    b = np.nextafter(a, np.inf)
    assert ulps(a, b).tolist() == [1, 1, 1]
    assert ulps(np.array([0.0]), np.array([-0.0])).tolist() == [0]


# ----------------------------------------------------------------- errors and checks
ERRORS_MODEL = """
movemo: 1
signals: {x: [-1, 1], y: [-1, 1]}
variables: {v: {type: real, init: 0}, w: {type: real, init: 0}}
automata:
  A:
    initial: s
    locations: {s: {reward: v}, t: {reward: w}}
    edges:
      - {from: s, to: t, when: "x > 0.5", do: ["v = 1 / y"]}
      - {from: s, to: s, when: "x < -0.5", do: ["w = sqrt(y)"]}
      - {from: t, to: s, when: "y > 2 ? 1 / (y - y) > 0 : true"}
"""


def test_division_by_zero_and_sqrt_stop_the_environment():
    model = loads_model(ERRORS_MODEL, "errors.yaml")
    mon = compile_model(model, backend="jax")
    step = jax.jit(jax.vmap(mon.step))
    s0 = mon.init(3)
    # env 0: 1 / 0 in a taken update; env 1: sqrt(-0.5); env 2: the untaken 1 / (y - y) never counts
    s1, r1 = step(s0, jnp.array([[0.9, 0.0], [-0.9, -0.5], [0.9, 0.5]]))
    err = np.asarray(s1.error)
    assert err[0] == ERR_DIV and err[1] == ERR_SQRT and err[2] == 0
    assert np.asarray(s1.k).tolist() == [0, 0, 1]
    assert not np.asarray(r1)[:2].any() and mon.variables(s1, 2)["v"] == 2.0
    s2, _ = step(s1, jnp.array([[0.0, 0.3], [0.0, 0.3], [0.0, 0.3]]))
    assert np.asarray(s2.k).tolist() == [0, 0, 2]  # failed environments stay where they failed
    with pytest.raises(ZeroDivisionError, match="env 0"):
        mon.check(s2)
    with pytest.raises(ValueError, match=r"sqrt of a negative number in the model \(env 0, after 0 steps"):
        mon.check(jax.tree.map(lambda a: a[1:], s2))  # env 1 of s2 is env 0 here
    mon.check(jax.tree.map(lambda a: a[2:], s2))


SIGNALS_MODEL = """
movemo: 1
signals: {x: [0, 10], y: [0, 10]}
assume: [y >= prev(y)]
variables: {v: {type: real, init: 0}}
automata:
  A:
    initial: s
    locations: {s: {reward: v}}
    edges:
      - {from: s, to: s, do: ["v = v + x * 0.5"]}
"""


def test_signal_checks_by_policy():
    model = loads_model(SIGNALS_MODEL, "signals.yaml")
    rows = jnp.array([[1.0, 5.0], [12.0, 5.0], [1.0, 4.0], [np.nan, 5.0]])  # ok, range, assume, NaN
    for policy in ("warn", "raise", "clip"):
        mon = compile_model(model, policy=policy, backend="jax")
        init = mon.init(4)._replace(fresh=jnp.zeros(4, bool), prev=jnp.array([[0.0, 4.5]] * 4))
        s, r = jax.jit(jax.vmap(mon.step))(init, rows)
        err, k, total = np.asarray(s.error), np.asarray(s.k), np.asarray(r)[:, -1]
        assert err.tolist() == [0, ERR_RANGE, ERR_ASSUME, ERR_SIGNAL], policy
        assert k[3] == 0 and total[0] == 0.5
        if policy == "raise":
            assert k.tolist() == [1, 0, 0, 0]
            with pytest.raises(SignalViolation, match="env 1"):
                mon.check(s)
        else:
            assert k.tolist() == [1, 1, 1, 0]
            assert total[1] == (5.0 if policy == "clip" else 6.0) and total[2] == 0.5
            with pytest.raises(SignalViolation, match=r"env 3.*not finite"):
                mon.check(s)
            with pytest.warns(RuntimeWarning, match="2 environment"):
                mon.check(jax.tree.map(lambda a: a[:3], s))


def test_nonfinite_combined_reward_is_flagged():
    model = loads_model("""
movemo: 1
signals: {x: [0, 800]}
automata:
  A:
    initial: s
    locations: {s: {reward: exp(x)}}
""", "exp.yaml")
    mon = compile_model(model, backend="jax")
    s, _r = jax.jit(jax.vmap(mon.step))(mon.init(2), jnp.array([[1.0], [800.0]]))
    assert np.asarray(s.error).tolist() == [0, ERR_NONFINITE]
    assert np.asarray(s.k).tolist() == [1, 1]  # the step ran (as the other backends: then raise)
    with pytest.raises(NonFiniteReward, match="env 1"):
        mon.check(s)


def test_float32_is_refused():
    model = movemo.load_model(ROOT / "models" / "fig1.yaml")
    mon = compile_model(model, backend="jax")
    state = mon.init()
    jax.config.update("jax_enable_x64", False)
    try:
        with pytest.raises(JaxFloat64Error, match="jax_enable_x64"):
            compile_model(model, backend="jax")
        with pytest.raises(JaxFloat64Error, match="JAX_ENABLE_X64=1"):
            jax.jit(mon.step)(state, jnp.zeros(1))
    finally:
        jax.config.update("jax_enable_x64", True)


def test_backend_arguments(fig1_model):
    with pytest.raises(ValueError, match="vmap"):
        compile_model(fig1_model, n_envs=4, backend="jax")
    with pytest.raises(ValueError, match="backend"):
        compile_model(fig1_model, backend="torch")  # type: ignore[call-overload]
    mon = compile_model(fig1_model, backend="jax")
    assert mon.signals({"x": jnp.array([1.0, 2.0])}).shape == (2, 1)
    with pytest.raises(ValueError, match="shape"):
        mon.step(mon.init(), jnp.zeros(3))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        mon.check(mon.init(3))  # no error bits: silent


def test_one_environment_without_vmap_eager_and_jitted(fig1_model):
    """The unbatched step, called eagerly and under jit, steps as the reference does."""
    mon = compile_model(fig1_model, backend="jax")
    jitted = jax.jit(mon.step)
    eager_state = jit_state = mon.init()
    ref = Interpreter(fig1_model)
    for x in (25.0, 20.0, -0.0, 3.5, 40.0):
        want = ref.step({"x": x}).rewards["reward"]
        eager_state, r_eager = mon.step(eager_state, jnp.array([x]))
        jit_state, r_jit = jitted(jit_state, jnp.array([x]))
        assert same_float(float(r_eager[-1]), want) and same_float(float(r_jit[-1]), want), x
    assert int(jit_state.k) == 5 and int(eager_state.error) == 0  # -0.0 and 40 are in [0, 40]
