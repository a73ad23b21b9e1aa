"""UPPAAL queries (``A[]``, ``E<>``, ``A<>``, ``E[]``, ``-->``, ``sup``/``inf``; embedded or in a
``.q`` file) -> movemo properties."""

from __future__ import annotations

import re

from movemo.errors import SourcePos
from movemo.lang.expr import REAL, AutoReward, Expr, Var, children, rebuild
from movemo.uppaal.clike import UppaalError, parse_c_expression
from movemo.uppaal.translate import FALSE, TRUE, Translator, Val, movemo_text

__all__ = ["parse_query_file", "translate_query", "LIVENESS_NOTE"]

_QUERY = re.compile(r"\s*(A\s*\[\s*\]|E\s*<\s*>|A\s*<\s*>|E\s*\[\s*\])")
_BOUND = re.compile(r"\s*(sup|inf)\s*(?:\{(?P<pred>[^{}]*)\})?\s*:")
_OTHER_QUERY = re.compile(r"\s*(bounds\b|Pr\b|simulate\b|saveStrategy\b|loadStrategy\b|control\s*:|"
                          r"strategy\b|E\s*\[|A\s*\[)")
#: UPPAAL's liveness forms are judged over maximal paths (also ones that stop in a deadlock
#: or wait for ever); movemo's over infinite step sequences: said once per import.
LIVENESS_NOTE = ("the queries {kinds} are judged by movemo over infinite step sequences; UPPAAL also counts "
                  "paths that end in a deadlock or wait for ever in a location without an invariant, so its "
                  "answer on the original network may differ")


def parse_query_file(text: str, file: str) -> list[tuple[str, str, SourcePos]]:
    """The queries of a ``.q`` file as (text, the comment right above it, position)."""
    out, pending, in_block = [], [], False
    for n, line in enumerate(text.splitlines(), 1):
        s = line.strip()
        if in_block or s.startswith("/*"):
            body = s if in_block else s[2:]
            end = body.find("*/")
            pending.append(body[:end] if end >= 0 else body)
            in_block = end < 0
        elif s.startswith("//"):
            pending.append(s[2:].strip())
        elif not s:
            pending = []  # a blank line: the comment above belongs to no query
        else:
            out.append((line, " ".join(p.strip() for p in pending if p.strip()), SourcePos(file, n, 1)))
            pending = []
    return out


def translate_query(imp, text: str, pos: SourcePos) -> str:
    """One UPPAAL query as a movemo property: ``A[]``, ``E<>``, ``A<>``, ``E[]``,
    ``p --> q``, ``sup: e``, ``inf: e``, ``sup{p}: e`` (``inf{p}: e``); the rest is a
    located error. ``Env.Idle`` (the post-step location) reads as ``true``."""
    arrow = _top_level(text, "-->")
    if arrow >= 0:
        if _QUERY.match(text) or _BOUND.match(text):
            raise UppaalError("--> takes two state formulas, not A[]/E<>/A<>/E[]/sup/inf queries", pos)
        left = movemo_text(_formula(imp, text[:arrow], pos, 0, "the left side of -->"))
        right = movemo_text(_formula(imp, text[arrow + 3:], pos, arrow + 3, "the right side of -->"))
        _note_liveness(imp, "-->")
        return f"{left} --> {right}"
    b = _BOUND.match(text)
    if b:
        return _bound(imp, text, b, pos)
    m = _QUERY.match(text)
    if not m:
        if _OTHER_QUERY.match(text):
            raise UppaalError(f"query {text.strip()[:40]!r}: movemo checks A[], E<>, A<>, E[], -->, sup: and inf: "
                              "queries only", pos)
        raise UppaalError(f"a query starts with A[], E<>, A<>, E[], sup: or inf: (or is p --> q), got "
                          f"{text.strip()[:40]!r}", pos)
    kind = re.sub(r"\s", "", m.group(1))
    if kind in ("A<>", "E[]"):
        _note_liveness(imp, kind)
    return f"{kind} {movemo_text(_formula(imp, text[m.end():], pos, m.end(), 'a query'))}"


def _formula(imp, body: str, pos: SourcePos, col: int, what: str, want_bool: bool = True,
             env_true: bool = False) -> Expr:
    """A UPPAAL state formula (or, with ``want_bool`` False, a number) as a movemo tree;
    with ``env_true`` every environment location reads as ``true``."""
    if not body.strip():
        raise UppaalError(f"{what} is empty", pos.shifted(0, col))
    member = imp.member
    if env_true:
        def member(proc: str, fld: str, at: SourcePos) -> Val:
            return TRUE if imp.env is not None and proc == imp.env.name and fld in imp.env_locs \
                else imp.member(proc, fld, at)
    tr = Translator(imp._lookup, member)
    v = tr.expr(parse_c_expression(body, pos.shifted(0, col)), None, None, query=True)
    if want_bool:
        tr.want_bool(v, pos, what)
    elif v.ty == "bool":
        raise UppaalError(f"{what} must be a number, got a formula",
                          pos.shifted(0, col + len(body) - len(body.lstrip())))
    # r_X is X's reward after every step: say so
    return _as_rewards(v.expr, imp.reward_variables())


def _as_rewards(e: Expr, reward_vars: dict[str, str]) -> Expr:
    """``e`` with every variable that is an automaton's reward read as ``Auto.reward``."""
    if isinstance(e, Var) and e.name in reward_vars:
        return AutoReward(reward_vars[e.name], ty=REAL)
    kids = children(e)
    return rebuild(e, tuple(_as_rewards(k, reward_vars) for k in kids)) if kids else e


def _bound(imp, text: str, b: re.Match, pos: SourcePos) -> str:
    """``sup: e`` / ``sup{p}: e``; UPPAAL's lists (``sup: a, b``) are one query per expression here."""
    kind, expr = b.group(1), text[b.end():]
    if _top_level(expr, ",", "([", ")]") >= 0:
        raise UppaalError(f"{kind}: with a list of expressions: movemo's {kind} takes one expression "
                          f"(write one {kind} query per expression)",
                          pos.shifted(0, b.end() + len(expr) - len(expr.lstrip())))
    e = movemo_text(_formula(imp, expr, pos, b.end(), f"the expression of {kind}:", want_bool=False))
    pred, col = b.group("pred"), b.start("pred")
    cond = TRUE.expr if pred is None else _formula(imp, pred, pos, col, f"the condition of {kind}")
    if cond == FALSE.expr and _formula(imp, pred, pos, col, "the condition", env_true=True) != FALSE.expr:
        # false only by the environment locations it names (Env.Sampled ...): no step; a literal `false` is fine
        raise UppaalError(f"the condition of {kind} holds in no post-step state (it names an environment "
                          "location other than the one after a step)", pos.shifted(0, col))
    return f"{kind}: {e}" if cond == TRUE.expr else f"{kind}{{{movemo_text(cond)}}}: {e}"


def _top_level(text: str, token: str, opens: str = "([{", closes: str = ")]}") -> int:
    """Index of ``token`` outside the brackets ``opens``/``closes``, or -1."""
    depth = 0
    for i, ch in enumerate(text):
        depth += ch in opens
        depth -= ch in closes
        if depth == 0 and text.startswith(token, i):
            return i
    return -1


def _note_liveness(imp, kind: str) -> None:
    """Remember a liveness query's kind: the import says once how movemo judges them (:data:`LIVENESS_NOTE`)."""
    if kind not in imp.liveness:
        imp.liveness.append(kind)
