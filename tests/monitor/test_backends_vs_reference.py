"""Every monitor backend computes what the reference semantics computes, on generated models.

Models come from the fuzz generator's hypothesis strategy
(:func:`movemo.fuzz.generator.model_specs`: the whole language, loaded from YAML like a
user's file); signal runs stay inside the declared ranges, half of the values aimed at
range ends and the model's own constants (:func:`movemo.fuzz.oracles.input_plan`).
Every path (scalar, numpy with lookup-table transitions, numpy with per-location masks,
C when a compiler is found) is stepped beside one :class:`movemo.semantics.Interpreter`
(float64) per environment, with resets: locations, per-automaton and combined rewards,
variables and clocks equal as float64 bit patterns at every step.

Errors, as the runtime defines them (docs/monitor.md, "Float semantics"):

- a step where the reference raises (division by zero, ``sqrt`` of a negative number):
  the scalar path raises the same exception, the C path ``ZeroDivisionError`` or
  ``ValueError`` naming the same environment; on both, the environments before it
  have stepped and the others are unchanged. The numpy path computes inf/NaN there
  instead (the documented gap), so its run ends without a check;
- a step whose combined reward is NaN or infinite in the reference: every path raises
  :class:`movemo.monitor.NonFiniteReward`.
"""

from __future__ import annotations

import contextlib
import math
import random
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, note, reject, settings
from hypothesis import strategies as st

import movemo.monitor.vector as vector
from movemo.errors import MovemoError
from movemo.fuzz.generator import CI_CONFIG, model_specs
from movemo.lang.build import ModelBuilder
from movemo.lang.loader import loads_model
from movemo.monitor import NonFiniteReward, compile_model
from movemo.monitor.ccode import find_compiler
from movemo.semantics import Interpreter, StepResult
from tests.monitor.rows import STEPS, assumptions_may_fail, signal_rows

HAS_CC = find_compiler() is not None
#: "vector-masks": the numpy path with the lookup-table transitions switched off
PATHS = ("scalar", "vector", "vector-masks") + (("c",) if HAS_CC else ())
MODEL_ERRORS = (ZeroDivisionError, ValueError)

# No shrinking: a generated model shrinks for minutes; the failing model's YAML is
# printed instead (`note`), for movemo.fuzz.harness.shrink or a hand edit.
SETTINGS = settings(max_examples=30, deadline=None, derandomize=True, database=None,
                    phases=(Phase.explicit, Phase.generate), suppress_health_check=list(HealthCheck))


@st.composite
def cases(draw):
    """(model, signal rows (steps, envs, signals), resets {(step, env)})."""
    spec = draw(model_specs(CI_CONFIG))
    try:
        model = loads_model(spec.yaml(), "generated.yaml")
    except MovemoError:
        reject()  # the generator aims at valid models but does not promise them
    note(f"model:\n{spec.yaml()}")
    n_envs = draw(st.integers(1, 3))
    rng = random.Random(draw(st.integers(0, 2 ** 32 - 1)))
    resets = {(rng.randrange(1, STEPS), rng.randrange(n_envs)) for _ in range(2)}
    return model, signal_rows(model, n_envs, rng), resets


def bits(x) -> int:
    return int(np.float64(x).view(np.int64))


def same_float(a, b) -> bool:
    """Equal bit patterns (``-0.0 != 0.0``); any two NaNs count as equal."""
    return bits(a) == bits(b) or (math.isnan(a) and math.isnan(b))


# ----------------------------------------------------------------- comparison
def assert_env_state(model, mon, state: dict, i: int, want, where: str) -> None:
    """Env ``i`` of the monitor (``state`` = its get_state) holds the reference's ``want``."""
    for a in model.automata:
        got = a.location_names[int(state[f"loc:{a.name}"][i])]
        assert got == want.locations[a.name], (where, a.name)
    for v in model.variables:
        got = state[f"var:{v.name}"][i]
        ok = bool(got) == want.variables[v.name] if v.type == "bool" else same_float(got, want.variables[v.name])
        assert ok, (where, v.name, got, want.variables[v.name])
    for c in model.clocks:
        assert same_float(state[f"clock:{c}"][i], want.clocks[c]), (where, c)


def assert_unchanged(model, before: dict, after: dict, i: int, where: str) -> None:
    keys = [f"loc:{a.name}" for a in model.automata] + [f"var:{v.name}" for v in model.variables]
    keys += [f"clock:{c}" for c in model.clocks]
    for key in keys:
        assert same_float(before[key][i], after[key][i]), (where, key)


def step_references(refs, keys, row_block) -> tuple[list[StepResult], tuple[int, Exception] | None, bool]:
    """Step every reference: (results before the first error, (env, error) or None,
    whether a combined reward came out non-finite before it)."""
    want: list[StepResult] = []
    nonfinite = False
    for i, ref in enumerate(refs):
        try:
            res = ref.step(dict(zip(keys, row_block[i].tolist())))
        except MODEL_ERRORS as e:
            return want, (i, e), nonfinite
        want.append(res)
        nonfinite |= not math.isfinite(res.rewards["reward"])
    return want, None, nonfinite


def check_error(model, mon, path: str, rows, env: int, err: Exception, want: list, where: str) -> None:
    before = mon.get_state()
    if path == "vector":
        with contextlib.suppress(NonFiniteReward):
            mon.step(rows)   # inf/NaN instead of the exception: no claim
        return
    with pytest.raises(MODEL_ERRORS) as got:
        mon.step(rows)
    if path == "scalar":
        assert type(got.value) is type(err), (where, got.value, err)
    else:  # C keeps the first error too, but the order of sibling operands is C's
        assert f"(env {env};" in str(got.value), (where, str(got.value))
    after = mon.get_state()
    for i in range(mon.n_envs):
        if i < env:
            assert_env_state(model, mon, after, i, want[i], f"{where} env={i} (stepped before the error)")
        else:
            assert_unchanged(model, before, after, i, f"{where} env={i} (not stepped)")


def run_path(model, rows: np.ndarray, resets: set, path: str) -> int:
    """Step ``path`` and the references side by side; returns the steps compared."""
    n_envs = rows.shape[1]
    kind = path.split("-")[0]
    mon = compile_model(model, n_envs=n_envs, path=kind, policy="warn")
    if mon.path != kind and kind == "c" and assumptions_may_fail(model):
        return 0  # the kernel's known-steps check fails where the scalar check raises: numpy runs
    assert mon.path == kind, "the path under test must really run (no fallback)"
    refs = [Interpreter(model) for _ in range(n_envs)]
    keys = [e.key for e in model.signal_elements]
    for k in range(len(rows)):
        where = f"path={path} step={k}"
        now = sorted(i for (kk, i) in resets if kk == k)
        if now:
            mon.reset(now)
            for i in now:
                refs[i].reset()
        want, error, nonfinite = step_references(refs, keys, rows[k])
        if error is not None:
            if not nonfinite and not assumptions_may_fail(model):
                env, err = error
                check_error(model, mon, kind, rows[k], env, err, want, where)
            return k
        if nonfinite:
            with pytest.raises(NonFiniteReward):
                mon.step(rows[k])
            return k
        total = mon.step(rows[k])
        state = mon.get_state()
        for i, res in enumerate(want):
            assert same_float(total[i], res.rewards["reward"]), (where, i)
            for a in model.automata:
                assert same_float(mon.rewards[a.name][i], res.rewards[a.name]), (where, i, a.name)
            assert_env_state(model, mon, state, i, res, f"{where} env={i}")
    return len(rows)


@SETTINGS
@given(case=cases())
def test_every_path_matches_the_reference(case):
    model, rows, resets = case
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # assume violations under "warn", numpy's inf/NaN
        for path in PATHS:
            saved = vector.TABLE_MAX_GUARDS
            vector.TABLE_MAX_GUARDS = -1 if path == "vector-masks" else saved
            try:
                run_path(model, rows, resets, path)
            finally:
                vector.TABLE_MAX_GUARDS = saved


# ----------------------------------------------------------------- errors, aimed at
BAD = ("1 / x", "sqrt(x)", "y / (x - 0.5)", "sqrt(y) + 1 / x", "(1 / x) ** 0")
XS = (0.0, -0.0, 0.5, -0.5, 1.0, -1.0, 0.25)


@st.composite
def error_cases(draw):
    """A division or root that fails for some signal values, in a guard, an update, a
    location reward or the combined reward, of the first or the second automaton."""
    bad = draw(st.sampled_from(BAD))
    place = draw(st.sampled_from(["guard", "update", "reward", "combined"]))
    second = draw(st.booleans())
    b = ModelBuilder("errors")
    b.signal("x", -1, 1)
    b.signal("y", -1, 1)
    b.variable("v", "real", 0)
    b.variable("w", "real", 0)
    first = b.automaton("A", "s")
    first.location("s", reward="v + x")
    first.location("t", reward="-v")
    first.edge("s", "t", when="x > 0", do=["v = v + y"])
    first.edge("t", "s", when="x <= 0")
    a = b.automaton("B", "p") if second else first
    if second:
        a.location("p", reward="w")
        a.edge("p", "p", when="y > 0", do=["w = w + 1"])
    home = "p" if second else "s"
    if place == "guard":
        a.edge(home, home, when=f"{bad} > 0.25", do=["w = 2"])
    elif place == "update":
        a.edge(home, home, when="y < 0.5", do=["w = x", f"w = w + {bad}"])
    elif place == "reward":
        a.location("q", reward=bad)
        a.edge(home, "q", when="y <= 0")
        a.edge("q", home, when="y > 0")
    else:
        b.reward_expression(f"A.reward + {bad}")
    model = b.build()
    n_envs = draw(st.integers(1, 3))
    rows = np.array([[[draw(st.sampled_from(XS)), draw(st.sampled_from(XS))] for _ in range(n_envs)]
                     for _ in range(12)])
    return model, rows, set()


@SETTINGS
@given(case=error_cases())
def test_errors_as_the_runtime_defines_them(case):
    model, rows, resets = case
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for path in PATHS:
            run_path(model, rows, resets, path)
