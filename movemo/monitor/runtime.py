"""The compiled monitor: steps N environments at once, checks the proof's assumptions.

``compile_model(model, n_envs)`` returns a :class:`Monitor`. It picks one of three
backends by ``n_envs`` (``path="auto"``): generated scalar Python per environment for
small N (no numpy per-operation overhead), a generated C kernel over all environments
above :data:`SCALAR_MAX_ENVS` when a C compiler is present, else generated numpy over
blocks of environments (:mod:`movemo.monitor.scalar`, :mod:`movemo.monitor.ccode`,
:mod:`movemo.monitor.vector`: each a walker of the model's step program). All compute
exactly :class:`movemo.semantics.FloatOps`.

>>> import movemo, numpy as np
>>> from movemo.monitor import compile_model
>>> mon = compile_model(movemo.load_model("models/fig1.yaml"), n_envs=2)  # doctest: +SKIP
>>> mon.step(np.array([[25.0], [3.0]]))                                   # doctest: +SKIP
array([-1.,  1.])
"""

from __future__ import annotations

import ctypes
import warnings
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, Literal, overload

import numpy as np

from movemo.lang.expr import BOOL
from movemo.lang.model import Model
from movemo.monitor.ccode import (
    CHECK_BLOCK,
    CTX,
    CCompileError,
    CKernel,
    c_source,
    find_compiler,
    load_kernel,
    location_ctype,
)
from movemo.monitor.layout import signal_columns
from movemo.monitor.scalar import compile_scalar
from movemo.monitor.vector import compile_assumptions, compile_vector

if TYPE_CHECKING:
    from movemo.monitor.jaxgen import JaxMonitor

__all__ = ["Monitor", "compile_model", "SignalViolation", "NonFiniteReward", "POLICIES",
           "SCALAR_MAX_ENVS", "SCALAR_MAX_ENVS_NO_C", "PATHS"]

POLICIES = ("warn", "raise", "clip")
PATHS = ("auto", "scalar", "vector", "c")
#: Up to this many environments ``path="auto"`` runs the scalar backend, above it the
#: C kernel (measured: benchmarks/monitor.py, ``crossover`` in its JSON).
SCALAR_MAX_ENVS = 1
#: Without a C compiler: scalar up to this many environments, numpy above.
SCALAR_MAX_ENVS_NO_C = 48
#: Environments per numpy block: temporaries of one block stay in the CPU caches.
BLOCK = 4096
_F64 = np.dtype(np.float64)
_ND = np.ndarray


class SignalViolation(ValueError):
    """A signal broke the proof's assumptions (non-finite, out of range, ``assume``)."""

    def __init__(self, message: str, key: str, value: float, env: int):
        super().__init__(message)
        self.key, self.value, self.env = key, value, env


class NonFiniteReward(FloatingPointError):
    """A reward came out NaN or infinite (e.g. a division by zero in the model)."""


@overload
def compile_model(model: Model, n_envs: int = 1, policy: str = "warn", path: str = "auto",
                  stats: bool = True, backend: Literal["numpy"] = "numpy") -> Monitor: ...
@overload
def compile_model(model: Model, n_envs: int = 1, policy: str = "warn", path: str = "auto",
                  stats: bool = True, *, backend: Literal["jax"]) -> JaxMonitor: ...
def compile_model(model: Model, n_envs: int = 1, policy: str = "warn", path: str = "auto",
                  stats: bool = True, backend: str = "numpy") -> Monitor | JaxMonitor:
    """Compile ``model`` into a monitor of ``n_envs`` environments.

    Args:
        model: a checked model (``movemo.load_model``).
        n_envs: number of environments stepped together.
        policy: what a violated assumption does: ``"warn"`` (warn once per signal,
            count, go on), ``"raise"`` (:class:`SignalViolation`), ``"clip"`` (clip to
            the declared range, count). A NaN or infinite signal raises under every policy.
        path: ``"scalar"``, ``"vector"`` (numpy), ``"c"`` (a generated C kernel;
            without a working C compiler the numpy path, with a one-time warning) or
            ``"auto"`` (scalar up to :data:`SCALAR_MAX_ENVS` environments, C above;
            without a compiler scalar up to :data:`SCALAR_MAX_ENVS_NO_C`, numpy above).
        stats: keep per-episode statistics (location fractions, reward sums, changes).
        backend: ``"numpy"`` (this :class:`Monitor`) or ``"jax"``: a
            :class:`movemo.monitor.jaxgen.JaxMonitor`, pure JAX functions for ``jit``/``vmap``
            (batch with ``vmap``: ``n_envs``, ``path`` and ``stats`` do not apply; extra ``movemo[jax]``).
    """
    if backend == "jax":
        if (n_envs, path, stats) != (1, "auto", True):
            raise ValueError("backend='jax' takes no n_envs, path or stats: batch with jax.vmap "
                             "(JaxMonitor.init(n))")
        from movemo.monitor.jaxgen import JaxMonitor as _Jax

        return _Jax(model, policy)
    if backend != "numpy":
        raise ValueError(f"backend must be 'numpy' or 'jax', got {backend!r}")
    return Monitor(model, n_envs, policy, path, stats)


class Monitor:
    """N copies of a model's automata, stepped by one call (see :func:`compile_model`).

    Attributes:
        rewards: dict automaton -> (N,) float64, the last step's rewards (plus
            ``"reward"``, the combined one).
        locations: dict automaton -> (N,) int, location indices
            (names: ``model.automaton(a).location_names``).
        violations: dict signal key (or ``"assume: <text>"``) -> total count.
    """

    def __init__(self, model: Model, n_envs: int = 1, policy: str = "warn", path: str = "auto",
                 stats: bool = True):
        if policy not in POLICIES:
            raise ValueError(f"policy must be one of {POLICIES}, got {policy!r}")
        if path not in PATHS:
            raise ValueError(f"path must be one of {PATHS}, got {path!r}")
        if n_envs < 1:
            raise ValueError(f"n_envs must be >= 1, got {n_envs}")
        self.model, self.n_envs, self.policy = model, int(n_envs), policy
        self._auto = path == "auto"
        self.path = _choose_path(path, self.n_envs)
        self.keys = tuple(e.key for e in model.signal_elements)
        self.lo = np.array([float(e.lo) for e in model.signal_elements])
        self.hi = np.array([float(e.hi) for e in model.signal_elements])
        self.names = tuple(a.name for a in model.automata)
        self.stats_enabled = stats
        self._assume_texts = tuple(f"assume: {t}" for t in model.assumption_texts)
        self.violations: dict[str, int] = {}
        self._warned: set[str] = set()
        self._backend = self._make_backend(model)
        self._cache: dict = {}
        self._shape = (self.n_envs, len(self.keys))
        self._step = self._backend.fast_step()

    # ----------------------------------------------------------------- public API
    def step(self, signals) -> np.ndarray:
        """One step of every environment; returns the combined rewards, shape (N,).

        Args:
            signals: float64 array (N, len(model.signal_elements)) in
                ``model.signal_elements`` order, or a dict name -> array of N values
                (vector signals: (N, shape)).
        """
        if signals.__class__ is _ND and signals.dtype is _F64 and signals.shape == self._shape:
            S = signals  # the common case, without the conversions of _as_array
        else:
            S = self._as_array(signals)
        if self._cache:
            self._cache.clear()
        return self._step(S)

    @property
    def rewards(self) -> dict[str, np.ndarray]:
        if "rewards" not in self._cache:
            R = self._backend.reward_matrix()
            d = {a: R[i] for i, a in enumerate(self.names)}
            d["reward"] = R[len(self.names)]
            self._cache["rewards"] = d
        return self._cache["rewards"]

    @property
    def locations(self) -> dict[str, np.ndarray]:
        if "locations" not in self._cache:
            self._cache["locations"] = dict(zip(self.names, self._backend.location_arrays()))
        return self._cache["locations"]

    def location_names(self, i: int = 0) -> dict[str, str]:
        """Location names of environment ``i``."""
        return {a.name: a.location_names[int(self.locations[a.name][i])] for a in self.model.automata}

    def reset(self, indices=None) -> None:
        """Initial state (and fresh episode statistics) for ``indices`` (default: all)."""
        idx = np.arange(self.n_envs) if indices is None else _env_indices(indices, self.n_envs)
        self._cache.clear()
        self._backend.reset(idx)

    def episode_stats(self, i: int) -> dict:
        """Statistics of environment ``i``'s current episode (so far).

        Returns ``{"steps", "rewards": {auto: sum, "reward": sum}, "locations":
        {auto: {loc: fraction of steps}}, "location_changes": {auto: count},
        "violations": {key: count}}``.
        """
        steps, loc_steps, changes, sums, viol = self._backend.episode(i)
        return {
            "steps": steps,
            "rewards": {**{a: sums[j] for j, a in enumerate(self.names)}, "reward": sums[-1]},
            "locations": {a.name: {ln: (loc_steps[j][li] / steps if steps else 0.0)
                                   for li, ln in enumerate(a.location_names)}
                          for j, a in enumerate(self.model.automata)},
            "location_changes": {a: changes[j] for j, a in enumerate(self.names)},
            "violations": viol,
        }

    def info(self, i: int = 0) -> dict:
        """``info["movemo"]`` of environment ``i`` after a step."""
        return {"rewards": {k: float(v[i]) for k, v in self.rewards.items()},
                "locations": self.location_names(i),
                "violations": dict(self._backend.env_violations(i))}

    def get_state(self) -> dict[str, np.ndarray]:
        """Everything the next steps depend on, as numpy arrays (for checkpoints)."""
        return self._backend.get_state()

    def set_state(self, state: Mapping[str, np.ndarray]) -> None:
        """Restore :meth:`get_state` (same model and ``n_envs``).

        Raises:
            ValueError: the state is not one of this model's with ``n_envs`` environments
                (a missing or unknown key, a wrong shape, a location index that no
                location of its automaton has, a negative counter, a non-finite
                value); the monitor is left unchanged.
        """
        d = validate_state(self.model, self.n_envs, state)
        self._cache.clear()
        self._backend.set_state(d)

    def row_from_dict(self, signals: Mapping[str, Any], out: np.ndarray | None = None) -> np.ndarray:
        """One environment's flat signal row from ``{"x": 1.0, "track": [...], ...}``."""
        row = np.empty(len(self.keys)) if out is None else out
        j = 0
        for s in self.model.signals:
            width = max(s.shape, 1)
            try:
                row[j:j + width] = signals[s.name]
            except KeyError:
                raise KeyError(f"signal {s.name!r} missing from {sorted(signals)}") from None
            j += width
        return row

    def __getstate__(self) -> dict:
        # compiled functions do not pickle: keep the model and the state, recompile on load
        return {"model": self.model, "n_envs": self.n_envs, "policy": self.policy, "path": self.path,
                "stats": self.stats_enabled, "state": self.get_state(),
                "violations": dict(self.violations), "warned": set(self._warned)}

    def __setstate__(self, d: dict) -> None:
        Monitor.__init__(self, d["model"], d["n_envs"], d["policy"], d["path"], d["stats"])
        self.set_state(d["state"])
        self.violations, self._warned = d["violations"], d["warned"]

    # ----------------------------------------------------------------- internals
    def _make_backend(self, model: Model):
        if self.path == "c":
            try:
                return _CBackend(model, self.n_envs, self)
            except CCompileError as e:
                _warn_no_c(e)
                self.path = "scalar" if self.n_envs <= SCALAR_MAX_ENVS_NO_C and self._auto else "vector"
        return (_ScalarBackend if self.path == "scalar" else _VectorBackend)(model, self.n_envs, self)

    def _as_array(self, signals) -> np.ndarray:
        if isinstance(signals, Mapping):
            return self._from_dict(signals)
        S = np.asarray(signals, dtype=np.float64)
        if S.ndim == 1 and self.n_envs == 1:
            S = S[None, :]
        if S.shape != (self.n_envs, len(self.keys)):
            raise ValueError(f"signals must have shape ({self.n_envs}, {len(self.keys)}) "
                             f"in model.signal_elements order, got {S.shape}")
        return S

    def _from_dict(self, signals: Mapping[str, Any]) -> np.ndarray:
        S = np.empty((self.n_envs, len(self.keys)))
        j = 0
        for s in self.model.signals:
            width = max(s.shape, 1)
            if s.name in signals:
                v = np.asarray(signals[s.name], dtype=np.float64)
                S[:, j:j + width] = v.reshape(self.n_envs, width)
            elif s.shape and all(k in signals for k in s.keys):
                for t, k in enumerate(s.keys):
                    S[:, j + t] = signals[k]
            else:
                raise ValueError(f"missing signal {s.name!r}")
            j += width
        return S

    def _range_violations(self, S: np.ndarray, env0: int) -> None:
        """Count, warn, raise or clip rows ``S`` (n, n_signals; envs from ``env0``; clipped in place)."""
        finite = np.isfinite(S)
        if not finite.all():
            r, c = np.argwhere(~finite)[0]
            raise SignalViolation(f"signal {self.keys[c]} of env {env0 + r} is {S[r, c]} (not finite);"
                                  " the monitor never turns NaN into a reward", self.keys[c],
                                  float(S[r, c]), int(env0 + r))
        bad = (self.lo > S) | (self.hi < S)
        for c in np.flatnonzero(bad.any(axis=0)):
            r = int(np.flatnonzero(bad[:, c])[0])
            msg = (f"signal {self.keys[c]} = {float(S[r, c])!r} of env {env0 + r} outside its declared range "
                   f"[{self.lo[c]:g}, {self.hi[c]:g}]")
            self._violation(self.keys[c], msg, float(S[r, c]), env0 + r, bad[:, c], env0)
        if self.policy == "clip":
            np.clip(S, self.lo, self.hi, out=S)

    def _assumption_violations(self, S: np.ndarray, P: np.ndarray, env0: int) -> None:
        """Count, warn or raise for violated ``assume`` on rows ``S`` (previous rows ``P``)."""
        for text, f in zip(self._assume_texts, _assumption_failures(self._backend, S, P)):
            if f.any():
                r = int(np.flatnonzero(f)[0])
                self._violation(text, f"{text} violated in env {env0 + r}", float("nan"), env0 + r, f, env0)

    def _violation(self, key: str, msg: str, value: float, env: int, mask: np.ndarray, env0: int) -> None:
        if self.policy == "raise":
            raise SignalViolation(msg, key, value, env)
        self.violations[key] = self.violations.get(key, 0) + int(mask.sum())
        self._backend.count_env_violations(key, np.flatnonzero(mask) + env0)
        if key not in self._warned:
            self._warned.add(key)
            warnings.warn(f"movemo monitor: {msg} (policy {self.policy!r}; warned once per signal, "
                          "counts in info['movemo']['violations'])", RuntimeWarning, stacklevel=4)


def _choose_path(path: str, n: int) -> str:
    if path != "auto":
        return path
    if n <= SCALAR_MAX_ENVS:
        return "scalar"
    if find_compiler() is None:
        return "scalar" if n <= SCALAR_MAX_ENVS_NO_C else "vector"
    return "c"


def _env_indices(indices, n: int) -> np.ndarray:
    """Environment indices as an intp array; each an integer in ``0 .. n - 1``."""
    raw = np.atleast_1d(np.asarray(indices))
    if raw.ndim != 1 or not (raw.size == 0 or np.issubdtype(raw.dtype, np.integer)
                             or (raw.dtype == bool and raw.size == n)):
        raise ValueError(f"reset: environment indices must be integers in 0..{n - 1}, got {indices!r}")
    idx = np.flatnonzero(raw) if raw.dtype == bool else raw.astype(np.intp)
    bad = idx[(idx < 0) | (idx >= n)]
    if bad.size:
        raise ValueError(f"reset: environment index {int(bad[0])} does not exist "
                         f"(valid: 0..{n - 1})")
    return idx


def state_shapes(model: Model, n: int) -> dict[str, tuple]:
    """The key and shape of every array of :meth:`Monitor.get_state` for ``model``."""
    na = len(model.automata)
    shapes: dict[str, tuple] = {f"loc:{a.name}": (n,) for a in model.automata}
    shapes.update({f"var:{v.name}": (n,) for v in model.variables})
    shapes.update({f"clock:{c}": (n,) for c in model.clocks})
    shapes.update(fresh=(n,), prev=(n, len(model.signal_elements)), rewards=(n, na + 1), k=(n,),
                  changes=(n, na), sums=(n, na + 1))
    shapes.update({f"loc_steps:{a.name}": (n, len(a.locations)) for a in model.automata})
    return shapes


def validate_state(model: Model, n: int, state: Mapping[str, Any]) -> dict[str, np.ndarray]:
    """``state`` as arrays, checked to be a state of ``model`` with ``n`` environments.

    Every path (scalar, numpy, C) indexes tables and ``switch`` cases by the location
    index: an index no location has would step with the rewards of no location, so it
    is refused here, once, for all of them (ValueError naming the automaton and the
    valid range). Values a run can reach (any float in a variable, a clock or a
    reward sum) are not judged: what :meth:`Monitor.get_state` gives is accepted.
    """
    shapes = state_shapes(model, n)
    missing, unknown = sorted(set(shapes) - set(state)), sorted(set(state) - set(shapes))
    if missing or unknown:
        raise ValueError(f"set_state: not a state of this model: missing {missing}, unknown {unknown}")
    d = {k: np.asarray(state[k]) for k in shapes}
    for k, shape in shapes.items():
        if d[k].shape != shape:
            raise ValueError(f"set_state: {k} must have shape {shape} (n_envs = {n}), got {d[k].shape}")
        if d[k].dtype.kind not in "biuf":
            raise ValueError(f"set_state: {k} must be numeric, got dtype {d[k].dtype}")
    for k in [k for k in shapes if k.startswith(("loc:", "loc_steps:")) or k in ("k", "changes")]:
        if d[k].dtype.kind == "f" and not (np.isfinite(d[k]) & (d[k] == np.round(d[k]))).all():
            raise ValueError(f"set_state: {k} must hold integers")
    for a in model.automata:
        loc = d[f"loc:{a.name}"]
        bad = np.flatnonzero((loc < 0) | (loc >= len(a.locations)))
        if bad.size:
            i = int(bad[0])
            raise ValueError(f"set_state: automaton {a.name!r} has no location {loc[i]} (env {i}); "
                             f"valid: 0..{len(a.locations) - 1} ({', '.join(a.location_names)})")
    for k in [k for k in shapes if k.startswith("loc_steps:")] + ["k", "changes"]:
        if (d[k] < 0).any():
            raise ValueError(f"set_state: {k} must not be negative, got {d[k].min()}")
    if not np.isfinite(d["prev"]).all():  # accepted signals are finite: so are previous ones
        raise ValueError("set_state: prev has a non-finite value")
    return d


_warned_no_c: list = []


def _warn_no_c(err: Exception) -> None:
    """Once per process: the C path is not available, the numpy path runs instead."""
    if not _warned_no_c:
        _warned_no_c.append(err)
        warnings.warn(f"movemo monitor: no C kernel ({err}); using the Python/numpy paths "
                      "(slower at large N, same results)", RuntimeWarning, stacklevel=4)


def _init_values(model: Model) -> tuple[list, list, list]:
    locs = [a.location_index(a.initial) for a in model.automata]
    vars_ = [bool(v.init) if v.type == BOOL else float(v.init) for v in model.variables]
    return locs, vars_, [0.0] * len(model.clocks)


class _ViolationCounts:
    """Per-environment violation counts of the current episode (sparse: dicts)."""

    def __init__(self, n: int):
        self.per_env: list[dict[str, int]] = [{} for _ in range(n)]

    def add(self, key: str, envs) -> None:
        for i in envs:
            d = self.per_env[int(i)]
            d[key] = d.get(key, 0) + 1

    def reset(self, idx) -> None:
        for i in idx:
            self.per_env[int(i)] = {}


# --------------------------------------------------------------------- scalar backend
class _ScalarBackend:
    """Generated Python per environment, its state in a closure (:func:`compile_scalar`).

    One environment is one call of the generated step with the check fused in (the
    fast path at N = 1: no numpy per operation, no per-step lists or dicts, the
    statistics as counters in the closure); several are checked first, all of them,
    then stepped, so a ``"raise"`` leaves the monitor unchanged.
    """

    def __init__(self, model: Model, n: int, mon: Monitor):
        self.mon, self.n = mon, n
        kernel = compile_scalar(model, stats=mon.stats_enabled)
        self.source, self.lay, self._make = kernel.source, kernel.layout, kernel.make
        locs, vars_, clocks = _init_values(model)
        self.init = locs + vars_ + clocks
        self.na = len(model.automata)
        self.nloc = [len(a.locations) for a in model.automata]
        self.viol = _ViolationCounts(n)
        envs = [self._make() for _ in range(n)]
        self.fns = [e[0] for e in envs]
        self.checked = [e[1] for e in envs]
        self.oks = [e[2] for e in envs]
        self.gets = [e[3] for e in envs]
        self.sets = [e[4] for e in envs]
        for put in self.sets:
            put(tuple(self.lay.fresh(self.init)))
        self._r0, self._r1 = self.lay.rewards, self.lay.rewards + self.na + 1

    def fast_step(self):
        """``step``, or at N = 1 a closure of it without attribute lookups (the fast path:
        one call of the generated step, the check fused in)."""
        if self.n != 1:
            return self.step
        checked, unchecked, violations, empty = self.checked[0], self.fns[0], self._violations, np.empty

        def step1(S: np.ndarray) -> np.ndarray:
            rows = S.tolist()
            R = checked(rows[0])
            if R is None:
                violations(rows, 0)
                R = unchecked(rows[0])
            if R - R != 0.0:  # NaN or infinite (the step is counted, as on the other paths)
                raise NonFiniteReward(f"combined reward of env 0 is {R}")
            one = empty(1)  # half the time of np.array((R,))
            one[0] = R
            return one
        return step1

    def step(self, S: np.ndarray) -> np.ndarray:
        if self.n == 1:
            return self.fast_step()(S)
        rows = S.tolist()
        # check every env before stepping any: a "raise" leaves the monitor unchanged
        for i, (s, ok) in enumerate(zip(rows, self.oks)):
            if not ok(s):
                self._violations(rows, i)
        out = [fn(s) for fn, s in zip(self.fns, rows)]
        for i, R in enumerate(out):
            if R - R != 0.0:
                raise NonFiniteReward(f"combined reward of env {i} is {R}")
        return np.array(out)

    def count_env_violations(self, key, envs) -> None:
        self.viol.add(key, envs)

    def env_violations(self, i):
        return self.viol.per_env[i]

    def _violations(self, rows: list, i: int) -> None:
        """Count, warn, raise or clip env ``i``'s row (``rows[i]`` is replaced if clipped)."""
        arr = np.array([rows[i]])
        self.mon._range_violations(arr, i)
        rows[i] = arr[0].tolist()
        prev = self.gets[i]()[self.lay.prev]
        if self.mon._assume_texts:
            self.mon._assumption_violations(arr, np.array([rows[i] if prev is None else prev]), i)

    def _states(self) -> list[tuple]:
        return [get() for get in self.gets]

    def reward_matrix(self) -> np.ndarray:
        r0, r1 = self._r0, self._r1
        return np.array([X[r0:r1] for X in self._states()], dtype=np.float64).reshape(self.n, r1 - r0).T.copy()

    def location_arrays(self) -> list[np.ndarray]:
        L = np.array([X[:self.na] for X in self._states()], dtype=np.int64).reshape(self.n, self.na).T
        return [L[a].copy() for a in range(self.na)]

    def reset(self, idx) -> None:
        for i in idx:
            self.sets[int(i)](tuple(self.lay.fresh(self.init)))
        self.viol.reset(idx)

    def _loc_steps(self, X: tuple) -> list[list[int]]:
        """Steps in each location this episode, the current stint included."""
        lay = self.lay
        cold, k = X[lay.cold], X[lay.k]
        out = []
        for a, (off, m) in enumerate(zip(lay.offsets, self.nloc)):
            row = cold[off:off + m]
            if k:
                row[X[a]] += k - cold[self.na + a] + 1
            out.append(row)
        return out

    def episode(self, i):
        lay, X = self.lay, self.gets[i]()
        return (X[lay.k], self._loc_steps(X), X[lay.cold][:self.na], list(X[lay.sums:lay.sums + self.na + 1]),
                dict(self.viol.per_env[i]))

    def get_state(self) -> dict:
        m, lay, na = self.mon.model, self.lay, self.na
        states = self._states()
        cols = list(zip(*states))
        d: dict[str, np.ndarray] = {f"loc:{a}": np.array(cols[j], dtype=np.int64) for j, a in enumerate(self.mon.names)}
        for j, v in enumerate(m.variables):
            d[f"var:{v.name}"] = np.array(cols[na + j], dtype=bool if v.type == BOOL else np.float64)
        for j, c in enumerate(m.clocks):
            d[f"clock:{c}"] = np.array(cols[lay.prev - lay.nc + j], dtype=np.float64)
        prev = cols[lay.prev]
        d["fresh"] = np.array([p is None for p in prev], dtype=bool)
        d["prev"] = np.array([p if p is not None else [0.0] * len(self.mon.keys) for p in prev],
                             dtype=np.float64).reshape(self.n, len(self.mon.keys))
        d["rewards"] = np.array([X[self._r0:self._r1] for X in states], dtype=np.float64)
        d["k"] = np.array(cols[lay.k], dtype=np.int64)
        d["changes"] = np.array([X[lay.cold][:na] for X in states], dtype=np.int64).reshape(self.n, na)
        d["sums"] = np.array([X[lay.sums:lay.sums + na + 1] for X in states], dtype=np.float64)
        steps = [self._loc_steps(X) for X in states]
        for j, a in enumerate(self.mon.names):
            d[f"loc_steps:{a}"] = np.array([ls[j] for ls in steps], dtype=np.int64).reshape(self.n, self.nloc[j])
        return d

    def set_state(self, d) -> None:
        m, na = self.mon.model, self.na
        cols = [d[f"loc:{a}"].astype(int).tolist() for a in self.mon.names]
        cols += [d[f"var:{v.name}"].tolist() for v in m.variables]
        cols += [d[f"clock:{c}"].tolist() for c in m.clocks]
        fresh, prev = d["fresh"].tolist(), d["prev"].tolist()
        ks, sums, rewards = d["k"].tolist(), d["sums"].tolist(), d["rewards"].tolist()
        changes = d["changes"].tolist()
        per_auto = [d[f"loc_steps:{a}"].astype(int).tolist() for a in self.mon.names]
        for i in range(self.n):
            k = int(ks[i])
            state = [c[i] for c in cols]
            # the saved counts include the current stint: restart it at this step
            cold = [int(c) for c in changes[i]] + [k if k > 0 else 1] * na
            for j in range(na):
                row = list(per_auto[j][i])
                if k > 0:
                    row[int(state[j])] -= 1
                cold += row
            self.sets[i]((*state, None if fresh[i] else prev[i], k, *sums[i], cold, *rewards[i]))


def _assumption_failures(backend, S: np.ndarray, P: np.ndarray) -> list[np.ndarray]:
    """Per assumption, where it fails on rows ``S`` with previous rows ``P``."""
    fns = getattr(backend, "_assume_fns", None)
    if fns is None:
        fns = backend._assume_fns = compile_assumptions(backend.mon.model)
    n = S.shape[0]
    St, Pt = np.ascontiguousarray(S.T), np.ascontiguousarray(P.T)
    with np.errstate(all="ignore"):
        return [~np.broadcast_to(f(St, Pt, None, None, None, None, n), (n,)) for f in fns]


# --------------------------------------------------------------------- vector backend
class _VectorBackend:
    """Generated numpy over blocks of :data:`BLOCK` environments; state in arrays."""

    def __init__(self, model: Model, n: int, mon: Monitor):
        self.mon, self.n = mon, n
        self._compile(model)
        self.used, self.prev_cols = signal_columns(model)
        self.na = len(model.automata)
        self.nloc = [len(a.locations) for a in model.automata]
        locs, vars_, clocks = _init_values(model)
        self.init = (locs, vars_, clocks)
        ns = len(mon.keys)
        self.L = [np.full(n, l, dtype=np.int8 if m < 128 else np.int16 if m < 32768 else np.int32)
                  for l, m in zip(locs, self.nloc)]
        self.V = [np.full(n, v, dtype=bool if isinstance(v, bool) else np.float64) for v in vars_]
        self.C = [np.zeros(n) for _ in clocks]
        self.R = np.zeros((self.na + 1, n))
        self.P = np.zeros((ns, n))
        self.fresh = np.ones(n, dtype=bool)
        self.k = np.zeros(n, dtype=np.int64)
        self.changes = np.zeros((self.na, n), dtype=np.int64)
        self.sums = np.zeros((self.na + 1, n))
        # steps in each location: one row per env, one column per (automaton, location)
        self.offsets = np.cumsum([0] + self.nloc[:-1]).astype(np.intp)[:, None]
        # completed stints only; the current one is k - entered + 1 steps long
        self.counts = np.zeros((n, sum(self.nloc)), dtype=np.int64)
        self.entered = np.ones((self.na, n), dtype=np.int64)
        self.viol = _ViolationCounts(n)
        self.T = np.empty((ns, min(n, BLOCK)))
        self.has_assume = bool(model.assumptions)

    def _compile(self, model: Model) -> None:
        self.fn, self.assume_fn, self.source = compile_vector(model)

    def fast_step(self):
        return self.step

    def step(self, S: np.ndarray) -> np.ndarray:
        fortran = S.flags.f_contiguous and not S.flags.c_contiguous
        with np.errstate(all="ignore"):
            for a in range(0, self.n, BLOCK):
                b = min(a + BLOCK, self.n)
                self._block(S, a, b, fortran)
        total = self.R[self.na]
        if not np.isfinite(total).all():
            i = int(np.flatnonzero(~np.isfinite(total))[0])
            raise NonFiniteReward(f"combined reward of env {i} is {total[i]} (a division by zero "
                                  "or sqrt of a negative number in the model?)")
        return total.copy()

    def _block(self, S: np.ndarray, a: int, b: int, fortran: bool) -> None:
        n = b - a
        if fortran:
            T = S[a:b].T  # rows are contiguous columns of the caller's array
        else:
            T = self.T[:, :n]
            np.copyto(T, S[a:b].T)
        if not ((T.min(axis=1) >= self.mon.lo).all() and (T.max(axis=1) <= self.mon.hi).all()):
            rows = np.ascontiguousarray(T.T)
            self.mon._range_violations(rows, a)
            T = self.T[:, :n]
            np.copyto(T, rows.T)
        P = self.P[:, a:b]
        fresh = self.fresh[a:b]
        if fresh.any():
            for j in self.prev_cols:
                np.copyto(P[j], T[j], where=fresh)
            fresh[...] = False
        if self.has_assume and not np.all(self.assume_fn(T, P, None, None, None, None, n)):
            self.mon._assumption_violations(np.ascontiguousarray(T.T), np.ascontiguousarray(P.T), a)
        L = [l[a:b] for l in self.L]
        old = np.stack(L) if self.mon.stats_enabled else None
        self.fn(T, P, L, [v[a:b] for v in self.V], [c[a:b] for c in self.C], self.R[:, a:b], n)
        for j in self.prev_cols:
            P[j][...] = T[j]
        self.k[a:b] += 1
        if old is not None:
            self._stats(a, b, old, L)

    def _stats(self, a, b, old, L) -> None:
        # whole-block operations for all automata at once, and work proportional to
        # the (few) location changes: a stint is added to its location when it ends
        self.sums[:, a:b] += self.R[:, a:b]
        changed = old != np.stack(L)
        self.changes[:, a:b] += changed
        if changed.any():
            auto, env = np.divmod(np.flatnonzero(changed), b - a)  # faster than np.nonzero
            k = self.k[a + env]
            ent = self.entered[:, a:b]
            flat = (a + env) * self.counts.shape[1] + self.offsets[auto, 0] + old[auto, env]
            self.counts.ravel()[flat] += k - ent[auto, env]
            ent[auto, env] = k

    def count_env_violations(self, key, envs) -> None:
        self.viol.add(key, envs)

    def env_violations(self, i):
        return self.viol.per_env[i]

    def reward_matrix(self) -> np.ndarray:
        return self.R

    def location_arrays(self) -> list[np.ndarray]:
        return self.L

    def reset(self, idx) -> None:
        locs, vars_, _ = self.init
        for arr, v in zip(self.L, locs):
            arr[idx] = v
        for arr, v in zip(self.V, vars_):
            arr[idx] = v
        for arr in self.C:
            arr[idx] = 0.0
        self.R[:, idx] = 0.0
        self.fresh[idx] = True
        self.k[idx] = 0
        self.changes[:, idx] = 0
        self.sums[:, idx] = 0.0
        self.counts[idx] = 0
        self.entered[:, idx] = 1
        self.viol.reset(idx)

    def _loc_steps(self, j: int) -> np.ndarray:
        """Completed stints of automaton ``j`` (N, locations), a view."""
        o = int(self.offsets[j, 0])
        return self.counts[:, o:o + self.nloc[j]]

    def _loc_steps_now(self, j: int) -> np.ndarray:
        """Steps in each location including the current stint (a copy)."""
        ls = self._loc_steps(j).copy()
        cur = np.flatnonzero(self.k > 0)
        ls[cur, self.L[j][cur].astype(np.intp)] += self.k[cur] - self.entered[j, cur] + 1
        return ls

    def episode(self, i):
        loc_steps = []
        for j in range(self.na):
            row = self._loc_steps(j)[i].tolist()
            if self.k[i]:
                row[int(self.L[j][i])] += int(self.k[i] - self.entered[j, i] + 1)
            loc_steps.append(row)
        return (int(self.k[i]), loc_steps, self.changes[:, i].tolist(), self.sums[:, i].tolist(),
                dict(self.viol.per_env[i]))

    def get_state(self) -> dict:
        m = self.mon.model
        d: dict[str, np.ndarray] = {f"loc:{a}": self.L[j].astype(np.int64) for j, a in enumerate(self.mon.names)}
        d.update({f"var:{v.name}": self.V[j].copy() for j, v in enumerate(m.variables)})
        d.update({f"clock:{c}": self.C[j].copy() for j, c in enumerate(m.clocks)})
        d["fresh"] = self.fresh.copy()
        d["prev"] = np.where(self.fresh[:, None], 0.0, self.P.T)
        d["rewards"] = self.R.T.copy()
        d["k"] = self.k.copy()
        d["changes"] = self.changes.T.copy()
        d["sums"] = self.sums.T.copy()
        for j, a in enumerate(self.mon.names):
            d[f"loc_steps:{a}"] = self._loc_steps_now(j)
        return d

    def set_state(self, d) -> None:
        m = self.mon.model
        for j, a in enumerate(self.mon.names):
            self.L[j][...] = d[f"loc:{a}"]
            self._loc_steps(j)[...] = d[f"loc_steps:{a}"]
            # the saved counts include the current stint: restart it at this step
            cur = np.flatnonzero(d["k"] > 0)
            self._loc_steps(j)[cur, d[f"loc:{a}"][cur].astype(np.intp)] -= 1
            self.entered[j] = np.where(d["k"] > 0, d["k"], 1)
        for j, v in enumerate(m.variables):
            self.V[j][...] = d[f"var:{v.name}"]
        for j, c in enumerate(m.clocks):
            self.C[j][...] = d[f"clock:{c}"]
        self.fresh[...] = d["fresh"]
        self.P[...] = d["prev"].T
        self.R[...] = d["rewards"].T
        self.k[...] = d["k"]
        self.changes[...] = d["changes"].T
        self.sums[...] = d["sums"].T


# --------------------------------------------------------------------- C backend
class _CBackend(_VectorBackend):
    """A generated C kernel over all environments (:mod:`movemo.monitor.ccode`).

    The state is the numpy backend's, in contiguous arrays the kernel reads and writes
    in place (per-env rows or (rows, N) columns, as :func:`movemo.monitor.ccode.c_source`
    says; locations in the smallest int type, real variables float64, bool
    variables as bytes viewed as bool); one ctypes call checks every environment's signals, one
    steps them and updates the episode statistics.
    """

    def _compile(self, model: Model) -> None:
        self.source = c_source(model)
        if self._given is not None:
            self.kernel = self._given
        else:
            self.kernel = load_kernel(self.source, check=lambda k: check_known_steps(model, k))

    def __init__(self, model: Model, n: int, mon: Monitor, kernel: CKernel | None = None):
        self._given = kernel
        super().__init__(model, n, mon)
        locs, vars_, clocks = self.init
        na = self.na
        # per-env rows (one contiguous record per env: few memory streams), exposed
        # as the numpy backend's (rows, N) arrays through transposed views
        self.LT = np.empty((n, na), dtype=location_ctype(model)[1])
        self.LT[...] = np.array(locs, dtype=self.LT.dtype)
        self.L = list(self.LT.T)
        self.RT = np.zeros((n, na + 1))
        self.R = self.RT.T
        self.sumsT = np.zeros((n, na + 1))
        self.sums = self.sumsT.T
        self.changesT = np.zeros((n, na), dtype=np.int64)
        self.changes = self.changesT.T
        self.enteredT = np.ones((n, na), dtype=np.int64)
        self.entered = self.enteredT.T
        self.countsT = np.zeros((n, self.counts.shape[1]), dtype=np.int64)
        self.counts = self.countsT  # per env rows, as the kernel reads them
        real = [i for i, v in enumerate(vars_) if not isinstance(v, bool)]
        boo = [i for i, v in enumerate(vars_) if isinstance(v, bool)]
        self.V2 = np.zeros((max(len(real), 1), n))
        self.B2 = np.zeros((max(len(boo), 1), n), dtype=np.uint8)
        self.V = [self.V2[0]] * len(vars_)  # each entry set below
        for r, i in enumerate(real):
            self.V2[r] = vars_[i]
            self.V[i] = self.V2[r]
        for r, i in enumerate(boo):
            self.B2[r] = vars_[i]
            self.V[i] = self.B2[r].view(bool)
        self.C2 = np.zeros((max(len(clocks), 1), n))
        self.C = list(self.C2[:len(clocks)])
        self.err = np.zeros(1, dtype=np.int64)
        arrays = dict(P=self.P, fresh=self.fresh, L=self.LT, V=self.V2, B=self.B2, C=self.C2, R=self.RT,
                      k=self.k, changes=self.changesT, sums=self.sumsT, counts=self.countsT, entered=self.enteredT)
        assert all(a.flags.c_contiguous for a in arrays.values())
        # the arrays never move (every update is in place): their addresses go into one
        # pointer table, so a step is one ctypes call with six plain arguments
        self._ctx = (ctypes.c_void_p * len(CTX))(*[arrays[name].ctypes.data for name in CTX])
        self._ctx_addr = ctypes.addressof(self._ctx)
        self._err_addr = self.err.ctypes.data

    def step(self, S: np.ndarray) -> np.ndarray:
        S = np.ascontiguousarray(S, dtype=np.float64)
        flags = 3 if self.mon.stats_enabled else 1
        run = self.kernel.run
        out = np.empty(self.n)
        rc = run(0, self.n, S.ctypes.data, self._ctx_addr, flags, self._err_addr, out.ctypes.data)
        if rc < 0:  # an env's signals fail the check: its block and the later ones have not stepped
            b0 = (-1 - rc) // CHECK_BLOCK * CHECK_BLOCK
            S = S.copy()
            self._violations(S[b0:], b0)
            rc = run(b0, self.n, S.ctypes.data, self._ctx_addr, flags & ~1, self._err_addr, out.ctypes.data)
        if rc:
            self._raise(rc, int(self.err[0]))
        return out

    def _violations(self, S: np.ndarray, env0: int) -> None:
        """The slow path: count, warn, raise or clip rows ``S`` (a copy) as the numpy path does."""
        self.mon._range_violations(S, env0)
        if self.has_assume:
            P = np.where(self.fresh[env0:, None], S, self.P.T[env0:])
            self.mon._assumption_violations(S, P, env0)

    def _raise(self, rc: int, i: int) -> None:
        if rc == 1:
            raise ZeroDivisionError(f"division by zero in the model (env {i}; envs before it have stepped)")
        if rc == 2:
            raise ValueError(f"sqrt of a negative number in the model (env {i}; envs before it have stepped)")
        raise NonFiniteReward(f"combined reward of env {i} is {self.R[self.na, i]} (a division by zero "
                              "or sqrt of a negative number in the model?)")


# --------------------------------------------------------------------- kernel check
#: environments and steps of the known-steps check of a loaded C kernel (5 envs: one
#: chunk of the kernel's SIMD lanes, ``ccode.LANES`` = 4, and one env of its scalar body)
PROBE_ENVS, PROBE_STEPS = 5, 8


def check_known_steps(model: Model, kernel: CKernel) -> None:
    """Step a few known rows through ``kernel`` and the scalar path; raise on a difference.

    The rows are the range bounds, the midpoints and seeded uniform draws inside the
    ranges (rows the scalar path refuses, e.g. by an ``assume``, are skipped). Rewards,
    locations, variables and clocks must agree bit for bit, and so must errors: a kernel that computes
    anything else (another model's, a damaged or miscompiled one) raises
    :class:`CCompileError`, so it is rebuilt or the numpy path runs.
    """
    ref = Monitor(model, PROBE_ENVS, policy="raise", path="scalar")
    ker = _CBackend(model, PROBE_ENVS, ref, kernel=kernel)
    for rows in _probe_rows(model, PROBE_ENVS, PROBE_STEPS):
        try:
            want = ref.step(rows)
        except SignalViolation:
            continue  # the scalar path refused these rows (monitor unchanged): next ones
        except (ZeroDivisionError, ValueError, FloatingPointError) as e:
            if _undefined_assumption(ref, rows):
                # an ``assume`` undefined on these rows: the scalar path raises in its check,
                # which the numpy path and the kernel make with IEEE values (1/0 = inf); no
                # state changed on either (fuzz seed 17000250: every row divides by zero there)
                continue
            try:
                ker.step(rows)
            except (type(e), SignalViolation):  # (an undefined ``assume``: the kernel calls it violated)
                return
            raise CCompileError(f"{kernel.path}: known step raised {type(e).__name__} on the "
                                "scalar path but not in the kernel") from None
        try:
            got = ker.step(rows)
        except Exception as e:  # noqa: BLE001 - any difference means: not this model's kernel
            raise CCompileError(f"{kernel.path}: known step failed in the kernel: {e}") from None
        same = (np.array_equal(got.view(np.int64), want.view(np.int64))
                and np.array_equal(ker.reward_matrix().view(np.int64),
                                   ref._backend.reward_matrix().view(np.int64))
                and all(np.array_equal(a, b) for a, b in zip(ker.location_arrays(),
                                                             ref._backend.location_arrays()))
                and _same_values(model, ker.get_state(), ref.get_state()))
        if not same:
            raise CCompileError(f"{kernel.path}: rewards, locations, variables or clocks differ from the scalar path "
                                f"on known rows (kernel {got.tolist()}, scalar {want.tolist()})")


def _undefined_assumption(ref: Monitor, rows: np.ndarray) -> bool:
    """Whether the scalar path's check (ranges and ``assume``) raises on one of ``rows``."""
    backend = ref._backend
    if not isinstance(backend, _ScalarBackend):
        return False
    for ok, s in zip(backend.oks, rows.tolist()):
        try:
            ok(s)
        except (ZeroDivisionError, ValueError, FloatingPointError):
            return True
    return False


def _same_values(model: Model, a: Mapping[str, np.ndarray], b: Mapping[str, np.ndarray]) -> bool:
    """Variables and clocks of two :meth:`Monitor.get_state` results agree bit for bit."""
    keys = [f"var:{v.name}" for v in model.variables] + [f"clock:{c}" for c in model.clocks]
    for k in keys:
        x, y = np.asarray(a[k]), np.asarray(b[k])
        if x.dtype == bool or y.dtype == bool:
            if not np.array_equal(x.astype(bool), y.astype(bool)):
                return False
        elif not np.array_equal(x.astype(np.float64).view(np.int64), y.astype(np.float64).view(np.int64)):
            return False
    return True


def _probe_rows(model: Model, n: int, steps: int):
    """``steps`` arrays (n, signals): bounds, midpoints, then seeded uniform rows."""
    lo = np.array([float(e.lo) for e in model.signal_elements])
    hi = np.array([float(e.hi) for e in model.signal_elements])
    rng = np.random.default_rng(20240)
    fixed = [lo, hi, lo / 2 + hi / 2]
    for t in range(steps):
        rows = np.empty((n, len(lo)))
        for i in range(n):
            j = t * n + i
            rows[i] = fixed[j] if j < len(fixed) else rng.uniform(lo, hi)
        yield np.nan_to_num(rows, nan=0.0, posinf=0.0, neginf=0.0)
