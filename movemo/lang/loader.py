"""Load a reward-model YAML file (SPEC section 1) into a checked :class:`Model`.

YAML is read with ruamel.yaml (YAML 1.2: ``1e3`` is a number; duplicate keys are
errors) so that every value keeps its line and column for messages. Numbers keep
their text: a YAML number means the exact decimal it shows (``0.44999999999999999999``
is not 0.45), never the float ruamel would make of it.
"""

from __future__ import annotations

import re
from fractions import Fraction
from pathlib import Path
from typing import Any

from ruamel.yaml import YAML
from ruamel.yaml.comments import CommentedMap
from ruamel.yaml.constructor import ConstructorError, RoundTripConstructor
from ruamel.yaml.error import MarkedYAMLError, YAMLError
from ruamel.yaml.scalarstring import DoubleQuotedScalarString, SingleQuotedScalarString

from movemo.errors import ModelError, MovemoError, SourcePos
from movemo.lang import build
from movemo.lang.model import Model
from movemo.limits import MAX_FILE_BYTES, check_literal, check_number, read_text

__all__ = ["load_model", "loads_model", "read_yaml", "Located", "ExactInt", "ExactFloat", "exact_value"]

FORMAT_VERSIONS = (1,)


class ExactInt(int):
    """A YAML integer with its exact value (``exact``) and source text (``text``)."""

    exact: Fraction
    text: str


class ExactFloat(float):
    """A YAML float that remembers the decimal it was written as: ``exact`` is that
    decimal as a Fraction, the float value is only what ruamel would have made of it."""

    exact: Fraction
    text: str

    def __str__(self) -> str:  # the decimal as written: str() never rounds it (mapping files, messages)
        return self.text

    __repr__ = __str__


def exact_value(v: Any) -> Fraction | None:
    """The exact value of a YAML number read by :func:`read_yaml` (None for other values)."""
    return getattr(v, "exact", None)


class _ExactConstructor(RoundTripConstructor):
    """Numbers from their text: limits checked before any conversion (a 10,000-digit
    integer would otherwise raise ValueError inside ruamel), the exact decimal kept."""

    def _text(self, node) -> str:
        text = str(self.construct_scalar(node))
        try:
            check_literal(text.replace("_", ""), None)
        except MovemoError as e:
            raise ConstructorError(None, None, e.message, node.start_mark) from None
        return text

    def construct_yaml_int(self, node):
        text = self._text(node)
        s = text.replace("_", "")
        sign = -1 if s.startswith("-") else 1
        body = s.lstrip("+-")
        base = {"0x": 16, "0o": 8, "0b": 2}.get(body[:2].lower(), 10)
        try:
            v = ExactInt(sign * int(body[2:] if base != 10 else body, base))
        except ValueError:  # e.g. YAML 1.1's sexagesimal 1:30
            raise ConstructorError(None, None, f"cannot read {text!r} as an exact number", node.start_mark) from None
        v.exact, v.text = Fraction(int(v)), text
        return v

    def construct_yaml_float(self, node):
        text = self._text(node)
        s = text.replace("_", "")
        low = s.lower().lstrip("+-")
        if low in (".inf", ".nan"):
            return super().construct_yaml_float(node)  # refused where a number must be finite
        try:
            v = ExactFloat(float(s))
            v.exact, v.text = Fraction(s), s
        except ValueError:  # e.g. YAML 1.1's sexagesimal 1:30.5
            raise ConstructorError(None, None, f"cannot read {text!r} as an exact number", node.start_mark) from None
        return v


_ExactConstructor.add_constructor("tag:yaml.org,2002:int", _ExactConstructor.construct_yaml_int)
_ExactConstructor.add_constructor("tag:yaml.org,2002:float", _ExactConstructor.construct_yaml_float)


class Located:
    """Positions of values inside a ruamel document."""

    def __init__(self, file: str):
        self.file = file

    def _pos(self, line0: int | None, col0: int | None) -> SourcePos:
        return SourcePos(self.file, (line0 or 0) + 1, (col0 or 0) + 1)

    def of(self, node: Any) -> SourcePos:
        lc = getattr(node, "lc", None)
        if lc is None or lc.line is None:
            return SourcePos(self.file, 1, 1)
        return self._pos(lc.line, lc.col)

    def key(self, mapping: Any, key: Any) -> SourcePos:
        try:
            line, col = mapping.lc.key(key)
            return self._pos(line, col)
        except Exception:  # noqa: BLE001  ruamel keeps no position for some keys, and says so in several ways
            return self.of(mapping)

    def value(self, mapping: Any, key: Any) -> SourcePos:
        try:
            line, col = mapping.lc.value(key)
            return self._text_start(self._pos(line, col), mapping[key])
        except Exception:  # noqa: BLE001  no position kept: fall back to the key's
            return self.key(mapping, key)

    def item(self, seq: Any, i: int) -> SourcePos:
        try:
            line, col = seq.lc.item(i)
            return self._text_start(self._pos(line, col), seq[i])
        except Exception:  # noqa: BLE001  no position kept: fall back to the sequence's
            return self.of(seq)

    @staticmethod
    def _text_start(pos: SourcePos, value: Any) -> SourcePos:
        # A quoted scalar starts one column after its quote.
        if isinstance(value, (DoubleQuotedScalarString, SingleQuotedScalarString)):
            return pos.shifted(0, 1)
        return pos


def read_yaml(text: str, file: str) -> Any:
    """Parse YAML text, turning every YAML problem into a located :class:`ModelError`."""
    yaml = YAML(typ="rt")
    yaml.Constructor = _ExactConstructor
    yaml.preserve_quotes = True
    yaml.allow_duplicate_keys = False
    try:
        return yaml.load(text)
    except MarkedYAMLError as e:
        mark = e.problem_mark or e.context_mark
        pos = SourcePos(file, mark.line + 1, mark.column + 1) if mark else SourcePos(file)
        problem = e.problem or e.context or "invalid YAML"
        if "duplicate key" in str(problem) or type(e).__name__ == "DuplicateKeyError":
            key = re.search(r'found duplicate key "([^"]*)"', str(e))
            problem = f"duplicate key {key.group(1)!r}" if key else "duplicate key"
        if any(h in str(problem) for h in ("expected ','", "cannot start any token", "mapping values are not allowed")):
            problem = f"{problem} (inside [...] or {{...}}, quote expressions that contain , : [ ] {{ }} > or !)"
        raise ModelError(f"YAML error: {problem}", pos) from None
    except YAMLError as e:
        raise ModelError(f"YAML error: {e}", SourcePos(file)) from None
    except RecursionError:
        raise ModelError("YAML error: document nested too deeply", SourcePos(file)) from None


def load_model(path: str | Path) -> Model:
    """Read and check a model file.

    Raises:
        ModelError: on any problem, located as ``file:line:col``.
    """
    return loads_model(read_text(path, "model file", ModelError, MAX_FILE_BYTES), str(path))


def loads_model(text: str, file: str = "<string>") -> Model:
    """Check a model given as YAML text."""
    doc = read_yaml(text, file)
    loc = Located(file)
    if not isinstance(doc, CommentedMap):
        raise ModelError("a model file must be a YAML mapping (movemo: 1, signals:, automata:, ...)",
                         SourcePos(file))
    return _from_document(doc, loc)


TOP_KEYS = ("movemo", "name", "description", "dt", "constants", "signals", "assume", "variables",
            "clocks", "functions", "automata", "reward", "simulator")


def _from_document(doc: CommentedMap, loc: Located):
    _only_keys(doc, TOP_KEYS, loc, "model")
    if "movemo" not in doc:
        raise ModelError("missing format version: add `movemo: 1` at the top", loc.of(doc))
    if doc["movemo"] not in FORMAT_VERSIONS or isinstance(doc["movemo"], bool):
        raise ModelError(f"unsupported format version {doc['movemo']!r} (this movemo reads "
                         f"{', '.join(map(str, FORMAT_VERSIONS))})", loc.value(doc, "movemo"))
    b = build.ModelBuilder(name=str(doc.get("name", Path(loc.file).stem)), source=loc.file,
                           description=str(doc.get("description", "") or ""))
    if "dt" in doc:
        b.set_dt(_number(doc["dt"], loc.value(doc, "dt"), "dt"), pos=loc.value(doc, "dt"))
    for name, value in _mapping(doc, "constants", loc).items():
        b.constant(str(name), _const_value(value, loc.value(doc["constants"], name)),
                   pos=loc.key(doc["constants"], name))
    for name, spec in _mapping(doc, "signals", loc).items():
        _signal(b, doc["signals"], name, spec, loc)
    for name, spec in _mapping(doc, "variables", loc).items():
        _variable(b, doc["variables"], name, spec, loc)
    clocks = _list(doc, "clocks", loc, "names, e.g. [c]")
    for i, c in enumerate(clocks):
        b.clock(_name(c, loc.item(clocks, i), "clock"), pos=loc.item(clocks, i))
    for key, body in _mapping(doc, "functions", loc).items():
        _function(b, doc["functions"], key, body, loc)
    assume = _list(doc, "assume", loc, "boolean expressions")
    for i, a in enumerate(assume):
        b.assume(_text(a, loc.item(assume, i), "assumption"), pos=loc.item(assume, i))
    automata = _mapping(doc, "automata", loc)
    if not automata:
        raise ModelError("a model needs at least one automaton under `automata:`", loc.of(doc))
    for name, spec in automata.items():
        _automaton(b, doc["automata"], name, spec, loc)
    if "reward" in doc:
        _reward(b, doc, loc)
    model = b.build()
    if "simulator" in doc:
        import dataclasses

        model = dataclasses.replace(model, simulator=_simulator(doc, loc))
    return model


def _simulator(doc: CommentedMap, loc: Located) -> tuple:
    """``simulator: {signals: {model signal: quantity or null}}`` (docs/replay.md).

    Only the form is checked here; which quantities exist is the simulator's
    business (:func:`movemo.sim.mapping.signal_map`, which reports a wrong one at
    its position when replay uses it).
    """
    sim = _mapping(doc, "simulator", loc)
    _only_keys(sim, ("signals",), loc, "simulator")
    out = []
    for name, quantity in _mapping(sim, "signals", loc).items():
        pos = loc.key(sim["signals"], name)
        if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z_]\w*(\[\d+\])?", name):
            raise ModelError(f"simulator signal must be a signal name or name[index], got {name!r}", pos)
        if quantity is not None and not isinstance(quantity, str):
            raise ModelError(f"simulator quantity for {name} must be a name (trackPos, track[9], ...) "
                             f"or null, got {quantity!r}", loc.value(sim["signals"], name))
        out.append((str(name), None if quantity is None else str(quantity),
                    loc.value(sim["signals"], name)))
    return tuple(out)


def _only_keys(m: CommentedMap, allowed, loc: Located, what: str):
    for k in m:
        if k not in allowed:
            raise ModelError(f"unknown key {k!r} in {what} (expected one of: {', '.join(allowed)})",
                             loc.key(m, k))


def _mapping(doc: CommentedMap, key: str, loc: Located) -> CommentedMap:
    v = doc.get(key)
    if v is None:
        return CommentedMap()
    if not isinstance(v, CommentedMap):
        raise ModelError(f"{key} must be a mapping", loc.value(doc, key))
    return v


def _list(doc: CommentedMap, key: str, loc: Located, what: str) -> list:
    """The list under ``key`` (empty when absent): clock names, assumptions."""
    v = doc.get(key) or []
    if not isinstance(v, list):
        raise ModelError(f"{key} must be a list of {what}", loc.value(doc, key))
    return v


def _name(v: Any, pos: SourcePos, what: str) -> str:
    if not isinstance(v, str) or not re.fullmatch(r"[A-Za-z_][A-Za-z_0-9]*", v):
        raise ModelError(f"{what} name must be an identifier, got {v!r}", pos)
    return str(v)


def _number(v: Any, pos: SourcePos, what: str) -> Fraction | build.ConstText:
    """A literal number (exact: the decimal text the file shows), or the text of a constant
    expression for the builder to fold."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        if isinstance(v, str):
            return build.ConstText(str(v), pos)  # a constant expression, folded by the builder
        raise ModelError(f"{what} must be a number, got {v!r}", pos)
    exact = exact_value(v)
    if exact is not None:  # the decimal the file shows
        return check_number(exact, pos, ModelError, what)
    if isinstance(v, float):
        if v != v or v in (float("inf"), float("-inf")):
            raise ModelError(f"{what} must be finite, got {v!r}", pos)
        return Fraction(repr(float(v)))
    return check_number(Fraction(int(v)), pos, ModelError, what)


def _const_value(v: Any, pos: SourcePos):
    if isinstance(v, bool):
        raise ModelError(f"constants are numbers, got {v!r}", pos)
    return _number(v, pos, "constant")


def _text(v: Any, pos: SourcePos, what: str) -> str:
    """Expression text from a YAML scalar (numbers and booleans are expressions too)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    exact = exact_value(v)
    if exact is not None:  # a number written as YAML: its exact decimal, not the float's repr
        return str(exact.numerator) if exact.denominator == 1 else v.text
    if isinstance(v, (int, float)):
        return repr(v) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return str(v)
    raise ModelError(f"{what} must be an expression (a string), got a {type(v).__name__}", pos)


def _range(v: Any, pos: SourcePos, what: str, loc: Located):
    if not isinstance(v, list) or len(v) != 2:
        raise ModelError(f"{what} must be [lo, hi]", pos)
    lo = _number(v[0], loc.item(v, 0), f"lower bound of {what}")
    hi = _number(v[1], loc.item(v, 1), f"upper bound of {what}")
    return lo, hi


def _signal(b, parent, name, spec, loc: Located):
    pos = loc.key(parent, name)
    name = _name(name, pos, "signal")
    shape, typical, tpos = 0, None, None
    if isinstance(spec, CommentedMap):
        _only_keys(spec, ("shape", "range", "typical"), loc, f"signal {name}")
        if "typical" in spec:
            tpos = loc.value(spec, "typical")
            t = spec["typical"]
            typical = ([_number(v, loc.item(t, i), f"typical value of {name}") for i, v in enumerate(t)]
                       if isinstance(t, list) else _number(t, tpos, f"typical value of {name}"))
        if "range" not in spec:
            raise ModelError(f"signal {name} needs a range: [lo, hi]", pos)
        if "shape" in spec:
            shape = spec["shape"]
            if isinstance(shape, bool) or not isinstance(shape, int) or not 1 <= shape <= 10_000:
                raise ModelError(f"shape of signal {name} must be an integer in 1..10000", loc.value(spec, "shape"))
        lo, hi = _range(spec["range"], loc.value(spec, "range"), f"range of signal {name}", loc)
    else:
        lo, hi = _range(spec, loc.value(parent, name), f"range of signal {name}", loc)
    b.signal(name, lo, hi, shape=shape, pos=pos, range_pos=loc.value(parent, name), typical=typical,
             typical_pos=tpos)


def _entry(parent, name, spec, loc: Located, kind: str, shape: str, keys: tuple[str, ...]) -> tuple[str, SourcePos]:
    """The checked name and position of one entry of a section: a mapping with known keys."""
    pos = loc.key(parent, name)
    name = _name(name, pos, kind)
    if not isinstance(spec, CommentedMap):
        raise ModelError(f"{kind} {name} must be a mapping {shape}", loc.value(parent, name))
    _only_keys(spec, keys, loc, f"{kind} {name}")
    return name, pos


def _variable(b, parent, name, spec, loc: Located):
    name, pos = _entry(parent, name, spec, loc, "variable", "like {type: real, init: 0}", ("type", "init", "range"))
    ty = spec.get("type", "real")
    if ty not in ("real", "int", "bool"):
        raise ModelError(f"type of variable {name} must be real, int or bool, got {ty!r}", loc.value(spec, "type"))
    init = spec.get("init", False if ty == "bool" else 0)
    ipos = loc.value(spec, "init") if "init" in spec else pos
    if ty == "bool":
        if not isinstance(init, bool):
            raise ModelError(f"init of bool variable {name} must be true or false", ipos)
    else:
        if isinstance(init, bool):
            raise ModelError(f"init of {ty} variable {name} must be a number", ipos)
        init = _number(init, ipos, f"init of {name}")
    rng = None
    if "range" in spec:
        if ty == "bool":
            raise ModelError(f"bool variable {name} cannot have a range", loc.value(spec, "range"))
        rng = _range(spec["range"], loc.value(spec, "range"), f"range of variable {name}", loc)
    b.variable(name, ty, init, range=rng, pos=pos, init_pos=ipos)


_FUNC_HEAD = re.compile(r"\s*([A-Za-z_][A-Za-z_0-9]*)\s*(?:\(\s*([^()]*?)\s*\))?\s*$")


def _function(b, parent, key, body, loc: Located):
    pos = loc.key(parent, key)
    m = _FUNC_HEAD.fullmatch(str(key))
    if not m:
        raise ModelError(f"function head must look like name or name(a, b), got {key!r}", pos)
    params = tuple(p.strip() for p in m.group(2).split(",")) if m.group(2) else ()
    for p in params:
        if not re.fullmatch(r"[A-Za-z_][A-Za-z_0-9]*", p):
            raise ModelError(f"bad parameter name {p!r} in function {m.group(1)}", pos)
    b.function(m.group(1), params, _text(body, loc.value(parent, key), "function body"),
               pos=pos, body_pos=loc.value(parent, key))


def _automaton(b, parent, name, spec, loc: Located):
    name, pos = _entry(parent, name, spec, loc, "automaton", "with initial, locations, edges",
                       ("initial", "locations", "edges"))
    if "initial" not in spec:
        raise ModelError(f"automaton {name} has no initial location (add `initial: <location>`)", pos)
    locs = spec.get("locations")
    if not isinstance(locs, CommentedMap) or not locs:
        where = loc.value(spec, "locations") if "locations" in spec else pos
        raise ModelError(f"automaton {name} needs a mapping of locations", where)
    a = b.automaton(name, initial=_name(spec["initial"], loc.value(spec, "initial"), "location"),
                    pos=pos, initial_pos=loc.value(spec, "initial"))
    for lname, lspec in locs.items():
        lpos = loc.key(locs, lname)
        lname = _name(lname, lpos, "location")
        reward, rpos, inv, ipos = "0", lpos, None, None
        if isinstance(lspec, CommentedMap):
            _only_keys(lspec, ("reward", "invariant"), loc, f"location {name}.{lname}")
            if "reward" in lspec:
                reward, rpos = _text(lspec["reward"], loc.value(lspec, "reward"), "reward"), loc.value(lspec, "reward")
            if "invariant" in lspec:
                ipos = loc.value(lspec, "invariant")
                inv = _text(lspec["invariant"], ipos, "invariant")
        elif lspec is not None:
            reward, rpos = _text(lspec, loc.value(locs, lname), "reward"), loc.value(locs, lname)
        a.location(lname, reward=reward, invariant=inv, pos=lpos, reward_pos=rpos, invariant_pos=ipos)
    edges = spec.get("edges") or []
    if not isinstance(edges, list):
        raise ModelError(f"edges of automaton {name} must be a list", loc.value(spec, "edges"))
    for i, e in enumerate(edges):
        epos = loc.item(edges, i)
        if not isinstance(e, CommentedMap):
            raise ModelError("an edge must be a mapping {from: ..., to: ..., when: ..., do: [...]}", epos)
        _only_keys(e, ("from", "to", "when", "do"), loc, "edge")
        for k in ("from", "to"):
            if k not in e:
                raise ModelError(f"edge needs `{k}:`", epos)
        guard = _text(e.get("when", True), loc.value(e, "when") if "when" in e else epos, "guard")
        do = e.get("do") or []
        if isinstance(do, str):
            do_items = [(str(do), loc.value(e, "do"))]
        elif isinstance(do, list):
            do_items = [(_text(d, loc.item(do, j), "update"), loc.item(do, j)) for j, d in enumerate(do)]
        else:
            raise ModelError("do: must be a list of assignments `name = expr`", loc.value(e, "do"))
        a.edge(_name(e["from"], loc.value(e, "from"), "location"), _name(e["to"], loc.value(e, "to"), "location"),
               when=guard, do=do_items, pos=epos, from_pos=loc.value(e, "from"), to_pos=loc.value(e, "to"),
               when_pos=loc.value(e, "when") if "when" in e else epos)


def _reward(b, doc, loc: Located):
    r, pos = doc["reward"], loc.value(doc, "reward")
    if r == "sum":
        b.reward_sum()
    elif isinstance(r, CommentedMap):
        _only_keys(r, ("weights",), loc, "reward")
        w = r.get("weights")
        if not isinstance(w, CommentedMap):
            raise ModelError("reward: {weights: {Automaton: number, ...}}", pos)
        b.reward_weights({str(k): _number(v, loc.value(w, k), f"weight of {k}") for k, v in w.items()},
                         positions={str(k): loc.key(w, k) for k in w})
    else:
        b.reward_expression(_text(r, pos, "reward"), pos=pos)
