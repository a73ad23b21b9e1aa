"""The checked expression tree: the one intermediate representation of expressions.

Every part of movemo (reference semantics, Z3 encoder, numpy compiler, exporters)
walks these nodes. They are built only by the checker (``movemo.lang.checker``) from
parsed text or by the builder, so every node is resolved (a name is known to be a
signal, variable, clock, ...), typed (``ty`` is ``"bool"``, ``"int"`` or ``"real"``)
and free of user functions and constants (those are inlined).

The checker desugars every expression once (:func:`desugar` documents how), so walkers
see only :data:`NODE_KINDS`: no ``prev(...)`` node (a :class:`Signal` read on the
previous step carries ``prev=True``), no ``=>``, no ``clamp``, ``min``/``max`` with two
arguments, ``**`` with exponents >= 0. A walker subclasses :class:`ExprWalker` and
defines a ``walk_<NodeClass>`` method for every one of them: a missing one is a
``TypeError`` when the class is defined, not when a model happens to use the node.
:func:`reads` is the one answer to "what does this expression read".
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any, ClassVar

__all__ = [
    "BOOL", "INT", "REAL", "Expr", "Num", "BoolLit", "Signal", "Var", "Clock", "Prev",
    "At", "AutoReward", "TotalReward", "Unary", "Binary", "Pow", "Ite", "Call",
    "ARITH_OPS", "COMPARE_OPS", "BOOL_OPS", "FUNCTIONS", "TRANSCENDENTAL",
    "ExprWalker", "NODE_KINDS", "UnsupportedNode", "children", "iter_nodes",
    "to_text", "Reads", "reads", "implies", "rebuild", "desugar", "as_prev",
]

BOOL, INT, REAL = "bool", "int", "real"

ARITH_OPS = ("+", "-", "*", "/")
COMPARE_OPS = ("<", "<=", ">", ">=", "==", "!=")
BOOL_OPS = ("&&", "||", "=>")
# Built-in functions taking numbers. min/max take any arity >= 1.
FUNCTIONS = ("abs", "min", "max", "clamp", "cos", "sin", "tanh", "sqrt", "exp")
TRANSCENDENTAL = ("cos", "sin", "tanh", "sqrt", "exp")


@dataclass(frozen=True)
class Expr:
    """Base of every checked expression node."""

    ty: str = field(default=REAL, kw_only=True)


@dataclass(frozen=True)
class Num(Expr):
    """A numeric literal (exact rational; ``ty`` int or real)."""

    value: Fraction


@dataclass(frozen=True)
class BoolLit(Expr):
    """``true`` or ``false``."""

    value: bool


@dataclass(frozen=True)
class Signal(Expr):
    """A scalar signal, or element ``index`` of a vector signal.

    ``prev``: read on the previous step's signals (``prev(x)``; on the first step, the
    current ones). The checker pushes ``prev(e)`` down to the signals of ``e``, which
    means the same: ``e`` holds only signals, constants and pure functions.
    """

    name: str
    index: int | None = None
    prev: bool = False

    @property
    def key(self) -> str:
        """Flat name of this element: ``x`` or ``track[3]``."""
        return self.name if self.index is None else f"{self.name}[{self.index}]"


@dataclass(frozen=True)
class Var(Expr):
    """A declared variable (int, real or bool), as the current state holds it."""

    name: str


@dataclass(frozen=True)
class Clock(Expr):
    """A clock: the seconds since its last reset (it advances by ``dt`` every step)."""

    name: str


@dataclass(frozen=True)
class Prev(Expr):
    """``prev(arg)`` as written; the checker never leaves one in a checked tree (it
    becomes ``Signal(..., prev=True)`` leaves, see :func:`desugar`)."""

    arg: Expr


@dataclass(frozen=True)
class At(Expr):
    """``Auto.Loc``: automaton ``automaton`` is in location ``location``."""

    automaton: str
    location: str


@dataclass(frozen=True)
class AutoReward(Expr):
    """``Auto.reward``: the reward of one automaton at this step."""

    automaton: str


@dataclass(frozen=True)
class TotalReward(Expr):
    """``reward``: the combined reward at this step."""


@dataclass(frozen=True)
class Unary(Expr):
    """``-x`` (op ``"-"``) or ``!x`` (op ``"!"``)."""

    op: str
    arg: Expr


@dataclass(frozen=True)
class Binary(Expr):
    """Arithmetic, comparison or boolean connective (``&&``, ``||``, ``=>``)."""

    op: str
    left: Expr
    right: Expr


@dataclass(frozen=True)
class Pow(Expr):
    """``base ** exponent`` with a constant integer exponent.

    Meaning in float64 (shared by every evaluator): repeated multiplication left to
    right, ``x**3 == (x*x)*x``; a negative exponent is ``1 / x**(-n)``; ``x**0 == 1``.
    """

    base: Expr
    exponent: int


@dataclass(frozen=True)
class Ite(Expr):
    """``ite(cond, then, other)``: ``then`` where ``cond`` holds, else ``other``."""

    cond: Expr
    then: Expr
    other: Expr


@dataclass(frozen=True)
class Call(Expr):
    """A built-in function: one of :data:`FUNCTIONS`."""

    fn: str
    args: tuple[Expr, ...]


class UnsupportedNode(Exception):
    """A walker met a node type it has no method for (a bug, not bad input)."""

    def __init__(self, walker: object, node: Expr):
        super().__init__(f"{type(walker).__name__} cannot handle {type(node).__name__}: {to_text(node)}")
        self.node = node


#: The node kinds of a desugared (checked) tree: what every :class:`ExprWalker` handles.
NODE_KINDS: tuple[type[Expr], ...] = ()  # filled in below, once the classes exist


class ExprWalker:
    """Dispatch ``walk(node)`` to ``walk_<ClassName>(node)`` over :data:`NODE_KINDS`.

    A concrete subclass must define a handler for every node kind; pass
    ``abstract=True`` in the class statement for a base that leaves some to its
    subclasses.
    """

    _handlers: ClassVar[dict[type, str]] = {}

    def __init_subclass__(cls, abstract: bool = False, **kw: Any) -> None:
        super().__init_subclass__(**kw)
        if abstract:
            return
        missing = [k.__name__ for k in NODE_KINDS if not callable(getattr(cls, "walk_" + k.__name__, None))]
        if missing:
            raise TypeError(f"{cls.__name__} has no handler for {', '.join(missing)}")
        cls._handlers = {k: "walk_" + k.__name__ for k in NODE_KINDS}

    def walk(self, node: Expr) -> Any:
        name = self._handlers.get(type(node))
        if name is None:
            raise UnsupportedNode(self, node)
        return getattr(self, name)(node)


def children(node: Expr) -> tuple[Expr, ...]:
    """Direct sub-expressions of ``node``."""
    if isinstance(node, (Unary, Prev)):
        return (node.arg,)
    if isinstance(node, Binary):
        return (node.left, node.right)
    if isinstance(node, Pow):
        return (node.base,)
    if isinstance(node, Ite):
        return (node.cond, node.then, node.other)
    if isinstance(node, Call):
        return node.args
    return ()


def iter_nodes(node: Expr) -> Iterator[Expr]:
    """Every node of the tree, parents before children (iterative: trees can be deep)."""
    stack = [node]
    while stack:
        n = stack.pop()
        yield n
        stack.extend(reversed(children(n)))


_PREC = {"=>": 1, "||": 2, "&&": 3, "!": 4, "<": 5, "<=": 5, ">": 5, ">=": 5, "==": 5,
         "!=": 5, "+": 6, "-": 6, "*": 7, "/": 7, "neg": 8, "**": 9}


_LITERAL_CHARS = 60  # movemo.limits.MAX_LITERAL_CHARS (not imported: limits imports errors, a cycle risk)
_CHUNK = 30


def _int_text(n: int, room: int = 0) -> str:
    """``n >= 0`` as text that parses back to exactly ``n``: one literal while it fits the
    literal limit (less ``room`` characters), else a sum of ``<digits>e<k>`` chunks (real-typed, exact)."""
    s = str(n)
    if len(s) + room <= _LITERAL_CHARS:
        return s
    terms = [f"{int(s[max(0, e - _CHUNK):e])}e{len(s) - e}" for e in range(len(s), 0, -_CHUNK)
             if int(s[max(0, e - _CHUNK):e])]
    return "(" + " + ".join(reversed(terms)) + ")"


def _num_text(v: Fraction) -> str:
    sign = "-" if v < 0 else ""
    if v.denominator == 1:
        return sign + _int_text(abs(v.numerator))
    try:
        f = float(v)
    except OverflowError:  # beyond float64 (an exact value of exp(exp(6.6))): the fraction
        f = math.inf
    if math.isfinite(f) and Fraction(repr(f)) == v:
        return repr(f)
    return f"({sign}{_int_text(abs(v.numerator))}/{_int_text(v.denominator)})"


def to_text(node: Expr, parent_prec: int = 0, typed: bool = False) -> str:
    """Expression text in movemo's syntax (parseable again). ``typed``: a real-typed integral
    literal is written ``2.0``, so that the text parses to the same types (an imported model's
    YAML), where a report writes ``2``."""
    if isinstance(node, Num):
        v = node.value
        t = _num_text(v)
        if typed and node.ty == REAL and v.denominator == 1:
            t = ("-" if v < 0 else "") + _int_text(abs(v.numerator), room=2)
            t += ".0" if t.lstrip("-").isdigit() else ""
        return f"({t})" if node.value < 0 and parent_prec > 0 else t
    if isinstance(node, BoolLit):
        return "true" if node.value else "false"
    if isinstance(node, Signal):
        return f"prev({node.key})" if node.prev else node.key
    if isinstance(node, (Var, Clock)):
        return node.name
    if isinstance(node, Prev):
        return f"prev({to_text(node.arg, 0, typed)})"
    if isinstance(node, At):
        return f"{node.automaton}.{node.location}"
    if isinstance(node, AutoReward):
        return f"{node.automaton}.reward"
    if isinstance(node, TotalReward):
        return "reward"
    if isinstance(node, Unary):
        p = _PREC["neg" if node.op == "-" else "!"]
        # `!` binds looser than comparisons here but tighter in C: parenthesise for readers.
        inner = to_text(node.arg, 100 if node.op == "!" and isinstance(node.arg, Binary) else p + 1, typed)
        s = ("-" if node.op == "-" else "!") + inner
        return f"({s})" if p < parent_prec else s
    if isinstance(node, Binary):
        p = _PREC[node.op]
        # left-assoc ops: the right child needs parentheses at equal precedence.
        left = to_text(node.left, p + (1 if node.op == "=>" else 0), typed)
        s = f"{left} {node.op} {to_text(node.right, p + (0 if node.op == '=>' else 1), typed)}"
        return f"({s})" if p < parent_prec else s
    if isinstance(node, Pow):
        s = f"{to_text(node.base, _PREC['**'] + 1, typed)} ** {node.exponent}"
        return f"({s})" if _PREC["**"] < parent_prec else s
    if isinstance(node, Ite):
        return f"ite({to_text(node.cond, 0, typed)}, {to_text(node.then, 0, typed)}, {to_text(node.other, 0, typed)})"
    if isinstance(node, Call):  # no arguments: a model function without parameters (an import's)
        return f"{node.fn}({', '.join(to_text(a, 0, typed) for a in node.args)})" if node.args else node.fn
    raise UnsupportedNode("to_text", node)


NODE_KINDS = (Num, BoolLit, Signal, Var, Clock, At, AutoReward, TotalReward, Unary, Binary, Pow,
              Ite, Call)


def rebuild(node: Expr, kids: tuple[Expr, ...]) -> Expr:
    """``node`` with its direct sub-expressions replaced by ``kids`` (same order as
    :func:`children`)."""
    if isinstance(node, Unary):
        return Unary(node.op, kids[0], ty=node.ty)
    if isinstance(node, Prev):
        return Prev(kids[0], ty=node.ty)
    if isinstance(node, Binary):
        return Binary(node.op, kids[0], kids[1], ty=node.ty)
    if isinstance(node, Pow):
        return Pow(kids[0], node.exponent, ty=node.ty)
    if isinstance(node, Ite):
        return Ite(kids[0], kids[1], kids[2], ty=node.ty)
    if isinstance(node, Call):
        return Call(node.fn, tuple(kids), ty=node.ty)
    return node


def as_prev(node: Expr) -> Expr:
    """``prev(node)``: every signal of ``node`` read on the previous step."""
    if isinstance(node, Signal):
        return Signal(node.name, node.index, True, ty=node.ty)
    kids = children(node)
    return rebuild(node, tuple(as_prev(k) for k in kids)) if kids else node


def implies(a: Expr, b: Expr) -> Expr:
    """``a => b`` as the desugared tree writes it: ``!a || b``."""
    if isinstance(a, BoolLit):
        return b if a.value else BoolLit(True, ty=BOOL)
    return Binary("||", Unary("!", a, ty=BOOL), b, ty=BOOL)


def _join_ty(a: Expr, b: Expr) -> str:
    return INT if a.ty == INT and b.ty == INT else REAL


def _fold(fn: str, args: tuple[Expr, ...]) -> Expr:
    acc = args[0]
    for x in args[1:]:
        acc = Call(fn, (acc, x), ty=_join_ty(acc, x))
    return acc


def desugar(node: Expr) -> Expr:
    """The same expression in the node kinds of :data:`NODE_KINDS` (float64 meaning kept
    bit for bit, SPEC section 2):

    - ``prev(e)``: ``e`` with every signal marked ``prev``;
    - ``a => b``: ``!a || b``;
    - ``clamp(x, lo, hi)``: ``min(max(x, lo), hi)``;
    - ``min``/``max`` of more than two arguments: folded left into binary calls;
    - ``x ** -n``: ``1 / x ** n``.

    Idempotent; the checker applies it once to every expression it returns.
    """
    kids = children(node)
    if not kids:
        return node
    new = tuple(desugar(k) for k in kids)
    if isinstance(node, Prev):
        return as_prev(new[0])
    if isinstance(node, Binary) and node.op == "=>":
        return implies(new[0], new[1])
    if isinstance(node, Call) and node.fn == "clamp":
        return _fold("min", (_fold("max", new[:2]), new[2]))
    if isinstance(node, Call) and node.fn in ("min", "max") and len(new) != 2:
        return _fold(node.fn, new)
    if isinstance(node, Pow) and node.exponent < 0:
        return Binary("/", Num(Fraction(1), ty=INT), Pow(new[0], -node.exponent, ty=new[0].ty), ty=REAL)
    return node if new == kids else rebuild(node, new)


@dataclass(frozen=True)
class Reads:
    """What an expression reads (flat signal keys)."""

    signals: frozenset[str] = frozenset()        # on this step
    prev_signals: frozenset[str] = frozenset()   # under prev(...)
    variables: frozenset[str] = frozenset()
    clocks: frozenset[str] = frozenset()
    locations: frozenset[str] = frozenset()      # automata whose location is read (Auto.Loc)
    rewards: frozenset[str] = frozenset()        # automata whose reward is read (Auto.reward)
    total: bool = False                          # the combined reward

    @property
    def all_signals(self) -> frozenset[str]:
        return self.signals | self.prev_signals

    @property
    def automata(self) -> frozenset[str]:
        """Automata read at all (their location or their reward)."""
        return self.locations | self.rewards

    @property
    def state(self) -> bool:
        """Whether anything but signals and constants is read."""
        return bool(self.variables or self.clocks or self.locations or self.rewards or self.total)

    def __or__(self, other: Reads) -> Reads:
        return Reads(self.signals | other.signals, self.prev_signals | other.prev_signals,
                     self.variables | other.variables, self.clocks | other.clocks,
                     self.locations | other.locations, self.rewards | other.rewards,
                     self.total or other.total)


def reads(*exprs: Expr | None) -> Reads:
    """What ``exprs`` read (``None`` entries are skipped)."""
    sig: set[str] = set()
    prev: set[str] = set()
    var: set[str] = set()
    clk: set[str] = set()
    loc: set[str] = set()
    rew: set[str] = set()
    total = False
    for e in exprs:
        if e is None:
            continue
        for n in iter_nodes(e):
            if isinstance(n, Signal):
                (prev if n.prev else sig).add(n.key)
            elif isinstance(n, Var):
                var.add(n.name)
            elif isinstance(n, Clock):
                clk.add(n.name)
            elif isinstance(n, At):
                loc.add(n.automaton)
            elif isinstance(n, AutoReward):
                rew.add(n.automaton)
            elif isinstance(n, TotalReward):
                total = True
            elif isinstance(n, Prev):  # a hand-built, not desugared tree
                inner = reads(n.arg)
                prev |= inner.all_signals
    return Reads(frozenset(sig), frozenset(prev), frozenset(var), frozenset(clk), frozenset(loc),
                 frozenset(rew), total)
