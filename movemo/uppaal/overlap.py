"""Which edges of an imported automaton can be enabled at once (Z3, the verifier's encoding).

UPPAAL picks any enabled edge, movemo the first in file order: the import warns about
every pair of guards leaving one location that Z3 cannot prove disjoint, encoded by
:class:`movemo.verify.encode.Encoder` on an arbitrary state within the declared ranges.
"""

from __future__ import annotations

from dataclasses import dataclass

import z3

from movemo.lang.expr import reads
from movemo.lang.model import Model
from movemo.verify.encode import Encoder, StepTerms, q

__all__ = ["Overlap", "overlapping_edges"]

TIMEOUT_MS = 2000


@dataclass(frozen=True)
class Overlap:
    """Edges ``first`` and ``second`` (indices) of ``automaton`` leaving ``location``."""

    automaton: str
    location: str
    first: int
    second: int
    witness: str        # signal values enabling both, or "" when Z3 gave up
    decided: bool       # False: unknown (timeout or too hard)


def _state_facts(enc: Encoder, st: StepTerms) -> list:
    """What every state of the model satisfies, as far as the guards care."""
    pre = st.pre
    facts = enc.well_formed(pre) + enc.environment(st.sig, st.prev)
    facts += [t >= 0 for t in pre.clocks.values()]
    for v in enc.variables:
        if v.range is not None:
            facts += [pre.vars[v.name] >= q(v.range[0]), pre.vars[v.name] <= q(v.range[1])]
    return facts


def _witness(m: z3.ModelRef, st: StepTerms, guards) -> str:
    """The signal values (and previous values) the two guards read, in a Z3 model."""
    r = reads(*guards)

    def show(t) -> str:
        v = m.eval(t, model_completion=True)
        return v.as_decimal(6).rstrip("?") if z3.is_rational_value(v) or z3.is_algebraic_value(v) else str(v)

    parts = [f"{k} = {show(st.sig[k])}" for k in r.signals] + [f"prev({k}) = {show(st.prev[k])}"
                                                               for k in r.prev_signals]
    return ", ".join(sorted(parts))


def overlapping_edges(model: Model) -> list[Overlap]:
    """Pairs of edges leaving one location whose guards Z3 cannot prove disjoint."""
    enc = Encoder(model)
    pre = enc.arbitrary_state()
    st = StepTerms(1, enc.inputs(1), dict(pre.psig), pre, pre, {}, {})
    facts = _state_facts(enc, st)
    out = []
    for a in model.automata:
        for loc in a.location_names:
            edges = a.edges_from(loc)
            for i, e1 in enumerate(edges):
                for e2 in edges[i + 1:]:
                    s = z3.Solver()
                    s.set("timeout", TIMEOUT_MS)
                    s.add(*facts, enc.holds(e1.guard, st), *enc.take_side_facts(),
                          enc.holds(e2.guard, st), *enc.take_side_facts())
                    r = s.check()
                    if r == z3.unsat:
                        continue
                    witness = _witness(s.model(), st, (e1.guard, e2.guard)) if r == z3.sat else ""
                    out.append(Overlap(a.name, loc, e1.index, e2.index, witness, r == z3.sat))
    return out
