"""Where the reals and float64 part on a trace: the two reference semantics side by side.

A proof over the reals says nothing about the last bits the float64 monitor computes.
On most steps that does not matter; on a step next to a guard's boundary or a reward's
zero it does: ``1 - abs(tp) * (1 / 0.45)`` is a tiny positive number over the reals and
exactly ``0.0`` in float64 at ``tp = 0.44999999999999996``. :func:`float_diff` runs the
exact (rational) and the float64 reference semantics (:mod:`movemo.semantics`) on the
*same inputs*, the float64 signal values the monitor is fed (the exact run reads each
as its exact binary value), so that every difference it reports is one of arithmetic,
not of rounding the inputs. Per step it names:

- the **locations** that differ;
- the **guards** decided differently (every guard of the edges leaving an automaton's
  location up to the first one either semantics takes, evaluated where the step
  evaluates it: after the clocks advanced and the earlier automata moved; a guard that
  is undefined in one semantics, a division by zero, counts as differing);
- the **rewards** and **variables** that differ in sign (``+``, ``0``, ``-``), or by more
  than :data:`VALUE_RTOL` relative (rounding alone moves a value by a few ulps; more
  means the runs took different paths);
- the **checks** (signal ranges, assumptions, variable ranges, invariants) that fail in
  one semantics only: a range end such as ``0.1`` is a different number in the two.

The two runs are independent: once a location differs, later steps may differ because
the states do (``after`` names the step at which the states parted, while they have not
joined again).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

from movemo.lang.model import Edge, Model
from movemo.semantics import Interpreter, StepResult
from movemo.step import Switch

__all__ = ["FloatDiff", "StepDiff", "Difference", "float_diff", "VALUE_RTOL", "sign"]

#: Relative difference of a reward or variable beyond which the two semantics are said
#: to differ in value (rounding of the operations moves a value by far less).
VALUE_RTOL = 1e-6
#: At most this many differing steps are kept (the count of all is kept too).
MAX_STEPS_SHOWN = 200
#: what the reference semantics raises where the model is undefined (SPEC 3)
_UNDEFINED = (ZeroDivisionError, ValueError, OverflowError)


def sign(v: Any) -> int:
    """-1, 0 or 1 (a bool is its truth); NaN has no sign and is 2 (differs from every sign)."""
    if isinstance(v, bool):
        return int(v)
    if isinstance(v, float) and math.isnan(v):
        return 2
    return (v > 0) - (v < 0)


@dataclass(frozen=True)
class Difference:
    """One thing that differs at a step.

    ``what`` is ``location``, ``guard``, ``reward``, ``variable`` or ``check``; ``name``
    the automaton (location, guard), the edge label and guard text (guard), the reward
    (``Auto`` or ``reward``), the variable, or the check's message; ``exact`` and
    ``float64`` the two values (a guard's or a check's truth; ``None``: undefined
    there); ``why`` says how they differ (``sign``, ``value``, ``decision``,
    ``location``, ``fails over the reals only``, ``fails in float64 only``).
    """

    what: str
    name: str
    exact: Any
    float64: Any
    why: str

    def to_json(self) -> dict:
        return {"what": self.what, "name": self.name, "exact": _plain(self.exact),
                "exact_text": _exact_text(self.exact), "float64": _plain(self.float64), "why": self.why}

    def text(self) -> str:
        """One line: ``reward Lane: reals 9.9e-17, float64 0 (sign)``."""
        return (f"{self.what} {self.name}: reals {_show(self.exact)}, float64 {_show(self.float64)}"
                f" ({self.why})")


@dataclass(frozen=True)
class StepDiff:
    """The differences of step ``k``; ``after`` is the step at which the two states parted
    (a location or a variable differs) where they had not joined again before step ``k``:
    a difference may then come from the states, not from this step's arithmetic."""

    k: int
    differences: tuple[Difference, ...]
    after: int | None = None

    def to_json(self) -> dict:
        return {"k": self.k, "after": self.after, "differences": [d.to_json() for d in self.differences]}


@dataclass(frozen=True)
class FloatDiff:
    """What :func:`float_diff` found over a trace's first ``checked`` steps."""

    steps: tuple[StepDiff, ...]
    checked: int
    differing: int                      # steps that differ (``steps`` keeps the first MAX_STEPS_SHOWN)
    stopped: str | None = None          # why the comparison ended early (a model error), if it did

    @property
    def none(self) -> bool:
        """True when the two semantics agree on every step compared."""
        return self.differing == 0

    @property
    def first(self) -> int | None:
        return self.steps[0].k if self.steps else None

    def message(self) -> str:
        """One sentence for the replay's summary."""
        if self.none:
            text = (f"no difference between the reals and float64 on the {self.checked} step(s) compared "
                    "(locations, guards, rewards, variables, checks)")
        else:
            first = self.steps[0]
            kinds = sorted({d.what for s in self.steps for d in s.differences})
            text = (f"the reals and float64 differ at {self.differing} of {self.checked} step(s), first at step "
                    f"{first.k} ({', '.join(kinds)}): " + "; ".join(d.text() for d in first.differences[:3]))
        return text + (f"; compared up to where {self.stopped}" if self.stopped else "")

    def to_json(self) -> dict:
        return {"none": self.none, "checked": self.checked, "differing": self.differing,
                "first": self.first, "stopped": self.stopped, "message": self.message(),
                "inputs": "the float64 signal values of the trace, read exactly by the reals",
                "steps": [s.to_json() for s in self.steps]}


class _Recording(Interpreter):
    """The reference semantics, also recording the value of every guard of the edges
    leaving each automaton's location, where the step evaluates them."""

    def __init__(self, model: Model, exact: bool):
        super().__init__(model, exact=exact)
        self.guards: dict[str, tuple[str, tuple[tuple[Edge, bool | None], ...]]] = {}

    def switch(self, sw: Switch) -> None:
        case = sw.cases[sw.locations.index(self.locations[sw.automaton])]
        self.guards[sw.automaton] = (case.name, tuple((e.edge, self._guard(e.guard)) for e in case.edges))
        super().switch(sw)

    def _guard(self, guard) -> bool | None:
        try:
            return bool(self.evaluate(guard))
        except _UNDEFINED:  # later edges of a location may be undefined where an earlier one is taken
            return None


def float_diff(model: Model, inputs: Sequence[Mapping[str, Any]]) -> FloatDiff:
    """Run ``inputs`` (flat or nested signal values per step; numbers are read as float64)
    through the exact and the float64 reference semantics and compare every step.

    The comparison stops at the first step where either semantics is undefined (a
    division by zero, the sqrt of a negative number): ``stopped`` says where.
    """
    exact, flt = _Recording(model, exact=True), _Recording(model, exact=False)
    steps: list[StepDiff] = []
    differing, checked = 0, 0
    parted: int | None = None
    stopped: str | None = None
    for i, sig in enumerate(inputs, 1):
        floats = {key: _as_float(v) for key, v in sig.items()}
        try:
            re_ = exact.step(floats)
        except _UNDEFINED as e:
            stopped = f"the reals are undefined at step {i} ({e})"
            break
        try:
            rf = flt.step(floats)
        except _UNDEFINED as e:
            stopped = f"float64 is undefined at step {i} ({e})"
            break
        checked = i
        found = _differences(model, re_, rf, exact.guards, flt.guards)
        if found:
            differing += 1
            if len(steps) < MAX_STEPS_SHOWN:
                steps.append(StepDiff(i, tuple(found), parted))
        # the states part where a location or a variable differs, and join again where none does
        apart = any(d.what in ("location", "variable") for d in found)
        parted = (parted or i) if apart else None
    return FloatDiff(tuple(steps), checked, differing, stopped)


def _as_float(v: Any) -> Any:
    if isinstance(v, (list, tuple)):
        return [float(x) for x in v]
    return float(v)


def _differences(model: Model, re_: StepResult, rf: StepResult, eg: dict, fg: dict) -> list[Difference]:
    out: list[Difference] = []
    for a in model.automata:
        out += _guard_differences(eg.get(a.name), fg.get(a.name), re_.fired.get(a.name), rf.fired.get(a.name))
        if re_.locations[a.name] != rf.locations[a.name]:
            out.append(Difference("location", a.name, re_.locations[a.name], rf.locations[a.name], "location"))
    for name, v in re_.variables.items():
        why = _value_differs(v, rf.variables[name])
        if why:
            out.append(Difference("variable", name, v, rf.variables[name], why))
    for name, v in re_.rewards.items():
        why = _value_differs(v, rf.rewards[name])
        if why:
            out.append(Difference("reward", name, v, rf.rewards[name], why))
    ev, fv = set(re_.violations), set(rf.violations)
    out += [Difference("check", text, False, True, "fails over the reals only") for text in sorted(ev - fv)]
    out += [Difference("check", text, True, False, "fails in float64 only") for text in sorted(fv - ev)]
    return out


def _guard_differences(exact: tuple | None, flt: tuple | None, fired_e: int | None, fired_f: int | None
                       ) -> list[Difference]:
    """Guards of the same source location decided differently, up to the later of the
    two edges taken (the step evaluates none after it)."""
    if exact is None or flt is None or exact[0] != flt[0]:
        return []  # different source locations: the location difference is reported
    pairs = list(zip(exact[1], flt[1]))
    last = max((i for i, ((e, _), _) in enumerate(pairs) if e.index in (fired_e, fired_f)), default=len(pairs) - 1)
    return [Difference("guard", f"{e.label} `{e.guard_text}`", ve, vf, "decision")
            for (e, ve), (_, vf) in pairs[:last + 1] if ve != vf]


def _value_differs(e: Any, f: Any) -> str | None:
    if isinstance(e, bool) or isinstance(f, bool):
        return None if e == f else "value"
    if sign(e) != sign(f):
        return "sign"
    if isinstance(f, float) and not math.isfinite(f):
        return "value"
    fe = float(e) if abs(e) < 2 ** 1023 else math.copysign(math.inf, e)
    return None if math.isclose(fe, f, rel_tol=VALUE_RTOL, abs_tol=0.0) else "value"


def _plain(v: Any) -> Any:
    """A JSON value: numbers as floats; one beyond float64 (exp over the reals) as text."""
    if v is None or isinstance(v, (bool, str)):
        return v
    try:
        f = float(v)
    except OverflowError:
        return _show(v)
    return f if math.isfinite(f) else str(f)


def _exact_text(v: Any) -> str | None:
    """The exact rational beside its float (``"1/10133099161583616"``), as traces write it."""
    if isinstance(v, Fraction) and v.denominator != 1 and max(v.numerator.bit_length(),
                                                              v.denominator.bit_length()) <= 2000:
        return str(v)
    return None


def _show(v: Any) -> str:
    if v is None:
        return "undefined"
    if isinstance(v, (bool, str)):
        return str(v)
    try:
        return f"{float(v):.17g}" if isinstance(v, Fraction) else repr(float(v))
    except OverflowError:  # an exact value past float64 (Python prints no 4,300-digit integer)
        return f"{'-' if v < 0 else ''}2**{abs(int(v)).bit_length() - 1} (about)"


#: rows of the difference table ``movemo replay`` prints (replay.json has every step kept)
TABLE_ROWS = 12


def print_table(console: Any, fd: dict | None) -> None:
    """The replay's ``float_diff`` JSON as a table a person scans (rich): one row per thing
    that differs at a step, or the line saying that nothing does."""
    if fd is None:
        return
    if fd["none"]:
        console.print(f"reals vs float64: {fd['message']}")
        return
    from rich.table import Table

    t = Table(title=f"reals vs float64 (same float64 inputs): {fd['differing']} of {fd['checked']} step(s) "
                    "differ", title_justify="left", box=None)
    for col in ("step", "what", "name", "reals", "float64", "how"):
        t.add_column(col)
    rows = [(s, d) for s in fd["steps"] for d in s["differences"]]
    for s, d in rows[:TABLE_ROWS]:
        exact = _cell(d["exact"]) + (f" ({d['exact_text']})" if d["exact_text"] and len(d["exact_text"]) <= 40 else "")
        how = d["why"] + (f" (states apart since step {s['after']})" if s["after"] else "")
        t.add_row(str(s["k"]), d["what"], d["name"], exact, _cell(d["float64"]), how)
    console.print(t)
    if len(rows) > TABLE_ROWS:
        console.print(f"  ... {len(rows) - TABLE_ROWS} more in replay.json (replay.float_diff)")
    if fd.get("stopped"):
        console.print(f"  compared up to where {fd['stopped']}")


def _cell(v: Any) -> str:
    if v is None:
        return "undefined"
    if isinstance(v, float):
        return f"{v:.6g}" if v != 0 and not 1e-3 <= abs(v) < 1e6 else repr(v)
    return str(v)
