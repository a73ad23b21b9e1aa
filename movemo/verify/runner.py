"""Run queries in worker processes that are killed on timeout (Z3's timeouts are soft).

Layout of one ``verify`` run:

1. a forked child derives the lemmas (Houdini, :mod:`movemo.verify.invariants`; an
   answer of an earlier run on the same model is taken from :mod:`movemo.verify.lemma_cache`
   once it proves jointly inductive again); meanwhile the parent translates every
   lemma candidate to Z3 once, on canonical states, so that the workers forked next
   inherit the terms (each encoder then gets its lemma facts by one ``z3.substitute``);
2. ``jobs`` forked workers (forked after z3 is imported, so a worker starts in
   milliseconds) take queries (and the sanity checks) one at a time from the parent;
   a query that runs past ``timeout`` gets its worker killed and answers ``unknown
   (timeout)``; the worker is replaced for the rest. Cheap queries therefore share a
   process; every query is still isolated from a stuck one.
3. Order: the sanity checks first (the reward ranges are the longest task), then the
   ``E<>`` queries and larger cones; a free worker prefers a query whose cone it has
   already encoded (the per-process encodings of :mod:`movemo.verify.engines` are
   shared by the queries of one cone), so each cone is encoded about once. Under a
   ``deadline`` the queries start in file order (which ones get answered stays as
   documented). Under a deadline the sanity checks never take more than half the
   workers (with one worker they come after the queries), so a tight deadline still
   answers queries; without one they start on as many workers as they are (three), which
   takes them off the end of the run (the reward ranges are the longest task).
4. A ``deadline`` holds end to end: the lemma derivation (candidates, the shared
   terms, Houdini) gets at most :data:`LEMMA_SHARE` of it, then the workers the rest.
5. With ``phases`` (a dict), :func:`verify_properties` records where the wall time
   went, in seconds (measured on the parent's clock, and each task's own time in its
   worker): a few ``time.perf_counter()`` calls, nothing when not asked for.
6. No child outlives the parent, however the parent ends (SIGKILL included): see
   :func:`_die_with_parent`. Every worker is killed before :func:`run_tasks` returns
   or raises (Ctrl-C, SIGTERM through :func:`movemo.cli.main`).
"""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import multiprocessing as mp
import os
import signal
import sys
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable
from multiprocessing.connection import wait
from typing import Any

from movemo.lang.model import Model
from movemo.lang.properties import Property
from movemo.verify import engines
from movemo.verify.cone import cone_of
from movemo.verify.engines import Budget, Lemmas, check_property
from movemo.verify.invariants import prepare_lemma_terms
from movemo.verify.results import InternalError, QueryResult, Verdict, VerifyOptions

__all__ = ["verify_properties", "verify_property", "derive_lemmas", "run_tasks", "Interrupted"]

GRACE = 0.5  # [s] beyond the query's own budget before the worker is killed
LEMMA_SHARE = 0.5  # of a --deadline, at most spent deriving lemmas before the queries start
LEMMA_SECONDS = 10.0  # [s] Houdini's limit (at most --timeout) ...
LEMMA_SECONDS_PER_AUTOMATON = 0.3  # [s] ... raised for large models: Houdini on the whole model took 4.6 s at
#                                    48 automata and 11 s at 96 on a quiet machine here, 21 s to over 30 s at 96
#                                    under a load of 6 to 9 on 2 cores; part by part (invariants.lemma_groups)
#                                    2.6 s at 48 and 6 to 14 s at 96 under a load of 5 to 7; without lemmas
#                                    most proofs of big models fail


PR_SET_PDEATHSIG = 1  # <linux/prctl.h>
WATCH_PERIOD = 0.5  # [s] how often a child without PR_SET_PDEATHSIG looks for its parent


def _die_with_parent(parent_pid: int, inherited=()) -> None:
    """Called first in every forked child: it must not outlive the verifier.

    A child killed with its parent is the only guarantee that holds when the parent
    is killed with SIGKILL (no ``finally`` runs then): on Linux the kernel sends the
    child SIGKILL when the parent dies (``PR_SET_PDEATHSIG``); elsewhere a thread
    watches the parent's pid. The ends of other pipes the child inherited by fork are
    closed, so that a worker never keeps another worker's pipe open. SIGINT (Ctrl-C
    reaches the whole process group) is left to the parent, which kills its children.
    """
    for c in inherited:
        c.close()
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
    except ValueError:  # not the main thread: nothing to change
        pass
    if not _pdeathsig():
        threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True).start()
    if os.getppid() != parent_pid:  # the parent died before the child got here
        os._exit(1)


def _pdeathsig() -> bool:
    """Ask Linux to SIGKILL this process when its parent dies; False where unsupported."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _watch_parent(parent_pid: int, period: float = WATCH_PERIOD) -> None:
    """The fallback of :func:`_pdeathsig`: exit once the parent is gone (we are reparented)."""
    while os.getppid() == parent_pid:
        time.sleep(period)
    os._exit(1)


def _lemma_child(conn, model: Model, timeout: float, seed: int, parent_pid: int, inherited,
                 float64: bool = False) -> None:
    _die_with_parent(parent_pid, inherited)
    try:
        conn.send(("ok", _houdini_cached(model, timeout, seed, float64)))
    except BaseException:  # noqa: BLE001 - reported to the parent
        conn.send(("error", traceback.format_exc()))


def _houdini_cached(model: Model, timeout: float, seed: int, float64: bool) -> tuple[int, ...]:
    """Houdini's answer, from :mod:`movemo.verify.lemma_cache` when an entry is there and
    proves jointly inductive again (one solver call instead of Houdini's rounds)."""
    from movemo.verify import lemma_cache
    from movemo.verify.invariants import candidates, houdini

    cands = candidates(model)
    hit = lemma_cache.load(model, cands, float64, seed)
    if hit is not None and lemma_cache.inductive(model, cands, hit, timeout, seed, float64):
        return hit
    keep = houdini(model, timeout=timeout, seed=seed, float64=float64)
    lemma_cache.store(model, cands, keep, float64, seed)
    return keep


def derive_lemmas(model: Model, timeout: float = 10.0, seed: int = 0,
                  meanwhile: Callable[[], Any] | None = None, t_end: float | None = None,
                  phases: dict | None = None, semantics: str = "reals") -> Lemmas:
    """Candidates and the jointly inductive subset, computed in a killable child.

    ``meanwhile`` runs in this process while the child works (the second core is
    otherwise idle then); what it builds is inherited by workers forked later.
    ``t_end`` (a ``time.monotonic()`` instant) bounds the whole derivation: the
    candidates stop at it and the child is killed then. Lemmas not derived in time
    are not used, which costs proofs, never soundness. ``phases`` gets the seconds of
    ``lemma_candidates``, ``lemma_terms`` (``meanwhile``) and ``houdini`` (the child,
    from its start until its answer or its end). ``semantics``: the encoding Houdini
    proves them in (``reals`` or ``float64``; lemmas hold in that one only).
    """
    from movemo.verify.invariants import DeadlineReached, candidates

    clock = _Clock(phases)
    try:
        cands = tuple(candidates(model, t_end=t_end))
    except DeadlineReached:
        return Lemmas()
    finally:
        clock.lap("lemma_candidates")
    ctx = mp.get_context("fork")
    a, b = ctx.Pipe(duplex=False)
    p = ctx.Process(target=_lemma_child, args=(b, model, timeout, seed, os.getpid(), (a,), semantics == "float64"),
                    daemon=True)
    keep: tuple[int, ...] = ()
    try:
        p.start()
        b.close()
        t_child = time.perf_counter()
        if meanwhile is not None:
            meanwhile()
            clock.lap("lemma_terms")
        wait_s = timeout + GRACE
        if t_end is not None:
            wait_s = min(wait_s, t_end - time.monotonic())
        if a.poll(max(0.0, wait_s)):
            try:
                status, value = a.recv()
                if status == "ok":
                    keep = value
            except EOFError:
                pass
        if phases is not None:
            phases["houdini"] = time.perf_counter() - t_child
    finally:
        if p.pid is not None:  # started (else there is nothing to end)
            if p.is_alive():
                p.kill()
            p.join()
        a.close()
        b.close()
    return Lemmas(cands, keep, semantics)


class _Clock:
    """Laps of ``time.perf_counter()`` into ``phases[name]`` (a no-op without a dict)."""

    def __init__(self, phases: dict | None):
        self.phases = phases
        self.t = time.perf_counter()

    def lap(self, name: str) -> None:
        if self.phases is not None:
            now = time.perf_counter()
            self.phases[name] = self.phases.get(name, 0.0) + now - self.t
            self.t = now


class TasksInterrupted(KeyboardInterrupt):
    """:func:`run_tasks` was interrupted (Ctrl-C, SIGTERM); ``results`` holds the tasks done."""

    def __init__(self, results: dict):
        super().__init__("interrupted")
        self.results = results


class Interrupted(KeyboardInterrupt):
    """:func:`verify_properties` was interrupted; ``results`` are those of every query, in
    file order, ``unknown (interrupted)`` where none was reached (still a KeyboardInterrupt)."""

    def __init__(self, results: list):
        super().__init__("interrupted")
        self.results = results


class _Worker:
    """This worker's pipe and current task (set in the worker process only), for
    :func:`_send_held`."""
    conn: Any = None
    task: Any = None
    t0 = 0.0
    prop: Property | None = None  # the query that may publish a held answer (see _check)


def _send_held(prop: Property, result: QueryResult) -> None:
    """An answer the query holds (a model error found while the engines go on): sent to
    the parent, which gives it if the worker is killed before its final answer. Only the
    task's own query (not a part that a bound or liveness query asks)."""
    if _Worker.conn is not None and prop is _Worker.prop:
        with contextlib.suppress(OSError, BrokenPipeError, ValueError):
            _Worker.conn.send(("held", _Worker.task, result, time.perf_counter() - _Worker.t0))


engines.held_sink = _send_held


def _worker(conn, run: Callable[[Any], Any], parent_pid: int, inherited) -> None:
    _die_with_parent(parent_pid, inherited)
    while True:
        try:
            task = conn.recv()
        except EOFError:
            return
        if task is None:
            return
        t0 = time.perf_counter()
        _Worker.conn, _Worker.task, _Worker.t0 = conn, task, t0
        try:  # a result that cannot be sent (pickled) is an error too
            conn.send(("ok", task, run(task), time.perf_counter() - t0))
        except BaseException:  # noqa: BLE001
            conn.send(("error", task, traceback.format_exc(), time.perf_counter() - t0))


class _Slot:
    started_s = 0.0  # [s] the parent spent starting workers (forks), all slots together

    def __init__(self, ctx, run, others=()):
        t0 = time.perf_counter()
        parent, child = ctx.Pipe()
        self.conn = parent
        # the worker closes its copy of our end and of the other workers' ends (fork copies them)
        inherited = (parent, *(s.conn for s in others))
        self.proc = ctx.Process(target=_worker, args=(child, run, os.getpid(), inherited), daemon=True)
        try:
            self.proc.start()
        finally:
            child.close()
            _Slot.started_s += time.perf_counter() - t0
        self.task = None
        self.held: Any = None  # the task's held answer (see _send_held)
        self.started = 0.0
        self.keys: set = set()

    def kill(self):
        if self.proc.is_alive():
            self.proc.kill()
        self.proc.join()
        self.conn.close()


def _pick(pending: deque, slot: _Slot | None, slots: list, key_of: Callable[[Any], Any] | None,
          allowed: Callable[[Any], bool] | None = None):
    """The next task for ``slot`` (None: a worker not started yet): one whose key
    (cone) it has already encoded, else one no other worker has, else the first (so
    every cone is encoded about once). Only ``allowed`` tasks; None if there is none."""
    keys = slot.keys if slot is not None else set()
    others = set().union(*(s.keys for s in slots if s is not slot)) if key_of is not None else set()
    first: int | None = None
    first_free: int | None = None
    for n, t in enumerate(pending):
        if allowed is not None and not allowed(t):
            continue
        if first is None:
            first = n
            if key_of is None:
                break
        k = key_of(t) if key_of is not None else None
        if k is not None and k in keys:
            first_free = n
            break
        if first_free is None and (k is None or k not in others):
            first_free = n
    pick = first_free if first_free is not None else first
    if pick is None:
        return None
    t = pending[pick]
    del pending[pick]
    return t


def _dispatch(pending: deque, slots: list, ctx, run, jobs: int, key_of, capped, cap: int) -> None:
    """Give every idle worker (and each one not started yet, up to ``jobs``) a task.

    At most ``cap`` workers at a time run a ``capped`` task (the sanity checks), so
    that they leave the other workers to the queries under a tight deadline.
    """
    while pending:
        idle = [s for s in slots if s.task is None]
        if not idle and len(slots) >= jobs:
            return
        n_capped = 0 if capped is None else sum(1 for s in slots if s.task is not None and capped(s.task))
        allowed = (lambda t: True) if capped is None or n_capped < cap else (lambda t: not capped(t))
        slot = idle[0] if idle else None
        task = _pick(pending, slot, slots, key_of, allowed)
        if task is None:
            return
        if slot is None:
            slot = _Slot(ctx, run, slots)
            slots.append(slot)
        slot.task = task
        slot.held = None
        if key_of is not None:
            slot.keys.add(key_of(task))
        slot.started = time.monotonic()
        slot.conn.send(task)


def run_tasks(tasks: list, run: Callable[[Any], Any], timeout_of: Callable[[Any], float], jobs: int,
              deadline: float | None, on_timeout: Callable[[Any, str], Any],
              key_of: Callable[[Any], Any] | None = None, capped: Callable[[Any], bool] | None = None,
              cap: int = 1, seconds: dict | None = None) -> dict:
    """Run ``run(task)`` for each task in ``jobs`` forked workers; ``{task: result}``.

    Tasks start in the given order, except that with ``key_of`` a free worker prefers
    a task whose key it has seen before (queries of one cone share its encodings), and
    that at most ``cap`` workers run ``capped`` tasks at the same time. Every worker is
    killed before this returns (or raises, e.g. on Ctrl-C). ``seconds`` gets each
    answered task's time in its worker and ``"worker_start"``, the parent's time in forks.
    """
    ctx = mp.get_context("fork")
    pending = deque(tasks)
    slots: list[_Slot] = []
    results: dict = {}
    t_end = None if deadline is None else time.monotonic() + deadline
    forks0 = _Slot.started_s
    try:
        while pending or any(s.task is not None for s in slots):
            now = time.monotonic()
            if t_end is not None and now >= t_end:
                for s in slots:
                    if s.task is not None:
                        results[s.task] = on_timeout(s.task, "deadline")
                        s.task = None
                while pending:
                    t = pending.popleft()
                    results[t] = on_timeout(t, "deadline")
                break
            _dispatch(pending, slots, ctx, run, jobs, key_of, capped, cap)
            busy = [s for s in slots if s.task is not None]
            limits = [s.started + timeout_of(s.task) + GRACE for s in busy]
            wake = min(limits) if limits else now
            if t_end is not None:
                wake = min(wake, t_end)
            ready = wait([s.conn for s in busy], timeout=max(0.0, wake - time.monotonic()))
            for s in busy:
                if s.conn in ready:
                    try:
                        status, task, value, took = s.conn.recv()
                    except (EOFError, OSError):
                        results[s.task] = _held_or(s, on_timeout, "the worker process died", timeout_of)
                        s.kill()
                        slots.remove(s)
                        continue
                    if status == "held":  # the task goes on; this is its answer if it is killed
                        s.held = value
                        continue
                    if status == "error":
                        raise InternalError(f"verifier failed on task {task!r}:\n{value}")
                    results[task] = value
                    if seconds is not None:
                        seconds[task] = took
                    s.task = None
                elif time.monotonic() > s.started + timeout_of(s.task) + GRACE:
                    results[s.task] = _held_or(s, on_timeout, "timeout", timeout_of)
                    s.kill()
                    slots.remove(s)
    except KeyboardInterrupt as e:  # the workers are killed below; the caller may report these
        raise TasksInterrupted(results) from e
    finally:
        for s in slots:
            with contextlib.suppress(OSError, BrokenPipeError):
                s.conn.send(None)
            s.kill()
        if seconds is not None:
            seconds["worker_start"] = _Slot.started_s - forks0
    return results


def _held_or(s: _Slot, on_timeout: Callable[[Any, str], Any], why: str, timeout_of: Callable[[Any], float]):
    """The answer of a task whose worker ended without one: its held answer (with the
    time it ran), else ``on_timeout``'s."""
    if s.held is None:
        return on_timeout(s.task, why)
    held = s.held
    if isinstance(held, QueryResult):
        held = dataclasses.replace(held, seconds=min(timeout_of(s.task), time.monotonic() - s.started))
    return held


def verify_properties(model: Model, props, options: VerifyOptions | None = None,
                      sanity: bool = False, sanity_out: list | None = None,
                      phases: dict | None = None) -> list[QueryResult]:
    """Answer every query (in file order). With ``sanity``, the sanity findings of
    :mod:`movemo.verify.sanity` are appended to ``sanity_out`` (run alongside).

    ``phases`` (a dict) gets seconds: the wall time of ``lemmas`` (with its parts, see
    :func:`derive_lemmas`), ``worker_start`` (forks) and ``workers`` (the tasks, start
    to end), and the time each kind of task took in its worker, summed over workers
    (``sanity_rewards``, ``sanity_structure`` with the model errors, ``queries``; with two workers their sum
    exceeds ``workers``), and ``total``: where a run's time goes, cheaply."""
    options = options or VerifyOptions()
    props = tuple(props)
    if options.semantics == "both":  # movemo.verify.results.combine_semantics
        return _both(model, props, options, sanity, sanity_out, phases)
    t0 = time.monotonic()
    if options.engine == "grid":
        return _grid_all(model, props, options, t0)
    # under a deadline the lemmas get at most a share of it; the queries the rest
    lemma_end = None if options.deadline is None else t0 + LEMMA_SHARE * options.deadline
    clock = _Clock(phases)
    lemmas = derive_lemmas(model, timeout=lemma_seconds(model, options), seed=options.seed,
                           meanwhile=lambda: prepare_lemma_terms(model, t_end=lemma_end), t_end=lemma_end,
                           phases=phases, semantics=options.semantics)
    clock.lap("lemmas")
    deadline = None if options.deadline is None else max(0.0, options.deadline - (time.monotonic() - t0))

    def run(task):
        if isinstance(task, str):  # "sanity:<part>"
            from movemo.verify.sanity import run_sanity_checks

            # the sanity checks encode the reals: float64 lemmas need not hold there
            sane = lemmas if lemmas.semantics == "reals" else Lemmas()
            part = task.split(":")[1]
            return run_sanity_checks(model, timeout=options.timeout * _sanity_share(part) / 2, lemmas=sane,
                                     parts=(part,))
        return _check(model, props[task], options, lemmas, Budget(options.timeout))

    def on_timeout(task, why):
        if isinstance(task, str):  # says so; an unfinished "errors" part still gets a cheap search
            from movemo.verify.sanity import unfinished

            return unfinished(model, task.split(":")[1], why)
        p = props[task]
        return QueryResult(p.text, p.line, Verdict.UNKNOWN, "-", options.timeout if why == "timeout" else 0.0,
                           why if why != "timeout" else f"timeout ({options.timeout:g} s)", None, p.description)

    # the longest task first; the model errors (SPEC 6) are a part of their own, before the structure
    sanity_tasks = ["sanity:rewards", "sanity:errors", "sanity:structure"] if sanity else []
    cones = [cone_of(model, [p.body]) for p in props]
    # under a deadline, file order decides which queries are answered (as documented)
    in_order = options.deadline is not None
    queries = list(range(len(props))) if in_order else _by_cost(props, cones)
    # the sanity checks share the workers with the queries: under a deadline at most half
    # of them (one of two) at a time, and with a single worker they come after the queries
    tasks: list = sanity_tasks + queries if options.jobs > 1 else queries + sanity_tasks
    key_of = None if in_order else (lambda t: None if isinstance(t, str) else cones[t])
    stopped = None
    took: dict | None = None if phases is None else {}
    clock.lap("cones")
    try:
        limit = lambda t: options.timeout * (_sanity_share(t.split(":")[1]) if isinstance(t, str) else 1)  # noqa: E731
        res = run_tasks(tasks, run, limit, options.jobs, deadline, on_timeout, key_of=key_of,
                        capped=lambda t: isinstance(t, str),
                        cap=max(1, options.jobs // 2) if in_order else options.jobs, seconds=took)
    except TasksInterrupted as e:  # Ctrl-C or SIGTERM: the workers are gone; report what was answered
        res, stopped = e.results, e
    clock.lap("workers")
    if phases is not None and took is not None:
        _task_phases(phases, took)
    why = "deadline" if stopped is None else "interrupted"
    out = []
    for i, p in enumerate(props):
        r = res.get(i)
        if r is None:
            r = QueryResult(p.text, p.line, Verdict.UNKNOWN, "-", 0.0, why, None, p.description)
        out.append(dataclasses.replace(r, semantics=options.semantics))
    if sanity_out is not None:  # reported in one order, whichever ran first
        from movemo.verify.sanity import ordered

        sanity_out.extend(ordered({t.split(":")[1]: res.get(t) or [] for t in sanity_tasks}))
    if phases is not None:
        phases["total"] = time.monotonic() - t0
    if stopped is not None:
        raise Interrupted(out) from stopped
    return out


def _both(model: Model, props, options: VerifyOptions, sanity: bool, sanity_out: list | None,
          phases: dict | None) -> list[QueryResult]:
    """``semantics="both"``: every query in the reals (with the sanity checks) and in
    float64, one after the other (a ``deadline`` split between them)."""
    from movemo.verify.results import combine_semantics

    half = None if options.deadline is None else options.deadline / 2
    t0 = time.monotonic()
    reals = verify_properties(model, props, dataclasses.replace(options, semantics="reals", deadline=half),
                              sanity, sanity_out, phases)
    left = None if options.deadline is None else max(0.001, options.deadline - (time.monotonic() - t0))
    f64 = verify_properties(model, props, dataclasses.replace(options, semantics="float64", deadline=left))
    if phases is not None:
        phases["total"] = time.monotonic() - t0
    return combine_semantics(reals, f64)


def lemma_seconds(model: Model, options: VerifyOptions) -> float:
    """How long Houdini may take: :data:`LEMMA_SECONDS`, more for many automata, never past ``timeout``."""
    return min(options.timeout, max(LEMMA_SECONDS, LEMMA_SECONDS_PER_AUTOMATON * len(model.automata)))


def _sanity_share(part: str) -> float:
    """A sanity part's hard limit in units of ``timeout`` (its own checks stop at half of
    it): the model errors (SPEC 6, a part of their own so that a slow structure part never
    hides one) 1, the structure and the reward ranges 2 (as before the split)."""
    return 1.0 if part == "errors" else 2.0


def _task_phases(phases: dict, took: dict) -> None:
    """Per kind of task, the seconds its tasks took in their workers (summed)."""
    phases["worker_start"] = took.pop("worker_start", 0.0)
    for kind in ("sanity_rewards", "sanity_structure", "queries"):
        phases.setdefault(kind, 0.0)
    for task, sec in took.items():
        part = task.split(":")[1] if isinstance(task, str) else ""
        # the model errors were checked in the structure part before: their time stays counted there
        kind = ("sanity_" + ("structure" if part == "errors" else part)) if part else "queries"
        phases[kind] = phases.get(kind, 0.0) + sec


def _check(model: Model, prop: Property, options: VerifyOptions, lemmas: Lemmas, budget: Budget) -> QueryResult:
    """The engine for the query's kind: safety, liveness (lassos) or bounds (sup/inf)."""
    if options.semantics == "float64" and prop.kind not in ("A[]", "E<>"):
        return QueryResult(prop.text, prop.line, Verdict.UNKNOWN, "-", 0.0,
                           f"{prop.kind} queries are decided over the reals only (--semantics reals)",
                           None, prop.description)
    if prop.kind in ("A<>", "E[]", "-->"):
        from movemo.verify.liveness import check_liveness

        return check_liveness(model, prop, options, lemmas, budget)
    if prop.kind in ("sup", "inf"):
        from movemo.verify.bounds import check_bound

        return check_bound(model, prop, options, lemmas, budget)
    if options.engine == "auto":
        from movemo.verify.compose import check_composed

        # None: not decided that way
        composed = check_composed(model, prop, lemmas, budget, float64=options.semantics == "float64")
        if composed is not None:
            return composed
    _Worker.prop = prop  # (its held model error is sent to the parent: _send_held)
    try:
        r = check_property(model, prop, options, lemmas, budget)
    finally:
        _Worker.prop = None
    if r.verdict == Verdict.VIOLATED and r.trace is not None and budget.left() > 0 and options.semantics == "reals":
        import z3

        from movemo.verify.region import violation_region

        try:  # the region is extra information: a solver error there must not cost the verdict
            region = violation_region(model, prop, r.trace)
        except (z3.Z3Exception, ArithmeticError, ValueError) as e:
            return dataclasses.replace(r, details=r.details + (("region", f"not computed: {e}"),))
        if region is not None:
            r = dataclasses.replace(r, region=region.text, details=r.details + (("region_latex", region.latex),))
    return r


def _by_cost(props, cones) -> list[int]:
    """Query indices, expensive ones first (they then do not end a run on one worker):
    ``E<>`` queries (a BMC search and a witness to replay) before ``A[]``, larger
    cones first; ties keep file order."""
    return sorted(range(len(props)), key=lambda i: (props[i].kind != "E<>", -len(cones[i].automata),
                                                    -len(cones[i].signals), i))


def verify_property(model: Model, prop: Property, options: VerifyOptions | None = None) -> QueryResult:
    """One query (in a killable worker, like :func:`verify_properties`)."""
    return verify_properties(model, (prop,), options)[0]


def _grid_all(model: Model, props, options: VerifyOptions, t0: float) -> list[QueryResult]:
    """The grid engine on each query in turn; a ``deadline`` is shared by all of them."""
    out = []
    for p in props:
        if options.deadline is None:
            out.append(_grid(model, p, options, options.timeout))
            continue
        left = options.deadline - (time.monotonic() - t0)
        if left <= 0:
            out.append(QueryResult(p.text, p.line, Verdict.UNKNOWN, "grid", 0.0, "deadline", None, p.description))
        else:
            out.append(_grid(model, p, options, min(left, options.timeout)))
    return out


def _grid(model: Model, prop: Property, options: VerifyOptions, seconds: float | None = None) -> QueryResult:
    try:
        from movemo.verify.grid import grid_check
    except ImportError:
        return QueryResult(prop.text, prop.line, Verdict.UNKNOWN, "grid", 0.0,
                           "the grid engine (movemo.verify.grid) is not installed", None, prop.description)
    step = options.grid_step if options.grid_step is not None else 0.1
    return grid_check(model, prop, step, seconds if seconds is not None else (options.deadline or options.timeout))
