"""Oracles that do not trust the engines (issue 11, item 2).

- :func:`search` simulates the reference semantics (exact rationals, or float64) on
  boundary-aimed inputs (range ends, every number the model and the query mention,
  their float neighbours and ``nextafter``, ``typical`` values, random points) for up
  to ``depth`` steps, looking for a step that violates an ``A[]`` body or witnesses
  an ``E<>`` body: against a ``proved`` / ``unreachable`` verdict such a run over the
  reals is an unsound verdict; in float64 only, the float64 gap.
- :func:`check_trace_json` replays a ``violated`` / ``reachable`` trace read back from
  its JSON (SPEC section 5) through the exact reference semantics.
- :func:`monitor_mismatches` steps every compiled monitor path and the float64
  reference on the same runs and compares bit patterns.
- :func:`uppaal_mismatches` exports the model to UPPAAL, imports it back and compares
  the two models' float64 runs.
- :func:`replay_problems` runs :func:`movemo.replay.replay_trace` (and, when asked,
  :func:`movemo.replay.replay_to_dir` with or without the simulator) on a trace.

Every oracle returns data (mismatch texts, a found run); exceptions escaping them
are the harness' business (a crash).
"""

from __future__ import annotations

import dataclasses
import json
import math
import random
from collections.abc import Iterable
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

from movemo.lang.expr import TRANSCENDENTAL, Call, Num, iter_nodes
from movemo.lang.model import Model
from movemo.semantics import ExactOps, Interpreter
from movemo.trace import _fits as exact_fits
from movemo.trace import json_number

__all__ = ["Run", "SearchResult", "input_plan", "search", "random_runs", "check_trace_json",
           "monitor_mismatches", "uppaal_mismatches", "replay_problems", "uses_transcendental"]

#: errors of the model itself (a reachable division by zero, sqrt of a negative number)
MODEL_ERRORS = (ZeroDivisionError, ValueError)
TRIES_PER_STEP = 12


def uses_transcendental(model: Model, exprs: Iterable = ()) -> bool:
    """True if the model (or ``exprs``) calls cos, sin, tanh, sqrt or exp anywhere."""
    every = list(exprs) + [model.reward] + list(model.assumptions)
    for a in model.automata:
        every += [l.reward for l in a.locations] + [l.invariant for l in a.locations if l.invariant is not None]
        every += [e.guard for e in a.edges] + [u.expr for e in a.edges for u in e.updates]
    return any(isinstance(n, Call) and n.fn in TRANSCENDENTAL for ex in every for n in iter_nodes(ex))


def _numbers(model: Model, exprs: Iterable) -> set[Fraction]:
    """Every number the model mentions (guards, updates, rewards, assumptions, queries)."""
    every = list(exprs) + [model.reward] + list(model.assumptions)
    for a in model.automata:
        every += [l.reward for l in a.locations] + [e.guard for e in a.edges]
        every += [u.expr for e in a.edges for u in e.updates]
    out = {v for _, v in model.constants}
    for ex in every:
        out.update(n.value for n in iter_nodes(ex) if isinstance(n, Num))
    return out


def input_plan(model: Model, exprs: Iterable = (), exact: bool = True) -> dict[str, list]:
    """Boundary values of every signal element, exact (Fractions) or float64.

    Range ends and their float neighbours, ``typical``, the midpoint, every number the
    model and ``exprs`` mention that lies in the range (with ``nextafter`` both ways,
    and +-1e-9 relative), and the negatives of those numbers.
    """
    nums = _numbers(model, exprs)
    nums |= {-v for v in nums}
    plan = {}
    for el in model.signal_elements:
        lo, hi = el.lo, el.hi
        cands = {lo, hi, (lo + hi) / 2}
        if el.typical is not None:
            cands.add(el.typical)
        for v in nums:
            if lo <= v <= hi:
                cands.add(v)
            for w in (v - abs(v) * Fraction(1, 10 ** 9), v + abs(v) * Fraction(1, 10 ** 9),
                      v - Fraction(1, 10 ** 9), v + Fraction(1, 10 ** 9)):
                if lo <= w <= hi:
                    cands.add(w)
        flo, fhi = float(lo), float(hi)
        floats: set[float] = set()
        for v in list(cands):
            f = float(v)
            floats.update((f, math.nextafter(f, math.inf), math.nextafter(f, -math.inf)))
        floats = {f for f in floats if math.isfinite(f) and lo <= Fraction(f) <= hi}
        vals: list = sorted(cands | {Fraction(f) for f in floats}) if exact else \
            sorted(f for f in floats if flo <= f <= fhi) or [flo]
        plan[el.key] = vals
    return plan


def _corner_values(el, exact: bool) -> list:
    return [el.lo, el.hi] if exact else [float(el.lo), float(el.hi)]


@dataclass(frozen=True)
class Run:
    """A run that reaches the goal: flat signal values per step (exact or float)."""

    steps: tuple[dict, ...]
    hit: int                  # 1-based step of the hit

    def to_json(self) -> list:
        return [{k: _show(v) for k, v in s.items()} for s in self.steps]


def _show(v):
    """A signal value for a report: exact text, shortened where it is huge."""
    if not isinstance(v, Fraction):
        return v
    if max(v.numerator.bit_length(), v.denominator.bit_length()) > 3000:
        try:
            return f"~{float(v)!r}"
        except OverflowError:
            return "huge"
    return str(v)


@dataclass(frozen=True)
class SearchResult:
    hit: Run | None = None                 # a counterexample / witness
    model_error: tuple[str, Run] | None = None   # a reachable division by zero, sqrt(<0), ...
    runs: int = 0
    steps: int = 0


def _draw(plan_vals: list, lo, hi, rng: random.Random, exact: bool, boundary: float):
    if rng.random() < boundary:
        return plan_vals[rng.randrange(len(plan_vals))]
    if exact:
        if lo == hi:
            return lo
        return lo + (hi - lo) * Fraction(rng.randrange(0, 10 ** 6 + 1), 10 ** 6)
    return rng.uniform(float(lo), float(hi))


def _env_ok(r) -> bool:
    return not any(v.startswith(("signal", "assumption")) for v in r.violations)


#: float64's exp overflows above this argument (libm gives inf): a model error (issue 11)
EXP_OVERFLOW = 709.782712893384


class _SearchExactOps(ExactOps):
    """The exact meaning, except that ``exp`` of an argument where float64 overflows is a
    model error (as the sanity checks report it) instead of a rational with billions of
    digits: ``Fraction(2) ** 10**12`` would stall the search for hours."""

    @classmethod
    def fn(cls, name: str, x):
        if name == "exp" and x > EXP_OVERFLOW:
            raise ValueError(f"exp overflows float64 (argument {_short_float(x)})")
        return super().fn(name, x)


def _short_float(x) -> str:
    """``x`` as a short decimal; a rational beyond float64 (``1 / 1e-400``) as a bound."""
    try:
        return f"{float(x):g}"
    except OverflowError:
        return "> 1.8e308" if x > 0 else "< -1.8e308"


def _search_interpreter(model: Model, exact: bool) -> Interpreter:
    it = Interpreter(model, exact=exact)
    if exact:
        it.ops = it._eval.ops = _SearchExactOps
    return it


def _env_ok_now(it: Interpreter) -> bool:
    """After a step raised: were this step's signals a legal input (ranges, ``assume``)?

    The interpreter has already set this step's signals when it raises; an input
    that breaks ``assume`` is not a reachable step, so its error is not the model's.
    An assumption that is itself undefined there (it divides by zero) is the model's
    error (SPEC 3: a division whose divisor can be 0 in a reachable step), so that
    input counts as reaching it.
    """
    try:
        return not it._check_environment(it._signals_now)
    except MODEL_ERRORS:
        return True


def _goal(it: Interpreter, body, kind: str) -> bool:
    v = bool(it.evaluate(body))
    return (not v) if kind == "A[]" else v


def search(model: Model, body, kind: str, depth: int, runs: int, seed: int = 0, exact: bool = True,
           plan: dict | None = None, max_steps: int | None = None) -> SearchResult:
    """Random boundary-aimed runs of the reference semantics looking for the query's goal.

    Args:
        model: the checked model.
        body: the query body (checked expression); ``kind`` is ``"A[]"`` or ``"E<>"``.
        depth: the longest run [steps].
        runs: how many runs.
        exact: rationals (the reals' meaning) or float64.
        plan: boundary values per signal key (default :func:`input_plan`).
        max_steps: stop after this many steps in all.
    """
    rng = random.Random(seed)
    plan = plan or input_plan(model, [body], exact)
    els = model.signal_elements
    # every fourth run only at the range ends (and just inside): corners of the box,
    # where sums of bounds meet a constant (x + y > 0.3 at x = 0.1, y = 0.2)
    corners = {el.key: _corner_values(el, exact) for el in els}
    it = _search_interpreter(model, exact)
    total = 0
    n_runs = 0
    error = None            # the first model error met (that run ends there; the search goes on)
    for n in range(runs):
        n_runs += 1
        it.reset()
        mode = n % 4
        boundary = (1.0, 0.9, 0.6, 0.3)[mode]
        draw_plan = corners if mode == 0 else plan
        sticky = rng.random() < 0.3        # repeat the last inputs (long runs of the same values)
        steps: list[dict] = []
        last = None
        for k in range(1, depth + 1):
            if max_steps is not None and total >= max_steps:
                return SearchResult(None, error, n_runs, total)
            saved = it.state()
            ended = False
            for attempt in range(TRIES_PER_STEP):
                if sticky and last is not None and attempt == 0 and rng.random() < 0.7:
                    sig = dict(last)
                else:
                    sig = {el.key: _draw(draw_plan[el.key], el.lo, el.hi, rng, exact, boundary) for el in els}
                try:
                    r = it.step(sig)
                except MODEL_ERRORS as e:
                    if _env_ok_now(it):
                        error = error or (f"{type(e).__name__}: {e}", Run(tuple(steps + [sig]), k))
                        ended = True
                        break
                    it.set_state(saved)
                    continue
                total += 1
                if _env_ok(r):
                    break
                it.set_state(saved)
            else:
                break           # no input satisfying the assumptions found: end this run
            if ended:
                break
            steps.append(sig)
            last = sig
            try:
                hit = _goal(it, body, kind)
            except MODEL_ERRORS as e:   # the query itself is undefined here (e.g. divides by 0)
                error = error or (f"{type(e).__name__}: {e}", Run(tuple(steps), k))
                break
            if hit:
                if exact and not _confirmed(model, body, kind, steps):
                    break   # a hit of the 60-digit evaluation only: this run ends, the search goes on
                return SearchResult(Run(tuple(steps), k), error, n_runs, total)
    return SearchResult(None, error, n_runs, total)


def _confirmed(model: Model, body, kind: str, steps: list[dict]) -> bool:
    """Whether a run the 60-digit evaluation shows meeting the goal shows it over the reals
    too (:func:`movemo.verify.witness.replay`: every comparison decided by error bounds).
    ``exp(s0)`` at ``s0 = 1e-70`` is 1 at 60 digits, so ``assume s0 / s0 >= exp(s0)`` held
    for the search there, while over the reals no ``s0`` in ``(0, 1]`` meets it and the
    model has no run at all: fuzz seed 12000461's vacuous ``proved`` was counted unsound."""
    from movemo.verify import witness

    return witness.replay(model, body, kind, [dict(s) for s in steps]).ok


def random_runs(model: Model, n_runs: int, depth: int, seed: int = 0) -> list[list[dict]]:
    """Float64 signal sequences (flat keys) in range and satisfying ``assume``, boundary-aimed."""
    rng = random.Random(seed)
    plan = input_plan(model, (), exact=False)
    it = Interpreter(model)
    out = []
    for _ in range(n_runs):
        it.reset()
        seq = []
        for _ in range(depth):
            saved = it.state()
            for _ in range(TRIES_PER_STEP):
                sig = {el.key: _draw(plan[el.key], el.lo, el.hi, rng, False, 0.6) for el in model.signal_elements}
                try:
                    r = it.step(sig)
                except MODEL_ERRORS:
                    r = None
                if r is not None and _env_ok(r):
                    break
                it.set_state(saved)
            else:
                break
            seq.append(sig)
            if r is None:
                break
        if seq:
            out.append(seq)
    return out


# ---------------------------------------------------------------- traces from JSON
def check_trace_json(model: Model, prop, result_json: dict) -> list[str]:
    """Problems of a violated/reachable result's trace, read back from its JSON.

    The trace must fit the model, every step's signals must be in range and satisfy
    ``assume``, the recorded locations, variables, clocks and rewards must be what
    the exact reference semantics computes, and the last step must violate (``A[]``)
    or witness (``E<>``) the query and no earlier step may (traces are shortest).
    """
    from movemo.verify.results import Trace

    verdict = result_json["verdict"]
    want = {"A[]": "violated", "E<>": "reachable"}[prop.kind]
    if verdict != want:
        return [f"verdict {verdict} for a {prop.kind} query"]
    if "trace" not in result_json:
        return [f"{verdict} without a trace"]
    trace = Trace.from_json(json.loads(json.dumps(result_json["trace"])), model)
    loose = uses_transcendental(model)
    it = Interpreter(model, exact=True)
    problems: list[str] = []
    certified = None  # "exists" (SPEC 5): the last step is the certificate's midpoint run
    if trace.exists is not None:
        from movemo.trace import exact_signals
        from movemo.verify import ivt

        why, certified = ivt.certified_steps(model, prop.body, prop.kind,
                                             [exact_signals(s, model) for s in trace.steps], trace.exists)
        if why is not None:
            problems.append(f"the \"exists\" certificate is refused: {why}")
            certified = None
    for n, ts in enumerate(trace.steps, 1):
        last_certified = certified is not None and n == len(trace.steps)
        if certified is not None and last_certified:
            r = certified[-1]
        elif trace.exists is not None and n == len(trace.steps):
            break  # refused above
        else:
            try:
                r = it.step(ts.signal_dict())
            except MODEL_ERRORS as e:
                return problems + [f"step {n}: the reference semantics raises {type(e).__name__}: {e}"]
        env = [v for v in r.violations if v.startswith(("signal", "assumption"))]
        if env:
            problems.append(f"step {n}: {env}")
        if dict(ts.locations) != {a: l for a, l in r.locations.items() if a in dict(ts.locations)} or \
                len(ts.locations) != len(r.locations):
            problems.append(f"step {n}: locations {dict(ts.locations)} != {r.locations}")
        for part, got in (("variables", r.variables), ("clocks", r.clocks), ("rewards", r.rewards)):
            for name, v in ts.pairs(part):
                g = got.get(name)
                if isinstance(v, bool) or isinstance(g, bool):
                    same = bool(v) == bool(g)
                elif g is None:
                    same = False
                elif v is None:  # the trace's null: a value too large to write (movemo.trace.json_number)
                    same = json_number(Fraction(g)) is None
                elif loose or not exact_fits(Fraction(g)):  # (too long to write exactly: its integer part)
                    a, b = Fraction(v), Fraction(g)
                    same = abs(a - b) <= Fraction(1, 10 ** 9) * (1 + abs(b))
                else:
                    same = Fraction(v) == Fraction(g)
                if not same:
                    problems.append(f"step {n}: {part[:-1]} {name} recorded {v} but the semantics gives {g}")
        hit = True if last_certified else _goal(it, prop.body, prop.kind)
        if n < len(trace.steps) and hit and not loose:
            problems.append(f"step {n}: the goal already holds before the last step (not shortest)")
        if n == len(trace.steps) and not hit:
            what = "violate" if prop.kind == "A[]" else "witness"
            problems.append(f"the last step (k={n}) does not {what} the query")
    return problems


# ---------------------------------------------------------------- monitor
def _bits(x) -> int:
    import numpy as np

    return int(np.float64(x).view(np.int64))


def monitor_mismatches(model: Model, runs: list[list[dict]], paths: Iterable[str]) -> list[str]:
    """Steps each monitor path and the float64 reference on ``runs``; bit-level differences.

    A run stops at a step where the reference raises (a division by zero in the model):
    what the monitor does there is not the float64 meaning's business.
    """
    import numpy as np

    from movemo.monitor import NonFiniteReward, compile_model

    keys = [e.key for e in model.signal_elements]
    out = []
    for path in paths:
        mon = compile_model(model, n_envs=1, path=path, policy="warn", stats=False)
        if mon.path != path:
            out.append(f"path {path}: compile_model ran {mon.path} instead")
            continue
        for n, seq in enumerate(runs):
            mon.reset([0])
            ref = Interpreter(model)
            for k, sig in enumerate(seq, 1):
                try:
                    res = ref.step(sig)
                except MODEL_ERRORS:
                    break
                where = f"path {path} run {n} step {k}"
                try:
                    with np.errstate(all="ignore"):
                        total = mon.step(np.array([[float(sig[key]) for key in keys]]))
                except NonFiniteReward as e:
                    # the monitor refuses a NaN / infinite combined reward (documented);
                    # right only when the float64 reference computes one too
                    if math.isfinite(res.rewards["reward"]):
                        out.append(f"{where}: the monitor raises {e}, the reference gives {res.rewards['reward']!r}")
                    break
                state = mon.get_state()
                for a in model.automata:
                    got = a.location_names[int(mon.locations[a.name][0])]
                    if got != res.locations[a.name]:
                        out.append(f"{where}: location {a.name} {got} != {res.locations[a.name]}")
                    if _bits(mon.rewards[a.name][0]) != _bits(res.rewards[a.name]):
                        out.append(f"{where}: reward {a.name} {mon.rewards[a.name][0]!r} != {res.rewards[a.name]!r}")
                if _bits(total[0]) != _bits(res.rewards["reward"]):
                    out.append(f"{where}: reward {total[0]!r} != {res.rewards['reward']!r}")
                for v in model.variables:
                    got = state[f"var:{v.name}"][0]
                    same = (bool(got) == res.variables[v.name]) if v.type == "bool" else \
                        _bits(got) == _bits(res.variables[v.name])
                    if not same:
                        out.append(f"{where}: variable {v.name} {got!r} != {res.variables[v.name]!r}")
                for c in model.clocks:
                    if _bits(state[f"clock:{c}"][0]) != _bits(res.clocks[c]):
                        out.append(f"{where}: clock {c} {state[f'clock:{c}'][0]!r} != {res.clocks[c]!r}")
                if out:
                    return out + [f"signals of {where}: {seq[:k]}"]
        if path in ("vector", "c") and runs:
            out += _batched_mismatches(model, runs, path)
            if out:
                return out
    return out


BATCH_ENVS = 5  # the C kernel steps 4 environments per chunk and the rest one by one: both run


def _batched_mismatches(model: Model, runs: list[list[dict]], path: str) -> list[str]:
    """All runs at once, one per environment of a monitor of at least :data:`BATCH_ENVS`
    environments (runs repeated to fill it), against the float64 reference of each: the
    batched kernels (the C kernel's 4-environment chunks, numpy's arrays) meet what
    ``n_envs=1`` never does. Up to the first step at which a run ends or the reference
    raises on one of them (the monitor steps every environment together)."""
    import numpy as np

    from movemo.monitor import NonFiniteReward, compile_model

    keys = [e.key for e in model.signal_elements]
    n = max(BATCH_ENVS, len(runs))
    seqs = [runs[i % len(runs)] for i in range(n)]
    mon = compile_model(model, n_envs=n, path=path, policy="warn", stats=False)
    refs = [Interpreter(model) for _ in range(n)]
    for k in range(min(len(seq) for seq in seqs)):
        try:
            res = [ref.step(seq[k]) for ref, seq in zip(refs, seqs)]
        except MODEL_ERRORS:
            break
        try:
            with np.errstate(all="ignore"):
                total = mon.step(np.array([[float(seq[k][key]) for key in keys] for seq in seqs]))
        except NonFiniteReward:
            break  # judged env by env above
        out = []
        for i, r in enumerate(res):
            where = f"path {path} batched ({n} envs) env {i} step {k + 1}"
            for a in model.automata:
                got = a.location_names[int(mon.locations[a.name][i])]
                if got != r.locations[a.name]:
                    out.append(f"{where}: location {a.name} {got} != {r.locations[a.name]}")
                if _bits(mon.rewards[a.name][i]) != _bits(r.rewards[a.name]):
                    out.append(f"{where}: reward {a.name} {mon.rewards[a.name][i]!r} != {r.rewards[a.name]!r}")
            if _bits(total[i]) != _bits(r.rewards["reward"]):
                out.append(f"{where}: reward {total[i]!r} != {r.rewards['reward']!r}")
        if out:
            return out + [f"signals of env {i}: {seqs[i][:k + 1]}" for i in range(n)][:2]
    return []


# ---------------------------------------------------------------- UPPAAL
def uppaal_mismatches(model: Model, props, runs: list[list[dict]]) -> tuple[str, list[str]]:
    """Export to UPPAAL and import back; ``("unsupported", [why])`` where export refuses.

    Returns ``("ok" | "mismatch" | "unsupported" | "import-error", details)``.
    """
    from movemo.errors import MovemoError
    from movemo.uppaal.exporter import ExportError, export_model
    from movemo.uppaal.importer import imports_uppaal

    try:   # queries UPPAAL has no form for are left out (they would refuse the whole model)
        from movemo.uppaal.exporter import EXPORTED_KINDS

        props = tuple(p for p in props if p.kind in EXPORTED_KINDS)
    except ImportError:
        props = tuple(p for p in props if p.kind in ("A[]", "E<>"))
    try:
        res = export_model(model, props)
    except ExportError as e:
        return "unsupported", [str(e)]
    try:
        back = imports_uppaal(res.xml, f"{model.name}.xml").model
    except MovemoError as e:
        return "import-error", [str(e)]
    # UPPAAL's reserved words come back renamed (`A` -> `A_`, docs/uppaal.md): map them back
    renamed = {n + "_": n for n in (*(d.name for d in model.signals), *(v.name for v in model.variables),
                                    *(a.name for a in model.automata))}
    renamed.update({c + "_": c for c in model.clocks})

    def named(d: dict) -> dict:
        return {renamed.get(k, k) if renamed.get(k, k) not in d else k: v for k, v in d.items()}

    sig_back = {renamed.get(s.name, s.name): s.name for s in back.signals}
    out = []
    for n, seq in enumerate(runs):
        a, b = Interpreter(model), Interpreter(back)
        for k, sig in enumerate(seq, 1):
            try:
                ra = a.step(sig)
            except MODEL_ERRORS:
                break
            sig_b = {}
            for key, v in sig.items():
                base = key.split("[")[0]
                sig_b[sig_back.get(base, base) + key[len(base):]] = v
            try:
                rb = b.step(sig_b)
            except MODEL_ERRORS as e:
                out.append(f"run {n} step {k}: the import raises {type(e).__name__}: {e}")
                break
            rb = dataclasses.replace(rb, locations=named(rb.locations), rewards=named(rb.rewards),
                                     variables=named(rb.variables), clocks=named(rb.clocks))
            where = f"run {n} step {k}"
            if ra.locations != rb.locations:
                out.append(f"{where}: locations {ra.locations} != {rb.locations}")
            for name, v in ra.rewards.items():
                if _bits(v) != _bits(rb.rewards.get(name, math.nan)):
                    out.append(f"{where}: reward {name} {v!r} != {rb.rewards.get(name)!r}")
            for name, v in ra.variables.items():
                w = rb.variables.get(name)
                if (v != w) if isinstance(v, bool) else (w is None or _bits(v) != _bits(w)):
                    out.append(f"{where}: variable {name} {v!r} != {w!r}")
            for name, v in ra.clocks.items():
                w = rb.clocks.get(name)
                if w is None or _bits(v) != _bits(w):
                    out.append(f"{where}: clock {name} {v!r} != {w!r}")
            if out:
                return "mismatch", out + [f"signals: {seq[:k]}"]
    return "ok", []


# ---------------------------------------------------------------- movemo replay
def replay_problems(model: Model, trace_json: dict, out_dir: str | None = None, sim: bool = False) -> list[str]:
    """What :mod:`movemo.replay` gets wrong on a verifier trace.

    The replay must show the hit over the reals (the verifier replayed it exactly);
    the monitor must agree with the float64 semantics; with ``out_dir`` the files of
    ``movemo replay`` (plot always, replay.json) must be written.
    """
    from movemo.replay import as_trace_doc, replay_to_dir, replay_trace

    doc = as_trace_doc(json.loads(json.dumps(trace_json)), model)
    out = []
    res = replay_trace(doc, model)
    if res.exact_hit is None:
        out.append(f"replay_trace: no hit over the reals ({res.status}: {res.message})")
    bad = [d for d in res.disagreements if "monitor vs float64" in d]
    if bad:
        out.append(f"replay_trace: {bad[:3]}")
    if out_dir is not None:
        rep = replay_to_dir(doc, model, out_dir, sim=sim, render=sim)
        for f in ("plot", "json"):
            if f not in rep.files:
                out.append(f"replay_to_dir(sim={sim}) wrote no {f}")
    return out


# ---------------------------------------------------------------- the sanity checks' claims
def sanity_claims(model: Model, findings) -> list[tuple[str, Any]]:
    """What the sanity checks claim for every reachable step, as boolean expressions.

    - a variable range with no finding about it is proved (SPEC: a claim the verifier
      proves); the same for a location invariant;
    - every reward range finding (``info``) is a proved bound ``[lo, hi]`` (widened by
      1e-9 relative: the finding carries float64 ends).
    """
    from movemo.lang.expr import BOOL, REAL, At, AutoReward, Binary, Num, TotalReward, Var, implies

    texts = " ".join(getattr(f, "message", "") for f in findings)
    out = []
    # the structure part (variable ranges, invariants) was cut off by its time limit: it
    # claimed nothing, so no silence of it is a claim (seed 4000172: an invariant violated
    # at step 1 was counted as an unsound proof)
    structure_ran = "sanity checks (structure) did not finish" not in texts

    def both(a, b):
        return Binary("&&", a, b, ty=BOOL)

    for v in model.variables if structure_ran else ():
        if v.range is not None and f"variable {v.name} " not in texts:
            x = Var(v.name, ty=v.type)
            out.append((f"variable {v.name} in [{v.range[0]}, {v.range[1]}] (no sanity finding)",
                        both(Binary(">=", x, Num(v.range[0], ty=REAL), ty=BOOL),
                             Binary("<=", x, Num(v.range[1], ty=REAL), ty=BOOL))))
    for a in model.automata if structure_ran else ():
        for loc in a.locations:
            if loc.invariant is not None and f"invariant of {a.name}.{loc.name}" not in texts:
                out.append((f"invariant of {a.name}.{loc.name} (no sanity finding)",
                            implies(At(a.name, loc.name, ty=BOOL), loc.invariant)))
    names = {a.name for a in model.automata}
    for f in findings:
        if getattr(f, "kind", "") != "reward-range":
            continue
        data = dict(getattr(f, "data", ()) or ())
        name, rng = data.get("automaton"), data.get("range")
        if not rng or None in rng or (name not in names and name != "reward"):
            continue
        r = TotalReward(ty=REAL) if name == "reward" else AutoReward(name, ty=REAL)
        lo, hi = (Fraction(x) for x in rng)
        lo -= abs(lo) * Fraction(1, 10 ** 9) + Fraction(1, 10 ** 12)
        hi += abs(hi) * Fraction(1, 10 ** 9) + Fraction(1, 10 ** 12)
        out.append((f"reward range of {name}: [{rng[0]:g}, {rng[1]:g}]",
                    both(Binary(">=", r, Num(lo, ty=REAL), ty=BOOL), Binary("<=", r, Num(hi, ty=REAL), ty=BOOL))))
    return out


def refute_claims(model: Model, claims: list, depth: int, runs: int, seed: int = 0,
                  max_steps: int | None = None) -> tuple[str, Run] | None:
    """The first claim a boundary-aimed exact run breaks, with the run (None: none found)."""
    from functools import reduce

    from movemo.lang.expr import BOOL, Binary

    if not claims:
        return None
    body = reduce(lambda a, b: Binary("&&", a, b, ty=BOOL), [c for _, c in claims])
    res = search(model, body, "A[]", depth, runs, seed=seed, max_steps=max_steps,
                 plan=input_plan(model, [c for _, c in claims], exact=True))
    if res.hit is None:
        return None
    it = _search_interpreter(model, True)
    for sig in res.hit.steps:
        it.step(sig)
    for label, c in claims:
        if not bool(it.evaluate(c)):
            return label, res.hit
    return "one of the claims", res.hit


def check_error_trace(model: Model, trace_json: dict, body=None) -> list[str]:
    """Problems of a model-error trace (SPEC 6: a reachable division by zero comes with the
    run that reaches it): every step but the last is a legal step of the exact semantics,
    and the last one raises (division by zero, sqrt of a negative number), or, for an
    error in the query ``body`` itself, every step is legal and ``body`` raises on the
    last post-state."""
    from movemo.verify.results import Trace

    trace = Trace.from_json(json.loads(json.dumps(trace_json)), model)
    it = _search_interpreter(model, True)  # an exp that overflows float64 raises, in an assume too
    for n, ts in enumerate(trace.steps, 1):
        try:
            r = it.step(ts.signal_dict())
        except MODEL_ERRORS:
            if n < len(trace.steps):
                return [f"step {n} of {len(trace.steps)} already raises"]
            return [] if _env_ok_now(it) else [f"step {n}: the signals break the ranges or `assume`"]
        if not _env_ok(r):
            return [f"step {n}: {[v for v in r.violations if v.startswith(('signal', 'assumption'))]}"]
    if body is not None and trace.steps:
        try:
            it.evaluate(body)
        except MODEL_ERRORS:
            return []   # the query is undefined there (its own division, sqrt, ...)
    if _float64_error(model, trace):
        return []   # undefined in float64 only (e.g. sin(x) ** -2 where float64's sin(x) ** 2 is 0)
    return [(f"the last step (k={len(trace.steps)}) does not raise: the model is defined there, over the reals "
             "and in float64")]


def _float64_error(model: Model, trace) -> bool:
    """The float64 semantics raises at the trace's last step, or gives a non-finite value there."""
    it = Interpreter(model)
    r = None
    for n, ts in enumerate(trace.steps, 1):
        sig = {k: ([float(x) for x in v] if isinstance(v, list) else float(v)) for k, v in ts.signal_dict().items()}
        try:
            r = it.step(sig)
        except MODEL_ERRORS:
            return n == len(trace.steps)
    if r is None:
        return False
    values = [v for d in (r.rewards, r.variables, r.clocks) for v in d.values() if not isinstance(v, bool)]
    return any(not math.isfinite(v) for v in values)


def bound_claim(prop, value: Fraction, attained: bool):
    """``A[] φ => e <= v`` (``<`` when not attained) for ``sup{φ}: e``; ``>=`` / ``>`` for inf."""
    from movemo.lang.expr import BOOL, REAL, Binary, Num, implies

    op = {("sup", True): "<=", ("sup", False): "<", ("inf", True): ">=", ("inf", False): ">"}[prop.kind, attained]
    return implies(prop.body, Binary(op, prop.target, Num(value, ty=REAL), ty=BOOL))


def check_bound_trace(model: Model, prop, value: Fraction, trace_json: dict) -> list[str]:
    """An attained ``sup``/``inf`` comes with a trace: legal steps, and at its last step φ
    holds and ``e`` equals the value (within 1e-12 relative where cos, sin, ... are used)."""
    certified = _certified_reach(model, prop, trace_json, ">=" if prop.kind == "sup" else "<=", value)
    if certified is not None:
        return certified
    problems, got = _bound_trace_end(model, prop, trace_json)
    if problems:
        return problems
    close = abs(got - value) <= abs(value) * TRANSCENDENTAL_SLACK if uses_transcendental(model) else got == value
    return [] if close else [f"the last step has {float(got)!r}, the value is {float(value)!r}"]


#: relative slack of a traced value where cos, sin, ... are used (evaluated to 60 digits, not exactly)
TRANSCENDENTAL_SLACK = Fraction(1, 10 ** 12)
#: a bracket is an answer when it is this narrow (relative), or one float64 ulp of its proved end
BRACKET_REL = Fraction(1, 10 ** 9)


def bracket_problems(prop, lo: Fraction, hi: Fraction) -> list[str]:
    """A ``sup``/``inf`` bracket ``[lo, hi]`` is an answer only when it is ordered and
    narrow: at most :data:`BRACKET_REL` relative, or one ulp of the proved end (``hi``
    for sup, ``lo`` for inf) where that is wider."""
    if lo > hi:
        return [f"bracket [{float(lo)!r}, {float(hi)!r}] has lo > hi"]
    end = hi if prop.kind == "sup" else lo
    width = max(max(abs(lo), abs(hi)) * BRACKET_REL, Fraction(math.ulp(float(end))))
    if hi - lo > width:
        return [f"bracket [{float(lo)!r}, {float(hi)!r}] is wider than {float(width):.3g}: not an answer"]
    return []


def check_bracket_trace(model: Model, prop, lo: Fraction, hi: Fraction, trace_json: dict) -> list[str]:
    """A bracket's trace: legal steps, φ at its last step, and ``e`` there reaching the
    bracket's other end (``>= lo`` for sup, ``<= hi`` for inf; 1e-12 relative slack
    where cos, sin, ... are used): the value lies in the bracket because a run reaches it."""
    end = lo if prop.kind == "sup" else hi
    certified = _certified_reach(model, prop, trace_json, ">=" if prop.kind == "sup" else "<=", end)
    if certified is not None:
        return certified
    problems, got = _bound_trace_end(model, prop, trace_json)
    if problems:
        return problems
    slack = abs(end) * TRANSCENDENTAL_SLACK if uses_transcendental(model) else Fraction(0)
    reached = got >= end - slack if prop.kind == "sup" else got <= end + slack
    side = ">=" if prop.kind == "sup" else "<="
    return [] if reached else [f"the last step has {float(got)!r}, the bracket needs {side} {float(end)!r}"]


#: repetitions of an unbounded bound's input run past its trace (the claim is "for ever")
PUMP_CHECK_STEPS = 1000


def check_unbounded_trace(model: Model, prop, trace_json: dict, pump_json: dict,
                          steps: int = PUMP_CHECK_STEPS) -> list[str]:
    """``sup = +inf`` (``inf = -inf``): the trace replays exactly, its steps from
    ``from_step`` have the certificate's input, and repeating that input ``steps`` more
    times every step is legal, takes the certificate's edges, has φ true and ``e`` on
    the certificate's line: ``e >= floor + rise * j`` at the ``j``-th repetition (sup;
    ``-e`` for inf). The verifier's proof says "for every j"; this replays a finite
    stretch of it with the reference semantics only."""
    from movemo.lang.expr import to_text
    from movemo.verify.results import Trace

    sign = 1 if prop.kind == "sup" else -1
    start = int(pump_json["from_step"])
    u = {k: Fraction(v) for k, v in pump_json["input_exact"].items()}
    rise, floor = Fraction(pump_json["rise_exact"]), Fraction(pump_json["floor_exact"])
    edges = {a: (None if e is None else int(e)) for a, e in pump_json["edges"].items()}
    if rise <= 0:
        return [f"the rise {float(rise)!r} is not positive"]
    trace = Trace.from_json(json.loads(json.dumps(trace_json)), model)
    if not 1 <= start <= len(trace.steps):
        return [f"from_step {start} is outside the trace ({len(trace.steps)} steps)"]
    it = _search_interpreter(model, True)
    for n in range(1, len(trace.steps) + steps + 1):
        sv = trace.steps[n - 1].signal_dict() if n <= len(trace.steps) else u
        try:
            r = it.step(sv)
            if n < start:
                continue
            if it.normalize_signals(sv) != it.normalize_signals(u):
                return [f"step {n}: the input is not the repeated one"]
            if not _env_ok(r):
                return [f"step {n}: {[v for v in r.violations if v.startswith(('signal', 'assumption'))]}"]
            if {a: r.fired.get(a) for a in edges} != edges:
                return [f"step {n}: edges {dict(r.fired)}, the certificate says {edges}"]
            if not bool(it.evaluate(prop.body)):
                return [f"step {n}: the condition does not hold"]
            v = it.evaluate(prop.target)
        except MODEL_ERRORS as exc:
            return [f"step {n}: the reference semantics raises {type(exc).__name__}: {exc}"]
        # (an irrational value, through cos, sqrt, ...: compared by its 60-digit float)
        e = (Fraction(v) if isinstance(v, (int, Fraction)) else Fraction(float(v))) * sign
        if e < floor + rise * (n - start):
            line = float((floor + rise * (n - start)) * sign)
            return [f"step {n}: {to_text(prop.target)} = {float(e * sign)!r}, off the certificate's line {line!r}"]
    return []


def _certified_reach(model: Model, prop, trace_json: dict, op: str, value: Fraction) -> list[str] | None:
    """None where the trace has no ``"exists"`` (SPEC 5); else the problems of its
    certificate for ``φ && e op value`` at its last step: a value reached only at an
    irrational point (``inf`` 0 where ``5 != s0 ** 4 * 3.1`` keeps the reward 0 at
    ``s0 = (5 / 3.1) ** (1/4)`` only: fuzz seed 11000010) is reached somewhere in the
    certificate's interval, not at the midpoint the trace records."""
    from movemo.lang.expr import BOOL, REAL, Binary, Num
    from movemo.trace import exact_signals
    from movemo.verify import ivt
    from movemo.verify.results import Trace

    trace = Trace.from_json(json.loads(json.dumps(trace_json)), model)
    if trace.exists is None:
        return None
    body = Binary("&&", prop.body, Binary(op, prop.target, Num(value, ty=REAL), ty=BOOL), ty=BOOL)
    why = ivt.check(model, body, "E<>", [exact_signals(s, model) for s in trace.steps], trace.exists)
    if why is None:
        return []
    return [f"the \"exists\" certificate is refused for {prop.kind} {op} {float(value)!r}: {why}"]


def _bound_trace_end(model: Model, prop, trace_json: dict) -> tuple[list[str], Fraction]:
    """Replay a ``sup``/``inf`` trace exactly: the problems (an illegal step, φ false at
    the end) and ``e``'s exact value at its last step."""
    from movemo.verify.results import Trace

    trace = Trace.from_json(json.loads(json.dumps(trace_json)), model)
    it = _search_interpreter(model, True)  # an exp that overflows float64 raises, in an assume too
    for n, ts in enumerate(trace.steps, 1):
        try:
            r = it.step(ts.signal_dict())
        except MODEL_ERRORS as e:
            return [f"step {n}: the reference semantics raises {type(e).__name__}: {e}"], Fraction(0)
        if not _env_ok(r):
            return [f"step {n}: {[v for v in r.violations if v.startswith(('signal', 'assumption'))]}"], Fraction(0)
    if not bool(it.evaluate(prop.body)):
        return ["the condition does not hold at the last step"], Fraction(0)
    return [], Fraction(it.evaluate(prop.target))


def _influence(model: Model, exprs) -> tuple[set, set, set, set]:
    """What can influence ``exprs`` over a run: automata (their locations), variables,
    clocks and prev(.) keys.

    A fixpoint of "reads" (the harness' own closure, written from SPEC 3, not the
    verifier's): an expression reads variables, clocks, locations and rewards; a
    variable or clock is decided by the location and the guards of each automaton that
    assigns it, and by the expressions assigned to it; a location by its automaton's
    guards; a reward by the location rewards. The assumptions are read at every step.
    (What this leaves out may still stop a later round with a model error: the replay
    of :func:`check_lasso_json` runs extra rounds for that.)"""
    from movemo.lang.expr import At, AutoReward, Clock, Signal, TotalReward, Var

    autos: set[str] = set()
    vs: set[str] = set()
    cs: set[str] = set()
    ps: set[str] = set()
    todo = list(exprs) + list(model.assumptions)
    assigned: dict = {}
    for a in model.automata:
        for e in a.edges:
            for u in e.updates:
                assigned.setdefault(u.target, []).append((a.name, u.expr))
    while todo:
        ex = todo.pop()
        for n in iter_nodes(ex):
            new_autos = set()
            if isinstance(n, (Var, Clock)) and n.name not in (vs if isinstance(n, Var) else cs):
                (vs if isinstance(n, Var) else cs).add(n.name)
                for name, e in assigned.get(n.name, ()):
                    new_autos.add(name)
                    todo.append(e)
            elif isinstance(n, (At, AutoReward)):
                new_autos.add(n.automaton)
            elif isinstance(n, TotalReward):
                todo.append(model.reward)
                new_autos |= {name for name, _w in model.weights}
            elif isinstance(n, Signal) and n.prev:  # prev(x) of the checked tree
                ps.add(n.key)
            for name in new_autos - autos:
                autos.add(name)
                a = model.automaton(name)
                todo += [l.reward for l in a.locations] + [e.guard for e in a.edges]
    return autos, vs, cs, ps


#: rounds of the loop the lasso oracle runs beyond the trace
LASSO_ROUNDS = 3


def check_lasso_json(model: Model, prop, result_json: dict) -> list[str]:
    """A lasso of ``A<>`` / ``E[]`` / ``-->`` (SPEC 4): legal steps, the loop closes (the
    state after the last step equals the state before ``loop_start``: locations, and the
    variables and previous signals anything reads; clocks too, or else the extra rounds
    must show the same), and the formulas show what the verdict claims on the infinite
    run. The loop is also run :data:`LASSO_ROUNDS` more times: every round must be legal,
    defined (no model error), end in the same state and show the same formulas."""
    from movemo.verify.results import Trace

    tj = json.loads(json.dumps(result_json["trace"]))
    k = tj.get("loop_start")
    if not isinstance(k, int):
        return ["a lasso verdict without loop_start"]
    trace = Trace.from_json(tj, model)
    n = len(trace.steps)
    if not 1 <= k <= n:
        return [f"loop_start {k} outside 1..{n}"]
    autos, vs, cs, ps = _influence(model, [prop.body] + ([prop.target] if prop.target is not None else []))
    it = Interpreter(model, exact=True)

    def state(sig):
        return (tuple(sorted((a, l) for a, l in it.locations.items() if a in autos)),
                tuple(sorted((v, it.variables[v]) for v in vs)), tuple(sorted((c, it.clocks[c]) for c in cs)),
                tuple(sorted((p, (sig or {}).get(p)) for p in ps)))

    inputs = [ts.signal_dict() for ts in trace.steps]
    states, phi, psi = [state(None)], [], []
    for i, sv in enumerate(inputs + inputs[k - 1:] * LASSO_ROUNDS, 1):
        try:
            r = it.step(sv)
        except MODEL_ERRORS as e:
            where = f"step {i}" if i <= n else f"round {(i - n - 1) // (n - k + 1) + 2} of the loop (step {i})"
            return [f"{where}: the reference semantics raises {type(e).__name__}: {e}"]
        if not _env_ok(r):
            return [f"step {i}: {[v for v in r.violations if v.startswith(('signal', 'assumption'))]}"]
        states.append(state(r.signals))
        phi.append(bool(it.evaluate(prop.body)))
        psi.append(bool(it.evaluate(prop.target)) if prop.kind == "-->" else None)
    after_n, before_k = states[n], states[k - 1]
    if k == 1 and ps:   # before step 1 prev(.) means the signals of step 1 itself
        before_k = before_k[:3] + (tuple(sorted((p, trace.steps[0].signal_dict().get(p.split("[")[0])
                                                 if "[" not in p else None) for p in ps)),)
    length = n - k + 1
    rounds_same = all(states[n + j * length][:2] == after_n[:2] and states[n + j * length][3] == after_n[3]
                      and phi[n + (j - 1) * length:n + j * length] == phi[k - 1:n]
                      and psi[n + (j - 1) * length:n + j * length] == psi[k - 1:n]
                      for j in range(1, LASSO_ROUNDS + 1))
    clocks_ok = after_n[2] == before_k[2] or rounds_same
    if after_n[:2] != before_k[:2] or not clocks_ok or (ps and k > 1 and after_n[3] != before_k[3]):
        return [f"the loop does not close: state after step {n} != state after step {k - 1}"]
    if not rounds_same:
        return ["the loop closes but a further round differs"]
    phi, psi = phi[:n], psi[:n]
    if prop.kind == "A<>" and any(phi):
        return [f"φ holds at step {phi.index(True) + 1} of the lasso (A<> violated needs it never)"]
    if prop.kind == "E[]" and not all(phi):
        return [f"φ fails at step {phi.index(False) + 1} of the lasso (E[] needs it always)"]
    if prop.kind == "-->":
        bad = [i for i in range(1, n + 1) if phi[i - 1] and not any(psi[j - 1] for j in range(min(i, k), n + 1))]
        if not bad:
            return ["no step of the lasso has φ without ψ then or later"]
    return []
