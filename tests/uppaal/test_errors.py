"""Constructs outside the subset are errors at their line in the XML, never dropped."""

from pathlib import Path

import pytest
from click.testing import CliRunner

from movemo.cli import cli
from movemo.errors import ModelError
from movemo.uppaal.importer import imports_uppaal

FIX = Path(__file__).resolve().parent / "fixtures"
BASE = (FIX / "fig1_clock.xml").read_text()


def _variant(old: str, new: str) -> str:
    assert old in BASE, old
    return BASE.replace(old, new, 1)


def _line_of(text: str, marker: str) -> int:
    return text[:text.index(marker)].count("\n") + 1


CASES = [
    # (old, new, marker on the expected line, words in the message)
    ("broadcast chan event;", "chan event;", "event!", "not a broadcast channel"),
    ("        r = -1;", "        for (i = 0; i &lt; 3; i++) r = -1;", "for (i", "loops"),
    ("double shaped = 0.0;", "double shaped = 0.0;\nint hist[3];", "int hist[3]", "arrays are only supported"),
    ('<label kind="guard" x="-40" y="-60">x &gt; limit</label>',
     '<label kind="select" x="0" y="0">k : int[0, 2]</label><label kind="guard" x="-40" y="-60">x &gt; limit</label>',
     "k : int[0, 2]", "select"),
    ('<name x="126" y="-34">high</name>', '<name x="126" y="-34">high</name><committed/>', "<committed/>",
     "committed location"),
    ('<name x="5" y="5">RewardT</name>', '<name x="5" y="5">RewardT</name><parameter>int id</parameter>',
     "Reward = RewardT();", "takes 1 parameter(s), got 0"),
    ('<name x="5" y="5">RewardT</name>', '<name x="5" y="5">RewardT</name><parameter>int id[2]</parameter>',
     "id[2]", "array parameters"),
    ("r = 1 - time / 10;", "r = 1 - v / 10;", "v / 10", "integer division"),
    ("r = 1 - time / 10;", "r = 1 - log(time);", "log(time)", "log"),
    ("<formula>A[] reward == 1 || reward == -1</formula>", "<formula>Pr[&lt;=10](&lt;&gt; reward == 1)</formula>",
     "Pr[", "A[]"),  # A<>, E[], -->, sup, inf import since issue 13 (tests/uppaal/test_query_kinds.py)
    ("reward = 1, shaped = rewardFor(x, stay)</label>\n\t\t\t<nail x=\"-170\"",
     "reward = 1, shaped = rewardFor(x, stay), x = 3</label>\n\t\t\t<nail x=\"-170\"", "x = 3", "signal"),
    ('<label kind="synchronisation" x="-220" y="77">event?</label>', "", None, "no synchronisation"),
    ("system Reward, Environment;", "system Reward &lt; Environment;", "system Reward", "priorities"),
    ('<label kind="guard" x="40" y="-43">t == 1</label>',
     '<label kind="guard" x="40" y="-43">t == 1</label><label kind="probability">3</label>',
     'kind="probability"', "probability"),
    ('<label kind="guard" x="40" y="-43">t == 1</label>',
     '<label kind="guard" x="40" y="-43">t == 1</label><label kind="exponentialrate"></label>',
     'kind="exponentialrate"', "exponentialrate"),  # an empty rate label marks stochastic semantics too
    ("<init ref=\"id2\"/>", "<init ref=\"id2\"/><branchpoint id=\"b0\" x=\"0\" y=\"0\"/>", "<branchpoint",
     "branchpoints"),
    ("    return r;\n}", "    x = 2;\n    return r;\n}", "x = 2", "signal"),
    # an environment edge to a location that does not exist (was a KeyError)
    ('<source ref="id2"/>\n\t\t\t<target ref="id2"/>', '<source ref="id2"/>\n\t\t\t<target ref="gone"/>', None,
     "unknown location"),
]


@pytest.mark.parametrize("old,new,marker,words", CASES, ids=[c[3] for c in CASES])
def test_unsupported_construct_located(old, new, marker, words):
    text = _variant(old, new)
    with pytest.raises(ModelError) as err:
        imports_uppaal(text, "bad.xml")
    msg = str(err.value)
    assert msg.startswith("bad.xml:"), msg
    assert words in msg, msg
    if marker:
        expected = _line_of(text, marker)
        assert err.value.pos.line == expected, (msg, expected)


def test_malformed_xml_located():
    with pytest.raises(ModelError, match=r"^bad.xml:3:\d+: malformed XML"):
        imports_uppaal("<nta>\n<declaration>int x;</declaration>\n<template></nta>", "bad.xml")


def test_column_is_exact_through_entities():
    text = _variant("r = 1 - time / 10;", "r = 1 - v &lt; 10 / w;")
    with pytest.raises(ModelError) as err:
        imports_uppaal(text, "bad.xml")
    line = text.splitlines()[err.value.pos.line - 1]
    assert line[err.value.pos.col - 1] == "w", (str(err.value), line)  # unknown name w


def test_cli_exit_2_with_location(tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text(_variant("broadcast chan event;", "chan event;"))
    res = CliRunner().invoke(cli, ["import-uppaal", str(bad), "-o", str(tmp_path / "m.yaml")])
    assert res.exit_code == 2
    assert f"{bad}:" in res.output and "broadcast" in res.output and "Traceback" not in res.output


# The C-like grammar (lark) refuses what movemo cannot translate at the token that says so.
GRAMMAR_CASES = [
    # (entry point, text, column of the error, words in the message)
    ("expr", "a & b", 3, "bitwise operator '&'"),
    ("expr", "a << 2", 3, "bitwise operator '<<'"),
    ("expr", "x <? y", 3, "old min/max operator"),
    ("expr", "x' == 1", 2, "clock rates"),
    ("expr", "~a", 1, "bitwise operator '~'"),
    ("expr", "a /* open", 3, "unterminated /* comment"),
    ("expr", "forall (i : int[0, 2]) a", 1, "forall expressions"),
    ("expr", "(a + b", 7, "expected ')'"),
    ("expr", "1e9999", 1, "exponent"),
    ("list", "x %= 2", 3, "remainder"),
    ("list", "x = 1; y = 2", 6, "unexpected ';'"),
    ("decls", "int a[2] = {1, 2};", 12, "array initialisers"),
    ("decls", "double[0, 1] d;", 1, "only int types take a range"),
    ("decls", "void f() { while (true) { } }", 12, "loops (while)"),
    ("decls", "typedef int[0, 3] small;", 1, "typedef"),
    ("sync", "go[1]!", 3, "channel arrays"),
    ("params", "int &x, double y[3]", 16, "array parameters"),
    ("system", "P = T(); system P < Q;", 19, "process priorities"),
    ("select", "i : double", 1, "select ranges must be int[lo, hi]"),
]


@pytest.mark.parametrize("entry,text,col,words", GRAMMAR_CASES, ids=[c[3] for c in GRAMMAR_CASES])
def test_grammar_refuses_at_the_token(entry, text, col, words):
    from movemo.errors import SourcePos
    from movemo.uppaal import clike

    parse = {"expr": clike.parse_c_expression, "list": clike.parse_expr_list, "decls": clike.parse_declarations,
             "sync": clike.parse_sync, "params": clike.parse_parameters, "system": clike.parse_system,
             "select": clike.parse_select}[entry]
    with pytest.raises(ModelError) as err:
        parse(text, SourcePos("g.xml", 4, 1))
    assert words in err.value.message, err.value.message
    assert (err.value.pos.line, err.value.pos.col) == (4, col), str(err.value)


def test_grammar_keeps_positions_and_precedence():
    from movemo.errors import SourcePos
    from movemo.uppaal.clike import Assign, BinOp, Cond, UnOp, parse_c_expression, parse_expr_list

    e = parse_c_expression("not a || b imply c and d ? 1 : 2", SourcePos("g.xml", 2, 5))
    assert isinstance(e, BinOp) and e.op == "imply" and (e.pos.line, e.pos.col) == (2, 16)
    assert isinstance(e.left, UnOp) and e.left.op == "!"           # `not` binds looser than ||
    assert isinstance(e.right, BinOp) and e.right.op == "&&" and isinstance(e.right.right, Cond)
    (a, b) = parse_expr_list("x := 1 - 2 - 3, y += x * 2 + 1", SourcePos("g.xml", 1, 1))
    assert isinstance(a, Assign) and a.op == "=" and a.value.op == "-" and a.value.left.op == "-"  # left-assoc
    assert isinstance(b, Assign) and b.op == "+=" and b.value.op == "+" and b.value.left.op == "*"
