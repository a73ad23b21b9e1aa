"""``sanity._round_up`` of margins beyond float64's range (fuzz seed 13000078: a margin
of about 1e-400 became 0.0 in float64 and ``log10`` raised, an InternalError)."""

from __future__ import annotations

from fractions import Fraction

from hypothesis import given, settings
from hypothesis import strategies as st

from movemo.verify.sanity import _round_up


def test_tiny_and_huge_margins_round_up_to_two_digits():
    assert _round_up(Fraction(123, 10 ** 402)) == Fraction(13, 10 ** 401)
    assert _round_up(Fraction(10 ** 400 + 1)) == Fraction(11 * 10 ** 399)
    assert _round_up(Fraction(0)) == 0 and _round_up(Fraction(-1)) == 0


@settings(max_examples=200, deadline=None)
@given(n=st.integers(min_value=1, max_value=10 ** 30), e=st.integers(min_value=-500, max_value=500))
def test_round_up_is_at_least_x_and_within_ten_percent(n, e):
    x = Fraction(n) * Fraction(10) ** e
    y = _round_up(x)
    assert x <= y <= x * Fraction(11, 10)
