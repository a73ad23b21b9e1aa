"""The JAX backend: the monitor's step as a pure JAX function (``compile_model(model, backend="jax")``).

:class:`JaxMonitor` builds, from the checked model's step program (``model.program``,
:mod:`movemo.step`), ``step(state, signals) -> (state, rewards)``: a pure function of
JAX arrays that runs under ``jax.jit``, ``jax.vmap`` and inside ``jax.lax.scan``, so a
reward monitor can live on the accelerator beside a JAX environment (gymnax, brax, ...;
:class:`GymnaxMonitor` wraps a gymnax-style one). Nothing is generated as text: a
:class:`~movemo.step.StepWalker` and an :class:`~movemo.lang.expr.ExprWalker` call
``jax.numpy`` while JAX traces ``step``, so names from the model never become code.

Semantics (SPEC section 3, as :class:`movemo.semantics.FloatOps` in float64): clocks +=
dt; each automaton in order takes the first enabled edge of its current location (file
order), its updates run in order, later automata see earlier updates; the rewards of
the new locations, then the combined reward. Under ``vmap`` every guard of every
location is evaluated and the taken values selected (``jnp.where``), which computes
the same numbers: the reference's lazy branches only decide *errors*, and errors are
counted only where the reference would evaluate the expression (a "live" mask: the
current location, the edges not yet pre-empted, the taken ``?:`` branch, the right
operand of ``&&``/``||`` when it is evaluated).

Exceptions cannot be raised under ``jit``, so the runtime checks of the other backends
are state: ``state.error`` holds sticky bits (:data:`ERR_DIV`, :data:`ERR_SQRT`,
:data:`ERR_NONFINITE` as the C kernel's codes, and :data:`ERR_SIGNAL`,
:data:`ERR_RANGE`, :data:`ERR_ASSUME` for the signal checks), and the host-side
:meth:`JaxMonitor.check` raises what :class:`~movemo.monitor.Monitor` raises. A step
that fails (a division by zero or ``sqrt`` of a negative number where the reference
evaluates it, a non-finite signal, an out-of-range signal or a broken ``assume`` under
``policy="raise"``) leaves the environment's state as it was and returns rewards 0;
an environment with such an error no longer steps (it is frozen at the failing step,
``state.k`` counts the steps taken), so :meth:`~JaxMonitor.check` after a whole
``scan`` reports the first failure. ``policy="warn"`` steps on out-of-range signals and
broken assumptions (bits set), ``"clip"`` clips the signals to their ranges first.

float64 only: JAX computes in float32 unless ``jax_enable_x64`` is on, which would
change every result, so :class:`JaxMonitor` (and every trace of ``step``) raises
:class:`JaxFloat64Error` unless it is. Enable it before any array is made:
``jax.config.update("jax_enable_x64", True)`` or ``JAX_ENABLE_X64=1`` in the environment.

What XLA changes, and what this module does about it (measured on XLA CPU, jax 0.10.2;
docs/monitor.md, "JAX backend"):

- XLA's algebraic simplifier rewrites ``x / c`` as ``x * (1/c)`` for a constant or a
  broadcast scalar ``c``, ``x + 0.0`` as ``x`` (wrong for ``-0.0``) and reassociates
  constants (``(x + c1) + c2``), and its CPU backend always allows contracting
  ``a * b + c`` into one fused multiply-add. Each changes the last bit. So every
  literal enters the graph *sealed*: ``bits(c) | z``, with ``z`` a zero that XLA cannot
  prove (it is ``state.k < 0 or s0 != s0``: the step count is never negative, and the
  step of a NaN signal is discarded), which also makes a constant divisor an
  elementwise array under ``vmap``; every product is sealed the same way, so no
  multiply-add can be fused. The seal is one integer OR per value.
- XLA's CPU runtime flushes subnormal numbers to zero (inputs and results; no flag
  turns it off). Where a subnormal occurs the JAX monitor computes 0 (with its sign)
  instead: the one documented difference on ``+ - * /``, comparisons, ``abs``,
  ``min``/``max`` and ``sqrt``.
- ``cos sin tanh exp`` are XLA's, not libm's: within :data:`ULP_BOUNDS` ulps of libm
  (``sqrt`` is IEEE's, correctly rounded, like libm's).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from fractions import Fraction
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from movemo.lang import expr as ex
from movemo.lang.expr import BOOL, At, AutoReward, Binary, BoolLit, Call, Clock, Expr, ExprWalker, Ite, Num, Pow, Signal
from movemo.lang.model import Model
from movemo.monitor.ccode import ERR_DIV, ERR_NONFINITE, ERR_SQRT
from movemo.monitor.layout import ModelLayout
from movemo.monitor.runtime import POLICIES, NonFiniteReward, SignalViolation
from movemo.step import AdvanceClocks, Combined, Rewards, StepWalker, Switch, Update

__all__ = ["JaxMonitor", "MonitorState", "GymnaxMonitor", "GymnaxMonitorState", "JaxFloat64Error",
           "compile_jax", "ERR_DIV", "ERR_SQRT", "ERR_NONFINITE", "ERR_SIGNAL", "ERR_RANGE", "ERR_ASSUME",
           "ULP_BOUNDS"]

#: a signal is NaN or infinite (the step does not run, under every policy)
ERR_SIGNAL = 8
#: a signal outside its declared range (under "raise" the step does not run)
ERR_RANGE = 16
#: an ``assume`` is false (under "raise" the step does not run)
ERR_ASSUME = 32
#: bits that stop an environment (the others only count under "warn" and "clip")
_FATAL = ERR_DIV | ERR_SQRT | ERR_NONFINITE | ERR_SIGNAL

#: the largest difference from libm, in ulps, that the tests allow for the transcendental
#: functions (measured on XLA CPU, jax 0.10.2: cos 0, sin 0, sqrt 0, exp 1, tanh 7;
#: benchmarks/monitor_jax.py records the figures of a run). Subnormal results excepted.
ULP_BOUNDS = {"sqrt": 0, "cos": 1, "sin": 1, "exp": 2, "tanh": 8}

_CMP: dict[str, Callable[[Any, Any], Any]] = {
    "<": jnp.less, "<=": jnp.less_equal, ">": jnp.greater, ">=": jnp.greater_equal,
    "==": jnp.equal, "!=": jnp.not_equal}


class JaxFloat64Error(RuntimeError):
    """JAX runs in float32 (``jax_enable_x64`` is off): the monitor would compute other numbers."""


def require_x64() -> None:
    """Raise :class:`JaxFloat64Error` unless JAX computes in float64."""
    if not jax.config.read("jax_enable_x64"):
        raise JaxFloat64Error(
            "movemo's JAX monitor computes in float64 (the verified semantics), but jax_enable_x64 is off, "
            "so JAX would compute in float32: call jax.config.update('jax_enable_x64', True) at the start "
            "of the program (before any array is created), or set JAX_ENABLE_X64=1 in the environment")


class MonitorState(NamedTuple):
    """One environment's monitor state (a pytree; under ``vmap`` every leaf gets a batch axis).

    Attributes:
        locations: int32 (automata,), location indices in ``model.automata`` order.
        reals: float64 (real and int variables,), in ``model.variables`` order (ints
            are float64, as in every backend).
        bools: bool (bool variables,).
        clocks: float64 (clocks,).
        prev: float64 (signals,), the last step's signals (``prev(...)``).
        fresh: bool (), no step yet (``prev(x)`` reads ``x``).
        k: int64 (), steps taken.
        error: int32 (), sticky ``ERR_*`` bits (see :meth:`JaxMonitor.check`).
    """

    locations: Any
    reals: Any
    bools: Any
    clocks: Any
    prev: Any
    fresh: Any
    k: Any
    error: Any


@functools.lru_cache(maxsize=65536)
def risky(node: Expr) -> bool:
    """Whether ``node`` holds a division by anything but a non-zero literal, or a ``sqrt``
    (the operations whose errors depend on where the reference evaluates them)."""
    for n in ex.iter_nodes(node):
        if isinstance(n, Binary) and n.op == "/" and not (isinstance(n.right, Num) and n.right.value != 0):
            return True
        if isinstance(n, Call) and n.fn == "sqrt":
            return True
    return False


def _seal(x: Any, z: Any) -> Any:
    """``x`` (float64) through ``bits(x) | z``: the same value, which XLA can neither fold
    nor fuse into a multiply-add (``z`` is a zero it cannot prove, see the module docstring)."""
    return lax.bitcast_convert_type(lax.bitcast_convert_type(x, jnp.int64) | z, jnp.float64)


class _Eval(ExprWalker):
    """An expression as ``jax.numpy`` values while ``step`` is traced (one environment).

    ``live`` is the mask of where the reference evaluates the node being walked; a
    division by zero or ``sqrt`` of a negative number counts only there.
    """

    def __init__(self, lay: ModelLayout, frame: _Frame):
        self.lay, self.f = lay, frame
        self.live: Any = True

    def const(self, v: Fraction | float) -> Any:
        return self.f.const(float(v))

    def walk_Num(self, n: Num) -> Any:
        return self.const(n.value)

    def walk_BoolLit(self, n: BoolLit) -> Any:
        return jnp.bool_(n.value)

    def walk_Signal(self, n: Signal) -> Any:
        return self.f.column(n.prev, self.lay.signal_index[n.key])

    def walk_Var(self, n: ex.Var) -> Any:
        return self.f.V[self.lay.variable_index[n.name]]

    def walk_Clock(self, n: Clock) -> Any:
        return self.f.C[self.lay.clock_index[n.name]]

    def walk_At(self, n: At) -> Any:
        return self.f.L[self.lay.automaton_index[n.automaton]] == self.lay.location_index[(n.automaton, n.location)]

    def walk_AutoReward(self, n: AutoReward) -> Any:
        return self.f.R[self.lay.automaton_index[n.automaton]]

    def walk_TotalReward(self, n: ex.TotalReward) -> Any:
        return self.f.total

    def walk_Unary(self, n: ex.Unary) -> Any:
        a = self.walk(n.arg)
        return jnp.logical_not(a) if n.op == "!" else jnp.negative(a)

    def under(self, mask: Any, node: Expr) -> Any:
        """``node`` walked where ``mask`` also holds (a lazily evaluated operand); without a
        risky operation below it the mask is not built (it would only count errors)."""
        if not risky(node):
            return self.walk(node)
        saved = self.live
        self.live = jnp.logical_and(saved, mask)
        try:
            return self.walk(node)
        finally:
            self.live = saved

    def walk_Binary(self, n: Binary) -> Any:
        if n.op in ("&&", "||"):
            a = self.walk(n.left)
            b = self.under(a if n.op == "&&" else jnp.logical_not(a), n.right)
            return (jnp.logical_and if n.op == "&&" else jnp.logical_or)(a, b)
        if n.op in _CMP:
            # a literal compared is not sealed: comparisons are exact, and XLA rewrites none
            return _CMP[n.op](self._operand(n.left), self._operand(n.right))
        a, b = self.walk(n.left), self.walk(n.right)
        if n.op == "+":
            return a + b
        if n.op == "-":
            return a - b
        if n.op == "*":
            return _seal(a * b, self.f.z)
        if not (isinstance(n.right, Num) and n.right.value != 0):
            self.f.fail(ERR_DIV, jnp.logical_and(self.live, b == 0))
        return a / b

    def _operand(self, n: Expr) -> Any:
        return jnp.float64(float(n.value)) if isinstance(n, Num) else self.walk(n)

    def walk_Pow(self, n: Pow) -> Any:
        x = self.walk(n.base)  # walked even for ** 0: its errors count, as in the reference
        if n.exponent == 0:
            return self.const(1)
        acc = x
        for _ in range(n.exponent - 1):
            acc = acc * x
        return _seal(acc, self.f.z) if n.exponent > 1 else acc

    def walk_Ite(self, n: Ite) -> Any:
        c = self.walk(n.cond)
        return jnp.where(c, self.under(c, n.then), self.under(jnp.logical_not(c), n.other))

    def walk_Call(self, n: Call) -> Any:
        if n.fn in ("min", "max"):
            # FloatOps: b if b < a else a (min), b if b > a else a (max): NaN and signed zeros kept
            a, b = self.walk(n.args[0]), self.walk(n.args[1])
            return jnp.where(b < a if n.fn == "min" else b > a, b, a)
        x = self.walk(n.args[0])
        if n.fn == "abs":
            return jnp.abs(x)
        if n.fn == "sqrt":
            self.f.fail(ERR_SQRT, jnp.logical_and(self.live, x < 0))
        return getattr(jnp, n.fn)(x)


class _Frame:
    """The values of one environment while its step is traced (SPEC section 3's state)."""

    def __init__(self, S: Any, P: Any, L: list, V: list, C: list, z: Any):
        self.S, self.P, self.L, self.V, self.C, self.z = S, P, L, V, C, z
        self.R: list[Any] = [None] * len(L)
        self.total: Any = None
        self.error: Any = jnp.int32(0)
        self._consts: dict[int, Any] = {}
        self._columns: dict[tuple[bool, int], Any] = {}

    def const(self, v: float) -> Any:
        """The sealed literal ``v`` (one per bit pattern and step: a smaller graph)."""
        key = int(np.float64(v).view(np.int64))
        if key not in self._consts:
            self._consts[key] = _seal(jnp.float64(v), self.z)
        return self._consts[key]

    def column(self, prev: bool, j: int) -> Any:
        """Signal ``j`` on this step or (``prev``) the last one."""
        if (prev, j) not in self._columns:
            self._columns[(prev, j)] = (self.P if prev else self.S)[j]
        return self._columns[(prev, j)]

    def fail(self, bit: int, where: Any) -> None:
        self.error = self.error | jnp.where(where, jnp.int32(bit), jnp.int32(0))


class _Step(StepWalker):
    """SPEC section 3's step over a :class:`_Frame`: one handler per instruction."""

    def __init__(self, model: Model, frame: _Frame, live: Any):
        self.lay = ModelLayout.of(model)
        self.f, self.ev = frame, _Eval(self.lay, frame)
        self.live = live
        self.ev.live = live

    def advance_clocks(self, ins: AdvanceClocks) -> None:
        dt = self.ev.const(ins.dt)
        for c in ins.clocks:
            i = self.lay.clock_index[c]
            self.f.C[i] = self.f.C[i] + dt

    def switch(self, sw: Switch) -> None:
        old = self.f.L[sw.index]  # every case tests the location before the step
        new = old
        for case in sw.cases:
            pending = jnp.logical_and(self.live, old == case.location)
            for e in case.edges:
                self.ev.live = pending
                guard = self.ev.walk(e.guard)
                fire = jnp.logical_and(pending, guard)
                for u in e.updates:
                    self._update(u, fire)
                new = jnp.where(fire, jnp.int32(e.target), new)
                pending = jnp.logical_and(pending, jnp.logical_not(guard))
        self.ev.live = self.live
        self.f.L[sw.index] = new

    def _update(self, u: Update, fire: Any) -> None:
        self.ev.live = fire
        value = self.ev.walk(u.expr)
        store, i = ((self.f.V, self.lay.variable_index[u.target]) if u.kind == "variable"
                    else (self.f.C, self.lay.clock_index[u.target]))
        store[i] = jnp.where(fire, value, store[i])

    def rewards(self, ins: Rewards) -> None:
        for r in ins.items:
            where = self.f.L[r.index]
            if len(set(r.by_location)) == 1:
                self.ev.live = self.live
                self.f.R[r.index] = self.ev.walk(r.by_location[0])
                continue
            value: Any = jnp.float64(0.0)
            for li, reward in enumerate(r.by_location):
                here = where == li
                self.ev.live = jnp.logical_and(self.live, here)
                value = jnp.where(here, self.ev.walk(reward), value)
            self.f.R[r.index] = value
        self.ev.live = self.live

    def combined(self, ins: Combined) -> None:
        self.ev.live = self.live
        self.f.total = self.ev.walk(ins.expr)


def _stack(values: list, dtype: Any) -> Any:
    return jnp.stack([jnp.asarray(v, dtype) for v in values]) if values else jnp.zeros((0,), dtype)


class JaxMonitor:
    """The compiled monitor as pure JAX functions (see the module docstring).

    >>> mon = compile_model(model, backend="jax")               # doctest: +SKIP
    >>> state = mon.init(4096)                                   # doctest: +SKIP
    >>> step = jax.jit(jax.vmap(mon.step))                       # doctest: +SKIP
    >>> state, rewards = step(state, signals)   # doctest: +SKIP
    >>> mon.check(state)                        # doctest: +SKIP

    ``signals`` is float64 (4096, len(mon.keys)) in ``model.signal_elements`` order;
    :meth:`check` raises what :meth:`Monitor.step` would have raised.

    ``rewards`` is float64 (automata + 1,): ``rewards[i]`` automaton ``mon.names[i]``'s,
    ``rewards[-1]`` the combined reward.
    """

    def __init__(self, model: Model, policy: str = "warn"):
        require_x64()
        if policy not in POLICIES:
            raise ValueError(f"policy must be one of {POLICIES}, got {policy!r}")
        self.model, self.policy = model, policy
        self.program = model.program
        self.keys = tuple(e.key for e in model.signal_elements)
        self.names = tuple(a.name for a in model.automata)
        self.lo = np.array([float(e.lo) for e in model.signal_elements], dtype=np.float64)
        self.hi = np.array([float(e.hi) for e in model.signal_elements], dtype=np.float64)
        self._assume_texts = tuple(f"assume: {t}" for t in model.assumption_texts)
        # variables: real and int ones in `reals`, bool ones in `bools` (their order kept)
        self._slot: list[tuple[str, int]] = []
        nr = nb = 0
        for v in model.variables:
            if v.type == BOOL:
                self._slot.append(("b", nb))
                nb += 1
            else:
                self._slot.append(("r", nr))
                nr += 1
        # under "raise" a bad signal stops the environment as a model error does
        self._fatal = _FATAL | (ERR_RANGE | ERR_ASSUME if policy == "raise" else 0)

    # ------------------------------------------------------------------ state
    def init(self, n: int | None = None) -> MonitorState:
        """The initial state of one environment, or of ``n`` (a leading batch axis, for ``vmap``)."""
        require_x64()
        m = self.model
        one = MonitorState(
            locations=jnp.asarray([a.location_index(a.initial) for a in m.automata], jnp.int32),
            reals=jnp.asarray([float(v.init) for v in m.variables if v.type != BOOL], jnp.float64),
            bools=jnp.asarray([bool(v.init) for v in m.variables if v.type == BOOL], jnp.bool_),
            clocks=jnp.zeros((len(m.clocks),), jnp.float64),
            prev=jnp.zeros((len(self.keys),), jnp.float64),
            fresh=jnp.bool_(True), k=jnp.int64(0), error=jnp.int32(0))
        if n is None:
            return one
        return jax.tree.map(lambda x: jnp.broadcast_to(x, (n, *jnp.shape(x))), one)

    def reset(self, state: MonitorState, done: Any) -> MonitorState:
        """``state`` with the environments where ``done`` holds back at the start (pure; for
        auto-resetting environments). The error bits stay: a failed environment stays failed
        until :meth:`check` has reported it and a fresh :meth:`init` replaces it."""
        init = self.init()
        done = jnp.asarray(done)

        def pick(fresh: Any, old: Any) -> Any:
            mask = jnp.reshape(done, done.shape + (1,) * (jnp.ndim(old) - done.ndim))
            return jnp.where(mask, fresh, old)
        out = jax.tree.map(pick, init, state)
        return out._replace(error=state.error)

    def signals(self, values: Mapping[str, Any]) -> Any:
        """The flat float64 signal array (``..., len(keys)``) from ``{"x": ..., "track": [...]}``
        (traceable: for a ``signals_of`` function)."""
        cols = []
        for s in self.model.signals:
            if s.name not in values:
                raise KeyError(f"signal {s.name!r} missing from {sorted(values)}")
            v = jnp.asarray(values[s.name], jnp.float64)
            cols.append(v if s.shape else v[..., None])
        return jnp.concatenate(cols, axis=-1) if cols else jnp.zeros((0,), jnp.float64)

    # ------------------------------------------------------------------ the step
    def step(self, state: MonitorState, signals: Any) -> tuple[MonitorState, Any]:
        """One step of one environment: ``(new state, rewards)`` (pure; jit, vmap, scan)."""
        require_x64()
        S = jnp.asarray(signals, jnp.float64)
        if S.shape != (len(self.keys),):
            raise ValueError(f"signals must have shape ({len(self.keys)},) in model.signal_elements order "
                             f"(vmap over environments), got {S.shape}")
        error = jnp.int32(0)
        finite = jnp.all(jnp.isfinite(S))
        error |= jnp.where(finite, 0, ERR_SIGNAL).astype(jnp.int32)
        in_range = jnp.all(jnp.less_equal(self.lo, S) & jnp.less_equal(S, self.hi))
        error |= jnp.where(finite & ~in_range, ERR_RANGE, 0).astype(jnp.int32)
        if self.policy == "clip":
            S = jnp.clip(S, self.lo, self.hi)
        P = jnp.where(state.fresh, S, state.prev)
        z = self._zero(state, S)
        frame = _Frame(S, P, list(state.locations), self._variables(state), list(state.clocks), z)
        ok = finite & (in_range | (self.policy != "raise"))
        if self.program.assumptions:
            assume = _Eval(ModelLayout.of(self.model), frame)
            assume.live = False  # the reference checks assumptions before the step: no model error here
            holds = jnp.all(jnp.stack([jnp.asarray(assume.walk(a), jnp.bool_) for a in self.program.assumptions]))
            broken = finite & in_range & ~holds if self.policy == "raise" else finite & ~holds
            error |= jnp.where(broken, ERR_ASSUME, 0).astype(jnp.int32)
            if self.policy == "raise":
                ok = ok & holds
        alive = (state.error & self._fatal) == 0
        go = ok & alive
        step = _Step(self.model, frame, go)
        step.walk_program(self.program)
        total = frame.total
        error |= frame.error
        error |= jnp.where(go & ~jnp.isfinite(total), ERR_NONFINITE, 0).astype(jnp.int32)
        write = go & ((frame.error & (ERR_DIV | ERR_SQRT)) == 0)
        new = MonitorState(
            locations=_stack(frame.L, jnp.int32), reals=_stack(self._pick(frame.V, "r"), jnp.float64),
            bools=_stack(self._pick(frame.V, "b"), jnp.bool_), clocks=_stack(frame.C, jnp.float64),
            prev=S, fresh=jnp.bool_(False), k=state.k + 1, error=state.error)
        out = jax.tree.map(lambda a, b: jnp.where(write, a, b), new, state)
        out = out._replace(error=state.error | jnp.where(alive, error, 0).astype(jnp.int32))
        rewards = jnp.stack([jnp.asarray(r, jnp.float64) for r in frame.R] + [jnp.asarray(total, jnp.float64)])
        return out, jnp.where(write, rewards, 0.0)

    def _zero(self, state: MonitorState, S: Any) -> Any:
        """A runtime int64 zero XLA cannot prove (see the module docstring).

        ``k < 0`` never holds (the step count starts at 0 and only grows) and ``s0 != s0``
        only on a NaN signal, whose step is discarded; each operand keeps the zero
        unknown to XLA when the other is a compile-time constant, and batched under
        ``vmap`` when either the state or the signals are.
        """
        never = state.k < 0
        if len(self.keys):
            never = never | (S[0] != S[0])
        return never.astype(jnp.int64)

    def _variables(self, state: MonitorState) -> list:
        return [state.bools[i] if kind == "b" else state.reals[i] for kind, i in self._slot]

    def _pick(self, values: list, kind: str) -> list:
        return [v for v, (k, _) in zip(values, self._slot) if k == kind]

    # ------------------------------------------------------------------ host side
    def check(self, state: MonitorState) -> None:
        """Raise, on the host, what :class:`~movemo.monitor.Monitor` raises for the first
        environment (in batch order) with an error bit; under ``policy="warn"``/``"clip"``
        out-of-range signals and broken assumptions only warn (once per call).

        Raises:
            ZeroDivisionError: a division by zero in the model (:data:`ERR_DIV`).
            ValueError: ``sqrt`` of a negative number (:data:`ERR_SQRT`).
            NonFiniteReward: the combined reward was NaN or infinite (:data:`ERR_NONFINITE`).
            SignalViolation: a non-finite signal; under ``"raise"`` also an out-of-range
                signal or a broken ``assume``.
        """
        err = np.asarray(jax.device_get(state.error)).reshape(-1)
        k = np.asarray(jax.device_get(state.k)).reshape(-1)
        bad = np.flatnonzero(err & self._fatal)
        if bad.size:
            i = int(bad[0])
            e, at = int(err[i]), f"env {i}, after {int(k[i])} steps"
            if e & ERR_DIV:
                raise ZeroDivisionError(f"division by zero in the model ({at})")
            if e & ERR_SQRT:
                raise ValueError(f"sqrt of a negative number in the model ({at})")
            if e & ERR_SIGNAL:
                raise SignalViolation(f"a signal of {at} is not finite; the monitor never turns NaN into a reward",
                                      "", float("nan"), i)
            if e & ERR_NONFINITE:
                raise NonFiniteReward(f"combined reward of {at} is not finite (a division by zero or exp "
                                      "overflow in the model?)")
            what = "outside its declared range" if e & ERR_RANGE else "broke an assume"
            raise SignalViolation(f"a signal of {at} {what} (policy 'raise')", "", float("nan"), i)
        soft = np.flatnonzero(err & (ERR_RANGE | ERR_ASSUME))
        if soft.size:
            import warnings

            warnings.warn(f"movemo JAX monitor: {soft.size} environment(s) saw an out-of-range signal or a "
                          f"broken assume (policy {self.policy!r}; bits in state.error)", RuntimeWarning, stacklevel=2)

    def location_names(self, state: MonitorState, i: int | None = None) -> dict[str, str]:
        """Location names of one environment's state (``i``: its index in a batched state)."""
        locs = np.asarray(jax.device_get(state.locations))
        row = locs if i is None else locs[i]
        return {a.name: a.location_names[int(row[j])] for j, a in enumerate(self.model.automata)}

    def variables(self, state: MonitorState, i: int | None = None) -> dict[str, Any]:
        """Variable values of one environment's state, by name (host side)."""
        reals, bools = (np.asarray(jax.device_get(x)) for x in (state.reals, state.bools))
        if i is not None:
            reals, bools = reals[i], bools[i]
        return {v.name: bool(bools[j]) if kind == "b" else float(reals[j])
                for v, (kind, j) in zip(self.model.variables, self._slot)}


def compile_jax(model: Model, policy: str = "warn") -> JaxMonitor:
    """The JAX monitor of ``model`` (``compile_model(model, backend="jax")``)."""
    return JaxMonitor(model, policy)


# --------------------------------------------------------------------- gymnax-style wrapper
class GymnaxMonitorState(NamedTuple):
    """The wrapped environment's state and the monitor's (one pytree)."""

    env: Any
    monitor: MonitorState


class GymnaxMonitor:
    """A gymnax-style environment whose reward is the monitor's combined reward.

    ``env`` has ``step(key, state, action, params) -> (obs, state, reward, done, info)``
    and ``reset(key, params) -> (obs, state)``; ``signals_of(obs, state, action, params)``
    (traceable) maps a transition to the model's flat signal array (``monitor.signals``
    builds one from a dict). The monitor state travels in the environment state
    (:class:`GymnaxMonitorState`), so ``jit``, ``vmap`` and ``scan`` over the wrapper work as
    over the environment.

    Which transition the signals describe: where ``env`` has gymnax's ``step_env`` and
    ``reset_env`` (an environment that resets itself when done), the wrapper steps with
    ``step_env``, takes the signals of the step that ended the episode, and then resets
    both the environment (as gymnax's ``Environment.step`` does) and the monitor; otherwise
    it calls ``env.step`` and resets the monitor when ``done``. ``info["movemo"]`` holds
    the monitor's rewards (per automaton, then the combined one) and its error bits;
    the environment's own reward is ``info["env_reward"]``.
    """

    def __init__(self, env: Any, monitor: JaxMonitor, signals_of: Callable[[Any, Any, Any, Any], Any]):
        self.env, self.monitor, self.signals_of = env, monitor, signals_of
        self._auto = callable(getattr(env, "step_env", None)) and callable(getattr(env, "reset_env", None))

    def __getattr__(self, name: str) -> Any:
        if name in ("env", "monitor", "signals_of", "_auto"):
            raise AttributeError(name)  # not set yet (copy, pickle): never ask the environment
        return getattr(self.env, name)  # spaces, default_params, num_actions, ... of the environment

    def reset(self, key: Any, params: Any = None) -> tuple[Any, GymnaxMonitorState]:
        obs, env_state = self.env.reset(key, params)
        return obs, GymnaxMonitorState(env_state, self.monitor.init())

    def step(self, key: Any, state: GymnaxMonitorState, action: Any,
             params: Any = None) -> tuple[Any, GymnaxMonitorState, Any, Any, dict]:
        if self._auto:
            if params is None:  # as gymnax's Environment.step
                params = self.env.default_params
            key, key_reset = jax.random.split(key)
            obs, env_state, env_reward, done, info = self.env.step_env(key, state.env, action, params)
        else:
            obs, env_state, env_reward, done, info = self.env.step(key, state.env, action, params)
        signals = self.signals_of(obs, env_state, action, params)
        mon_state, rewards = self.monitor.step(state.monitor, signals)
        if self._auto:
            obs_re, state_re = self.env.reset_env(key_reset, params)
            env_state = jax.tree.map(lambda x, y: jax.lax.select(done, x, y), state_re, env_state)
            obs = jax.lax.select(done, obs_re, obs)
        mon_state = self.monitor.reset(mon_state, done)
        info = {**dict(info), "movemo": {"rewards": rewards, "error": mon_state.error}, "env_reward": env_reward}
        return obs, GymnaxMonitorState(env_state, mon_state), rewards[-1], done, info
