"""Read an UPPAAL model (XML) into a movemo model (YAML) and its queries into a property file.

The subset and how each construct maps (docs/uppaal.md): one *environment* process emits the
step broadcast(s) and samples the signals; every other process is a reward automaton whose
edges receive a step channel. Everything outside the subset is an error at its place in the
XML, never dropped silently.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, replace
from fractions import Fraction
from pathlib import Path
from typing import Any

from movemo.errors import ModelError, SourcePos
from movemo.lang import expr as ex
from movemo.lang.build import ModelBuilder
from movemo.lang.checker import RESERVED
from movemo.lang.expr import At, Var
from movemo.lang.model import Model
from movemo.uppaal import clike
from movemo.uppaal.clike import BinOp, FuncDef, Name, UppaalError, VarDecl
from movemo.uppaal.exporter import reward_var
from movemo.uppaal.mapping import Mapping
from movemo.uppaal.queries import LIVENESS_NOTE, parse_query_file, translate_query
from movemo.uppaal.translate import TRUE, Sym, SymbolicState, Translator, Val, literal, names_read
from movemo.uppaal.xmltree import XNode, parse_xml, parsed

__all__ = ["ImportResult", "import_uppaal", "imports_uppaal"]

OVERLAP_TIMEOUT_MS = 2000  # per pair of guards


@dataclass
class _Loc:
    name: str
    reward: Val
    invariant: Val | None
    pos: SourcePos


@dataclass
class _Edge:
    source: str
    target: str
    guard: Val
    guard_pos: SourcePos
    updates: list[tuple[str, Val, SourcePos]]   # (movemo variable or clock, value, position)
    pos: SourcePos


@dataclass
class _Auto:
    name: str
    initial: str
    locations: list[_Loc]
    edges: list[_Edge]
    pos: SourcePos
    channel: str | None = None


@dataclass
class ImportResult:
    """The translated model as YAML text (checked), its queries, and notes for the user."""

    yaml: str
    properties: str
    model: Model
    notes: list[str] = field(default_factory=list)
    n_queries: int = 0


@dataclass
class _Proc:
    name: str
    template: XNode
    tname: str
    pos: SourcePos
    args: tuple = ()          # instantiation arguments (clike expressions)
    params: tuple = ()        # the template's parameters (clike.VarDecl)


class _Importer:
    """One import: reads the XML, declares the names, reads the environment process (what it
    tells about the signals, clocks, assumptions, the combined reward, the step's channels and
    duration), translates the reward automata (``run``); :func:`_build_model` makes the model."""

    def __init__(self, root: XNode, file: str, mapping: Mapping, name: str | None):
        self.root, self.file, self.map = root, file, mapping
        self.name = name or Path(file).stem
        self.notes: list[str] = []
        self.globals: dict[str, Sym] = {}
        self.locals: dict[str, dict[str, Sym]] = {}
        self.taken: set[str] = set()
        self.consts: dict[str, Sym] = {}
        self.constants: list[tuple[str, Fraction, SourcePos]] = []
        self.variables: list[tuple[str, str, object, tuple | None, SourcePos]] = []
        self.tr = Translator(self._lookup, functions=self._function)
        self.functions: list[tuple[str, tuple[str, ...], Val, SourcePos]] = []
        self._kept: dict[tuple, tuple[str, str] | None] = {}
        self.env: _Proc | None = None
        self.autos: list[_Auto] = []
        self.procs: dict[str, _Proc] = {}
        self.env_writes: dict[str, list] = {}
        self._selects: dict[int, set[str]] = {}
        self.env_clocks: set[str] = set()
        self.env_vars: dict[str, clike.VarDecl] = {}
        self.env_locs: set[str] = set()
        self.env_post_locs: set[str] = set()
        self.signals: dict[str, dict] = {}      # uppaal name -> {name, shape, pos, ranges, lo, hi}
        self.clocks: list[tuple[str, SourcePos]] = []
        self.assumptions: list[tuple[Val, SourcePos]] = []
        self.combined: tuple[Any, SourcePos, str] | None = None
        self.channels: list[str] = []
        self.dt: Fraction | None = None
        self.env_rewards: dict[str, tuple] = {}  # automaton -> (value, pos): rewards set after the last stage
        self.liveness: list[str] = []  # the kinds of liveness queries met (A<>, E[], -->)

    # -- names ----------------------------------------------------------------------
    def _movemo_name(self, want: str, owner: str | None = None) -> str:
        name = want
        if name in RESERVED or name.startswith("__") or name in self.taken:
            base = f"{owner}_{want}" if owner and name not in RESERVED else f"{want}_v"
            name, k = base, 2
            while name in self.taken:
                name, k = f"{base}{k}", k + 1
            self.notes.append(f"{(owner + '.') if owner else ''}{want} is called {name} in movemo "
                              f"({'a reserved word' if want in RESERVED else 'the name is taken'})")
        self.taken.add(name)
        return name

    def _function(self, sym: Sym, proc: str | None) -> tuple[str, str] | None:
        """A pure UPPAAL function as a movemo function (translated once, on first use)."""
        key = (sym.owner and proc, sym.fn.name)
        if key in self._kept:
            return self._kept[key]
        self._kept[key] = None  # while translating (a recursive call inlines and hits the depth limit)
        f = sym.fn
        params = [p.name if p.name not in RESERVED else f"{p.name}_v" for p in f.params]
        value, _writes = self.tr.function_body(sym, proc, params)
        if value is None:
            return None
        name = self._movemo_name(f.name, proc if sym.owner else None)
        self.functions.append((name, tuple(params), value, f.pos))
        self._kept[key] = (name, value.ty)
        return self._kept[key]

    def _lookup(self, name: str, proc: str | None) -> Sym | None:
        if proc is not None and name in self.locals.get(proc, {}):
            return self.locals[proc][name]
        return self.globals.get(name)

    # -- reading --------------------------------------------------------------------
    def run(self):
        if self.root.tag != "nta":
            raise UppaalError(f"not an UPPAAL model: the root element is <{self.root.tag}>, expected <nta>",
                              self.root.pos)
        for child in self.root.children:
            if child.tag not in ("declaration", "template", "instantiation", "system", "queries"):
                raise UppaalError(f"unsupported element <{child.tag}>", child.pos)
        raw_globals = parsed(self.root.find("declaration"), clike.parse_declarations, [])
        system = self._system()
        templates = {}
        for t in self.root.findall("template"):
            n = t.find("name")
            if n is None or not n.text.strip():
                raise UppaalError("a template without a name", t.pos)
            templates[n.text.strip()] = t
            self._check_elements(t)
        self._processes(system, templates)
        self._choose_environment()
        self._classify_environment(raw_globals)
        self._declare(raw_globals + list(system.decls), None)
        others = [p for p in self.procs.values() if p is not self.env]
        for p in others:
            self._declare_locals(p)
        self._analyse_environment()
        self.autos = [self._automaton(p) for p in others]
        self._order_automata()
        self._rewards()
        return self

    def _system(self):
        sysn = self.root.find("system")
        if sysn is None:
            raise UppaalError("the model has no <system> declaration (system P1, P2, ...;)", self.root.pos)
        system = clike.parse_system(sysn.text, sysn.origin)
        inst = parsed(self.root.find("instantiation"), clike.parse_instantiations)
        if inst is not None:
            decls, insts = inst
            system = replace(system, decls=tuple(decls) + system.decls,
                             instantiations=tuple(insts) + system.instantiations)
        return system

    def _check_elements(self, t: XNode) -> None:
        """Template elements and labels outside the subset are errors, not ignored."""
        allowed = {"name", "parameter", "declaration", "location", "init", "transition"}
        for c in t.children:
            if c.tag not in allowed:
                why = "branchpoints (probabilistic branching) are" if c.tag == "branchpoint" else f"<{c.tag}> is"
                raise UppaalError(f"{why} not supported", c.pos)
        for l in t.findall("location"):
            for lab in l.findall("label"):
                if lab.attrib.get("kind") not in ("invariant", "comments") and lab.text.strip():
                    raise UppaalError(f"location label {lab.attrib.get('kind')!r} is not supported", lab.pos)
        for tr in t.findall("transition"):
            for lab in tr.findall("label"):
                kind = lab.attrib.get("kind")
                # a probability or rate label marks stochastic semantics even when it is empty
                if kind in ("probability", "exponentialrate") or (lab.text.strip() and kind not in (
                        "select", "guard", "synchronisation", "assignment", "comments", "testcode")):
                    raise UppaalError(f"transition label {kind!r} is not supported "
                                      "(stochastic and hybrid semantics are outside movemo's)", lab.pos)

    def _processes(self, system, templates) -> None:
        insts = {i.name: i for i in system.instantiations}
        for name, pos in system.processes:
            inst = insts.get(name)
            tname = inst.template if inst else name
            if tname not in templates:
                raise UppaalError(f"process {name}: no template {tname!r}", pos)
            t = templates[tname]
            params = tuple(parsed(t.find("parameter"), clike.parse_parameters, ()))
            args = inst.args if inst else ()
            if len(args) != len(params):
                where = inst.pos if inst else pos
                raise UppaalError(f"process {name}: template {tname} takes {len(params)} parameter(s), got "
                                  f"{len(args)} (automatic instantiation over parameter ranges is not supported: "
                                  f"write `{name} = {tname}(...);`)", where)
            if name in self.procs:
                raise UppaalError(f"process {name} is listed twice in the system line", pos)
            self.procs[name] = _Proc(name, t, tname, pos, tuple(args), params)
        if not self.procs:
            raise UppaalError("the system line lists no process", system.pos)

    def _bind_parameters(self, p: _Proc) -> None:
        """Template parameters become the instantiation's values (by value) or names (by reference)."""
        for par, arg in zip(p.params, p.args):
            base = par.type.base
            if base == "chan":
                if not par.ref or not isinstance(arg, Name) or self.globals.get(arg.id, Sym("", "", "")).kind != "chan":
                    raise UppaalError(f"channel parameter {par.name} needs a global channel by reference "
                                      f"(chan &{par.name})", arg.pos)
                self.locals[p.name][par.name] = self.globals[arg.id]
                continue
            if par.ref:
                sym = self.globals.get(arg.id) if isinstance(arg, Name) else None
                if sym is None or sym.kind not in ("var", "clock", "signal", "prev", "const"):
                    raise UppaalError(f"reference parameter {par.name} needs a global variable", arg.pos)
                self.locals[p.name][par.name] = sym
                continue
            if base not in ("int", "double", "bool"):
                raise UppaalError(f"parameter {par.name} of type {base} is not supported", par.pos)
            # a by-value parameter is a per-process constant: inlined as its value
            v = self._constant(arg, f"the argument for {par.name}")
            self.locals[p.name][par.name] = _const_sym(base, par.name, v, f"int parameter {par.name} gets a "
                                                       "non-integer argument", arg.pos)

    def _choose_environment(self) -> None:
        senders = [p for p in self.procs.values() if any((s := self._sync(t)) and s[1] == "!" for t in self._edges(p))]
        if self.map.environment:
            if self.map.environment not in self.procs:
                raise UppaalError(f"the mapping names environment {self.map.environment!r}, which is not a process "
                                  f"({', '.join(self.procs)})", SourcePos(self.map.file))
            self.env = self.procs[self.map.environment]
            others = [p.name for p in senders if p is not self.env]
            if others:
                raise UppaalError(f"process {others[0]} emits a channel too: only the environment may emit "
                                  "(movemo's automata only react to the step)", self.procs[others[0]].pos)
        elif len(senders) > 1:
            raise UppaalError("more than one process emits channels (" + ", ".join(p.name for p in senders)
                              + "): only the environment may emit; name it with `environment:` in the mapping",
                              senders[1].pos)
        elif senders:
            self.env = senders[0]
        if self.env is not None:
            if self.env.params:
                par = self.env.template.find("parameter")
                raise UppaalError(f"the environment template {self.env.tname} has parameters: not supported",
                                  par.text_pos if par is not None else self.env.pos)
            self.notes.append(f"process {self.env.name} is the environment: it is dropped, its variables "
                              "become signals")

    # -- declarations ---------------------------------------------------------------
    def _classify_environment(self, raw_globals) -> None:
        """Which globals the environment assigns (to know the signals before declaring)."""
        if self.env is None:
            return
        for d in parsed(self.env.template.find("declaration"), clike.parse_declarations, []):
            if isinstance(d, VarDecl) and d.type.base == "clock":
                self.env_clocks.add(d.name)
        for t in self._edges(self.env):
            for item in parsed(t.label("assignment"), clike.parse_expr_list, []):
                if isinstance(item, clike.Assign):
                    tgt = item.target.base if isinstance(item.target, clike.Index) else item.target
                    if isinstance(tgt, Name):
                        self.env_writes.setdefault(tgt.id, []).append((t, item))

    def _declare(self, decls: list, owner: str | None) -> None:
        """Global declarations (``owner`` None) or a process's local ones."""
        table = self.globals if owner is None else self.locals[owner]
        for d in decls:
            if d.name in table:
                raise UppaalError(f"{d.name} is declared twice", d.pos)
            if isinstance(d, FuncDef):
                table[d.name] = Sym("func", "", d.name, func=d, owner=owner)
            else:
                self._declare_var(d, owner, table)

    def _declare_var(self, d: VarDecl, owner: str | None, table: dict[str, Sym]) -> None:
        ty = d.type
        if ty.base == "chan":
            table[d.name] = Sym("chan", "", d.name, value=ty.broadcast)
            return
        if ty.meta:
            raise UppaalError("meta variables are not supported", d.pos)
        if ty.base == "void":
            raise UppaalError(f"variable {d.name} cannot be void", d.pos)
        mty = {"int": "int", "double": "real", "bool": "bool", "clock": "real"}[ty.base]
        if ty.base == "clock":
            if d.dims:
                raise UppaalError(f"clock arrays ({d.name}) are not supported", d.pos)
            if self.env is not None and owner is None and self._env_only(d.name):
                table[d.name] = Sym("env", "real", d.name, why="the environment's own clock")
                self.env_clocks.add(d.name)
                return
            name = self._movemo_name(d.name, owner)
            table[d.name] = Sym("clock", "real", name, owner=owner)
            self.clocks.append((name, d.pos))
            return
        if ty.const:
            if d.init is None:
                raise UppaalError(f"constant {d.name} needs a value", d.pos)
            if d.dims:
                raise UppaalError(f"constant arrays ({d.name}) are not supported", d.pos)
            v = self._constant(d.init, f"the value of constant {d.name}")
            if ty.base == "bool":
                table[d.name] = self.consts[d.name] = _const_sym("bool", d.name, v, "", d.pos)
                return
            sym = _const_sym(ty.base, d.name, v, f"int constant {d.name} gets a non-integer value", d.pos)
            name = sym.name = self._movemo_name(d.name, owner)
            table[d.name] = sym
            if owner is None:
                self.consts[d.name] = sym
            self.constants.append((name, Fraction(v), d.pos))
            return
        if owner is None and (d.name in self.map.signals or self._env_assigns_from_select(d.name)):
            self._declare_signal(d)
            return
        if owner is None and d.name in self.env_writes and self._is_prev_of(d.name):
            return  # declared by _declare_prev once its signal is known
        if d.dims:
            raise UppaalError(f"array {d.name}: arrays are only supported as environment signals (assigned by "
                              "the environment from select, or named in the mapping's signals)", d.pos)
        if owner is None and ty.base in ("double", "int") and not d.dims and self._is_step_clock(d.name):
            self.env_vars[d.name] = d
            self._declare_step_clock(d.name)
            return  # c = c + dt in the environment: a movemo clock
        if owner is None and d.name in self.env_writes and self._only_env_writes(d.name):
            self.env_vars[d.name] = d
            return  # a step clock or the combined reward: decided in _analyse_environment
        rng = None
        if ty.base == "int" and ty.lo is not None:
            rng = (self._constant(ty.lo, "an int range bound"), self._constant(ty.hi, "an int range bound"))
        init = self._constant(d.init, f"the initial value of {d.name}") if d.init is not None else (
            False if ty.base == "bool" else Fraction(0))
        if ty.base == "bool" and not isinstance(init, bool):
            raise UppaalError(f"bool {d.name} needs true or false as initial value", d.pos)
        if ty.base != "bool" and isinstance(init, bool):
            raise UppaalError(f"{ty.base} {d.name} cannot start as a boolean", d.pos)
        if ty.base == "int" and init.denominator != 1:
            raise UppaalError(f"int {d.name} needs an integer initial value", d.pos)
        name = self._movemo_name(d.name, owner)
        table[d.name] = Sym("var", mty, name, owner=owner)
        self.variables.append((name, mty, init, rng, d.pos))

    def _env_only(self, name: str) -> bool:
        """A name read or written only inside the environment template."""
        return self._not_in_others(name, lambda p: _all_text_nodes(p.template))

    def _not_in_others(self, name: str, nodes: Callable[[_Proc], Iterable[XNode | None]]) -> bool:
        """Whether ``name`` is absent from the texts ``nodes`` gives of every other process."""
        pat = re.compile(rf"\b{re.escape(name)}\b")
        return not any(n is not None and pat.search(n.text)
                       for p in self.procs.values() if p is not self.env for n in nodes(p))

    def _select_names(self, t: XNode) -> set[str]:
        """The select variables of an environment edge (its label parsed once)."""
        if id(t) not in self._selects:
            self._selects[id(t)] = {s[0] for s in parsed(t.label("select"), clike.parse_select, [])}
        return self._selects[id(t)]

    def _env_assigns_from_select(self, name: str) -> bool:
        for t, item in self.env_writes.get(name, []):
            names = self._select_names(t)
            if names and any(isinstance(n, Name) and n.id in names for n in clike.walk_nodes(item.value)):
                return True
        return False

    def _is_prev_of(self, name: str) -> bool:
        items = self.env_writes.get(name, [])
        return bool(items) and all(isinstance(strip_index(i.value), Name) and
                                   (strip_index(i.value).id in self.map.signals or
                                    self._env_assigns_from_select(strip_index(i.value).id))
                                   for _, i in items)

    def _is_step_clock(self, name: str) -> bool:
        items = self.env_writes.get(name, [])
        return bool(items) and all(self._increment(name, i.value) is not None for _, i in items)

    def _increment(self, name: str, v) -> Fraction | None:
        """``k`` where ``v`` is ``name + k`` with a constant number ``k`` (a step clock's update)."""
        if not (isinstance(v, BinOp) and v.op == "+" and isinstance(v.left, Name) and v.left.id == name):
            return None
        try:
            k = self._constant(v.right, "a clock increment")
        except UppaalError:
            return None
        return None if isinstance(k, bool) else k

    def _only_env_writes(self, name: str) -> bool:
        return self._not_in_others(name, lambda p: (t.label("assignment") for t in self._edges(p)))

    def _declare_signal(self, d: VarDecl) -> None:
        if d.type.base not in ("int", "double"):
            raise UppaalError(f"signal {d.name} must be an int or a double, not {d.type.base}", d.pos)
        shape = 0
        if d.dims:
            if len(d.dims) > 1:
                raise UppaalError(f"signal {d.name}: only one-dimensional arrays are supported", d.pos)
            size = self._constant(d.dims[0], f"the size of {d.name}")
            if isinstance(size, bool) or size.denominator != 1 or size < 1:
                raise UppaalError(f"the size of {d.name} must be a positive integer", d.pos)
            shape = int(size)
        name = self._movemo_name(d.name)
        # an int signal keeps UPPAAL's int typing (int division stays an error, as it truncates there)
        self.globals[d.name] = Sym("signal", "int" if d.type.base == "int" else "real", name, shape=shape)
        self.signals[d.name] = {"name": name, "shape": shape, "pos": d.pos, "ranges": {}}

    def _declare_locals(self, p: _Proc) -> None:
        self.locals[p.name] = {}
        self._bind_parameters(p)
        self._declare(parsed(p.template.find("declaration"), clike.parse_declarations, []), p.name)

    # -- reward automata ----------------------------------------------------------------
    def _automaton(self, p: _Proc) -> _Auto:
        t = p.template
        locs, names = [], {}
        for l in t.findall("location"):
            lid = l.attrib.get("id", "")
            n = l.find("name")
            name = n.text.strip() if n is not None and n.text.strip() else lid
            if not re.fullmatch(r"[A-Za-z_][A-Za-z_0-9]*", name):
                raise UppaalError(f"location name {name!r} is not an identifier", l.pos)
            for flag in ("committed", "urgent"):
                marked = l.find(flag)
                if marked is not None:
                    raise UppaalError(f"{flag} location {p.name}.{name}: its semantics (no time may pass; "
                                      f"{'it must be left first' if flag == 'committed' else 'urgency'}) has no movemo "
                                      "counterpart in a reward automaton, whose edges fire once per step", marked.pos)
            inv = l.label("invariant")
            inv_val = None
            if inv is not None and inv.text.strip():
                inv_val = self.tr.want_bool(self.tr.expr(clike.parse_c_expression(inv.text, inv.origin), p.name),
                                            inv.text_pos, "an invariant")
                self.notes.append(f"the invariant of {p.name}.{name} constrains time in UPPAAL; movemo checks it as "
                                  "a property (A[] in every step)")
            names[lid] = name
            locs.append(_Loc(name, literal(0, "int"), inv_val, l.pos))
        if len(set(names.values())) != len(names):
            raise UppaalError(f"two locations of {p.name} have the same name", t.pos)
        if t.ref("init") not in names:
            raise UppaalError(f"template {p.tname} has no initial location", t.pos)
        auto = _Auto(p.name, names[t.ref("init")], locs, [], p.pos)
        for tr in self._edges(p):
            auto.edges.append(self._edge(p, tr, names, auto))
        return auto

    def _edge(self, p: _Proc, t: XNode, names, auto: _Auto) -> _Edge:
        src, dst = t.ref("source"), t.ref("target")
        if src not in names or dst not in names:
            raise UppaalError("a transition to or from an unknown location (branchpoints are not supported)", t.pos)
        sel = t.label("select")
        if sel is not None and sel.text.strip():
            raise UppaalError("select on a reward automaton's edge is not supported (nondeterministic choice)",
                              sel.text_pos)
        sync = self._sync(t)
        if self.env is not None:
            if sync is None:
                raise UppaalError(f"this edge of {p.name} has no synchronisation: it could fire between steps; every "
                                  f"edge of a reward automaton must receive a step channel ({self.channels[0]}?)",
                                  t.pos)
            ch, direction, spos = sync
            alias = self.locals.get(p.name, {}).get(ch)
            if alias is not None and alias.kind == "chan":
                ch = alias.name
            if direction != "?" or ch not in self.channels:
                raise UppaalError(f"{ch}{direction}: reward automata may only receive the environment's step "
                                  f"channels ({', '.join(c + '?' for c in self.channels)})", spos)
            if auto.channel is not None and auto.channel != ch:
                raise UppaalError(f"{p.name} receives both {auto.channel} and {ch}: one step channel per automaton",
                                  spos)
            auto.channel = ch
        elif sync is not None:
            raise UppaalError("a synchronisation without an environment emitting it", sync[2])
        g = t.label("guard")
        guard, gpos = TRUE, t.pos
        if g is not None and g.text.strip():
            v = self.tr.expr(clike.parse_c_expression(g.text, g.origin), p.name)
            guard, gpos = self.tr.want_bool(v, g.text_pos, "a guard"), g.text_pos
        updates = [u for item in parsed(t.label("assignment"), clike.parse_expr_list, [])
                   for u in self._updates(item, p.name)]
        return _Edge(names[src], names[dst], guard, gpos, updates, t.pos)

    def _updates(self, item, proc: str) -> list[tuple[str, Val, SourcePos]]:
        """One item of an assignment label -> movemo assignments (in order)."""
        st = SymbolicState()
        self.tr.effect(item, proc, st)
        writes = {self.tr.known(uname, proc, item.pos).name: v for uname, v in st.vars.items()}  # by movemo name
        return [(name, writes[name], item.pos) for name in _assignment_order(writes, item.pos)]

    def _order_automata(self) -> None:
        if not self.channels:
            return
        rank = {c: i for i, c in enumerate(self.channels)}
        for a in self.autos:
            if a.channel is None:
                a.channel = self.channels[0]
                self.notes.append(f"{a.name} has no edges: it stays in {a.initial}")
        self.autos.sort(key=lambda a: rank[a.channel or ""])  # stable: system-line order within a stage
        writers: dict[str, str] = {}
        for a in self.autos:
            for e in a.edges:
                for target, _, _ in e.updates:
                    writers.setdefault(target, a.name)
        stage_of = {a.name: a.channel for a in self.autos}
        before: set[str] = set()
        for a in self.autos:
            for e in a.edges:
                for n in sorted(names_read(e.guard)):
                    w = writers.get(n)
                    if w is not None and w != a.name and w in before and stage_of[w] == a.channel:
                        raise UppaalError(f"the guard of {a.name} reads {n}, which {w} writes on the same broadcast "
                                          f"({a.channel}): UPPAAL evaluates every guard before any update, movemo in "
                                          "order; emit a second channel for the readers (see docs/uppaal.md)",
                                          e.guard_pos)
            before.add(a.name)

    def _rewards(self) -> None:
        unknown = sorted(set(self.map.rewards) - {a.name for a in self.autos})
        if unknown:
            raise UppaalError(f"the mapping gives a reward for {unknown[0]!r}, which is not a reward automaton "
                              f"({', '.join(a.name for a in self.autos)})", SourcePos(self.map.file))
        for a in self.autos:
            spec = self.map.rewards.get(a.name)
            if spec is None and a.name in self.env_rewards:
                self._env_reward(a)
                continue
            if spec is None:
                var = self._reward_variable(a)
                if var is None:
                    self.notes.append(f"{a.name} has no reward (name a variable in the mapping: rewards: "
                                      f"{{{a.name}: variable}}): 0")
                    continue
                spec = var
            for loc in a.locations:
                text = spec.get(loc.name) if isinstance(spec, dict) else spec
                if text is None:
                    continue
                pos = SourcePos(self.map.file)
                v = self.tr.expr(clike.parse_c_expression(str(text), pos), a.name)
                loc.reward = self.tr.want_num(v, pos, f"the reward of {a.name}")
            if isinstance(spec, dict):
                missing = set(spec) - {l.name for l in a.locations}
                if missing:
                    raise UppaalError(f"the mapping gives rewards for unknown locations of {a.name}: "
                                      f"{', '.join(sorted(missing))}", SourcePos(self.map.file))

    def _env_reward(self, a: _Auto) -> None:
        """``r_<Auto> = e`` in the environment after the last stage: ``e`` is the reward in every location."""
        value, pos = self.env_rewards[a.name]
        v = self.tr.want_num(self.tr.expr(value, None), pos, f"the reward of {a.name}")
        for loc in a.locations:
            loc.reward = v

    def _reward_variable(self, a: _Auto) -> str | None:
        written = {target for e in a.edges for target, _, _ in e.updates}
        for cand in (reward_var(a.name), f"reward_{a.name}", f"{a.name}_reward"):
            sym = self._lookup(cand, a.name)
            if sym is not None and sym.kind == "var" and sym.name in written:
                return cand
        sym = self._lookup("reward", a.name)  # `reward`: when no other automaton writes it
        if sym is not None and sym.kind == "var" and sym.name in written and not any(
                sym.name in {t for e in b.edges for t, _, _ in e.updates} for b in self.autos if b is not a):
            self.notes.append(f"{a.name}'s reward is its variable reward")
            return "reward"
        return None

    def reward_variables(self) -> dict[str, str]:
        """movemo variable -> automaton, where the variable is that automaton's reward everywhere."""
        out = {}
        names = {v[0] for v in self.variables}
        for a in self.autos:
            r = a.locations[0].reward.expr if a.locations else None
            if isinstance(r, Var) and r.name in names and all(l.reward.expr == r for l in a.locations):
                out[r.name] = a.name
        return out

    # -- output -------------------------------------------------------------------------
    def combined_reward(self) -> tuple[Val, SourcePos | None] | None:
        if self.map.reward is not None:
            if self.map.reward.strip() == "sum":
                return None
            pos = SourcePos(self.map.file)
            return self.tr.expr(clike.parse_c_expression(self.map.reward, pos), None), pos
        if self.combined is not None:
            value, pos, _ = self.combined
            return self.tr.expr(value, None), pos
        return None

    def member(self, proc: str, fld: str, pos: SourcePos) -> Val:
        if self.env is not None and proc == self.env.name:
            if fld in self.env_locs:
                return literal(fld in self.env_post_locs, "bool")
            raise UppaalError(f"{proc}.{fld}: the environment is dropped; only its locations can be read "
                              "(true after a step, false in between)", pos)
        a = next((x for x in self.autos if x.name == proc), None)
        if a is None:
            raise UppaalError(f"unknown process {proc!r}", pos)
        if fld in {l.name for l in a.locations}:
            return Val(At(proc, fld, ty="bool"), len(proc) + len(fld) + 1)
        sym = self.locals.get(proc, {}).get(fld)
        if sym is None:
            raise UppaalError(f"process {proc} has no location or local variable {fld!r}", pos)
        return self.tr.sym_value(sym, fld, pos, True)

    # -- the environment process ------------------------------------------------------
    def _edges(self, p) -> list[XNode]:
        return p.template.findall("transition")

    def _sync(self, t: XNode) -> tuple[str, str, SourcePos] | None:
        return parsed(t.label("synchronisation"), clike.parse_sync)

    def _constant(self, node, what: str) -> Fraction | bool:
        """The exact value of a constant expression, folded by the translator over the
        constants declared so far (UPPAAL's int division truncates, as in C)."""
        try:
            v = Translator(lambda name, proc: self.consts.get(name)).expr(node, None)
        except UppaalError as e:
            raise UppaalError(f"{what} must be a constant expression: {e.message}", e.pos) from None
        if v.const is None:
            raise UppaalError(f"{what} must be a constant expression", getattr(node, "pos", None))
        return v.const

    def _analyse_environment(self) -> None:
        for name in self.map.signals:
            if name not in self.globals:
                raise UppaalError(f"the mapping names signal {name!r}, which is no global variable of the model",
                                  SourcePos(self.map.file))
        if self.env is None:
            self._finish_signals()
            self._choose_dt(None, None)
            return
        env = self.env
        locs = {l.attrib.get("id", ""): l for l in env.template.findall("location")}
        if env.template.ref("init") not in locs:
            raise UppaalError(f"environment template {env.tname} has no initial location", env.template.pos)
        self.env_init = env.template.ref("init")
        names = {lid: (n.text.strip() if (n := l.find("name")) is not None else lid) for lid, l in locs.items()}
        self.env_locs = set(names.values())
        step_clock: dict[str, Fraction] = {}
        period: Fraction | None = None
        emitting: list[tuple[str, XNode]] = []
        sampling_note = False
        guards: list = []
        for t in self._edges(env):
            src = t.ref("source")
            if src not in locs or t.ref("target") not in locs:
                raise UppaalError("a transition to or from an unknown location (branchpoints are not supported)",
                                  t.pos)
            sel_vars = {n: (self._constant(lo, "a select bound"), self._constant(hi, "a select bound"))
                        for n, lo, hi, _pos in parsed(t.label("select"), clike.parse_select, [])}
            sync = self._sync(t)
            if sync is not None:
                ch, direction, spos = sync
                sym = self.globals.get(ch)
                if sym is None or sym.kind != "chan":
                    raise UppaalError(f"unknown channel {ch!r}", spos)
                if not sym.value:
                    raise UppaalError(f"channel {ch} is not a broadcast channel: movemo's step reaches every "
                                      "automaton at once (declare it `broadcast chan`)", spos)
                if direction != "!":
                    raise UppaalError("the environment may only emit (!) the step channels", spos)
                emitting.append((ch, t))
            samples = False
            seen_signals: set[str] = set()
            for item in parsed(t.label("assignment"), clike.parse_expr_list, []):
                kind = self._env_assignment(item, sel_vars, seen_signals, src == self.env_init, step_clock)
                if kind == "signal":
                    samples = True
                if kind == "period":
                    period = self._period(t, item, period)
            if samples and sync is not None:
                sampling_note = True
            guards.append((t, sel_vars))
        for t, sel_vars in guards:  # after every assignment: prev variables are known by now
            guard = t.label("guard")
            if guard is not None and guard.text.strip():
                self._env_guard(guard, sel_vars, t)
        self.channels = self._channel_order()
        if not self.channels:
            raise UppaalError(f"environment {env.name} emits no channel", env.pos)
        if sampling_note:
            self.notes.append("the environment assigns signals on the edge that emits the step: UPPAAL evaluates "
                              "the receivers' guards before that update (on the previous values); movemo reads this "
                              "step's values, the intent of the paper's Fig. 1")
        self._post_step_locations(locs, emitting, names)
        self._finish_signals()
        self._choose_dt(step_clock, period)

    def _env_assignment(self, item, sel_vars, seen_signals, first: bool, step_clock) -> str:
        if not isinstance(item, clike.Assign) or item.op != "=":
            raise UppaalError("the environment's updates must be plain assignments `x = ...`", item.pos)
        tgt = item.target
        index = None
        if isinstance(tgt, clike.Index):
            index = self._constant(tgt.index, "a signal index")
            tgt = tgt.base
        if not isinstance(tgt, Name):
            raise UppaalError("unsupported assignment target", item.pos)
        name = tgt.id
        if name in self.env_clocks:
            if not (isinstance(item.value, clike.Number) and Fraction(item.value.text) == 0):
                raise UppaalError(f"the environment's clock {name} may only be reset to 0", item.pos)
            return "period"
        if name in self.signals:
            key = name if index is None else (name, int(index))
            seen_signals.add(key)
            if name in self.map.signals:
                return "signal"
            vals = self._sample_range(item.value, sel_vars)
            if vals is None:
                raise UppaalError(f"the environment assigns signal {name} from something other than select values "
                                  "(a*i + b, each read once, optionally clamped with fmin/fmax): give its range in "
                                  "the mapping file", item.value.pos)
            key_index = int(index) if index is not None else None
            rng = self.signals[name]["ranges"].setdefault(key_index, [min(vals), max(vals)])
            rng[0], rng[1] = min(rng[0], *vals), max(rng[1], *vals)
            return "signal"
        src = strip_index(item.value)
        if isinstance(src, Name) and src.id in self.signals:
            self._declare_prev(name, src.id, item)
            key = src.id if src is item.value else (src.id, int(self._constant(item.value.index, "i")))
            if first and key not in seen_signals:
                raise UppaalError(f"{name} = {src.id} on the first step must follow the assignment of {src.id} "
                                  "(movemo's prev(x) is x at the first step)", item.pos)
            if not first and key in seen_signals:
                raise UppaalError(f"{name} = {src.id} must come before {src.id} is assigned: {name} holds the "
                                  "previous step's value", item.pos)
            return "prev"
        if name in self.env_vars:
            k = self._increment(name, item.value)
            if k is not None:
                if self.combined is not None and self.combined[2] == name:
                    raise UppaalError(f"{name} is both a step clock and the combined reward", item.pos)
                self._declare_step_clock(name)
                step_clock[name] = k
                return "clock"
            auto = self._reward_owner(name)
            if auto is not None:
                self._declare_env_reward(name, auto, item)
                return "reward"
            self._declare_combined(name, item)
            return "combined"
        raise UppaalError(f"the environment assigns {name}: movemo environments only sample signals (from select "
                          "or as named in the mapping), keep their previous values, advance clocks (c = c + dt) and "
                          "compute the combined reward", item.pos)

    def _sample_range(self, node, sel: dict) -> tuple[Fraction, Fraction] | None:
        """The values a sampled signal takes over the select ranges ``sel``: exact where
        ``node`` reads each select value once, through + - and * / by constants, and
        fmin/fmax (interval arithmetic on the translated tree); else None."""
        from movemo.verify.float_error import Bound, error_bound

        try:
            e = Translator(lambda n, _: Sym("var", "real", n) if n in sel else self.consts.get(n)).expr(node, None).expr
        except UppaalError:
            return None
        names = [n.name for n in ex.iter_nodes(e) if isinstance(n, ex.Var)]
        linear = all(isinstance(n, (ex.Num, ex.Var)) or (isinstance(n, ex.Unary) and n.op == "-")
                     or (isinstance(n, ex.Call) and n.fn in ("min", "max"))
                     or (isinstance(n, ex.Binary) and (n.op in ("+", "-") or (n.op in ("*", "/") and isinstance(
                         n.right, ex.Num)) or (n.op == "*" and isinstance(n.left, ex.Num)))) for n in ex.iter_nodes(e))
        if not names or len(set(names)) != len(names) or not linear:
            return None
        b = error_bound(e, {n: Bound(lo, hi, Fraction(0)) for n, (lo, hi) in sel.items()})
        return None if b.lo is None or b.hi is None else (b.lo, b.hi)

    def _declare_prev(self, name: str, signal: str, item) -> None:
        sym = self.globals.get(name)
        if sym is not None and sym.kind == "prev":
            return
        sig = self.signals[signal]
        self.globals[name] = Sym("prev", self.globals[signal].ty, sig["name"], shape=sig["shape"])

    def _declare_step_clock(self, name: str) -> None:
        if self.globals.get(name) is not None and self.globals[name].kind == "clock":
            return
        d = self.env_vars[name]
        mname = self._movemo_name(name)
        self.globals[name] = Sym("clock", "real", mname)
        self.clocks.append((mname, d.pos))

    def _reward_owner(self, name: str) -> str | None:
        """The reward automaton whose ``r_<Process>`` the environment computes (docs/uppaal.md, "Rewards")."""
        return next((p for p, proc in self.procs.items() if proc is not self.env and reward_var(p) == name), None)

    def _declare_env_reward(self, name: str, auto: str, item) -> None:
        self.env_rewards[auto] = (item.value, item.pos)
        self.globals[name] = Sym("reward", "real", auto)

    def _declare_combined(self, name: str, item) -> None:
        if self.combined is not None and self.combined[2] != name:
            raise UppaalError(f"the environment computes both {self.combined[2]} and {name}: only one combined "
                              "reward is supported", item.pos)
        self.globals[name] = Sym("combined", "real", "reward")
        self.combined = (item.value, item.pos, name)

    def _period(self, t: XNode, item, period):
        g = t.label("guard")
        if g is None:
            raise UppaalError("the environment resets its clock without a guard: the period of a step is unknown",
                              item.pos)
        value = None
        for atom in _conjuncts(clike.parse_c_expression(g.text, g.origin)):
            if isinstance(atom, BinOp) and atom.op in ("==", ">=") and isinstance(atom.left, Name) and \
                    atom.left.id in self.env_clocks:
                value = Fraction(self._constant(atom.right, "a clock bound"))
        if value is None or value <= 0:
            raise UppaalError("the environment's clock guard must be `t == T` or `t >= T` with T > 0 "
                              "(the period of one step)", g.text_pos)
        if period is not None and period != value:
            raise UppaalError(f"the environment uses two periods ({period} and {value})", g.text_pos)
        return value

    def _env_guard(self, g: XNode, sel_vars, t) -> None:
        atoms = _conjuncts(clike.parse_c_expression(g.text, g.origin))
        rest = [a for a in atoms
                if not (isinstance(a, BinOp) and isinstance(a.left, Name) and a.left.id in self.env_clocks)]
        for a in rest:
            if any(isinstance(n, Name) and n.id in sel_vars for n in clike.walk_nodes(a)):
                raise UppaalError("an environment guard reading select values is not supported: check the sampled "
                                  "signals on a following committed edge (it becomes an assumption)", a.pos)
            self.assumptions.append((self.tr.want_bool(self.tr.expr(a, None), a.pos, "an environment guard"), a.pos))

    def _env_reach(self, starts: list[str], follow: Callable[[XNode], bool]) -> list[str]:
        """The environment locations reachable from ``starts`` along the edges ``follow``
        accepts: depth first, edges in file order (ids, in the order visited)."""
        by_src: dict[str, list[XNode]] = {}
        for t in self._edges(self.env):
            by_src.setdefault(t.ref("source"), []).append(t)
        seen: dict[str, None] = {}
        stack = list(reversed(starts))
        while stack:
            lid = stack.pop()
            if lid not in seen:
                seen[lid] = None
                stack.extend(reversed([t.ref("target") for t in by_src.get(lid, []) if follow(t)]))
        return list(seen)

    def _channel_order(self) -> list[str]:
        """The step channels in the order the environment first emits them from its initial location."""
        out: list[str] = []

        def note(t: XNode) -> bool:  # called once per edge of each location, as it is visited
            s = self._sync(t)
            if s and s[0] not in out:
                out.append(s[0])
            return True

        self._env_reach([self.env_init], note)
        return out

    def _post_step_locations(self, locs: dict[str, XNode], emitting, names) -> None:
        """The locations the environment rests in after the last stage (committed ones passed through)."""
        def passes(t: XNode) -> bool:
            return (self._sync(t) is None and t.label("select") is None
                    and locs[t.ref("source")].find("committed") is not None)

        last = self.channels[-1]
        passed = self._env_reach([t.ref("target") for ch, t in emitting if ch == last], passes)
        self.env_post_locs = {names[l] for l in passed if locs[l].find("committed") is None
                              and locs[l].find("urgent") is None}

    def _finish_signals(self) -> None:
        for uname, s in self.signals.items():
            if uname in self.map.signals:
                s["lo"], s["hi"] = self.map.signals[uname]
                continue
            if not s["ranges"]:
                raise UppaalError(f"signal {uname}: no range (give it in the mapping file: "
                                  f"signals: {{{uname}: [lo, hi]}})", s["pos"])
            if s["shape"]:
                missing = [i for i in range(s["shape"]) if i not in s["ranges"]]
                if missing:
                    raise UppaalError(f"the environment never assigns {uname}[{missing[0]}]: give the range of "
                                      f"{uname} in the mapping file", s["pos"])
                if len({tuple(r) for r in s["ranges"].values()}) > 1:
                    self.notes.append(f"the elements of {uname} have different ranges; movemo uses their hull")
            s["lo"] = min(r[0] for r in s["ranges"].values())
            s["hi"] = max(r[1] for r in s["ranges"].values())

    def _choose_dt(self, step_clock, period) -> None:
        candidates = set((step_clock or {}).values())
        if period is not None:
            candidates.add(period)
        if self.map.dt is not None:
            candidates.add(self.map.dt)
        if len(candidates) > 1:
            raise UppaalError(f"conflicting step durations {sorted(map(str, candidates))} (clock increments, the "
                              "environment's period, the mapping's dt)", self.env.pos if self.env else None)
        if not candidates and self.clocks:
            raise UppaalError("the model has clocks but the duration of a step is unknown: give the environment a "
                              "period (invariant t <= T, guard t == T, reset t = 0) or `dt:` in the mapping",
                              self.clocks[0][1])
        self.dt = candidates.pop() if candidates else Fraction(1)


def _const_sym(base: str, name: str, v: Fraction | bool, not_int: str, pos: SourcePos) -> Sym:
    """A constant of UPPAAL type ``base`` (bool, int or double), inlined where it is read."""
    if base == "bool":
        return Sym("const", "bool", name, value=bool(v))
    if base == "int" and (isinstance(v, bool) or v.denominator != 1):
        raise UppaalError(not_int, pos)
    return Sym("const", "int" if base == "int" else "real", name, value=Fraction(v))


def _all_text_nodes(x: XNode):
    stack = [x]
    while stack:
        n = stack.pop()
        if n.text.strip():
            yield n
        stack.extend(n.children)


def _assignment_order(writes: dict[str, Val], pos: SourcePos) -> list[str]:
    """Emit order for simultaneous writes: one that reads a name comes before the write of it."""
    pending = dict(writes)
    out = []
    while pending:
        free = [k for k in pending if not any(k in names_read(pending[o]) for o in pending if o != k)]
        if not free:
            raise UppaalError("this update writes " + ", ".join(sorted(pending)) + " from each other's old values; "
                              "movemo assigns in sequence (split it into steps with a local copy)", pos)
        k = free[0]
        out.append(k)
        del pending[k]
    return out


def strip_index(v):
    return v.base if isinstance(v, clike.Index) else v


def _conjuncts(e) -> list:
    if isinstance(e, BinOp) and e.op == "&&":
        return _conjuncts(e.left) + _conjuncts(e.right)
    return [e]


def _build_model(imp) -> tuple[Model, ModelBuilder]:
    """Check the translation with movemo's builder, positions pointing into the XML (the
    builder writes the same content as the YAML file)."""
    _widen_int_variables(imp)
    b = ModelBuilder(imp.name, source=imp.file,
                     description=f"imported from UPPAAL ({Path(imp.file).name}) by movemo import-uppaal")
    b.set_dt(imp.dt)
    for name, v, pos in imp.constants:
        b.constant(name, v, pos=pos)
    for s in imp.signals.values():
        b.signal(s["name"], s["lo"], s["hi"], shape=s["shape"], pos=s["pos"])
    for v, pos in imp.assumptions:
        b.assume(v.text, pos=pos)
    for name, ty, init, rng, pos in imp.variables:
        b.variable(name, ty, init, range=rng, pos=pos)
    for name, pos in imp.clocks:
        b.clock(name, pos=pos)
    for name, params, body, pos in imp.functions:
        b.function(name, params, body.text, pos=pos)
    for a in imp.autos:
        ab = b.automaton(a.name, a.initial, pos=a.pos)
        for l in a.locations:
            ab.location(l.name, reward=l.reward.text, invariant=None if l.invariant is None else l.invariant.text,
                        pos=l.pos, reward_pos=l.pos)
        for e in a.edges:
            ab.edge(e.source, e.target, when=e.guard.text, pos=e.pos, when_pos=e.guard_pos,
                    do=[(f"{target} = {v.text}", pos) for target, v, pos in e.updates])
    combined = imp.combined_reward()
    if combined is not None:
        b.reward_expression(combined[0].text, pos=combined[1])
    return b.build(), b


def _nondeterminism_notes(model: Model) -> list[str]:
    """Warnings for edges UPPAAL could choose between (movemo takes the first): every pair
    of guards leaving one location that Z3, on the verifier's encoding of an arbitrary
    state within the declared ranges, cannot prove disjoint."""
    import z3

    from movemo.verify.encode import Encoder, StepTerms, q

    enc = Encoder(model)
    pre = enc.arbitrary_state()
    st = StepTerms(1, enc.inputs(1), dict(pre.psig), pre, pre, {}, {})
    facts = enc.well_formed(pre) + enc.environment(st.sig, st.prev) + [t >= 0 for t in pre.clocks.values()]
    for v in enc.variables:
        if v.range is not None:
            facts += [pre.vars[v.name] >= q(v.range[0]), pre.vars[v.name] <= q(v.range[1])]
    out = []
    for a in model.automata:
        for loc in a.location_names:
            edges = a.edges_from(loc)
            for i, e1 in enumerate(edges):
                for e2 in edges[i + 1:]:
                    s = z3.Solver()
                    s.set("timeout", OVERLAP_TIMEOUT_MS)
                    s.add(*facts, enc.holds(e1.guard, st), *enc.take_side_facts(),
                          enc.holds(e2.guard, st), *enc.take_side_facts())
                    r = s.check()
                    where = f"lines {e1.pos.line} and {e2.pos.line}" if e1.pos and e2.pos else "in file order"
                    if r == z3.sat:
                        out.append(f"warning: {a.name}.{loc}: the edges at {where} can both be enabled "
                                   f"({_witness(s.model(), st, (e1.guard, e2.guard)) or 'for some state'}); "
                                   "UPPAAL picks either, movemo the first")
                    elif r != z3.unsat:
                        out.append(f"warning: {a.name}.{loc}: could not prove the edges at {where} exclusive "
                                   "(Z3 gave up); where both are enabled movemo takes the first, UPPAAL either")
    return out


def _witness(m, st, guards) -> str:
    """The signal values (and previous values) the two guards read, in a Z3 model."""
    import z3

    r = ex.reads(*guards)

    def show(t) -> str:
        v = m.eval(t, model_completion=True)
        return v.as_decimal(6).rstrip("?") if z3.is_rational_value(v) or z3.is_algebraic_value(v) else str(v)

    return ", ".join(sorted([f"{k} = {show(st.sig[k])}" for k in r.signals]
                            + [f"prev({k}) = {show(st.prev[k])}" for k in r.prev_signals]))


def _value_names(v) -> set[str]:
    """The names an assigned expression's VALUE reads: not those read only by conditions
    (an ``ite``'s condition, a comparison), which choose among values but add none."""
    from movemo.lang.expr import Call, Ite, children

    out: set[str] = set()
    stack = [v.expr]
    while stack:
        n = stack.pop()
        if n.ty == "bool":
            continue
        if isinstance(n, Ite):
            stack += [n.then, n.other]
            continue
        kids = children(n)
        if not kids:
            out |= names_read(type(v)(n))
        else:
            out |= {n.fn} if isinstance(n, Call) else set()
            stack += list(kids)
    return out


def _widen_int_variables(imp) -> None:
    """An int reward variable (``int r_A`` of an int-only export) computed from a signal becomes
    real (signals and rewards are reals in movemo); other such ints stay an error."""
    tainted = {s["name"] for s in imp.signals.values()}
    ints = {name for name, ty, *_ in imp.variables if ty == "int"} & set(imp.reward_variables())
    funcs = {name: names_read(body) for name, _params, body, _pos in imp.functions}
    # (an int-valued expression that reads a signal only in a condition, `s0 < 0.1 ? 5 : n1`,
    # stays int: widening its variable broke `n3 = n2` for an int n3, fuzz seed 8000114)
    writes = [(t, _value_names(v)) for a in imp.autos for e in a.edges for t, v, _ in e.updates]
    widened: set[str] = set()
    changed = True
    while changed:
        changed = False
        for f, reads in funcs.items():
            if f not in tainted and reads & tainted:
                tainted.add(f)
                changed = True
        for target, reads in writes:
            if target in ints and target not in widened and reads & tainted:
                widened.add(target)
                tainted.add(target)
                changed = True
    if widened:
        imp.variables = [(n, "real" if n in widened else ty, init, rng, pos) for n, ty, init, rng, pos in imp.variables]
        imp.notes.append("int reward variables computed from signals become real variables (movemo's signals "
                         "and rewards are reals): " + ", ".join(sorted(widened)))


def imports_uppaal(xml_text: str | bytes, file: str = "<xml>", queries_text: str | None = None,
                   queries_file: str = "<queries>", mapping: Mapping | None = None,
                   name: str | None = None) -> ImportResult:
    """Translate UPPAAL XML text (and optionally a ``.q`` query file's text).

    Raises:
        ModelError: anything outside the subset, located in the XML (or query) file.
    """
    try:
        return _imports_uppaal(xml_text, file, queries_text, queries_file, mapping, name)
    except RecursionError:
        # Each label is depth-limited as it is parsed (movemo.uppaal.clike); what remains is
        # functions calling functions, each nesting deeply: still an error, never a traceback.
        raise UppaalError("nested too deeply: functions calling functions that each nest deeply "
                          "(translated recursively); simplify the chain of calls", SourcePos(file)) from None


def _imports_uppaal(xml_text, file, queries_text, queries_file, mapping, name) -> ImportResult:
    from movemo.lang.loader import loads_model
    from movemo.lang.properties import loads_properties, parse_property

    root = parse_xml(xml_text, file)
    imp = _Importer(root, file, mapping or Mapping(), name).run()
    model, builder = _build_model(imp)
    imp.notes += _nondeterminism_notes(model)
    queries: list[tuple[str, str, SourcePos]] = []
    qn = root.find("queries")
    if qn is not None and queries_text is not None and qn.findall("query"):
        imp.notes.append(f"the queries embedded in {file} are ignored: the query file {queries_file} replaces them")
    elif qn is not None:
        for node in qn.findall("query"):
            f, c = node.find("formula"), node.find("comment")
            if f is not None and f.text.strip():
                queries.append((f.text.strip(), c.text.strip() if c is not None else "", f.text_pos))
    if queries_text is not None:
        queries += parse_query_file(queries_text, queries_file)
    lines = [f"// Queries imported from UPPAAL ({file})", ""]
    for text, comment, pos in queries:
        q = translate_query(imp, text, pos)
        parse_property(q, model, pos)  # located check of the translation
        lines += (["// " + " ".join(comment.split())] if comment else []) + [q, ""]
    if imp.liveness:
        imp.notes.append(LIVENESS_NOTE.format(kinds=", ".join(imp.liveness)))
    props_text = "\n".join(lines)
    yaml_text = builder.yaml_text("\n".join([f"Imported from UPPAAL: {imp.file}"] + [f"note: {n}" for n in imp.notes]))
    checked = loads_model(yaml_text, "<generated>")
    loads_properties(props_text, checked)
    return ImportResult(yaml_text, props_text, checked, list(imp.notes), len(queries))


def import_uppaal(xml_path: str | Path, queries_path: str | Path | None = None, mapping: Mapping | None = None,
                  name: str | None = None) -> ImportResult:
    """Read an UPPAAL XML file (and a ``.q`` file) into movemo: see :func:`imports_uppaal`."""
    from movemo.limits import MAX_XML_BYTES, read_bytes, read_text

    data = read_bytes(xml_path, "UPPAAL model", ModelError, MAX_XML_BYTES)
    qtext = None if queries_path is None else read_text(queries_path, "query file", ModelError)
    return imports_uppaal(data, str(xml_path), qtext, str(queries_path), mapping, name)
