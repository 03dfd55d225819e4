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
being carried (Gram-Schmidt replaces them by directions orthogonal to the live ones) but
their growth is not summed.
"""

from __future__ import annotations

import math

import numpy as np


class QRAccumulator:
    """Sums of log |R_kk| over re-orthonormalisations, with lost (-inf) columns."""

    def __init__(self, d: int):
        self.d = int(d)
        self.sums = np.zeros(self.d)
        self.lost = np.zeros(self.d, dtype=bool)
        #: largest relative |R_kk| among the columns marked lost (how exact the collapse was)
        self.worst_collapse = 0.0

    def reorthonormalise(self, Phi: np.ndarray) -> np.ndarray:
        """Phi <- Q in place; add log |R_kk| to the sums of the live columns; return diag R."""
        Q, R = np.linalg.qr(Phi)
        diag = np.diag(R).copy()
        Phi[:] = Q * np.where(diag < 0, -1.0, 1.0)
        with np.errstate(divide="ignore"):
            logs = np.log(np.abs(diag))
        self.sums[~self.lost] += logs[~self.lost]
        return diag

    def collapse(self, Phi: np.ndarray, rank_loss: int) -> np.ndarray:
        """Re-orthonormalise after a map of rank d - rank_loss and mark the collapsed columns."""
        norms = np.linalg.norm(Phi, axis=0)
        Q, R = np.linalg.qr(Phi)
        diag = np.diag(R).copy()
        ratio = np.abs(diag) / np.where(norms > 0, norms, 1.0)
        order = np.argsort(ratio)
        gone = order[:rank_loss]
        self.worst_collapse = max(self.worst_collapse, float(ratio[gone].max()) if gone.size else 0.0)
        self.lost[gone] = True
        Phi[:] = Q * np.where(diag < 0, -1.0, 1.0)
        with np.errstate(divide="ignore"):
            logs = np.log(np.abs(diag))
        self.sums[~self.lost] += logs[~self.lost]
        return diag

    def exponents(self, elapsed_s: float) -> np.ndarray:
        """Per-column exponents [1/s]: sums / elapsed, -inf for lost columns."""
        lam = self.sums / elapsed_s
        lam[self.lost] = -math.inf
        return lam


def rank_loss(S: np.ndarray, rtol: float = 1e-9) -> int:
    """Number of singular values of S below rtol * the largest (0 for a regular map)."""
    sv = np.linalg.svd(S, compute_uv=False)
    return int(np.sum(sv <= rtol * sv[0]))
