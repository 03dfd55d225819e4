"""The wide-state DOP853 sums (analytic.dop853_wide) against the generated ones, to the bit."""

from __future__ import annotations

import numpy as np
import pytest

from analytic._dop853_steps import dense_coefficients, error_norm, stage_sum
from analytic.dop853_wide import (
    dense_coefficients_wide,
    error_norm_wide,
    stage_sum_wide,
)

RNG = np.random.default_rng(11)


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and np.array_equal(np.asarray(a).view(np.int64), np.asarray(b).view(np.int64))


@pytest.mark.parametrize("n2", [1, 6, 42, 120])
def test_stage_sums_are_the_generated_ones_to_the_bit(n2: int) -> None:
    K = RNG.normal(size=(16, n2)) * 10.0 ** RNG.integers(-8, 3, size=(16, n2))
    y = RNG.normal(size=n2)
    mine, theirs = np.empty(n2), np.empty(n2)
    for s in range(16):
        stage_sum_wide(K, s, y, 0.0137, mine, n2)
        stage_sum(K, s, y, 0.0137, theirs, n2)
        assert _same_bits(mine, theirs), s


@pytest.mark.parametrize("n2", [1, 6, 42, 120])
def test_dense_coefficients_are_the_generated_ones_to_the_bit(n2: int) -> None:
    K = RNG.normal(size=(16, n2))
    y_old, y = RNG.normal(size=n2), RNG.normal(size=n2)
    mine, theirs = np.full((7, n2), np.nan), np.full((7, n2), np.nan)
    dense_coefficients_wide(0.021, y_old, y, K, mine, n2)
    dense_coefficients(0.021, y_old, y, K, theirs, n2)
    assert _same_bits(mine, theirs)


@pytest.mark.parametrize(("i0", "i1"), [(0, 6), (6, 42), (0, 120)])
def test_error_measure_is_the_generated_one_to_the_bit(i0: int, i1: int) -> None:
    K = RNG.normal(size=(16, 120)) * 1e-6
    y, ynew = RNG.normal(size=120), RNG.normal(size=120)
    args = (K, y, ynew, 0.01, 1e-9, 1e-12, i0, i1)
    assert error_norm_wide(*args) == error_norm(*args)
    ynew[i1 - 1] = np.inf  # a non-finite new state: rejected by both
    assert error_norm_wide(*args) == error_norm(*args) == (np.inf, False)
    assert error_norm_wide(np.zeros((16, 120)), y, y, 0.01, 1e-9, 1e-12, i0, i1) == (0.0, True)
