"""The reward model: one immutable intermediate representation (SPEC sections 1 and 3).

Built only through :mod:`movemo.lang.loader` (YAML files) or :mod:`movemo.lang.builder`
(Python), both of which run the checker, so a :class:`Model` is always valid.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from functools import cached_property
from typing import TYPE_CHECKING, TypeVar

from movemo.errors import SourcePos
from movemo.lang.expr import Expr

if TYPE_CHECKING:
    from movemo.step import StepProgram

__all__ = ["SignalDecl", "VariableDecl", "Assignment", "Edge", "Location", "Automaton",
           "Model", "SignalElement"]


@dataclass(frozen=True)
class SignalDecl:
    """A signal of the environment: scalar (``shape == 0``) or a vector of ``shape``."""

    name: str
    lo: Fraction
    hi: Fraction
    shape: int = 0
    pos: SourcePos | None = field(default=None, compare=False)
    # A value the environment typically reports (one per element for vectors): where a
    # counterexample leaves a signal free, the verifier prefers it, so that traces look
    # like driving and replay in a simulator. Changes no verdict.
    typical: tuple[Fraction, ...] | None = None

    @property
    def keys(self) -> tuple[str, ...]:
        """Flat element names: ``("x",)`` or ``("track[0]", ..., "track[18]")``."""
        if self.shape == 0:
            return (self.name,)
        return tuple(f"{self.name}[{i}]" for i in range(self.shape))


@dataclass(frozen=True)
class SignalElement:
    """One scalar element of the flat signal vector."""

    key: str
    name: str
    index: int | None
    lo: Fraction
    hi: Fraction
    typical: Fraction | None = None


@dataclass(frozen=True)
class VariableDecl:
    """Model state written by edge updates. ``range`` is a claim the verifier proves."""

    name: str
    type: str  # "real" | "int" | "bool"
    init: Fraction | bool
    range: tuple[Fraction, Fraction] | None = None
    writer: str | None = None  # the automaton that assigns it, if any
    pos: SourcePos | None = field(default=None, compare=False)


@dataclass(frozen=True)
class Assignment:
    """``target = expr``; ``target`` is a variable or a clock."""

    target: str
    expr: Expr
    text: str = ""
    pos: SourcePos | None = field(default=None, compare=False)


@dataclass(frozen=True)
class Edge:
    """An edge; edges leaving a location are tried in file order (``index``)."""

    automaton: str
    index: int
    source: str
    target: str
    guard: Expr
    updates: tuple[Assignment, ...] = ()
    guard_text: str = "true"
    pos: SourcePos | None = field(default=None, compare=False)

    @property
    def label(self) -> str:
        """Human-readable name, e.g. ``Reward#0 s0->s1``."""
        return f"{self.automaton}#{self.index} {self.source}->{self.target}"


@dataclass(frozen=True)
class Location:
    name: str
    reward: Expr
    invariant: Expr | None = None
    reward_text: str = "0"
    invariant_text: str | None = None
    pos: SourcePos | None = field(default=None, compare=False)


@dataclass(frozen=True)
class Automaton:
    name: str
    initial: str
    locations: tuple[Location, ...]
    edges: tuple[Edge, ...]
    pos: SourcePos | None = field(default=None, compare=False)

    @cached_property
    def location_names(self) -> tuple[str, ...]:
        return tuple(loc.name for loc in self.locations)

    def location_index(self, name: str) -> int:
        """Index of location ``name`` (the integer used for it by encoders)."""
        return self.location_names.index(name)

    def location(self, name: str) -> Location:
        return self.locations[self.location_index(name)]

    def edges_from(self, source: str) -> tuple[Edge, ...]:
        """Edges leaving ``source``, in priority (file) order."""
        return tuple(e for e in self.edges if e.source == source)


@dataclass(frozen=True)
class Model:
    """A checked reward model (SPEC section 1)."""

    name: str
    dt: Fraction
    constants: tuple[tuple[str, Fraction], ...]
    signals: tuple[SignalDecl, ...]
    assumptions: tuple[Expr, ...]
    variables: tuple[VariableDecl, ...]
    clocks: tuple[str, ...]
    automata: tuple[Automaton, ...]
    reward: Expr
    reward_kind: str = "sum"  # "sum" | "weights" | "expression"
    weights: tuple[tuple[str, Fraction], ...] = ()
    reward_order: tuple[str, ...] = ()  # automata in an order that respects Auto.reward uses
    assumption_texts: tuple[str, ...] = ()
    functions: tuple[tuple[str, tuple[str, ...], str], ...] = ()  # (name, params, body text)
    source: str = "<builder>"
    description: str = ""
    # `simulator: signals:` (docs/replay.md): (model signal, simulator quantity or None,
    # where it is written). How replay drives a simulator, not part of the model's
    # meaning: not compared, so it changes no verdict, cache key or equality.
    simulator: tuple[tuple[str, str | None, SourcePos | None], ...] = field(
        default=(), compare=False, repr=False)

    @cached_property
    def signal_elements(self) -> tuple[SignalElement, ...]:
        """The flat signal vector: scalars and vector elements in declaration order."""
        out = []
        for s in self.signals:
            if s.shape == 0:
                out.append(SignalElement(s.name, s.name, None, s.lo, s.hi,
                                         s.typical[0] if s.typical else None))
            else:
                out.extend(SignalElement(f"{s.name}[{i}]", s.name, i, s.lo, s.hi,
                                         s.typical[i] if s.typical else None) for i in range(s.shape))
        return tuple(out)

    @cached_property
    def program(self) -> StepProgram:
        """The step IR of this model (:mod:`movemo.step`), lowered once."""
        from movemo.step import lower

        return lower(self)

    def signal(self, name: str) -> SignalDecl:
        return _named(self.signals, name)

    def variable(self, name: str) -> VariableDecl:
        return _named(self.variables, name)

    def automaton(self, name: str) -> Automaton:
        return _named(self.automata, name)

    @property
    def n_locations(self) -> int:
        return sum(len(a.locations) for a in self.automata)

    @property
    def n_edges(self) -> int:
        return sum(len(a.edges) for a in self.automata)


_Named = TypeVar("_Named", SignalDecl, VariableDecl, Automaton)


def _named(items: tuple[_Named, ...], name: str) -> _Named:
    """The declaration called ``name`` (KeyError if there is none)."""
    for x in items:
        if x.name == name:
            return x
    raise KeyError(name)
