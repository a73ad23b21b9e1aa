"""The C kernel's known-steps check and an ``assume`` undefined on some rows
(movemo.monitor.runtime.check_known_steps).

Fuzz seed 17000250 (shrunk): ``assume: max(f0) > 0`` with ``f0 = s0 ** -2 * (s0 + 1e-9)``
and ``s0`` in ``[0, 0]`` divides by zero on every row. The scalar path raises in its
check (SPEC 6: a model error), the numpy path and the kernel evaluate the assumption with
IEEE values; the check took that for a kernel that misses an error, refused the kernel
and ran the numpy path instead of the C path asked for. Rows on which the scalar check
itself is undefined are skipped now (no state changed on either path); every other row
is still compared bit for bit.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from movemo import loads_model
from movemo.monitor import compile_model
from movemo.monitor.ccode import find_compiler

pytestmark = pytest.mark.skipif(find_compiler() is None, reason="no C compiler")

EVERY_ROW = """\
movemo: 1
name: undefined_assume
signals:
  s0: [0, 0]
assume:
  - "(max(f0) > 0)"
functions:
  "f0": "(((s0) ** (-2)) * (s0 + 1e-9))"
automata:
  A0:
    initial: l2
    locations:
      l2: {}
"""

SOME_ROWS = """\
movemo: 1
name: undefined_at_zero
signals:
  x: [0, 1]
assume:
  - "1 / x < 5"
automata:
  A:
    initial: a
    locations: {a: {reward: "x * 3"}}
"""


def _c(text: str):
    model = loads_model(text, "m.yaml")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a refused kernel warns: that fails here
        return model, compile_model(model, n_envs=5, path="c", policy="warn", stats=False)


def test_an_assumption_undefined_on_every_row_keeps_the_c_path():
    _, mon = _c(EVERY_ROW)
    assert mon.path == "c"


def test_an_assumption_undefined_on_some_rows_keeps_the_c_path_and_its_rewards():
    model, mon = _c(SOME_ROWS)
    assert mon.path == "c"
    ref = compile_model(model, n_envs=5, path="scalar", policy="warn", stats=False)
    rows = np.array([[0.5], [0.25], [1.0], [0.3], [0.9]])
    assert np.array_equal(mon.step(rows), ref.step(rows))
