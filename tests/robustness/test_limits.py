"""core.limits: one place for every limit, its helpers, and the README's table of them."""
from __future__ import annotations

import math
from pathlib import Path

import pytest

from core import limits as L

README = Path(__file__).resolve().parents[2] / "README.md"


def test_the_readme_lists_every_limit():
    assert L.limits_table() in README.read_text(), "README's table of limits differs from core.limits.limits_table()"
    assert len({x.name for x in L.LIMITS}) == len(L.LIMITS)
    for x in L.LIMITS:
        assert getattr(L, x.name) == x.value


@pytest.mark.parametrize("declared", [11, 1e30, math.nan, math.inf])
def test_check_declared_refuses_above_the_limit_and_nan(declared):
    with pytest.raises(ValueError, match=r"the count is .*; the limit is 10"):
        L.check_declared(declared, 10, "the count", ValueError)


def test_check_declared_accepts_the_limit_and_refuses_a_non_number():
    L.check_declared(10, 10, "the count", ValueError)
    with pytest.raises(ValueError, match="is 'ten', not a number"):
        L.check_declared("ten", 10, "the count", ValueError)


def test_sizes_read_in_words():
    assert L.fmt_bytes(13 * 10 ** 9) == "12.1 GiB"
    assert L.fmt_bytes(5 << 20) == "5.0 MiB"
    assert L.fmt_bytes(10_000) == "10,000 bytes"


def test_check_values_bounds_every_number():
    L.check_values([[0.0, -L.MOTION_VALUE]], "x", ValueError)
    with pytest.raises(ValueError, match="x holds a value of 1e\\+308; the limit is 1e\\+09"):
        L.check_values([0.0, 1e308], "x", ValueError)
    with pytest.raises(ValueError, match="NaN or infinite"):
        L.check_values([math.inf], "x", ValueError)


def test_check_resampled_bounds_the_output_not_the_input():
    L.check_resampled(60.0, 30, 22, ValueError)
    with pytest.raises(ValueError, match="resampled to 1e\\+06 fps"):
        L.check_resampled(60.0, 1e6, 22, ValueError)
    with pytest.raises(ValueError, match="frame rate must be a positive number"):
        L.check_resampled(60.0, math.nan, 22, ValueError)
