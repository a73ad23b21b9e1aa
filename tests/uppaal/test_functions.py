"""C-like functions, run symbolically, against the same code written in Python."""

import itertools
from xml.sax.saxutils import escape

import pytest

from movemo.errors import ModelError
from movemo.semantics import Interpreter
from movemo.uppaal.importer import imports_uppaal


def network(declarations: str, assignment: str, guard: str = "") -> str:
    """Environment sampling a in [-5, 5] and b in [0, 4] (integers); one automaton, one edge."""
    g = f'<label kind="guard">{escape(guard)}</label>' if guard else ""
    return f"""<nta><declaration>broadcast chan event;
int a; int b;
{escape(declarations)}</declaration>
<template><name>Env</name><location id="e"><name>s</name></location><init ref="e"/>
<transition><source ref="e"/><target ref="e"/><label kind="select">i : int[-5, 5], j : int[0, 4]</label>
<label kind="synchronisation">event!</label><label kind="assignment">a = i, b = j</label></transition></template>
<template><name>R</name><location id="r"><name>s0</name></location><init ref="r"/>
<transition><source ref="r"/><target ref="r"/>{g}<label kind="synchronisation">event?</label>
<label kind="assignment">{escape(assignment)}</label></transition></template>
<system>system Env, R;</system></nta>"""


def run(xml: str, a: int, b: int, steps: int = 1) -> dict:
    it = Interpreter(imports_uppaal(xml, "f.xml").model)
    for _ in range(steps):
        res = it.step({"a": a, "b": b})
    return res.variables


GRID = list(itertools.product(range(-5, 6), range(5)))

NESTED = """
double y = 0.0;
double f(int x, int k) {
    double acc = 0;
    int n = k;
    if (x < 0) {
        if (k == 0) return -1;
        acc = x * 2.0;
        n += 1;
    } else if (x == 0) {
        return 0.5;
    } else {
        acc = x;
        n++;
    }
    acc = acc + n;
    if (acc > 4) { acc = 4; }
    return acc / 2;
}"""


def f_reference(x, k):
    if x < 0:
        if k == 0:
            return -1
        acc, n = x * 2.0, k + 1
    elif x == 0:
        return 0.5
    else:
        acc, n = x, k + 1
    acc = acc + n
    if acc > 4:
        acc = 4
    return acc / 2


@pytest.mark.parametrize("a,b", GRID)
def test_nested_if_else_and_early_returns(a, b, nested_model):
    it = Interpreter(nested_model)
    assert it.step({"a": a, "b": b}).variables["y"] == f_reference(a, b)


@pytest.fixture(scope="module")
def nested_model():
    r = imports_uppaal(network(NESTED, "y = f(a, b)"), "f.xml")
    assert [f[0] for f in r.model.functions] == ["f"]   # a pure function stays a movemo function
    return r.model


VOID = """
int count = 0;
double lo = 0.0, hi = 0.0;
void track(int x) {
    if (x < lo) lo = x;
    if (x > hi) { hi = x; count = count + 1; }
    if (x == 0) return;
    count += 1;
}"""


def test_void_function_writes_globals_over_steps():
    xml = network(VOID, "track(a)")
    it = Interpreter(imports_uppaal(xml, "v.xml").model)
    lo = hi = 0.0
    count = 0
    for a in [2, -3, 0, 5, 1, -4, 0]:
        # the Python twin of track(a)
        if a < lo:
            lo = a
        if a > hi:
            hi, count = a, count + 1
        if a != 0:
            count += 1
        res = it.step({"a": a, "b": 0})
        assert (res.variables["lo"], res.variables["hi"], res.variables["count"]) == (lo, hi, count)


def test_sequential_assignments_in_a_label():
    v = run(network("int p = 1; int q = 0; double d = 0.0;", "p := p + 3, q = p * 2, p++, d += a * q"), 3, 0)
    assert (v["p"], v["q"], v["d"]) == (5, 8, 24)   # p = 1 + 3, q = 4 * 2, p = 5, d = 0 + 3 * 8


@pytest.mark.parametrize("label,want", [("n++", 1), ("++n", 1), ("n--", -1), ("--n", -1), ("n++, n++", 2),
                                        ("n += 1, n--", 0), ("d++", None)])
def test_increments_are_updates_by_one(label, want):
    # n++ / --n are n += 1 / n -= 1 (the same update, before and after the C-like parse)
    xml = network("int n = 0; double d = 0.5;", label)
    v = run(xml, 0, 0, steps=2)
    assert v["n"] == 2 * (want or 0) and v["d"] == (2.5 if want is None else 0.5)


def test_increment_of_a_boolean_is_an_error():
    with pytest.raises(ModelError, match=r"f.xml:\d+:\d+: the left operand of \+ must be a number"):
        imports_uppaal(network("bool f = false;", "f++"), "f.xml")


def test_int_variable_from_a_signal_is_an_error():
    # movemo's signals are reals over their whole range: p would not stay an integer
    with pytest.raises(ModelError, match=r"f.xml:\d+:\d+: int variable p cannot be assigned a real expression"):
        imports_uppaal(network("int p = 0;", "p = p + a"), "f.xml")


def test_function_reading_a_global_written_earlier_in_the_caller():
    decls = "double g = 0; double h = 0;\ndouble twice() { return g * 2; }\nvoid both(int x) { g = x; h = twice(); }"
    v = run(network(decls, "both(a)"), 4, 0)
    assert (v["g"], v["h"]) == (4, 8)   # twice() sees the new g: inlined, not called


def test_swap_needs_an_order():
    decls = "int u = 1; int w = 2;\nvoid swap() { int t = u; u = w; w = t; }"
    with pytest.raises(ModelError, match="each other's old values"):
        imports_uppaal(network(decls, "swap()"), "s.xml")


def test_function_guard_and_ternary():
    decls = "int hits = 0;\nbool far(int x, int lim) { return x > lim || x < -lim; }"
    xml = network(decls, "hits = hits + (b > 2 ? 10 : 1)", guard="far(a, 3)")
    it = Interpreter(imports_uppaal(xml, "g.xml").model)
    seq = [(4, 3), (1, 0), (-5, 0), (2, 4)]
    expected, hits = [], 0
    for a, b in seq:
        if a > 3 or a < -3:
            hits += 10 if b > 2 else 1
        expected.append(hits)
    assert [it.step({"a": a, "b": b}).variables["hits"] for a, b in seq] == expected


@pytest.mark.parametrize("decls,label,words", [
    ("int n = 0;\nint f(int x) { while (x > 0) { x--; } return x; }", "n = f(a)", "loops (while)"),
    ("int n = 0;\nint f(int x) { if (x > 0) return 1; }", "n = f(a)", "without `return`"),
    ("int n = 0;\nint f(int x) { return x / 2; }", "n = f(a)", "integer division"),
    ("int n = 0;\nint f(int x) { return x % 2; }", "n = f(a)", "remainder"),
    ("int n = 0;\nint f(int &x) { return x; }", "n = f(a)", "reference parameter"),
    ("int n = 0;\ndouble f(double x) { return x; }", "n = f(a)", "is int but gets a double"),
    ("int n = 0;\nint f(int x) { return f(x); }", "n = f(a)", "recursion"),
    ("int n = 0;\nint arr[3];", "n = arr[0]", "arrays are only supported"),
])
def test_unsupported_code(decls, label, words):
    with pytest.raises(ModelError, match=words.replace("(", r"\(").replace(")", r"\)")):
        imports_uppaal(network(decls, label), "u.xml")


PARTIAL_RETURNS = """
double out = 0.0;
double g = 2.0;
double f(int p, int q) {
    double x = 0;
    if (p < 0) {
        x = 1;
    } else {
        if (q > 2) { return 7; }
    }
    g = 3;              // only on the paths that did not return
    if (p > 3) return x + 10;
    g = g + 1;
    return x;
}"""


@pytest.mark.parametrize("a,b", [(1, 3), (-1, 3), (1, 0), (-1, 0), (4, 0), (4, 4), (0, 3)])
def test_writes_after_a_possible_return(a, b):
    g, out = 2.0, None
    x = 0.0
    if a < 0:
        x = 1.0
    elif b > 2:
        out = 7.0
    if out is None:
        g = 3.0
        if a > 3:
            out = x + 10
        else:
            g += 1
            out = x
    v = run(network(PARTIAL_RETURNS, "out = f(a, b)"), a, b)
    assert (v["out"], v["g"]) == (out, g)


def test_order_of_writes_uses_movemo_names():
    # `reward` is renamed reward_v; min_v must be written before reward_v is overwritten
    decls = "double reward = 1.0; double min = 0.0;\nvoid upd(int x) { double t = reward; reward = x; min = t; }"
    v = run(network(decls, "upd(a)"), 3, 0)
    assert (v["min_v"], v["reward_v"]) == (1.0, 3.0)


def test_branch_writes_keep_their_order():
    """The globals an if-branch writes are assigned in the order the function writes them, on every
    run (they came out in hash order before, so the YAML differed between runs)."""
    names = [f"g{k}" for k in range(1, 9)]
    body = " ".join(f"{n} = {k};" for k, n in enumerate(names, 1))
    decls = "".join(f"double {n} = 0.0;\n" for n in names) + f"void upd() {{ if (a > 0) {{ {body} }} }}"
    text = imports_uppaal(network(decls, "upd()"), "f.xml").yaml
    assert sorted(names, key=lambda n: text.index(f'"{n} = ')) == names, text
