"""DOP853's stage sums, error measure and dense-output coefficients for wide states.

The free integrator's sums (``analytic._dop853_steps``) have the tableau's non-zero
coefficients written in, one expression per component, compiled for a state size known at
compile time. The variational states of ``analytic.sensitivity`` have 2n (1 + m) components,
m the number of columns, which varies from one fit to the next: there the size is a run-time
int, and the generated functions would be compiled a second time for it (stage sum, error
measure and dense coefficients: ~2.5 s of identification's first run). These loop over the
same non-zero coefficients, read from arrays (the rows of A, E3, E5 and D kept as compressed
rows), one pass over the state per coefficient:

    Y_s = y + h sum_{j<s} A_sj K_j,   e5 = sum_j E5_j K_j,   F_3+r = h sum_j D_rj K_j

The terms are added in the same order as the generated expressions (j ascending, the first
term assigned, not added to zero), without fused multiply-adds: the results are the same to
the bit (``tests/analytic/test_dop853_wide.py``). Compiled without reference counting.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .dop853 import E3, E5, N_STAGES, A, D, error_measure


def _compressed_rows(M: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(row pointers, column indices, values) of the non-zero entries of M, row by row."""
    M = np.atleast_2d(M)
    ptr, col, val = [0], [], []
    for row in M:
        nz = np.flatnonzero(row)
        col += nz.tolist()
        val += row[nz].tolist()
        ptr.append(len(col))
    return np.array(ptr, dtype=np.int64), np.array(col, dtype=np.int64), np.array(val, dtype=float)


_A_PTR, _A_COL, _A_VAL = _compressed_rows(A)
_D_PTR, _D_COL, _D_VAL = _compressed_rows(D)
_E5_COL, _E5_VAL = _compressed_rows(E5)[1:]
_E3_COL, _E3_VAL = _compressed_rows(E3)[1:]

_JIT = {"cache": True, "error_model": "numpy", "no_cfunc_wrapper": True, "_nrt": False}


@nb.njit(**_JIT)
def _row_sum(K, ptr, col, val, r, out, n2):
    """out[:n2] = sum_q val_q K[col_q, :n2] over row r's entries (j ascending); False if none."""
    a = ptr[r]
    b = ptr[r + 1]
    if a == b:
        return False
    j = col[a]
    c = val[a]
    for i in range(n2):
        out[i] = c * K[j, i]
    for q in range(a + 1, b):
        j = col[q]
        c = val[q]
        for i in range(n2):
            out[i] += c * K[j, i]
    return True


@nb.njit(**_JIT)
def stage_sum_wide(K, s, y, h, out, n2):
    """out[i] = y[i] + h sum_{j<s} A[s, j] K[j, i], i < n2 (an int): ``_dop853_steps.stage_sum``
    for a run-time size. out must not be y or a row of K."""
    if not _row_sum(K, _A_PTR, _A_COL, _A_VAL, s, out, n2):
        for i in range(n2):
            out[i] = y[i]
        return
    for i in range(n2):
        out[i] = y[i] + h * out[i]


@nb.njit(**_JIT)
def error_norm_wide(K, y, ynew, h, rtol, atol, i0, i1):
    """``_dop853_steps.error_norm`` over the components i0 <= i < i1 (ints): (err, finite)."""
    e5n = 0.0
    e3n = 0.0
    finite = True
    for i in range(i0, i1):
        e5 = _E5_VAL[0] * K[_E5_COL[0], i]
        for q in range(1, _E5_COL.size):
            e5 += _E5_VAL[q] * K[_E5_COL[q], i]
        e3 = _E3_VAL[0] * K[_E3_COL[0], i]
        for q in range(1, _E3_COL.size):
            e3 += _E3_VAL[q] * K[_E3_COL[q], i]
        sc = atol + max(abs(y[i]), abs(ynew[i])) * rtol
        e5n += (e5 / sc) ** 2
        e3n += (e3 / sc) ** 2
        if not np.isfinite(ynew[i]):
            finite = False
    return error_measure(e5n, e3n, finite, h, i1 - i0)


@nb.njit(**_JIT)
def dense_coefficients_wide(h, y_old, y, K, F, n2):
    """``_dop853_steps.dense_coefficients`` for a run-time size n2: the 7 x n2 coefficients F."""
    for i in range(n2):
        dy = y[i] - y_old[i]
        F[0, i] = dy
        F[1, i] = h * K[0, i] - dy
        F[2, i] = 2.0 * dy - h * (K[N_STAGES, i] + K[0, i])
    for r in range(_D_PTR.size - 1):
        row = F[3 + r]
        _row_sum(K, _D_PTR, _D_COL, _D_VAL, r, row, n2)
        for i in range(n2):
            row[i] = h * row[i]
