"""Parameter uncertainty from the residual Jacobian at the optimum.

With r (m residuals), J = dr/dz (scaled unknowns z = theta / scale) and p unknowns:

    s^2 = r^T r / (m - p),   Cov(z) = s^2 (J^T J)^+,   SE(theta_i) = scale_i sqrt(Cov_ii),
    Corr_ij = Cov_ij / sqrt(Cov_ii Cov_jj).

(J^T J)^+ is the SVD pseudo-inverse; right singular vectors whose singular value is below
``rcond`` x the largest are directions the data do not determine: they are named by
their largest components (and their variance is not counted). Residuals of a fitted
trajectory are correlated in time, so these standard errors are optimistic by roughly
sqrt(correlation length in samples); the report says so.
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
    undetermined = []
    for k in np.nonzero(~keep)[0]:
        v = Vt[k]
        order = np.argsort(-np.abs(v))[:4]
        terms = [f"{v[i]:+.2f} {names[i]}" for i in order if abs(v[i]) > 0.1]
        undetermined.append({"singular_value_ratio": float(sv[k] / sv[0]), "direction": " ".join(terms)})
    return {
        "standard_error": dict(zip(names, (se * scale).tolist())),
        "correlation": corr.tolist(),
        "names": names,
        "condition_number": float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf"),
        "undetermined_directions": undetermined,
        "residual_variance_rad2": s2,
    }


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
