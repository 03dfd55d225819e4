"""The generated DOP853 arithmetic (analytic/_dop853_steps.py) against scipy's tableau."""

from __future__ import annotations

import numpy as np
import pytest

from analytic._dop853_steps import dense_coefficients, dense_sample, error_norm, stage_sum
from analytic.codegen_dop853 import MODULE_PATH, TABLEAU_NAMES, TABLEAU_PATH, module_source, tableau_source
from analytic.dop853 import A, D, E3, E5, N_STAGES, eval_dense_row, state_size, state_token

RNG = np.random.default_rng(7)


def test_generated_module_is_up_to_date() -> None:
    assert MODULE_PATH.read_text() == module_source(), "run: python -m analytic.codegen"
    assert TABLEAU_PATH.read_text() == tableau_source(), "run: python -m analytic.codegen"


@pytest.mark.parametrize("name", TABLEAU_NAMES)
def test_the_written_tableau_is_scipys_to_the_bit(name: str) -> None:
    """analytic.dop853's constants (read from the generated literals, not from scipy) are
    scipy's DOP853 coefficients, every float's bits and the array's shape."""
    from scipy.integrate._ivp import dop853_coefficients as dop

    import analytic.dop853 as ours

    theirs = np.asarray(getattr(dop, name), dtype=float)
    mine = getattr(ours, name)
    assert mine.shape == theirs.shape
    assert np.array_equal(mine.view(np.int64), theirs.view(np.int64))
    assert ours.N_STAGES == dop.N_STAGES


@pytest.mark.parametrize("n2", [1, 6, 7])
def test_every_stage_coefficient_is_scipys_to_the_bit(n2: int) -> None:
    """K = the unit row j, y = 0, h = 1: stage s's argument is A[s, j] itself (every other
    term is an exact zero), for the zeros too; with the size as an int and as a token."""
    y = np.zeros(n2)
    out = np.empty(n2)
    for s in range(1, 16):
        for j in range(16):
            K = np.zeros((16, n2))
            K[j] = 1.0
            for size in (n2, state_token(n2)):
                stage_sum(K, s, y, 1.0, out, size)
                assert np.all(out == A[s, j]), (s, j)
    K = RNG.normal(size=(16, n2))
    stage_sum(K, 0, y + 2.5, 0.3, out, n2)  # stage 0 is y itself
    assert np.all(out == 2.5)


def test_every_dense_coefficient_is_scipys_to_the_bit() -> None:
    n2 = 3
    F = np.empty((7, n2))
    z = np.zeros(n2)
    for j in range(16):
        K = np.zeros((16, n2))
        K[j] = 1.0
        dense_coefficients(1.0, z, z, K, F, state_token(n2))
        assert np.all(F[3:, 0] == D[:, j]), j


def test_error_coefficients_are_scipys() -> None:
    """With K = the unit row j the measure is E5_j^2 / sqrt(E5_j^2 + 0.01 E3_j^2) (atol 1)."""
    z = np.zeros(1)
    for j in range(N_STAGES + 1):
        K = np.zeros((16, 1))
        K[j] = 1.0
        err, finite = error_norm(K, z, z, 1.0, 0.0, 1.0, 0, 1)
        e5, e3 = E5[j] ** 2, E3[j] ** 2
        want = 0.0 if e5 == 0.0 and e3 == 0.0 else e5 / np.sqrt(e5 + 0.01 * e3)
        assert finite and err == pytest.approx(want, rel=1e-15, abs=0.0), j


def test_sums_equal_the_tableau_products_on_random_stages() -> None:
    """Random stages: the generated sums are the matrix products of scipy's arrays to
    rounding (fused multiply-adds change the last bits only), over a sub-range for the error."""
    n2, h = 9, 0.0137
    K = RNG.normal(size=(16, n2))
    y = RNG.normal(size=n2)
    out = np.empty(n2)
    for s in range(1, 16):
        stage_sum(K, s, y, h, out, state_token(n2))
        np.testing.assert_allclose(out, y + h * (A[s, :s] @ K[:s]), rtol=1e-14, atol=1e-15)
    ynew = y + h * (A[N_STAGES, :N_STAGES] @ K[:N_STAGES])
    rtol, atol = 1e-6, 1e-8
    for i0, i1 in ((0, n2), (3, n2), (0, 4)):
        sc = atol + np.maximum(np.abs(y), np.abs(ynew))[i0:i1] * rtol
        e5 = ((E5 @ K[:N_STAGES + 1])[i0:i1] / sc) ** 2
        e3 = ((E3 @ K[:N_STAGES + 1])[i0:i1] / sc) ** 2
        want = h * e5.sum() / np.sqrt((e5.sum() + 0.01 * e3.sum()) * (i1 - i0))
        err, finite = error_norm(K, y, ynew, h, rtol, atol, i0, i1)
        assert finite and err == pytest.approx(want, rel=1e-13)
    bad = ynew.copy()
    bad[2] = np.nan
    assert error_norm(K, y, bad, h, rtol, atol, 0, n2) == (np.inf, False)


@pytest.mark.parametrize("n2", [6, 7])
def test_dense_sample_is_the_dense_output_of_the_coefficients(n2: int) -> None:
    """A sample straight from the stages equals the dense output through its coefficients F
    to round-off (a few 1e-16 of the stages' scale), at the step's ends exactly y_old and y up
    to that, for a state token and an int size."""
    rng = np.random.default_rng(4)
    for _ in range(20):
        K = rng.normal(size=(16, n2))
        y_old = rng.normal(size=n2)
        y = y_old + 0.01 * rng.normal(size=n2)
        h = float(rng.uniform(1e-4, 0.1))
        F = np.zeros((7, n2))
        dense_coefficients(h, y_old, y, K, F, state_token(n2))
        for x in (0.0, 0.13, 0.5, 0.87, 1.0):
            via_f = np.zeros((1, n2))
            direct = np.zeros((1, n2))
            eval_dense_row(F, y_old, x, via_f, 0, n2)
            dense_sample(K, y_old, y, h, x, direct, 0, state_token(n2) if x < 0.5 else n2)
            assert np.abs(direct - via_f).max() <= 1e-14 * max(1.0, h * np.abs(K).max() * 500.0)
        assert np.abs(direct[0] - y).max() <= 1e-13 * max(1.0, h * np.abs(K).max() * 500.0)


def test_state_size_of_an_int_and_of_a_token() -> None:
    assert state_size(5) == 5 and state_size(state_token(5)) == 5 and state_token(3) == (0, 0, 0)
