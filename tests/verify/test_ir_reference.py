"""The verifier's step backends against the reference semantics, on generated models.

Three backends walk the step of SPEC section 3 besides :mod:`movemo.semantics`; each is
checked here against :class:`~movemo.semantics.Interpreter` on models nobody wrote by
hand (:func:`movemo.fuzz.generator.model_specs`, the whole language):

- the Z3 encoder (exact semantics): with the inputs fixed, the one-step relation admits
  exactly the interpreter's successor (locations, edges taken, variables, clocks,
  rewards): that successor satisfies it, and no other post-state does. Transcendental
  terms are over-approximated (SPEC 4.3), so for models with them the check is
  soundness only: the interpreter's successor satisfies the relation;
- the interval analysis (exact semantics): its bounds of every variable and clock, and
  the bounds of each location's reward over them, contain every value a random run
  reaches;
- the grid baseline (float semantics; it steps on the compiled vector monitor): a grid
  step of one state over a batch of signal points gives the float interpreter's
  post-state at every point, and every trace the grid reports replays through the exact
  semantics to its violation or witness.

Signal values are exact rationals inside the declared ranges, aimed at the range ends
and at the constants the guards compare with (where an off-by-one comparison or a wrong
edge priority shows), besides uniform values.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import z3
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from movemo.errors import MovemoError
from movemo.fuzz.generator import model_specs
from movemo.lang.expr import COMPARE_OPS, TRANSCENDENTAL, Binary, Call, Num, iter_nodes
from movemo.lang.loader import loads_model
from movemo.lang.properties import loads_properties, parse_property
from movemo.semantics import Interpreter
from movemo.verify.encode import Encoder, q
from movemo.verify.invariants import _Interval, intervals

SETTINGS = dict(deadline=None, derandomize=True, database=None,
                suppress_health_check=list(HealthCheck))
MODEL_ERRORS = (ZeroDivisionError, ValueError, ArithmeticError)   # what the semantics raises
TOL = Fraction(1, 10 ** 30)     # mpmath's 60 digits, after the arithmetic of a few steps


# --------------------------------------------------------------------------- inputs
def _load(spec):
    try:
        return loads_model(spec.yaml(), "fuzz.yaml")
    except MovemoError:
        return None


def _model_exprs(model) -> list:
    out = [model.reward, *model.assumptions]
    for a in model.automata:
        out += [loc.reward for loc in a.locations] + [loc.invariant for loc in a.locations if loc.invariant]
        out += [e.guard for e in a.edges] + [u.expr for e in a.edges for u in e.updates]
    return out


def _transcendental(model) -> bool:
    return any(isinstance(n, Call) and n.fn in TRANSCENDENTAL for e in _model_exprs(model) for n in iter_nodes(e))


def _guard_constants(model) -> set[Fraction]:
    out = set()
    for a in model.automata:
        for e in a.edges:
            for n in iter_nodes(e.guard):
                if isinstance(n, Binary) and n.op in COMPARE_OPS:
                    out.update(s.value for s in (n.left, n.right) if isinstance(s, Num))
    return out


def _float_inside(lo: Fraction, hi: Fraction) -> list[Fraction]:
    """The floats nearest to the range ends that lie inside it (none if there is none)."""
    out = []
    f = float(lo)
    if Fraction(f) < lo:
        f = math.nextafter(f, math.inf)
    if Fraction(f) <= hi:
        out.append(Fraction(f))
    g = float(hi)
    if Fraction(g) > hi:
        g = math.nextafter(g, -math.inf)
    if Fraction(g) >= lo:
        out.append(Fraction(g))
    return out


def element_values(model, el, floats_only: bool = False):
    """Exact values of one signal element: its ends, guard constants and their float
    neighbours inside the range, then uniform ones."""
    lo, hi = el.lo, el.hi
    special = set(_float_inside(lo, hi))
    if not floats_only:
        special |= {lo, hi}
    for c in _guard_constants(model):
        for v in (c, Fraction(math.nextafter(float(c), -math.inf)), Fraction(math.nextafter(float(c), math.inf))):
            if lo <= v <= hi and (not floats_only or Fraction(float(v)) == v):
                special.add(v)
    ends = _float_inside(lo, hi)
    if not ends:
        return st.sampled_from(sorted(special))
    uniform = st.floats(float(ends[0]), float(ends[-1]), allow_nan=False).map(Fraction)
    return st.one_of(st.sampled_from(sorted(special)), uniform) if special else uniform


def signal_runs(model, max_steps: int, floats_only: bool = False):
    step = st.fixed_dictionaries({el.key: element_values(model, el, floats_only) for el in model.signal_elements})
    return st.lists(step, min_size=1, max_size=max_steps)


def exact_run(model, seq) -> list:
    """The exact interpreter's steps on ``seq``, up to the first model error or the
    first step outside the environment (a signal out of range, an ``assume`` false): the
    runs the verifier speaks of. The encoder bounds a step's inputs by the ranges the
    assumptions imply (``Encoder(implied=True)``), so a step the assumptions exclude has
    no successor in ``u.constraints`` (s1 = 1 - 1e-9 under ``abs(s0) >= s1`` with
    s0 = 0: ``exp(s1)`` was bounded to [1, 1])."""
    it = Interpreter(model, exact=True)
    out = []
    for sv in seq:
        try:
            r = it.step(sv)
        except MODEL_ERRORS:
            break
        if any(v.startswith(("assumption violated", "signal ")) for v in r.violations):
            break
        out.append(r)
    return out


def _floats_exist(model) -> bool:
    return all(_float_inside(el.lo, el.hi) for el in model.signal_elements)


# --------------------------------------------------------------------------- Z3 encoder
def _value(term, v):
    if isinstance(v, bool):
        return z3.BoolVal(v)
    v = Fraction(v)
    if z3.is_int(term):
        assert v.denominator == 1, (term, v)
        return z3.IntVal(v.numerator)
    return q(v)


def _successor(enc: Encoder, u, want) -> tuple[list, list]:
    """(discrete facts, numeric (term, value) pairs) of the interpreter's post-states."""
    discrete, numeric = [], []
    for st_, r in zip(u.steps, want):
        for a, t in st_.post.locs.items():
            discrete.append(t == enc.loc_index[a][r.locations[a]])
        for a, t in st_.fired.items():
            discrete.append(t == (-1 if r.fired[a] is None else r.fired[a]))
        for name, t in st_.post.vars.items():
            v = r.variables[name]
            (discrete.append(t == _value(t, v)) if isinstance(v, bool) else numeric.append((t, v)))
        numeric += [(t, r.clocks[c]) for c, t in st_.post.clocks.items()]
        numeric += [(t, r.rewards[n]) for n, t in st_.rewards.items()]
    return discrete, numeric


@settings(max_examples=25, **SETTINGS)
@given(spec=model_specs(), data=st.data())
def test_encoder_step_admits_exactly_the_reference_successor(spec, data):
    model = _load(spec)
    assume(model is not None)
    seq = data.draw(signal_runs(model, 4))
    want = exact_run(model, seq)
    assume(want)
    enc = Encoder(model)
    u = enc.unroll(len(want))
    s = z3.Solver()
    s.set("timeout", 60_000)
    s.add(u.constraints)
    s.add(enc.fix_inputs(u, seq[: len(want)]))
    discrete, numeric = _successor(enc, u, want)
    if _transcendental(model):
        # over-approximated functions: the true successor must be admitted (sound)
        s.add(discrete)
        for t, v in numeric:
            v, tol = Fraction(v), q(TOL * (1 + abs(Fraction(v))))
            s.add(z3.And(t - _value(t, v) <= tol, _value(t, v) - t <= tol))
        assert s.check() == z3.sat, f"the encoding excludes the reference successor on {seq}"
        return
    exact = discrete + [t == _value(t, v) for t, v in numeric]
    assert s.check() == z3.sat, f"the encoding has no successor on {seq}"
    s.add(z3.Not(z3.And(*exact)))
    res = s.check()
    assert res == z3.unsat, f"the encoding admits another successor on {seq}: {res}"


# --------------------------------------------------------------------------- intervals
def _inside(bounds, v) -> bool:
    lo, hi = bounds
    return (lo is None or lo <= v) and (hi is None or v <= hi)


@settings(max_examples=40, **SETTINGS)
@given(spec=model_specs(), data=st.data())
def test_interval_bounds_contain_every_reached_value(spec, data):
    model = _load(spec)
    assume(model is not None)
    seq = data.draw(signal_runs(model, 6))
    env = intervals(model)
    for k, r in enumerate(exact_run(model, seq), 1):
        for name, bounds in env.items():
            v = r.variables[name] if name in r.variables else r.clocks[name]
            assert _inside(bounds, v), f"step {k}: {name} = {v} outside {bounds}"
        for a in model.automata:
            loc = a.location(r.locations[a.name])
            b = _Interval(model, env).walk(loc.reward)
            assert _inside(b, r.rewards[a.name]), f"step {k}: reward of {a.name}.{loc.name} outside {b}"


# --------------------------------------------------------------------------- grid
def _everything(model):
    """A property whose cone is the whole model: every location, variable, clock, reward."""
    atoms = [f"{a.name}.{a.initial}" for a in model.automata]
    atoms += [f"{v.name} == {v.name}" for v in model.variables] + [f"{c} == {c}" for c in model.clocks]
    atoms += ["reward == reward"]
    return parse_property("A[] " + " || ".join(atoms), model)


def _same(got, want) -> bool:
    got, want = float(got), float(want)
    return got == want or (math.isnan(got) and math.isnan(want))


def _grid_stepper(model, body):
    """The grid's one-state stepper for ``body``'s value cone."""
    from movemo.verify import grid
    from movemo.verify.cone import value_cone

    return grid._Stepper(model, value_cone(model, [body]), body)


def _grid_node(model, stepper, state):
    """The grid's search node of an interpreter state (float)."""
    from movemo.verify import grid

    locs, vars_, clocks = dict(state.locations), dict(state.variables), dict(state.clocks)
    prev = None if state.prev_signals is None else dict(state.prev_signals)
    return grid._Node({a: model.automaton(a).location_index(locs[a]) for a in stepper.automata},
                      {v: float(vars_[v]) for v in stepper.variables}, {c: float(clocks[c]) for c in stepper.clocks},
                      None if prev is None else {k: float(prev[k]) for k in stepper.prev_signals}, ())


def _grid_post(stepper, node, sig, n) -> dict:
    """Post-state arrays of one grid step: locations (indices), variables, clocks, rewards."""
    env = stepper.run(node, sig, n)[0]
    return {part: {k: np.broadcast_to(v, (n,)) for k, v in env[part].items()}
            for part in ("locations", "variables", "clocks", "rewards")}


@settings(max_examples=25, **SETTINGS)
@given(spec=model_specs(), data=st.data())
def test_grid_step_is_the_float_reference_step(spec, data):
    """From the states of a float run, one grid step over a batch of points gives the
    float interpreter's post-state at every point where the interpreter has one."""
    model = _load(spec)
    assume(model is not None and _floats_exist(model))
    prop = _everything(model)
    seq = data.draw(signal_runs(model, 3, floats_only=True))
    batch = data.draw(st.lists(signal_runs(model, 1, floats_only=True).map(lambda s: s[0]), min_size=1, max_size=8))
    stepper = _grid_stepper(model, prop.body)
    it = Interpreter(model)
    for sv in seq:
        pre = it.state()
        sig = {k: np.array([float(p[k]) for p in batch]) for k in stepper.signals}
        got = _grid_post(stepper, _grid_node(model, stepper, pre), sig, len(batch))
        for i, p in enumerate(batch):
            it.set_state(pre)
            try:
                r = it.step({k: float(v) for k, v in p.items()})
            except MODEL_ERRORS:
                continue
            want = {"locations": {a: model.automaton(a).location_index(l) for a, l in r.locations.items()},
                    "variables": r.variables, "clocks": r.clocks, "rewards": r.rewards}
            for part, arrays in got.items():
                for name, arr in arrays.items():
                    assert _same(arr[i], want[part][name]), (part, name, arr[i], want[part][name], p)
        it.set_state(pre)
        try:
            it.step({k: float(v) for k, v in sv.items()})
        except MODEL_ERRORS:
            return


def _replays(model, prop, trace) -> None:
    it = Interpreter(model, exact=True)
    for s in trace.steps:
        r = it.step(s.signal_dict())
        assert not [v for v in r.violations if v.startswith(("signal ", "assumption "))], r.violations
        assert r.locations == dict(s.locations)
        assert {k: Fraction(v) if not isinstance(v, bool) else v for k, v in r.variables.items()} == \
            {k: Fraction(v) if not isinstance(v, bool) else v for k, v in dict(s.variables).items()}
    assert bool(it.evaluate(prop.body)) != prop.is_invariant


@settings(max_examples=20, **SETTINGS)
@given(spec=model_specs())
def test_grid_traces_replay(spec):
    from movemo.verify.grid import grid_search

    model = _load(spec)
    assume(model is not None)
    try:
        props = loads_properties(spec.properties(), model, "fuzz.q")
    except MovemoError:
        return
    steps = {s.name: (s.hi - s.lo) / 4 if s.hi > s.lo else Fraction(1) for s in model.signals}
    for p in props:
        out = grid_search(model, p, steps, max_points=600, max_depth=2, max_states=4)
        assert out.result.verdict.value in ("violated", "reachable", "unknown")
        if out.result.trace is not None:
            _replays(model, p, out.result.trace)


def _goal(prop, value) -> bool:
    """A[]: the body fails; E<>: it holds."""
    return bool(value) != prop.is_invariant


def _exact_goal(model, prop, inputs) -> bool:
    it = Interpreter(model, exact=True)
    try:
        r = it.step(inputs)
        return not [v for v in r.violations if v.startswith(("signal ", "assumption "))] and \
            _goal(prop, it.evaluate(prop.body))
    except MODEL_ERRORS:
        return False


@settings(max_examples=20, **SETTINGS)
@given(spec=model_specs())
def test_grid_misses_no_grid_point_that_shows_a_violation(spec):
    """Depth 1 on a full (uncapped) grid: when a grid point is a violation (witness) in
    float64 and in the exact semantics, and at most 15 float ones come before it, the
    grid reports one (it replays the first 16 float ones of its grid in order)."""
    import itertools

    from movemo.verify.cone import value_cone
    from movemo.verify.grid import grid_axis, grid_search
    from movemo.verify.witness import complete_inputs

    model = _load(spec)
    assume(model is not None and not model.assumptions)
    try:
        props = loads_properties(spec.properties(), model, "fuzz.q")
    except MovemoError:
        return
    steps = {s.name: (s.hi - s.lo) / 3 if s.hi > s.lo else Fraction(1) for s in model.signals}
    for p in props:
        out = grid_search(model, p, steps, max_points=2000, max_depth=1)
        if p.kind not in ("A[]", "E<>") or out.capped or out.result.verdict.value != "unknown":
            continue
        keys = [el.key for el in model.signal_elements if el.key in value_cone(model, [p.body]).signals]
        axes = [grid_axis(el.lo, el.hi, steps[el.name]) for el in model.signal_elements if el.key in keys]
        seen = 0
        for point in itertools.product(*axes):
            full = complete_inputs(model, [{k: Fraction(float(v)) for k, v in zip(keys, point)}])[0]
            it = Interpreter(model)
            try:
                it.step({k: float(v) for k, v in full.items()})
                if not _goal(p, it.evaluate(p.body)):
                    continue
            except MODEL_ERRORS:  # the grid's float64 step goes on with inf/nan here: unknown to this test
                break
            seen += 1
            if seen > 16:
                break
            assert not _exact_goal(model, p, full), f"the grid missed {dict(zip(keys, point))} for {p.text}"
