"""Benettin's re-orthonormalisation: log |R_kk| of successive QR factorisations.

A perturbation basis Phi (d x d) is carried along the tangent flow; at re-orthonormalisation
instants Phi = Q R, Phi <- Q (signs fixed so diag R > 0) and log |R_kk| is added to the k-th
sum. lambda_k = sum_k / elapsed time.

Collapsed directions. A singular saltation matrix (a plastic impact, e = 0, or the onset of
permanent contact) maps the basis onto a subspace of lower dimension: the tangent map has
lost rank r for good, and r exponents are -inf. ``collapse(Phi, r)`` re-orthonormalises
right after such a map and marks the r columns with the smallest |R_kk| / |Phi_k| (the ones
whose images fell into the span of the earlier columns; ~1e-16 for an exact collapse) as
lost; later collapses of already lost columns do not add to the count. Lost columns keep
being carried but are moved behind the live ones in every later QR (Gram-Schmidt order),
so they never enter the orthogonalisation of a live column, and their growth is not
summed. (A lost column ahead of live ones would project the live growth onto its own,
non-invariant direction: at rest on an obstacle the first collapse hits a position column
in the middle of the basis.)
"""

from __future__ import annotations

import math

import numpy as np


class QRAccumulator:
    """Sums of log |R_kk| over re-orthonormalisations, with lost (-inf) columns."""

    def __init__(self, d: int, keep_last: int = 0):
        self.d = int(d)
        #: trailing columns kept last in every QR (the forcing-phase column: orthogonalised
        #: against the whole state space, live and lost, its R_kk stays exactly 1)
        self.keep_last = int(keep_last)
        self.sums = np.zeros(self.d)
        self.lost = np.zeros(self.d, dtype=bool)
        #: largest relative |R_kk| among the columns marked lost (how exact the collapse was)
        self.worst_collapse = 0.0

    def _qr(self, Phi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """QR with the live columns first (in their order), the lost ones after them, so that
        a lost column never takes part in orthogonalising a live one, and the keep_last
        columns at the very end. Phi <- Q in place;
        returns (order, diag R in that order, column norms before)."""
        head = np.arange(self.d - self.keep_last)
        tail = np.arange(self.d - self.keep_last, self.d)
        order = np.concatenate([head[~self.lost[head]], head[self.lost[head]], tail])
        A = Phi[:, order]
        norms = np.linalg.norm(A, axis=0)
        Q, R = np.linalg.qr(A)
        diag = np.diag(R).copy()
        Phi[:, order] = Q * np.where(diag < 0, -1.0, 1.0)
        return order, diag, norms

    def _add(self, order: np.ndarray, diag: np.ndarray) -> None:
        with np.errstate(divide="ignore"):
            logs = np.log(np.abs(diag))
        live = ~self.lost[order]
        self.sums[order[live]] += logs[live]

    def reorthonormalise(self, Phi: np.ndarray) -> np.ndarray:
        """Phi <- Q in place; add log |R_kk| to the sums of the live columns; return diag R
        (in column order)."""
        order, diag, _ = self._qr(Phi)
        self._add(order, diag)
        out = np.empty(self.d)
        out[order] = diag
        return out

    def collapse(self, Phi: np.ndarray, rank_loss: int) -> np.ndarray:
        """Re-orthonormalise after a map of rank d - rank_loss and mark the collapsed columns:
        the rank_loss smallest |R_kk| / |Phi_k| (already lost columns usually collapse again
        and then add nothing)."""
        order, diag, norms = self._qr(Phi)
        ratio = np.abs(diag) / np.where(norms > 0, norms, 1.0)
        gone = np.argsort(ratio, kind="stable")[:rank_loss]
        if gone.size:
            self.worst_collapse = max(self.worst_collapse, float(ratio[gone].max()))
        self.lost[order[gone]] = True
        self._add(order, diag)
        out = np.empty(self.d)
        out[order] = diag
        return out

    def exponents(self, elapsed_s: float) -> np.ndarray:
        """Per-column exponents [1/s]: sums / elapsed, -inf for lost columns."""
        lam = self.sums / elapsed_s
        lam[self.lost] = -math.inf
        return lam


def rank_loss(S: np.ndarray, rtol: float = 1e-9) -> int:
    """Number of singular values of S below rtol * the largest (0 for a regular map)."""
    sv = np.linalg.svd(S, compute_uv=False)
    return int(np.sum(sv <= rtol * sv[0]))


def basis_with_first(v0: np.ndarray, d: int | None = None, seed: int = 1) -> np.ndarray:
    """An orthonormal d x d basis whose first column is v0 / |v0| (the perturbation a
    finite-difference check follows), the others completed from a seeded random draw; for
    d > len(v0) the extra coordinates (the forcing phase) keep their identity block."""
    v0 = np.asarray(v0, float)
    m = v0.size
    d = m if d is None else int(d)
    Q = np.linalg.qr(np.column_stack([v0, np.random.default_rng(seed).standard_normal((m, m - 1))]))[0]
    Q[:, 0] *= np.sign(Q[:, 0] @ v0)
    B = np.eye(d)
    B[:m, :m] = Q
    return B

