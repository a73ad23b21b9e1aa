"""Signal rows and model tests shared by the monitor-vs-reference property tests
(every numpy/C/scalar path, and the JAX backend)."""

from __future__ import annotations

import random

import numpy as np

from movemo.fuzz.oracles import input_plan
from movemo.lang.expr import Binary, Call, iter_nodes

STEPS = 24


def signal_rows(model, n_envs: int, rng: random.Random) -> np.ndarray:
    """In-range rows: about half boundary values, model constants and signed zeros, half
    uniform draws."""
    plan = input_plan(model, exact=False)
    els = model.signal_elements
    rows = np.empty((STEPS, n_envs, len(els)))
    for j, e in enumerate(els):
        lo, hi = float(e.lo), float(e.hi)
        # signed zeros must match too (min/max ties, the sign of a product)
        zeros = [0.0, -0.0] if e.lo <= 0 <= e.hi else plan[e.key]
        for k in range(STEPS):
            for i in range(n_envs):
                r = rng.random()
                rows[k, i, j] = rng.choice(zeros) if r < 0.1 else rng.choice(plan[e.key]) if r < 0.55 else \
                    min(max(rng.uniform(lo, hi), lo), hi)
    return rows


def assumptions_may_fail(model) -> bool:
    """An ``assume`` that divides or takes a root: the reference raises in its environment
    check, before the step, which no monitor path mirrors (the C check substitutes 0)."""
    return any((isinstance(n, Binary) and n.op == "/") or (isinstance(n, Call) and n.fn == "sqrt")
               for a in model.assumptions for n in iter_nodes(a))
