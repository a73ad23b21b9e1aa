"""The signal mapping file of ``movemo import-uppaal`` (YAML; keys in docs/uppaal.md).

UPPAAL models the environment as one more automaton; the mapping says which of its
variables are signals (and their ranges) and what each automaton's reward is.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

from ruamel.yaml.comments import CommentedMap

from movemo.errors import ModelError, SourcePos
from movemo.lang.loader import Located, exact_value, read_yaml
from movemo.limits import check_number, parse_decimal, read_text

__all__ = ["Mapping", "load_mapping", "parse_signal_option"]

KEYS = ("signals", "rewards", "reward", "environment", "dt")


@dataclass(frozen=True)
class Mapping:
    signals: dict[str, tuple[Fraction, Fraction]] = field(default_factory=dict)
    rewards: dict[str, object] = field(default_factory=dict)    # process -> str | {location: str}
    reward: str | None = None
    environment: str | None = None
    dt: Fraction | None = None
    file: str = "<options>"

    def merged(self, signals: dict[str, tuple[Fraction, Fraction]]) -> Mapping:
        """This mapping with more signals (command-line ``--signal`` options win)."""
        return Mapping({**self.signals, **signals}, self.rewards, self.reward, self.environment, self.dt, self.file)


def _fraction(v, pos: SourcePos, what: str) -> Fraction:
    """The exact number a YAML value or an option's text shows (limits checked first:
    ``Fraction("1e999999999")`` alone would run for minutes)."""
    if isinstance(v, bool) or not isinstance(v, (int, float, str)):
        raise ModelError(f"{what} must be a number, got {v!r}", pos)
    exact = exact_value(v)
    if exact is not None:
        return check_number(exact, pos, ModelError, what)
    if isinstance(v, float):
        return check_number(Fraction(repr(v)), pos, ModelError, what)
    num, slash, den = str(v).partition("/")  # a rational such as 1/3 too
    value = parse_decimal(num, pos, ModelError, what)
    if slash:
        d = parse_decimal(den, pos, ModelError, what)
        if d == 0:
            raise ModelError(f"{what} must be a number, got {v!r} (division by zero)", pos)
        value = check_number(value / d, pos, ModelError, what)
    return value


def _range(v, pos: SourcePos, name: str) -> tuple[Fraction, Fraction]:
    if not isinstance(v, list) or len(v) != 2:
        raise ModelError(f"signal {name} needs a range [lo, hi]", pos)
    lo, hi = (_fraction(x, pos, f"range of signal {name}") for x in v)
    if lo > hi:
        raise ModelError(f"range of signal {name} is empty: {lo} > {hi}", pos)
    return lo, hi


def load_mapping(path: str | Path) -> Mapping:
    """Read a mapping file (errors located as ``file:line:col``)."""
    file = str(path)
    doc = read_yaml(read_text(path, "mapping file", ModelError), file)
    loc = Located(file)
    if doc is None:
        return Mapping(file=file)
    if not isinstance(doc, CommentedMap):
        raise ModelError("a mapping file is a YAML mapping with signals:, rewards:, reward:", SourcePos(file))
    for k in doc:
        if k not in KEYS:
            raise ModelError(f"unknown key {k!r} in mapping file (expected one of: {', '.join(KEYS)})", loc.key(doc, k))
    signals = {}
    sig = doc.get("signals") or {}
    if not isinstance(sig, CommentedMap):
        raise ModelError("signals: must map UPPAAL variables to [lo, hi]", loc.value(doc, "signals"))
    for name, rng in sig.items():
        signals[str(name)] = _range(rng, loc.value(sig, name), str(name))
    rewards: dict[str, object] = {}
    rw = doc.get("rewards") or {}
    if not isinstance(rw, CommentedMap):
        raise ModelError("rewards: must map processes to an expression or {location: expression}",
                         loc.value(doc, "rewards"))
    for proc, spec in rw.items():
        if isinstance(spec, CommentedMap):
            rewards[str(proc)] = {str(l): str(e) for l, e in spec.items()}
        elif isinstance(spec, (str, int, float)) and not isinstance(spec, bool):
            rewards[str(proc)] = str(spec)
        else:
            raise ModelError(f"reward of {proc} must be an expression", loc.value(rw, proc))
    reward = doc.get("reward")
    dt = _fraction(doc["dt"], loc.value(doc, "dt"), "dt") if "dt" in doc else None
    if dt is not None and dt <= 0:
        raise ModelError("dt must be positive", loc.value(doc, "dt"))
    env = doc.get("environment")
    return Mapping(signals, rewards, None if reward is None else str(reward), None if env is None else str(env),
                   dt, file)


def parse_signal_option(text: str) -> tuple[str, tuple[Fraction, Fraction]]:
    """``NAME=LO:HI`` (a ``--signal`` option)."""
    pos = SourcePos("--signal")
    name, sep, rng = text.partition("=")
    lo, sep2, hi = rng.partition(":")
    if not sep or not sep2 or not name.strip().isidentifier():
        raise ModelError(f"--signal takes NAME=LO:HI, got {text!r}", pos)
    return name.strip(), _range([lo.strip(), hi.strip()], pos, name.strip())
