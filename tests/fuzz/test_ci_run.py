"""The CI-sized fuzzing run (issue 11): a fixed corpus of generated models through the pipeline.

Model ``i`` is ``generate_model(CI_SEED * 1_000_000 + i, CI_CONFIG_SMALL)``, one test
each (so a failure names its model, and xdist spreads them). Every model goes
through ``movemo check`` (the loader), ``verify`` (library, with the sanity checks
on every fourth model) and the oracles of :mod:`movemo.fuzz.oracles`: no crash, no
unsound verdict (exact-semantics search), every trace replays from its JSON, the
scalar monitor (and on a third of the models the numpy one) equals the float64
reference bit for bit; the UPPAAL round trip and ``movemo replay`` run on a sample.
Each model runs in a forked child (a hang is a failure, not a stalled suite); the
child is forked from a process that has imported everything a case needs
(:func:`movemo.fuzz.harness.preload`), so a case pays for its own work only.
The corpus is fixed (seeded), so the run is deterministic apart from timeouts,
which only turn verdicts into ``unknown``. A model that shows an open finding of
/tmp/movemo-findings.md is listed in ``OPEN`` with the finding's id and marked
xfail(strict=True): it fails the suite once the bug is fixed, so that the entry
is removed.

To reproduce one model: ``python -c "from movemo.fuzz.campaign import *;
from movemo.fuzz.generator import generate_model;
print(generate_model(CI_SEED * 1_000_000 + I, CI_CONFIG_SMALL).yaml())"``.
"""

from __future__ import annotations

from dataclasses import replace

import pytest

from movemo.fuzz.campaign import CI_CONFIG_SMALL, CI_MODELS, CI_SEED, ci_case_options
from movemo.fuzz.generator import generate_model
from movemo.fuzz.harness import run_case_isolated

#: model index -> the open finding it shows (ids of /tmp/movemo-findings.md)
OPEN: dict[int, str] = {}


def _params() -> list:
    return [pytest.param(i, marks=[pytest.mark.xfail(strict=True, reason=OPEN[i])] if i in OPEN else [],
                         id=f"model{i}") for i in range(CI_MODELS)]


def _report(o) -> str:
    lines = [f"model {o.seed}: {o.status} {o.stage}"]
    lines += [f"  {p.kind} [{p.area}] {p.signature}: {p.detail[-1500:]}" for p in o.problems()]
    return "\n".join(lines)


@pytest.mark.parametrize("i", _params())
def test_generated_model(i):
    spec = generate_model(CI_SEED * 1_000_000 + i, CI_CONFIG_SMALL)
    # in a forked child with a hard limit: a hang fails this test instead of stalling the suite
    outcome = run_case_isolated(spec, replace(ci_case_options(i), case_timeout=120.0), tag=f"ci-{i}")
    assert outcome.status in ("ok", "rejected"), _report(outcome) + "\n" + spec.yaml() + spec.properties()
    assert not outcome.problems(), _report(outcome) + "\n" + spec.yaml() + spec.properties()


def test_ci_corpus_is_mostly_accepted():
    """The rejection rate by `movemo check` on the CI corpus stays below 10 %."""
    from movemo.errors import MovemoError
    from movemo.lang.loader import loads_model

    rejected = 0
    for i in range(CI_MODELS):
        try:
            loads_model(generate_model(CI_SEED * 1_000_000 + i, CI_CONFIG_SMALL).yaml(), f"m{i}.yaml")
        except MovemoError:
            rejected += 1
    assert rejected / CI_MODELS < 0.10, rejected
