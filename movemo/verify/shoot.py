"""Runs of the simulation with their next step solved: a falsifier for goals deep in a run
that need one exact input at the end.

The random runs of :mod:`movemo.verify.simulate` reach deep states (a clock at 8.6 after
43 steps) but meet a goal only where a drawn input meets it, and an equality on a real
signal (``A0.reward != 10`` where the reward is ``1 + c0 + s1 + 1e-9``: ``s1 = 0.4 - 1e-9``
at exactly that step) is met by no random input. BMC meets it exactly but only 15 steps
deep. Here each state a run reaches (exact, concrete) is the pre-state of one encoded step
whose inputs are free, and Z3 is asked for inputs that meet the goal: a one-step problem
over the signals alone, cheap where the whole unrolling is not (fuzz seed 15000571: both
``E<> reward == 100`` and ``A[] A0.reward != 10`` ended ``unknown (timeout)``).

What it finds is a candidate only: the engines replay it in the exact reference semantics
(:func:`movemo.verify.engines._trace_result`), like every trace; nothing is ever concluded
from a goal not found here. Over the reals only (the states are the exact semantics').
"""

from __future__ import annotations

import random
import time
from fractions import Fraction
from typing import Any

import z3

from movemo.lang.expr import BOOL, INT
from movemo.verify.encode import StateVars, q, value_of

#: [s] at most, per state, for its one-step check (and its search for rational inputs)
CHECK_SECONDS = 0.25
#: of a run's states, one in this many (on average) is asked
EVERY = 2
#: states remembered, to skip one reached again (a held input, a run's shared prefix)
SEEN_MAX = 20_000


class Shooter:
    """Resumable: the runs (:func:`movemo.verify.simulate._runs`) go on where the last
    :meth:`run` stopped. ``search`` is the engines' query search (its encoder, cone,
    property and solver settings)."""

    def __init__(self, search: Any, pools: Any, max_depth: int, seed: int = 0):
        from movemo.verify import simulate

        self.search = search
        self._runs = simulate._runs(search.model, pools, max_depth, float("inf"), random.Random(seed), ends=True)
        self._rng = random.Random(seed + 1)
        self._seen: set = set()
        self.checks = 0  #: one-step checks asked so far
        self.seconds = 0.0  #: [s] spent in :meth:`run` so far

    def run(self, seconds: float, done: int = 0) -> list[dict] | None:
        """Inputs of a run whose last step may meet the goal (to be replayed), or None.
        ``done``: BMC found no goal up to this step (its states before are not asked);
        of the others, every :data:`EVERY`-th on average (runs reach deeper per second)."""
        t0 = time.monotonic()
        t_end = t0 + seconds
        try:
            for inputs, it in self._runs:
                if time.monotonic() >= t_end:
                    return None
                if it is None or it.k < 1 or it.k + 1 <= done or self._rng.random() * EVERY >= 1:
                    continue
                key = it.state()
                if key in self._seen:
                    continue
                if len(self._seen) < SEEN_MAX:
                    self._seen.add(key)
                last = self._solve(it, min(CHECK_SECONDS, t_end - time.monotonic()))
                if last is not None:
                    full = dict(inputs[-1])
                    full.update(last)
                    return [dict(x) for x in inputs] + [full]
            return None
        finally:
            self.seconds += time.monotonic() - t0

    @staticmethod
    def _state(enc, it) -> StateVars | None:
        """The interpreter's state as Z3 constants of ``enc``'s cone."""
        try:
            locs = {a.name: z3.IntVal(enc.loc_index[a.name][it.locations[a.name]]) for a in enc.automata}
            vars_: dict[str, Any] = {}
            for v in enc.variables:
                x = it.variables[v.name]
                vars_[v.name] = (z3.BoolVal(bool(x)) if v.type == BOOL else z3.IntVal(int(x)) if v.type == INT
                                 else q(Fraction(x)))
            clocks = {c: q(Fraction(it.clocks[c])) for c in enc.clocks}
            prev = it._signals_prev or {}
            psig = {el.key: q(Fraction(prev[el.key])) for el in enc.elements}
        except (KeyError, TypeError, ValueError):
            return None
        return StateVars(locs, vars_, clocks, psig, True)

    def _solve(self, it, seconds: float) -> dict | None:
        """Inputs of the cone for the step after ``it``'s state that meet the goal, or None."""
        from movemo.verify.engines import Budget, _add_defined_goal_step, _check, _rational_model

        if seconds <= 0.01:
            return None
        search = self.search
        # a fresh encoder per state: its caches (a transcendental's symbol by its argument)
        # hold facts added to an earlier step's solver only
        enc = search.encoder(search.enc.cone, tag="shoot")
        pre = self._state(enc, it)
        if pre is None:
            return None
        budget = Budget(seconds)
        st = enc.step(pre, it.k + 1)
        solver = search.solver()
        inv, query_defined = _add_defined_goal_step(search, solver, enc, st)
        solver.add(query_defined)
        goal = z3.Not(inv)
        self.checks += 1
        try:
            if _check(solver, budget, goal) != z3.sat:
                return None
            m = _rational_model(solver, [st], solver.model(), goal, budget) or solver.model()
            return {k: value_of(m.eval(t, model_completion=True)) for k, t in st.sig.items()}
        except (z3.Z3Exception, ValueError):
            return None
