"""Value types of the verifier: options, verdicts and query results (SPEC 6).

Everything here is plain data (frozen dataclasses with tuple fields) so that results
cross process boundaries (the verifier runs each query in a worker process) and
serialise to the JSON of SPEC section 6. Traces (SPEC 5) are :mod:`movemo.trace`'s
one trace type; ``Trace``, ``TraceStep`` and the number helpers stay importable here.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

from movemo.trace import EXACT_DIGITS, Trace, _fits, _put, _short_decimal, exact_text, json_number  # noqa: F401  (kept importable for older callers)
from movemo.trace import Step as TraceStep

__all__ = ["Verdict", "VerifyOptions", "QueryResult", "Pump", "Trace", "TraceStep", "InternalError",
           "json_number", "exact_text", "EXACT_DIGITS", "SEMANTICS", "combine_semantics"]


class InternalError(RuntimeError):
    """A bug in the verifier (e.g. a trace that does not replay): never a verdict."""


class Verdict(str, enum.Enum):  # noqa: UP042  (kept as it is: verdicts are their text in JSON and sorting)
    """Verdicts, ordered from the worst news to the best (as CrossHair orders them)."""

    VIOLATED = "violated"
    UNREACHABLE = "unreachable"
    UNKNOWN = "unknown"
    REACHABLE = "reachable"
    PROVED = "proved"

    @property
    def rank(self) -> int:
        return list(Verdict).index(self)

    def __lt__(self, other):  # ordered enum: sorted(verdicts)[0] is the worst
        if not isinstance(other, Verdict):
            return NotImplemented
        return self.rank < other.rank

    @property
    def satisfied(self) -> bool:
        return self in (Verdict.PROVED, Verdict.REACHABLE)

    @property
    def failed(self) -> bool:
        return self in (Verdict.VIOLATED, Verdict.UNREACHABLE)

    def __str__(self) -> str:
        return self.value


SEMANTICS = ("reals", "float64", "both")


@dataclass(frozen=True)
class VerifyOptions:
    """How hard to try.

    Attributes:
        depth: BMC depth bound (steps) for counterexamples and witnesses.
        timeout: per-query wall-clock limit [s], enforced by killing the worker.
        deadline: overall wall-clock limit [s] for all queries (None: no limit).
        jobs: worker processes run at the same time.
        engine: ``auto`` (all engines), ``bmc``, ``kind`` (k-induction), ``pdr`` or ``grid``.
        seed: Z3 random seed (a small portfolio of seeds is derived from it).
        grid_step: step of the grid engine (``engine="grid"`` only).
        semantics: what the queries are decided for: ``reals`` (the mathematical
            reals), ``float64`` (the float64 monitor: a ``proved`` holds for every run
            of the compiled monitor on in-range finite signals, a trace is one the
            monitor reproduces bit for bit), or ``both`` (each query in both; the
            result is the float64 one with the reals verdict beside it).
    """

    depth: int = 30
    timeout: float = 30.0
    deadline: float | None = None
    jobs: int = 2
    engine: str = "auto"
    seed: int = 0
    grid_step: float | None = None
    semantics: str = "reals"

    def __post_init__(self):
        if self.depth < 1:
            raise ValueError(f"depth must be >= 1, got {self.depth}")
        if self.timeout <= 0:
            raise ValueError(f"timeout must be > 0, got {self.timeout}")
        if self.jobs < 1:
            raise ValueError(f"jobs must be >= 1, got {self.jobs}")
        if self.engine not in ("auto", "bmc", "kind", "pdr", "grid"):
            raise ValueError(f"engine must be auto, bmc, kind, pdr or grid, got {self.engine!r}")
        if self.semantics not in SEMANTICS:
            raise ValueError(f"semantics must be reals, float64 or both, got {self.semantics!r}")


@dataclass(frozen=True)
class Pump:
    """The certificate of ``sup = +inf`` (``inf = -inf``, SPEC 4): from step ``start`` of the
    result's trace on, every step has the input ``inputs``; the ``j``-th such step (``j`` from
    0) takes the edges ``edges`` (automaton -> edge index, None: none), has φ true and
    ``e >= floor + rise * j`` (sup; ``e <= -(floor + rise * j)`` for inf), for every ``j``
    (proved for all of them, not only those the trace shows)."""

    sign: int                                  # 1: sup = +inf; -1: inf = -inf
    start: int                                 # the first step (1-based) of the repeated input
    inputs: tuple[tuple[str, Fraction], ...]   # flat signal key -> value, each repetition
    rise: Fraction                             # > 0: the slope of the lower bound, per repetition
    floor: Fraction                            # the lower bound at the first repetition
    edges: tuple[tuple[str, int | None], ...]

    def to_json(self) -> dict:
        return {"from_step": self.start, "input": {k: json_number(v) for k, v in self.inputs},
                "input_exact": {k: exact_text(v) for k, v in self.inputs},
                "rise": json_number(self.rise), "rise_exact": exact_text(self.rise),
                "floor": json_number(self.floor), "floor_exact": exact_text(self.floor),
                "edges": dict(self.edges)}


@dataclass(frozen=True)
class QueryResult:
    """The answer to one query (one row of SPEC section 6)."""

    query: str
    line: int
    verdict: Verdict
    engine: str
    seconds: float
    reason: str | None = None
    trace: Trace | None = None
    description: str = ""
    details: tuple[tuple[str, Any], ...] = field(default=(), compare=False)
    value: Fraction | None = None      # sup / inf: the proved bound (exact)
    attained: bool | None = None       # sup / inf: some reachable step has it
    region: str | None = None          # violated A[]: the last-step signal values that violate
    # SPEC 6: a reachable division by zero (sqrt of a negative number) is a model error
    # (exit 2): ``file:line:col: what``, and the run that reaches it (its last step has
    # signals only: the model has no post-state there)
    model_error: str | None = None
    error_trace: Trace | None = None
    semantics: str = "reals"           # reals | float64 (``both``: float64, with the reals answer in ``reals``)
    reals: QueryResult | None = field(default=None, compare=False)
    # sup / inf whose value is not a rational movemo can name (sqrt(7), a supremum approached
    # but not shown tight): ``(lo, hi)`` with the value in it; for sup ``hi`` is proved at every
    # step and ``trace`` reaches ``lo`` or more (inf: ``lo`` proved, ``trace`` reaches ``hi``)
    bracket: tuple[Fraction, Fraction] | None = None
    # sup = +inf / inf = -inf: the pumping certificate (``value`` is None; JSON has no infinity:
    # ``"value": null, "value_exact": "+inf"``, not attained)
    unbounded: Pump | None = None

    @property
    def differs(self) -> bool:
        """``both``: the float64 verdict is not the reals one (both decided: an ``unknown``
        on either side is no difference, only an answer missing)."""
        return (self.reals is not None and Verdict.UNKNOWN not in (self.verdict, self.reals.verdict)
                and self.reals.verdict != self.verdict)

    def to_json(self) -> dict:
        out: dict[str, Any] = {"query": self.query, "line": self.line, "verdict": self.verdict.value,
                               "engine": self.engine, "seconds": round(self.seconds, 4),
                               "semantics": self.semantics}
        if self.reason:
            out["reason"] = self.reason
        if self.description:
            out["description"] = self.description
        if self.value is not None:
            out["value"] = json_number(self.value)
            out["value_exact"] = exact_text(self.value)
            out["attained"] = bool(self.attained)
        if self.unbounded is not None:
            out["value"] = None
            out["value_exact"] = "+inf" if self.unbounded.sign > 0 else "-inf"
            out["attained"] = False
            out["unbounded"] = self.unbounded.to_json()
        if self.bracket is not None:
            out["bracket"] = [json_number(self.bracket[0]), json_number(self.bracket[1])]
            out["bracket_exact"] = [exact_text(self.bracket[0]), exact_text(self.bracket[1])]
        if self.region is not None:
            out["region"] = self.region
        if self.trace is not None:
            out["trace"] = self.trace.to_json()
        if self.model_error is not None:
            out["model_error"] = self.model_error
            if self.error_trace is not None:
                out["error_trace"] = self.error_trace.to_json()
        if self.reals is not None:
            out["reals"] = self.reals.to_json()
            out["differs"] = self.differs
        return out


def combine_semantics(reals: list[QueryResult], float64: list[QueryResult]) -> list[QueryResult]:
    """``semantics="both"``: per query the float64 result (what the monitor runs), with
    the reals one in ``reals`` (``differs`` marks the queries whose verdicts differ)."""
    from dataclasses import replace

    return [replace(f, semantics="float64", reals=replace(r, semantics="reals")) for r, f in zip(reals, float64)]
