"""Parameter uncertainty from the residual Jacobian at the optimum.

With r (m residuals), J = dr/dz (scaled unknowns z = theta / scale) and p unknowns:

    s^2 = r^T r / (m - p),   Cov(z) = s^2 (J^T J)^+,   SE(theta_i) = scale_i sqrt(Cov_ii),
    Corr_ij = Cov_ij / sqrt(Cov_ii Cov_jj).

(J^T J)^+ is the SVD pseudo-inverse; right singular vectors whose singular value is below
``rcond`` x the largest are directions the data do not determine: they are named by
their largest components (and their variance is not counted). Residuals of a fitted
trajectory are correlated in time, so these standard errors are optimistic by roughly
sqrt(correlation length in samples); the report says so.

Multiple shooting has thousands of unknowns, each segment's state touching only its own
rows: J = [J_m | blockdiag(A_k)]. ``block_uncertainty`` then works per block (Schur
complement): with P_k the projector onto the complement of range(A_k),

    Cov(theta) = s^2 (sum_k J_mk^T P_k J_mk)^+,
    Cov(s_k)   = s^2 (A_k^T A_k)^+ + C_k Cov(theta) C_k^T,   C_k = A_k^+ J_mk,

the same numbers as the dense formula at the cost of one small SVD per segment; the
correlation matrix is then that of the model parameters only.
"""

from __future__ import annotations

import numpy as np


def parameter_uncertainty(J: np.ndarray, r: np.ndarray, names: list[str], scale: np.ndarray,
                          rcond: float = 1e-7) -> dict:
    m, p = J.shape
    U, sv, Vt = np.linalg.svd(J, full_matrices=False)
    s2 = float(r @ r) / max(m - p, 1)
    keep = sv > rcond * sv[0]
    inv = np.where(keep, 1.0 / np.where(keep, sv, 1.0) ** 2, 0.0)
    cov = (Vt.T * inv) @ Vt * s2
    se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    d = np.where(se > 0, se, 1.0)
    corr = cov / np.outer(d, d)
    undetermined = _undetermined(sv, Vt, keep, names)
    return {
        "standard_error": dict(zip(names, (se * scale).tolist())),
        "correlation": corr.tolist(),
        "names": names,
        "condition_number": float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf"),
        "undetermined_directions": undetermined,
        "residual_variance_rad2": s2,
    }


def _undetermined(sv: np.ndarray, Vt: np.ndarray, keep: np.ndarray, names: list[str]) -> list[dict]:
    """Right singular vectors below rcond, each named by its largest components."""
    out = []
    for k in np.nonzero(~keep)[0]:
        v = Vt[k]
        order = np.argsort(-np.abs(v))[:4]
        terms = [f"{v[i]:+.2f} {names[i]}" for i in order if abs(v[i]) > 0.1]
        out.append({"singular_value_ratio": float(sv[k] / sv[0]), "direction": " ".join(terms)})
    return out


def strongest_correlations(unc: dict, model_names: list[str], threshold: float = 0.95) -> list[dict]:
    """Pairs of model parameters with |correlation| above the threshold."""
    names = unc["names"]
    C = np.array(unc["correlation"])
    out = []
    idx = [names.index(n) for n in model_names if n in names]
    for a in range(len(idx)):
        for b in range(a + 1, len(idx)):
            c = C[idx[a], idx[b]]
            if abs(c) >= threshold:
                out.append({"a": names[idx[a]], "b": names[idx[b]], "correlation": float(c)})
    return sorted(out, key=lambda d: -abs(d["correlation"]))


def block_uncertainty(J, r: np.ndarray, names: list[str], scale: np.ndarray, n_model: int,
                      row_offsets: np.ndarray, n_block: int, rcond: float = 1e-7) -> dict:
    """``parameter_uncertainty`` for J = [J_m | blockdiag(A_k)] (a scipy sparse or dense
    array): n_model model columns, then one block of n_block columns per run k on the rows
    row_offsets[k]:row_offsets[k+1]. Same keys; "names"/"correlation" cover the model only."""
    m, p = J.shape
    J = J.tocsr() if hasattr(J, "tocsr") else np.asarray(J)
    Jm = np.asarray(J[:, :n_model].toarray() if hasattr(J, "toarray") else J[:, :n_model], float)
    Jp = Jm.copy()
    pinv_blocks = []
    for k in range(len(row_offsets) - 1):
        a, b = int(row_offsets[k]), int(row_offsets[k + 1])
        c = n_model + k * n_block
        A = J[a:b, c:c + n_block]
        A = np.asarray(A.toarray() if hasattr(A, "toarray") else A, float)
        U, sv, Vt = np.linalg.svd(A, full_matrices=False)
        keep = sv > rcond * (sv[0] if sv.size and sv[0] > 0 else 1.0)
        U, sv, Vt = U[:, keep], sv[keep], Vt[keep]
        Jp[a:b] -= U @ (U.T @ Jp[a:b])
        pinv_blocks.append((Vt.T / sv) @ U.T)  # A_k^+
    s2 = float(r @ r) / max(m - p, 1)
    U, sv, Vt = np.linalg.svd(Jp, full_matrices=False)
    keep = sv > rcond * sv[0]
    inv = np.where(keep, 1.0 / np.where(keep, sv, 1.0) ** 2, 0.0)
    cov_m = (Vt.T * inv) @ Vt * s2
    se = list(np.sqrt(np.clip(np.diag(cov_m), 0.0, None)))
    for k, Ap in enumerate(pinv_blocks):
        a, b = int(row_offsets[k]), int(row_offsets[k + 1])
        C = Ap @ Jm[a:b]
        cov_k = s2 * (Ap @ Ap.T) + C @ cov_m @ C.T
        se += list(np.sqrt(np.clip(np.diag(cov_k), 0.0, None)))
    se = np.array(se)
    d = np.where(se[:n_model] > 0, se[:n_model], 1.0)
    undetermined = _undetermined(sv, Vt, keep, names)
    return {
        "standard_error": dict(zip(names, (se * scale).tolist())),
        "correlation": (cov_m / np.outer(d, d)).tolist(),
        "names": names[:n_model],
        "condition_number": float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf"),
        "undetermined_directions": undetermined,
        "residual_variance_rad2": s2,
    }
