"""UPPAAL's C-like language as a lark grammar: the subset movemo translates (the rest refused where
it stands), trees with positions in the XML file, never evaluated (:mod:`movemo.uppaal.translate`).

The limits of :mod:`movemo.limits` are checked before the work: length and bracket nesting before
parsing, literals as they are tokenised, the tree's depth right after (nothing here recurses).
"""

from __future__ import annotations

from contextvars import ContextVar
from dataclasses import dataclass, fields
from functools import lru_cache
from typing import Any, NoReturn

import lark

from movemo.errors import ModelError, MovemoError, SourcePos
from movemo.limits import CHAIN_FOLD, MAX_DEPTH, balanced, check_literal, tree_depth
from movemo.uppaal.xmltree import TextOrigin

__all__ = [
    "UppaalError", "Name", "Number", "BoolConst", "UnOp", "BinOp", "Cond", "CallE", "Index", "Member",
    "Assign", "TypeSpec", "VarDecl", "FuncDef", "If", "Return",
    "Block", "Instantiation", "SystemDecl", "parse_c_expression", "parse_expr_list", "parse_declarations",
    "parse_select", "parse_sync", "parse_system", "parse_parameters", "parse_instantiations", "walk_nodes",
]

MAX_LABEL_CHARS = 200_000
# Nested brackets in one label, as many as movemo's own expressions may have (so an
# exported model imports again); conditionals, assignments and statements nest in the
# tree, which is at most movemo's depth plus room for what wraps an expression in UPPAAL
# (an assignment, the statements of a function body) that the translation removes again.
MAX_NESTING = MAX_DEPTH
MAX_TREE_DEPTH = MAX_DEPTH + 16


class UppaalError(ModelError):
    """An UPPAAL model uses something movemo cannot translate (or is malformed)."""


# -- nodes -----------------------------------------------------------------------------
@dataclass(frozen=True)
class Name:
    id: str
    pos: SourcePos


@dataclass(frozen=True)
class Number:
    text: str
    pos: SourcePos


@dataclass(frozen=True)
class BoolConst:
    value: bool
    pos: SourcePos


@dataclass(frozen=True)
class UnOp:
    op: str        # "-", "+", "!"
    arg: Any
    pos: SourcePos


@dataclass(frozen=True)
class BinOp:
    op: str        # + - * / % < <= > >= == != && || imply
    left: Any
    right: Any
    pos: SourcePos


@dataclass(frozen=True)
class Cond:
    cond: Any
    then: Any
    other: Any
    pos: SourcePos


@dataclass(frozen=True)
class CallE:
    fn: str
    args: tuple
    pos: SourcePos


@dataclass(frozen=True)
class Index:
    base: Any
    index: Any
    pos: SourcePos


@dataclass(frozen=True)
class Member:
    """``P.loc`` (a process location, in queries) or ``P.x`` (a process-local variable)."""

    obj: str
    field: str
    pos: SourcePos


@dataclass(frozen=True)
class Assign:
    op: str        # "=" (":=" is normalised to "="), "+=", "-=", "*=", "/="
    target: Any
    value: Any
    pos: SourcePos


@dataclass(frozen=True)
class TypeSpec:
    base: str                      # int double bool clock chan void
    lo: Any = None                 # int[lo, hi]
    hi: Any = None
    const: bool = False
    broadcast: bool = False
    urgent: bool = False
    meta: bool = False
    pos: SourcePos | None = None


@dataclass(frozen=True)
class VarDecl:
    """A declaration (also a local one, a statement) or a parameter (``ref``: ``int &x``)."""

    type: TypeSpec
    name: str
    dims: tuple                    # array dimensions (expressions)
    init: Any
    pos: SourcePos
    ref: bool = False


class If(Cond):
    """``if (cond) then [else other]`` (``other`` None without ``else``)."""


@dataclass(frozen=True)
class Return:
    value: Any
    pos: SourcePos


@dataclass(frozen=True)
class Block:
    stmts: tuple
    pos: SourcePos


@dataclass(frozen=True)
class FuncDef:
    ret: TypeSpec
    name: str
    params: tuple                  # VarDecl
    body: Block
    pos: SourcePos


@dataclass(frozen=True)
class Instantiation:
    """``P = T(args);`` in the system declarations."""

    name: str
    template: str
    args: tuple
    pos: SourcePos


@dataclass(frozen=True)
class SystemDecl:
    """The ``system`` label: its declarations, instantiations and the process list."""

    decls: tuple = ()              # VarDecl / FuncDef
    instantiations: tuple = ()     # Instantiation
    processes: tuple = ()          # (name, pos)
    pos: SourcePos | None = None


# -- the grammar -------------------------------------------------------------------------
# Operators are named terminals (kept in the tree, with their positions); keywords are
# string terminals, which lark's lexer tells apart from names (`iffy` is a NAME).
# Precedence, loosest first: imply, or, and, not (UPPAAL's keyword operators), then C's
# assignment, ?:, ||, &&, bitwise (refused), equality, relations, + -, * / %, unary, postfix.
GRAMMAR = r"""
expr_: expr
list_: [expr ("," expr)*]
decls_: top*
system_: (top | inst)* system_line
insts_: (top | inst)*
select_: sel_item ("," sel_item)*
sync_: NAME [LSQB expr "]"] (BANG | QMARK)
params_: [param ("," param)*]

?expr: kw_imply
?kw_imply: kw_or (IMPLY kw_or)*
?kw_or: kw_and (KW_OR kw_and)*
?kw_and: kw_not (KW_AND kw_not)*
?kw_not: KW_NOT kw_not                     -> prefix
       | assign
?assign: ternary ASSIGNOP assign
       | ternary
?ternary: lor QMARK expr ":" ternary       -> cond
        | lor
?lor: land (OROR land)*
?land: bits (ANDAND bits)*
?bits: eq ((BITOP | AMP) eq)*
?eq: rel (EQOP rel)*
?rel: add (RELOP add)*
?add: mul ((PLUS | MINUS) mul)*
?mul: unary ((STAR | SLASH | PERCENT) unary)*
?unary: (MINUS | PLUS | BANG | INCDEC) unary  -> prefix
      | postfix
?postfix: atom
        | postfix LSQB expr "]"            -> index
        | postfix DOT NAME                 -> member
        | NAME "(" [expr ("," expr)*] ")"  -> call
        | postfix INCDEC                   -> postfix_op
?atom: NUMBER                              -> number
     | TRUE                                -> boolean
     | FALSE                               -> boolean
     | NAME                                -> name
     | REFUSED                             -> refused
     | "(" expr ")"

type: prefix_word* base_type ["[" expr "," expr "]"]
!?prefix_word: "const" | "broadcast" | "urgent" | "meta"
!?base_type: "int" | "double" | "bool" | "clock" | "chan" | "void"
?top: var_decls | function | ";"           -> empty
var_decls: type var_item ("," var_item)* ";"
var_item: NAME dim* [(ASSIGNOP) (expr | array_init)]
array_init: LBRACE [expr ("," expr)*] "}"
?dim: "[" expr "]"
function: type NAME "(" [param ("," param)*] ")" block
param: type [AMP] NAME dim*
inst: NAME ASSIGNOP NAME "(" [expr ("," expr)*] ")" ";"
system_line: "system" NAME ((COMMA | RELOP) NAME)* ";"
sel_item: NAME ":" type

block: LBRACE stmt* "}"
?stmt: block
     | SEMI                                -> empty_stmt
     | "if" "(" expr ")" stmt ["else" stmt]  -> if_
     | "return" [expr] ";"                 -> return_
     | type var_item ("," var_item)* ";"   -> decl_stmt
     | expr ";"

TRUE: "true"
FALSE: "false"
IMPLY: "imply"
KW_OR: "or"
KW_AND: "and"
KW_NOT: "not"
ASSIGNOP: "=" | ":=" | "+=" | "-=" | "*=" | "/=" | "%="
OROR.4: "||"
ANDAND.4: "&&"
AMP: "&"
BITOP.3: "|" | "^" | "<<" | ">>"
EQOP.2: "==" | "!="
RELOP.2: "<=" | ">=" | "<" | ">"
INCDEC.2: "++" | "--"
PLUS: "+"
MINUS: "-"
STAR: "*"
SLASH: "/"
PERCENT: "%"
BANG: "!"
QMARK: "?"
DOT: "."
LSQB: "["
LBRACE: "{"
COMMA: ","
SEMI: ";"
REFUSED.3: "<?" | ">?" | "~" | "'"
NUMBER: /(\d+\.\d*|\.\d+|\d+)([eE][-+]?\d+)?/
NAME: /[A-Za-z_][A-Za-z_0-9]*/
%ignore /[ \t\r\n]+/
%ignore /\/\/[^\n]*/
%ignore /\/\*(.|\n)*?\*\//
"""

_STARTS = ("expr_", "list_", "decls_", "system_", "insts_", "select_", "sync_", "params_")

#: UPPAAL words outside the subset: refused where the tokeniser meets them.
_REFUSED_WORDS = {
    "for": "loops (for) are not supported: movemo translates straight-line code with if/else and return",
    "while": "loops (while) are not supported: movemo translates straight-line code with if/else and return",
    "do": "loops (do-while) are not supported: movemo translates straight-line code with if/else and return",
    "typedef": "typedef is not supported",
    "struct": "structs are not supported",
    "forall": "forall expressions are not supported",
    "exists": "exists expressions are not supported",
    "sum": "sum expressions over ranges are not supported",
    "switch": "switch is not supported (use if/else)",
    "break": "break is not supported",
    "continue": "continue is not supported",
    "scalar": "scalar sets are not supported",
    "string": "strings are not supported",
    "priority": "channel or process priorities are not supported",
    "import": "import of external libraries is not supported",
    "deadlock": "deadlock has no movemo counterpart",
    "%=": "the remainder operator % is not supported",
    "<?": "the old min/max operator '<?' is not supported (use fmin/fmax)",
    ">?": "the old min/max operator '>?' is not supported (use fmin/fmax)",
    "'": "clock rates (x') are not supported",
    "~": "bitwise operator '~' is not supported",
}
_KEYWORD_OP = {"imply": "imply", "or": "||", "and": "&&", "not": "!"}
_ASSOCIATIVE = ("+", "*", "&&", "||")
_EXPECTED = {"SEMICOLON": "';'", "SEMI": "';'", "RPAR": "')'", "LPAR": "'('", "RSQB": "']'", "RBRACE": "'}'",
             "COMMA": "','", "COLON": "':'", "NAME": "a name", "NUMBER": "a number"}


#: (text, origin) of the label being parsed, for the tokeniser's checks
_LABEL: ContextVar[tuple[str, TextOrigin]] = ContextVar("_LABEL")


def _check_token(tok: lark.Token) -> lark.Token:
    """Every literal is checked as it is read (before anything converts it); words and
    operators outside the subset are refused where they stand."""
    text, origin = _LABEL.get()
    if tok.type == "NUMBER":
        check_literal(str(tok), _at(origin, tok), UppaalError)
    elif tok.type == "SLASH" and text.startswith("/*", tok.start_pos or 0):
        _fail("unterminated /* comment", _at(origin, tok))  # a closed one is skipped
    elif str(tok) in _REFUSED_WORDS:
        _fail(_REFUSED_WORDS[str(tok)], _at(origin, tok))
    return tok


@lru_cache(maxsize=1)
def _parser() -> lark.Lark:
    # NAME last: lark 1.3 chains a user callback after its keyword callback with a closure
    # over its loop variable, which then holds the last terminal of this dict.
    checked = dict.fromkeys(("NUMBER", "SLASH", "ASSIGNOP", "REFUSED", "NAME"), _check_token)
    return lark.Lark(GRAMMAR, parser="lalr", lexer="basic", start=list(_STARTS), propagate_positions=True,
                     maybe_placeholders=True, lexer_callbacks=checked)


def _chain(terms: list, ops: list[str], positions: list):
    """``t0 op1 t1 op2 t2 ...`` left-associated; long chains of one associative
    operator (``-`` as ``+ (-t)``) balanced, so a 1,000-term sum is 10 deep."""
    if len(terms) > CHAIN_FOLD and set(ops) <= {"+", "-"}:
        terms = [terms[0]] + [t if o == "+" else UnOp("-", t, p) for t, o, p in zip(terms[1:], ops, positions)]
        ops = ["+"] * len(ops)
    if len(terms) > CHAIN_FOLD and len(set(ops)) == 1 and ops[0] in _ASSOCIATIVE:
        items = list(zip(terms, [None] + positions))
        return balanced(items, lambda a, b: (BinOp(ops[0], a[0], b[0], b[1]), a[1]))[0]
    left = terms[0]
    for t, o, p in zip(terms[1:], ops, positions):
        left = BinOp(o, left, t, p)
    return left


def _incdec(op: str, target, pos: SourcePos) -> Assign:
    """``n++`` / ``--n`` as the update it is: ``n += 1`` / ``n -= 1``."""
    return Assign(op[0] + "=", target, Number("1", pos), pos)


def _fail(msg: str, pos: SourcePos | None) -> NoReturn:
    raise UppaalError(msg, pos)


@lark.v_args(inline=True)
class _ToNodes(lark.visitors.Transformer_NonRecursive):
    """lark tree -> the node dataclasses above, positions in the XML file."""

    def __init__(self, origin: TextOrigin):
        super().__init__()
        self.origin = origin

    def at(self, where) -> SourcePos:
        return _at(self.origin, where)

    # expressions
    def _binary(self, *items):
        for op in items[1::2]:
            if op.type in ("BITOP", "AMP"):
                _fail(f"bitwise operator {str(op)!r} is not supported", self.at(op))
        return _chain(list(items[::2]), [_KEYWORD_OP.get(str(o), str(o)) for o in items[1::2]],
                      [self.at(o) for o in items[1::2]])

    kw_imply = kw_or = kw_and = lor = land = bits = eq = rel = add = mul = _binary

    def prefix(self, op, arg):
        text = _KEYWORD_OP.get(str(op), str(op))
        return _incdec(text, arg, self.at(op)) if text in ("++", "--") else UnOp(text, arg, self.at(op))

    def assign(self, target, op, value):
        return Assign("=" if str(op) in ("=", ":=") else str(op), target, value, self.at(op))

    def cond(self, c, q, a, b):
        return Cond(c, a, b, self.at(q))

    def index(self, base, bracket, idx):
        return Index(base, idx, self.at(bracket))

    def member(self, obj, dot, field):
        if not isinstance(obj, Name):
            _fail("only Process.name is supported after '.'", self.at(dot))
        return Member(obj.id, str(field), obj.pos)

    def call(self, fn, *args):
        return CallE(str(fn), tuple(a for a in args if a is not None), self.at(fn))

    def postfix_op(self, target, op):
        return _incdec(str(op), target, self.at(op))

    def number(self, tok):
        return Number(str(tok), self.at(tok))

    def boolean(self, tok):
        return BoolConst(str(tok) == "true", self.at(tok))

    def name(self, tok):
        return Name(str(tok), self.at(tok))

    def refused(self, tok):
        _fail(_REFUSED_WORDS[str(tok)], self.at(tok))

    # declarations
    @lark.v_args(inline=False, meta=True)
    def type(self, meta, children):
        *words, base, lo, hi = children
        if lo is not None and str(base) != "int":
            _fail(f"only int types take a range ({base}[...])", self.at(base))
        return TypeSpec(str(base), lo, hi, "const" in words, "broadcast" in words, "urgent" in words,
                        "meta" in words, self.at(meta))

    def var_item(self, name, *rest):
        *dims, op, init = rest
        if op is not None and str(op) not in ("=", ":="):
            _fail(f"expected '=' in a declaration, found {str(op)!r}", self.at(op))
        return lambda ty: VarDecl(ty, str(name), tuple(dims), init, self.at(name))

    def array_init(self, brace, *items):
        _fail("array initialisers {...} are not supported", self.at(brace))

    def var_decls(self, ty, *items):
        return [make(ty) for make in items]

    def function(self, ret, name, *rest):
        *params, body = rest
        return FuncDef(ret, str(name), tuple(p for p in params if p is not None), body, self.at(name))

    def param(self, ty, amp, name, *dims):
        if dims:
            _fail("array parameters are not supported", self.at(name))
        return VarDecl(ty, str(name), (), None, self.at(name), amp is not None)

    def empty(self, *_):
        return []

    def inst(self, name, op, template, *args):
        return Instantiation(str(name), str(template), tuple(a for a in args if a is not None), self.at(name))

    @lark.v_args(inline=False, meta=True)
    def system_line(self, meta, items):
        for sep in items[1::2]:
            if str(sep) != ",":
                _fail("process priorities (`<` in the system line) are not supported", self.at(sep))
        return meta, [(str(n), self.at(n)) for n in items[::2]]

    def sel_item(self, name, ty):
        if ty.base != "int" or ty.lo is None:
            _fail("select ranges must be int[lo, hi] (scalar sets and types are not supported)", self.at(name))
        return (str(name), ty.lo, ty.hi, self.at(name))

    # statements
    def block(self, brace, *stmts):
        return Block(tuple(stmts), self.at(brace))

    def empty_stmt(self, tok):
        return Block((), self.at(tok))

    @lark.v_args(inline=False, meta=True)
    def if_(self, meta, children):
        c, then, other = children
        return If(c, then, other, self.at(meta))

    @lark.v_args(inline=False, meta=True)
    def return_(self, meta, children):
        return Return(children[0], self.at(meta))

    @lark.v_args(inline=False, meta=True)
    def decl_stmt(self, meta, children):
        ty, *items = children
        return Block(tuple(make(ty) for make in items), self.at(meta))  # each VarDecl a statement


def _origin(text: str, base: TextOrigin | SourcePos) -> TextOrigin:
    """Where each offset of ``text`` is in the file: a label's own origin (exact through
    entities), or one chunk starting at ``base`` (a mapping file, a query)."""
    return base if isinstance(base, TextOrigin) else TextOrigin([0], [base], [text])


def _at(origin: TextOrigin, where) -> SourcePos:
    """Where a token (or a tree's meta, or an offset) starts in the file."""
    return origin.at(where if isinstance(where, int) else getattr(where, "start_pos", None) or 0)


def _precheck(text: str, origin: TextOrigin) -> None:
    """The limits before the work: length and bracket nesting (literals: as they are read)."""
    if len(text) > MAX_LABEL_CHARS:
        _fail(f"text too long ({len(text)} characters)", _at(origin, 0))
    if sum(text.count(b) for b in "([{") <= MAX_NESTING:
        return
    depth = 0
    for i, ch in enumerate(text):
        if ch in "([{":
            depth += 1
            if depth > MAX_NESTING:
                _fail(f"nested too deeply (more than {MAX_NESTING} levels of parentheses, conditionals "
                      "and statements)", _at(origin, i))
        elif ch in ")]}":
            depth -= 1


def _children(node) -> list:
    out = []
    for f in fields(node):
        v = getattr(node, f.name)
        for x in (v if isinstance(v, tuple) else (v,)):
            if hasattr(x, "__dataclass_fields__") and not isinstance(x, SourcePos):
                out.append(x)
    return out


def walk_nodes(node):
    """Every node of a tree, parents first (iterative: trees can be deep)."""
    stack = [node]
    while stack:
        n = stack.pop()
        yield n
        stack.extend(_children(n))


def _check_depth(result) -> None:
    """Refuse a tree deeper than MAX_TREE_DEPTH (every walker of it recurses)."""
    stack = [result]
    while stack:
        v = stack.pop()
        if isinstance(v, (list, tuple)):
            stack.extend(v)
        elif hasattr(v, "__dataclass_fields__") and not isinstance(v, SourcePos):
            _, deep = tree_depth(v, _children, limit=MAX_TREE_DEPTH)
            if deep is not None:
                _fail(f"nested too deeply (more than {MAX_TREE_DEPTH} levels of operators and statements)",
                      getattr(deep, "pos", None))


def _parse(text: str, base: TextOrigin | SourcePos, start: str) -> list:
    origin = _origin(text, base)
    token = _LABEL.set((text, origin))
    try:
        _precheck(text, origin)
        result = _ToNodes(origin).transform(_parser().parse(text, start=start))
    except lark.exceptions.VisitError as e:
        if isinstance(e.orig_exc, MovemoError):
            raise UppaalError(e.orig_exc.message, e.orig_exc.pos) from None
        raise
    except lark.exceptions.UnexpectedInput as e:
        raise _syntax_error(text, origin, e) from None
    finally:
        _LABEL.reset(token)
    children = result.children
    _check_depth(children)
    return children


def _syntax_error(text: str, origin: TextOrigin, e: lark.exceptions.UnexpectedInput) -> UppaalError:
    if isinstance(e, lark.exceptions.UnexpectedCharacters):
        at = e.pos_in_stream or 0
        return UppaalError(f"unexpected character {text[at]!r}", _at(origin, at))
    tok = getattr(e, "token", None)
    if tok is None or tok.type == "$END":
        where, found = _at(origin, len(text.rstrip())), "end of text"
    else:
        where, found = _at(origin, tok), repr(str(tok))
    wanted = sorted(_EXPECTED.get(t, "") for t in getattr(e, "expected", ()) or ())
    hint = f" (expected {' or '.join(w for w in wanted if w)})" if 0 < len(wanted) <= 4 and all(wanted) else ""
    return UppaalError(f"unexpected {found}{hint}", where)


# -- entry points --------------------------------------------------------------------------
def parse_c_expression(text: str, base):
    """One expression (a guard, an invariant, a query body)."""
    return _parse(text, base, "expr_")[0]


def parse_expr_list(text: str, base) -> list:
    """Comma-separated expressions (an assignment label: ``x := 1, y = 2, f()``)."""
    return [e for e in _parse(text, base, "list_") if e is not None]


def _flat(items) -> list:
    return [d for item in items for d in (item if isinstance(item, list) else [item])]


def parse_declarations(text: str, base) -> list:
    """Variable, constant, channel, clock and function declarations."""
    return _flat(_parse(text, base, "decls_"))


def parse_select(text: str, base) -> list[tuple[str, Any, Any, SourcePos]]:
    """A select label ``i : int[0, 10], j : int[-2, 2]`` as (name, lo, hi, pos)."""
    return _parse(text, base, "select_")


def parse_sync(text: str, base) -> tuple[str, str, SourcePos]:
    """A synchronisation label ``event!`` or ``event?`` as (channel, '!' or '?', pos)."""
    name, bracket, _index, direction = _parse(text, base, "sync_")
    origin = _origin(text, base)
    if bracket is not None:
        _fail("channel arrays are not supported", _at(origin, bracket))
    return str(name), str(direction), _at(origin, name)


def parse_parameters(text: str, base) -> list[VarDecl]:
    """A template's parameter label: ``const int id, broadcast chan &step``."""
    return [p for p in _parse(text, base, "params_") if p is not None]


def _split(items) -> tuple[list, list]:
    flat = _flat(items)
    return ([d for d in flat if not isinstance(d, Instantiation)], [d for d in flat if isinstance(d, Instantiation)])


def parse_instantiations(text: str, base) -> tuple[list, list]:
    """An ``<instantiation>`` element (older files): declarations and ``P = T(...);``."""
    return _split(_parse(text, base, "insts_"))


def parse_system(text: str, base) -> SystemDecl:
    """The system label: declarations, ``P = T(...);`` and ``system A, B;``."""
    *items, (kw, procs) = _parse(text, base, "system_")
    decls, insts = _split(items)
    return SystemDecl(tuple(decls), tuple(insts), tuple(procs), _at(_origin(text, base), kw))
