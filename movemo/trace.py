"""Runs and traces: the one step record, the one trace type, its reader and its writer.

A *step* is what SPEC section 3 computes for one step of a run: the signals, the
locations, variables and clocks after the step, the rewards, which edge each automaton
took and what the step broke. The reference semantics returns it (``StepResult``),
the Z3 encoder reads it out of a model, the grid baseline and the verifier's witness
search collect it, and a trace (SPEC section 5) is a list of them with the query it
answers; ``movemo replay`` reads the same record back from JSON. One record means one
meaning of "a step" for every part of movemo, and a trace the verifier wrote reads
back as the very steps it wrote (``read(write(t)) == t``).

Values are what the producer computed: ``Fraction`` in the exact semantics, ``float``
in the float64 semantics, ``bool`` for bool variables; a trace read from JSON holds
exact values: the ``*_exact`` rational where the file gives one, else a JSON integer
as it is (``int``) and a JSON float as the decimal it prints as (``0.1`` is 1/10).
Signals are flat, keyed as the model's signal elements (``"x"``, ``"track[3]"``);
:meth:`Step.signal_dict` and the JSON nest vectors.

The reader (:func:`load_trace`, :func:`loads_trace`, :func:`read_trace`) is written for
hostile input (docs/replay.md, "What a trace must be") and reports every problem as a
:class:`~movemo.errors.TraceError` ``file: steps[i].field: message`` (JSON syntax errors
as ``file:line:col``), so the CLI exits 2 without a traceback:

- limits first (:mod:`movemo.limits`): the file size before it is read, the number of
  steps before any step is looked at, the digits of every number and of every
  ``*_exact`` text before it is converted (``Fraction("1e999999999")`` would build a
  billion-digit integer);
- every number finite and a float64 (``NaN``, ``Infinity``, ``1e400`` are refused), no
  key twice in one object (JSON readers differ on which one wins);
- every signal inside the model's declared range, a value and its ``_exact`` rational in
  agreement (the value is the float64 nearest to the rational), every location,
  variable, clock and reward one the model has.

The writer (:meth:`Trace.to_json`) writes each number as a JSON number and adds the
exact rational beside it (``"x_exact": "41/2"``) where the short decimal is not exact.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

from movemo import limits
from movemo.errors import SourcePos, TraceError
from movemo.lang.model import Model

__all__ = ["Step", "Trace", "Exists", "trace_of", "load_trace", "loads_trace", "read_trace",
           "exact_signals", "float_signals", "json_number", "exact_text", "exact_value",
           "MAX_STEPS", "EXACT_DIGITS"]

#: the parts of a step a trace records, in the order SPEC section 5 writes them
SECTIONS = ("signals", "locations", "variables", "clocks", "rewards")
#: Most steps a trace may have (checked before any step is read).
MAX_STEPS = limits.MAX_TRACE_STEPS
#: Most digits of one number or one side of an ``*_exact`` rational: as many as a
#: :data:`movemo.limits.MAX_CONSTANT_BITS`-bit integer has. Exact values of chained
#: exp() over the reals can be far longer (and Python refuses to print integers of
#: 4,300+ digits): the writer keeps only their float, so that the reader takes back
#: everything the writer writes.
EXACT_DIGITS = math.ceil(limits.MAX_CONSTANT_BITS * math.log10(2)) + 1
MAX_DIGITS = EXACT_DIGITS
_EXACT_BITS = int(EXACT_DIGITS / math.log10(2))
_RATIONAL = re.compile(r"[-+]?\d+(?:/\d+)?")
_DECIMAL = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE]([-+]?\d+))?")
_ELEMENT = re.compile(r"(.+)\[(\d+)\]")


# ---------------------------------------------------------------- the step record
@dataclass(frozen=True)
class Step:
    """The post-step state and rewards of step ``k`` (SPEC section 3).

    The sections are plain dicts (read them, do not change them): the semantics builds
    them at no extra cost per step and they cross process boundaries (pickle). ``fired``
    and ``violations`` say how the state was reached; a trace records the state only,
    so they take no part in comparing steps (a step read back from JSON equals the
    step that was written).
    """

    k: int
    signals: dict[str, Any]             # flat keys: "x", "track[3]"
    locations: dict[str, str]
    variables: dict[str, Any]
    clocks: dict[str, Any]
    rewards: dict[str, Any]             # per automaton, plus "reward" (combined)
    fired: dict[str, int | None] = field(default_factory=dict, compare=False)  # edge index; None: stayed
    violations: tuple[str, ...] = field(default=(), compare=False)  # assumptions, ranges, invariants broken

    def __post_init__(self) -> None:
        # Older callers give sections as tuples of (name, value) pairs, vector signals
        # as one tuple each; they are normalised once, here. A dict is taken as it is
        # (flat keys): the semantics builds one per step, so this check stays a few
        # type tests (scanning the signals for nested vectors cost ~2 % of a TORCS step).
        for name in ("locations", "variables", "clocks", "rewards", "fired"):
            v = getattr(self, name)
            if type(v) is not dict:
                object.__setattr__(self, name, dict(v))
        s = self.signals
        if type(s) is not dict:
            object.__setattr__(self, "signals", _flatten(s.items() if isinstance(s, Mapping) else s))

    def signal_dict(self) -> dict[str, Any]:
        """Signals as the interpreter and the JSON take them: vectors as lists."""
        return {n: list(v) if isinstance(v, tuple) else v for n, v in _nest(self.signals)}

    def pairs(self, section: str) -> tuple[tuple[str, Any], ...]:
        """A section as ``(name, value)`` pairs, vector signals as one tuple each."""
        if section == "signals":
            return tuple(_nest(self.signals))
        return tuple(getattr(self, section).items())


def _flatten(pairs: Iterable[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name, v in pairs:
        if isinstance(v, (tuple, list)):
            out.update({f"{name}[{i}]": x for i, x in enumerate(v)})
        else:
            out[name] = v
    return out


def _nest(flat: Mapping[str, Any]) -> list[tuple[str, Any]]:
    """``(name, value)`` in the order of first appearance; ``name[i]`` keys as one tuple."""
    out: dict[str, Any] = {}
    for key, v in flat.items():
        m = _ELEMENT.fullmatch(key)
        if m is None:
            out[key] = v
        else:
            out.setdefault(m.group(1), {})[int(m.group(2))] = v
    return [(n, tuple(v[i] for i in sorted(v)) if isinstance(v, dict) else v) for n, v in out.items()]


# ---------------------------------------------------------------- the trace type
#: the longest atom text an ``"exists"`` may carry
MAX_ATOM_CHARS = 10_000


@dataclass(frozen=True)
class Exists:
    """A trace's ``"exists"`` (SPEC 5): the run violates (A[]) or meets (E<>) the query
    at some value of ``signal`` at step ``k`` in the open interval ``(lo, hi)``, the other
    signals as recorded: a point where the equality ``atom`` holds, found by the
    intermediate value theorem (:mod:`movemo.verify.ivt`). Step ``k`` records the
    midpoint, with its values computed as if ``atom`` held there."""

    k: int
    signal: str
    lo: Fraction
    hi: Fraction
    atom: str

    def to_json(self) -> dict[str, Any]:
        return {"k": self.k, "signal": self.signal, "lo": exact_text(self.lo), "hi": exact_text(self.hi),
                "atom": self.atom}

    def text(self) -> str:
        """For reports: where the violation is."""
        return (f"at an irrational point: {self.signal} at step {self.k} in ({float(self.lo):.17g}, "
                f"{float(self.hi):.17g}) where the two sides of {self.atom} are equal (certified by the "
                f"intermediate value theorem; step {self.k} is recorded at the midpoint)")


def _exists(raw: Any, model: Model, n: int, file: str) -> Exists | None:
    """Check and read a trace's ``"exists"`` (the structure; :func:`movemo.verify.ivt.check`
    checks what it claims)."""
    if raw is None:
        return None
    where = f"{file}: exists"
    if not isinstance(raw, dict):
        raise TraceError(f"{where}: must be an object with k, signal, lo, hi, atom")
    extra = sorted(set(raw) - {"k", "signal", "lo", "hi", "atom"})
    if extra:
        raise TraceError(f"{where}: unknown field(s) {', '.join(map(repr, extra))}")
    k = raw.get("k")
    if isinstance(k, bool) or not isinstance(k, int) or k != n:
        raise TraceError(f"{where}.k: must be the last step's number {n}, got {k!r}")
    signal = raw.get("signal")
    keys = {el.key for el in model.signal_elements}
    if not isinstance(signal, str) or signal not in keys:
        raise TraceError(f"{where}.signal: must name a scalar signal of the model, got {str(signal)[:40]!r}")
    lo, hi = (exact_value(raw.get(f), f"{where}.{f}") for f in ("lo", "hi"))
    if not lo < hi:
        raise TraceError(f"{where}: lo must be below hi, got {_show(lo)} and {_show(hi)}")
    atom = raw.get("atom")
    if not isinstance(atom, str) or not atom or len(atom) > MAX_ATOM_CHARS:
        raise TraceError(f"{where}.atom: must be the text of an equality (at most {MAX_ATOM_CHARS:,} characters)")
    return Exists(k, signal, lo, hi, atom)


@dataclass(frozen=True)
class Trace:
    """A counterexample or witness (SPEC section 5): steps 1..n of one run.

    ``loop_start`` (a lasso, SPEC section 4): steps ``loop_start..n`` repeat for ever;
    ``None`` for a finite trace (old traces stay valid: the field is optional).
    ``region`` is a violated ``A[]``'s region text when the file carries one, ``source``
    where the trace was read from (for messages). ``exists``: the last step stands for an
    irrational point of an interval (:class:`Exists`); ``None`` for an ordinary trace.
    """

    model: str
    query: str
    steps: tuple[Step, ...]
    loop_start: int | None = None
    source: str = field(default="<trace>", compare=False)
    region: str | None = field(default=None, compare=False)
    exists: Exists | None = None

    def __post_init__(self) -> None:
        if self.loop_start is not None and not 1 <= self.loop_start <= len(self.steps):
            raise TraceError(f"{self.source}: \"loop_start\" must be a step number in "
                             f"1..{len(self.steps)}, got {self.loop_start!r}")

    def to_json(self) -> dict:
        """The SPEC 5 document (the one writer of traces)."""
        out: dict[str, Any] = {"movemo_trace": 1, "model": self.model, "query": self.query,
                               "steps": [step_json(s) for s in self.steps]}
        if self.loop_start is not None:
            out["loop_start"] = self.loop_start
        if self.region is not None:
            out["region"] = self.region
        if self.exists is not None:
            out["exists"] = self.exists.to_json()
        return out

    @staticmethod
    def from_json(d: Any, model: Model, file: str = "<trace>") -> Trace:
        """Read a trace written for ``model`` (its name must match; see :func:`read_trace`)."""
        return read_trace(d, model, file, same_model=True)


def trace_of(model: Model, query: str, steps: Iterable[Step], loop_start: int | None = None) -> Trace:
    """The trace of a run of the exact semantics (the grid baseline's and the verifier's).

    Numbers become ``Fraction`` (ints and floats are exact already; a float is taken as
    its binary value), bools stay bools: the steps are then what the file will hold.
    """
    return Trace(model.name, query, tuple(_exact_step(r) for r in steps), loop_start)


def _exact_step(r: Step) -> Step:
    def ex(d: Mapping[str, Any]) -> dict[str, Any]:
        return {k: v if isinstance(v, (bool, Fraction)) or v is None else Fraction(v) for k, v in d.items()}

    return Step(r.k, ex(r.signals), dict(r.locations), ex(r.variables), ex(r.clocks), ex(r.rewards),
                dict(r.fired), tuple(r.violations))


# ---------------------------------------------------------------- the writer
def exact_text(v: Fraction) -> str:
    """``p/q`` (``p`` for an integer): the exact rational as a trace writes it."""
    return str(v.numerator) if v.denominator == 1 else f"{v.numerator}/{v.denominator}"


def _fits(v: Fraction) -> bool:
    """Both sides of ``v`` have at most EXACT_DIGITS digits (checked by bit length)."""
    return v.numerator.bit_length() <= _EXACT_BITS and v.denominator.bit_length() <= _EXACT_BITS


def _short_decimal(v: Fraction) -> bool:
    """True if ``float(v)`` prints as a decimal that is exactly ``v``."""
    try:
        return Fraction(repr(float(v))) == v
    except (OverflowError, ValueError):
        return False


def json_number(v: Any) -> Any:
    """A JSON value for an exact value (bool stays bool, integers stay ints)."""
    if isinstance(v, bool):
        return v
    if isinstance(v, Fraction):
        if v.denominator == 1 and abs(v) < 2 ** 53:
            return int(v)
        try:
            return float(v)
        except OverflowError:  # beyond float64 (exp(1000) over the reals): a JSON integer, exact text beside
            return int(v) if _fits(Fraction(int(v))) else None  # null: too large to write
    return v


def _put(out: dict, name: str, v: Any) -> None:
    """``out[name]`` as a JSON number, plus ``name_exact`` where the number is not exact."""
    if isinstance(v, tuple):
        out[name] = [json_number(x) for x in v]
        if all(not isinstance(x, Fraction) or _fits(x) for x in v) and \
                any(isinstance(x, Fraction) and not _short_decimal(x) for x in v):
            out[name + "_exact"] = [exact_text(x) for x in v]
        return
    out[name] = json_number(v)
    if isinstance(v, Fraction) and _fits(v) and not _short_decimal(v):
        out[name + "_exact"] = exact_text(v)  # (an exact value too long to write keeps its float only)


def section_json(step: Step, section: str) -> dict[str, Any]:
    """One section of a step as SPEC 5 writes it (numbers with ``*_exact`` beside)."""
    if section == "locations":
        return dict(step.locations)
    out: dict[str, Any] = {}
    for name, v in step.pairs(section):
        _put(out, name, v)
    return out


def step_json(step: Step) -> dict[str, Any]:
    """A step as SPEC 5 writes it: ``k`` and the five sections."""
    return {"k": step.k, **{s: section_json(step, s) for s in SECTIONS}}


# ---------------------------------------------------------------- the reader
def load_trace(path: str | Path, model: Model) -> Trace:
    """Read a SPEC 5 trace file (or a ``movemo verify --json`` result holding one, or a
    case fixture) for replaying on ``model``.

    The size is checked while reading (:data:`movemo.limits.MAX_FILE_BYTES`).
    """
    text = limits.read_text(path, "trace", TraceError)
    return loads_trace(text, model, file=str(path))


class _Refused:
    """A JSON value refused while parsing, kept so the check can say where it was."""

    __slots__ = ("text", "why")

    def __init__(self, text: str, why: str):
        self.text, self.why = text, why


class _Object(dict):
    """A JSON object that remembers the keys it had more than once."""

    duplicates: tuple[str, ...] = ()


def _pairs(pairs: list[tuple[str, Any]]) -> _Object:
    obj = _Object(pairs)
    if len(obj) != len(pairs):
        seen: set[str] = set()
        obj.duplicates = tuple(dict.fromkeys(k for k, _ in pairs if k in seen or seen.add(k)))  # type: ignore[func-returns-value]  # add() is None: the or-chain records k
    return obj


def _parse_float(text: str) -> Any:
    if len(text) > MAX_DIGITS:
        return _Refused(text, f"number with {len(text)} characters (at most {MAX_DIGITS})")
    m = _DECIMAL.fullmatch(text)
    if m and m.group(1) and len(m.group(1).lstrip("+-").lstrip("0")) > limits.MAX_EXPONENT_DIGITS:
        return _Refused(text, "exponent too large")
    v = float(text)
    return v if math.isfinite(v) else _Refused(text, "outside the float64 range")


def _parse_int(text: str) -> Any:
    if len(text) > MAX_DIGITS:
        return _Refused(text, f"integer with {len(text)} digits (at most {MAX_DIGITS})")
    return int(text)


def _parse_constant(text: str) -> Any:
    return _Refused(text, "not a finite number")


def loads_trace(text: str, model: Model, file: str = "<trace>") -> Trace:
    """Parse trace text; see :func:`load_trace`."""
    if len(text) > limits.MAX_FILE_BYTES:
        raise TraceError(f"{file}: trace too large ({len(text):,} characters, at most "
                         f"{limits.MAX_FILE_BYTES:,})")
    try:
        doc = json.loads(text, object_pairs_hook=_pairs, parse_float=_parse_float,
                         parse_int=_parse_int, parse_constant=_parse_constant)
    except json.JSONDecodeError as e:
        raise TraceError(f"invalid JSON: {e.msg}", SourcePos(file, e.lineno, e.colno)) from None
    except RecursionError:
        raise TraceError(f"{file}: JSON nested too deeply") from None
    _refuse_bad_values(doc, file)
    return read_trace(_unwrap(doc, file), model, file)


def _refuse_bad_values(doc: Any, file: str) -> None:
    """The first refused number or repeated key, located by its JSON path (iterative)."""
    stack: list[tuple[Any, str]] = [(doc, "")]
    while stack:
        value, path = stack.pop()
        if isinstance(value, _Refused):
            raise TraceError(f"{file}: {path or '(top)'}: {value.text[:40]}"
                             f"{'...' if len(value.text) > 40 else ''}: {value.why}")
        if isinstance(value, dict):
            if getattr(value, "duplicates", ()):
                raise TraceError(f"{file}: {path or '(top)'}: key {value.duplicates[0]!r} "   # type: ignore[attr-defined]  # an _Object
                                 "appears more than once")
            stack.extend((v, f"{path}.{k}" if path else str(k))
                         for k, v in reversed(list(value.items())))
        elif isinstance(value, list):
            stack.extend((v, f"{path}[{i}]") for i, v in reversed(list(enumerate(value))))


def _unwrap(doc: Any, file: str) -> Any:
    # Accept a `movemo verify --json` document with exactly one trace, or a
    # case fixture (tests/cases/NAME.json), so users can pass what they have.
    if isinstance(doc, dict) and "movemo_case" in doc:
        return doc.get("trace")
    if isinstance(doc, dict) and "results" in doc and "movemo_trace" not in doc:
        held = [r for r in doc["results"] if isinstance(r, dict) and r.get("trace")]
        if len(held) != 1:
            raise TraceError(f"{file}: a verify result holds {len(held)} traces; "
                             "pass one trace (movemo verify --replay DIR writes each)")
        trace = held[0]["trace"]
        if "region" in held[0] and isinstance(trace, dict):  # the result's region goes on the plot
            trace = {**trace, "region": held[0]["region"]}
        return trace
    return doc


def read_trace(doc: Any, model: Model, file: str = "<trace>", same_model: bool = False) -> Trace:
    """Check a SPEC 5 document (a dict, or a :class:`Trace`) against ``model`` and read it.

    Args:
        doc: the JSON document (as :func:`json.loads` gives it) or a trace.
        model: the model whose signals, automata, variables and clocks the steps name.
        file: where the document came from (every message starts with it).
        same_model: refuse a trace recorded on another model (the verifier reading its
            own traces); replay accepts one, to show a fix, and notes it.

    Raises:
        TraceError: ``file: steps[i].field: message``.
    """
    if isinstance(doc, Trace):
        doc = doc.to_json()
    if not isinstance(doc, dict):
        raise TraceError(f"{file}: a trace is a JSON object, got {type(doc).__name__}")
    if doc.get("movemo_trace") != 1:
        raise TraceError(f"{file}: not a movemo trace (needs \"movemo_trace\": 1)")
    recorded = doc.get("model")
    if same_model and recorded != model.name:
        raise TraceError(f"{file}: model: the trace is for model {recorded!r}, not {model.name!r}")
    steps = doc.get("steps")
    if not isinstance(steps, list) or not steps:
        raise TraceError(f"{file}: \"steps\" must be a non-empty list")
    if len(steps) > MAX_STEPS:
        raise TraceError(f"{file}: steps: {len(steps):,} steps, at most {MAX_STEPS:,} "
                         "(docs/replay.md)")
    try:
        out = tuple(_step(s, i, model, file) for i, s in enumerate(steps))
    except TraceError as e:
        if recorded and recorded != model.name:  # the likely cause: say it
            raise TraceError(f"{e.message} (the trace is for model {recorded!r}, "
                             f"not {model.name!r})", e.pos) from None
        raise
    query = doc.get("query", "")
    if not isinstance(query, str):
        raise TraceError(f"{file}: \"query\" must be a string")
    loop = doc.get("loop_start")
    if loop is not None and (isinstance(loop, bool) or not isinstance(loop, int) or not 1 <= loop <= len(out)):
        raise TraceError(f"{file}: \"loop_start\" must be a step number in 1..{len(out)}, got {loop!r}")
    region = doc.get("region")
    if region is not None and not isinstance(region, str):
        raise TraceError(f"{file}: \"region\" must be a string (the verifier's region text), "
                         f"got {type(region).__name__}")
    exists = _exists(doc.get("exists"), model, len(out), file)
    if exists is not None and loop is not None:
        raise TraceError(f"{file}: a lasso (\"loop_start\") cannot carry \"exists\"")
    return Trace(str(recorded or ""), query, out, loop, file, region, exists)


def _step(raw: Any, i: int, model: Model, file: str) -> Step:
    where = f"{file}: steps[{i}]"
    if not isinstance(raw, dict):
        raise TraceError(f"{where}: a step is a JSON object")
    k = raw.get("k", i + 1)
    if not isinstance(k, int) or isinstance(k, bool):
        raise TraceError(f"{where}.k: k must be an integer, got {k!r}")
    if k != i + 1:
        raise TraceError(f"{where}.k: k must be {i + 1} (steps are numbered from 1), got {k}")
    sections = {}
    for name in SECTIONS:
        value = raw.get(name, {})
        if not isinstance(value, dict):
            raise TraceError(f"{where}.{name}: must be an object")
        sections[name] = value
    signals = _signals(sections["signals"], model, f"{where}.signals")
    locations = _locations(sections["locations"], model, f"{where}.locations")
    variables = _state(sections["variables"], [v.name for v in model.variables], "variable",
                       f"{where}.variables")
    clocks = _state(sections["clocks"], list(model.clocks), "clock", f"{where}.clocks")
    rewards = _state(sections["rewards"], [a.name for a in model.automata] + ["reward"], "reward",
                     f"{where}.rewards")
    return Step(k, signals, locations, variables, clocks, rewards)


def _signals(signals: dict, model: Model, where: str) -> dict[str, Any]:
    """Flat ``key -> exact value`` (model order), every check of docs/replay.md made."""
    for decl in model.signals:
        if decl.name not in signals:
            if decl.shape and all(key in signals for key in decl.keys):
                continue
            raise TraceError(f"{where}: missing {decl.name!r}, a signal of model {model.name}")
        value = signals[decl.name]
        if decl.shape == 0:
            _number(value, f"{where}.{decl.name}")
        else:
            if not isinstance(value, list) or len(value) != decl.shape:
                raise TraceError(f"{where}.{decl.name}: needs a list of {decl.shape} numbers")
            for j, v in enumerate(value):
                _number(v, f"{where}.{decl.name}[{j}]")
    known = {d.name for d in model.signals} | {el.key for el in model.signal_elements}
    for key, value in signals.items():
        base = key[:-len("_exact")] if key.endswith("_exact") else None
        if base is not None and base in known:
            _check_exact_shape(value, base, model, f"{where}.{key}")
        elif key not in known:
            raise TraceError(f"{where}: unknown signal {key!r} (model {model.name} has "
                             f"{', '.join(d.name for d in model.signals)})")
    values = _flat_numbers(signals, model)
    exact = _flat_exact(signals, where)
    out = {}
    for el in model.signal_elements:
        v, x = values[el.key], exact.get(el.key)
        if x is not None and float(x) != float(v):
            raise TraceError(f"{where}.{el.key}: the value {v!r} and {el.key}_exact "
                             f"{_show(x)} disagree (the float64 nearest to it is {float(x)!r})")
        value = x if x is not None else _value(v)
        if not el.lo <= value <= el.hi:
            raise TraceError(f"{where}.{el.key}: {_show(value)} is outside the model's range "
                             f"[{_show(el.lo)}, {_show(el.hi)}] (a trace must fit the model)")
        out[el.key] = value
    return out


def _check_exact_shape(value: Any, base: str, model: Model, where: str) -> None:
    shape = next((d.shape for d in model.signals if d.name == base), 0)
    if shape and (not isinstance(value, list) or len(value) != shape):
        raise TraceError(f"{where}: needs a list of {shape} exact rationals")
    if not shape and isinstance(value, list):
        raise TraceError(f"{where}: {base} is a scalar; expected one exact rational")


def _locations(locations: dict, model: Model, where: str) -> dict[str, str]:
    names = {a.name: a for a in model.automata}
    for auto, loc in locations.items():
        if auto not in names:
            raise TraceError(f"{where}: unknown automaton {auto!r}")
        if loc not in names[auto].location_names:
            raise TraceError(f"{where}.{auto}: {auto} has no location {loc!r}")
    return {a.name: locations[a.name] for a in model.automata if a.name in locations}


def _state(section: dict, names: Sequence[str], what: str, where: str) -> dict[str, Any]:
    """A variables / clocks / rewards section: known names, numbers (exact where given).

    These are records the replay compares with its own run, not inputs: an integer
    beyond float64 (an exact reward of ``exp(1000)``) and ``null`` (a value too large to
    write) are kept as they are.
    """
    known = set(names)
    out: dict[str, Any] = {}
    for key in section:
        base = key[:-len("_exact")] if key.endswith("_exact") else key
        if base not in known:
            raise TraceError(f"{where}: unknown {what} {key!r}"
                             + (f" (the model has {', '.join(names)})" if names else ""))
    for name in names:
        if name not in section:
            continue
        v, here = section[name], f"{where}.{name}"
        if v is None or isinstance(v, bool):
            out[name] = v
            continue
        if not isinstance(v, (int, float)):
            raise TraceError(f"{here}: expected a number, got {v!r}")
        if isinstance(v, float) and not math.isfinite(v):
            raise TraceError(f"{here}: {v!r} is not a finite number")
        ex = section.get(name + "_exact")
        out[name] = _value(v) if ex is None else exact_value(ex, f"{here}_exact", float64=False)
    return out


def _number(v: Any, where: str) -> None:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise TraceError(f"{where}: expected a number, got {v!r}")
    if isinstance(v, float) and not math.isfinite(v):
        raise TraceError(f"{where}: {v!r} is not a finite number")
    if isinstance(v, int) and abs(v) > limits.FLOAT64_MAX:
        raise TraceError(f"{where}: {v} is outside the float64 range")


def _show(v: Fraction | int) -> str:
    text = str(v)
    return text if len(text) <= 40 else f"{float(v)!r} (= {text[:30]}...)"


def _value(v: int | float) -> int | Fraction:
    """A JSON number's exact value: an integer as it is, a float as the decimal it prints
    as (``0.1`` is 1/10)."""
    return v if isinstance(v, int) else Fraction(repr(v))


def _decimal(v: int | float) -> Fraction:
    """A JSON number as the decimal it prints as (``0.1`` is 1/10)."""
    return Fraction(v) if isinstance(v, int) else Fraction(repr(v))


def exact_value(item: Any, where: str, float64: bool = True) -> Fraction:
    """One ``*_exact`` entry: a ``p/q`` or decimal text (limits checked before it is
    converted), or a JSON number (its decimal). ``float64``: it must be a number a
    float64 can hold (signals: the monitor takes them)."""
    if isinstance(item, bool):
        raise TraceError(f"{where}: not an exact rational: {item!r}")
    if isinstance(item, (int, float)):
        _number(item, where)
        return _decimal(item)
    if not isinstance(item, str):
        raise TraceError(f"{where}: not an exact rational: {item!r}")
    text = item.strip()
    if _RATIONAL.fullmatch(text):
        num, _, den = text.lstrip("+-").partition("/")
        if max(len(num), len(den)) > MAX_DIGITS:
            raise TraceError(f"{where}: exact rational with more than {MAX_DIGITS} digits")
    else:
        m = _DECIMAL.fullmatch(text)
        if m is None:
            raise TraceError(f"{where}: not an exact rational: {item[:40]!r}")
        if len(text) > MAX_DIGITS:
            raise TraceError(f"{where}: exact decimal with more than {MAX_DIGITS} characters")
        if m.group(1) and len(m.group(1).lstrip("+-").lstrip("0")) > limits.MAX_EXPONENT_DIGITS:
            raise TraceError(f"{where}: exponent of {text[:30]!r} too large (at most "
                             f"{limits.MAX_EXPONENT_DIGITS} digits)")
    try:
        value = Fraction(text)
    except ZeroDivisionError:
        raise TraceError(f"{where}: not an exact rational: {text[:40]!r} divides by zero") from None
    if not float64:
        return value
    try:
        return limits.check_number(value, None, TraceError, "exact value")
    except TraceError as e:
        raise TraceError(f"{where}: {e.message}") from None


def _flat_numbers(signals: Mapping[str, Any], model: Model) -> dict[str, Any]:
    """Flat ``key -> JSON number`` of a step's signals (list or flat vector form)."""
    out = {}
    for decl in model.signals:
        if decl.shape == 0:
            out[decl.name] = signals[decl.name]
        elif decl.name in signals:
            out.update({f"{decl.name}[{j}]": v for j, v in enumerate(signals[decl.name])})
        else:
            out.update({key: signals[key] for key in decl.keys})
    return out


def _flat_exact(signals: Mapping[str, Any], where: str) -> dict[str, Fraction]:
    """Flat ``key -> Fraction`` of the ``*_exact`` entries that a step gives."""
    out = {}
    for key, value in signals.items():
        if not key.endswith("_exact"):
            continue
        base = key[:-len("_exact")]
        if isinstance(value, list):
            out.update({f"{base}[{j}]": exact_value(v, f"{where}.{key}[{j}]")
                        for j, v in enumerate(value)})
        else:
            out[base] = exact_value(value, f"{where}.{key}")
    return out


# ---------------------------------------------------------------- views of a step's signals
def float_signals(step: Step, model: Model) -> dict[str, float]:
    """Flat ``key -> float`` signals of a step: the float64 values a trace's JSON holds
    (the float64 nearest to each exact value), what the monitor is fed."""
    return {el.key: float(step.signals[el.key]) for el in model.signal_elements}


def exact_signals(step: Step, model: Model) -> dict[str, Fraction]:
    """Flat ``key -> Fraction``: the exact values (a float, e.g. one the simulator
    achieved, as the decimal it prints as, the way the JSON would carry it)."""
    return {el.key: _as_exact(step.signals[el.key]) for el in model.signal_elements}


def _as_exact(v: Any) -> Fraction:
    if isinstance(v, Fraction):
        return v
    return Fraction(v) if isinstance(v, int) else Fraction(repr(float(v)))
