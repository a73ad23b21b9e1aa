"""Houdini's answer kept on disk between runs, and used only after it is proved again.

Deriving the lemmas (:func:`movemo.verify.invariants.houdini`) is a fixed cost of every
``movemo verify`` run, the largest one on big models (11 s at 96 automata), and the
usual loop (edit the property file, verify again) repeats it on the same model. So the
kept candidates are stored under a key of everything their computation depends on:
the model (its checked tree, ``repr`` of the frozen dataclasses, deterministic across
processes), the candidate texts, the semantics, Houdini's seed, and the source of the
modules that encode a step.

A cache entry is never trusted: before use, the kept set is checked to hold in the
initial state and to be preserved by one step when all of it holds before (one solver
call per independent part of the model, the last round of Houdini). That is the
definition of a jointly inductive set, so
a stale, corrupt or planted entry can only fail the check (Houdini then runs as
without a cache) or be a valid set of invariants (sound lemmas). Houdini's answer is
the largest jointly inductive subset, unique for given candidates and encoding, so a
hit under the same key is the set Houdini would compute: the verdicts stay the same.
Empty answers (Houdini timed out, or nothing is inductive) are not stored.

``MOVEMO_LEMMA_CACHE=0`` turns the cache off; ``MOVEMO_LEMMA_CACHE=<dir>`` puts it there.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import tempfile
from pathlib import Path

import z3

from movemo.lang.model import Model

__all__ = ["load", "store", "inductive", "cache_file"]

VERSION = 1
MAX_ENTRIES = 256  # the oldest entries beyond this are removed when one is stored (fuzzing makes many models)
_CODE = ("movemo/verify/invariants.py", "movemo/verify/encode.py", "movemo/step.py", "movemo/verify/cone.py",
         "movemo/lang/expr.py", "movemo/verify/transcend.py")


def _directory() -> Path | None:
    setting = os.environ.get("MOVEMO_LEMMA_CACHE", "")
    if setting == "0":
        return None
    if setting:
        d = Path(setting)
    else:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        d = Path(base) / "movemo" / "lemmas"
    try:
        d.mkdir(mode=0o700, parents=True, exist_ok=True)
    except OSError:
        return None
    return d if os.access(d, os.W_OK | os.X_OK) else None


def _code_digest() -> bytes:
    root = Path(__file__).resolve().parents[2]
    h = hashlib.sha256()
    for rel in _CODE:
        try:
            h.update((root / rel).read_bytes())
        except OSError:
            h.update(rel.encode())
    return h.digest()


def _key(model: Model, texts: list[str], float64: bool, seed: int) -> str:
    import movemo

    h = hashlib.sha256()
    h.update(f"{VERSION} {movemo.__version__} {'float64' if float64 else 'reals'} {seed}\n".encode())
    h.update(_code_digest())
    h.update(repr(model).encode())
    h.update("\n".join(texts).encode())
    return h.hexdigest()


def cache_file(model: Model, texts: list[str], float64: bool = False, seed: int = 0) -> Path | None:
    """Where the entry of this model, these candidate texts, this semantics and Houdini's
    seed (its simulation filter draws with it) lives (None: no cache)."""
    d = _directory()
    return None if d is None else d / f"{_key(model, texts, float64, seed)}.json"


def load(model: Model, cands, float64: bool = False, seed: int = 0) -> tuple[int, ...] | None:
    """The kept indices stored for ``model`` and ``cands``, not yet checked (None: no entry)."""
    texts = [c.text for c in cands]
    path = cache_file(model, texts, float64, seed)
    if path is None:
        return None
    try:
        doc = json.loads(path.read_text())
        kept = doc["kept"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    index = {t: i for i, t in enumerate(texts)}
    if not isinstance(kept, list) or not kept or not all(isinstance(t, str) and t in index for t in kept):
        return None
    return tuple(sorted(index[t] for t in kept))


def store(model: Model, cands, keep, float64: bool = False, seed: int = 0) -> None:
    """Keep Houdini's answer (best effort: a cache that cannot be written is no error)."""
    if not keep:
        return
    texts = [c.text for c in cands]
    path = cache_file(model, texts, float64, seed)
    if path is None:
        return
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
        with os.fdopen(fd, "w") as f:
            json.dump({"kept": [texts[i] for i in keep]}, f)
        os.replace(tmp, path)
    except OSError:
        return
    _prune(path.parent)


def _prune(d: Path) -> None:
    """Keep the :data:`MAX_ENTRIES` newest entries (best effort: another run may prune too)."""
    try:
        entries = sorted(d.glob("*.json"), key=lambda p: p.stat().st_mtime)
    except OSError:
        return
    for old in entries[:max(0, len(entries) - MAX_ENTRIES)]:
        with contextlib.suppress(OSError):
            old.unlink()


def inductive(model: Model, cands, keep, timeout: float, seed: int = 0, float64: bool = False) -> bool:
    """Whether the candidates ``keep`` hold initially and are preserved by every step when
    all of them hold before it (Houdini's last round, one solver call per independent
    part of the model, :func:`movemo.verify.invariants.lemma_groups`: a part's step is
    the model's sliced, so a set inductive in each part is inductive in the model), in
    the reals or in the float64 encoding."""
    from movemo.verify.encode import Encoder
    from movemo.verify.invariants import lemma_groups

    kept = set(keep)
    if any(cands[i].kind == "grid" for i in kept if 0 <= i < len(cands)):
        # Houdini never keeps a grid candidate (its integrality is proved apart, by
        # invariants.grid_lemmas): an entry with one is wrong, and a solver with it can
        # spend the whole timeout (10 s on torcs) before saying so
        return False
    extra = {"float64": True} if float64 else {}
    for n, (cone, members) in enumerate(lemma_groups(model, list(cands))):
        part = [cands[i] for i in members if i in kept]
        if part and not _inductive_part(Encoder(model, cone, tag="houdini" if n == 0 else f"houdini{n}", **extra),
                                        part, timeout, seed):
            return False
    return True


def _inductive_part(enc, kept, timeout: float, seed: int) -> bool:
    """The check on one part's encoder (the candidates of ``kept`` read only its state)."""
    from movemo.verify.invariants import candidate_terms

    init = enc.initial_state()
    if not all(z3.is_true(z3.simplify(c.term(enc, init))) for c in kept):
        return False
    s0 = enc.arbitrary_state("h")
    st = enc.step(s0, 1, rewards=False)
    solver = z3.Solver()
    solver.set("timeout", max(1, int(timeout * 1000)))
    solver.set("random_seed", seed)
    solver.add(enc.well_formed(s0))
    solver.add(st.constraints)
    solver.add(st.environment)
    solver.add(candidate_terms(enc, kept, s0))
    solver.add(z3.Or(*[z3.Not(t) for t in candidate_terms(enc, kept, st.post)]))
    return solver.check() == z3.unsat
