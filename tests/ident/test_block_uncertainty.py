"""Multiple shooting's per-segment uncertainty (Schur complement) equals the dense SVD formula."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from mbs_pendulum.ident.uncertainty import block_uncertainty, parameter_uncertainty


def test_block_uncertainty_matches_dense_formula() -> None:
    rng = np.random.default_rng(0)
    n_model, n_block, segments, rows = 5, 4, 30, 20
    m = segments * rows
    J = np.zeros((m, n_model + segments * n_block))
    J[:, :n_model] = rng.normal(size=(m, n_model))
    for k in range(segments):
        J[k * rows:(k + 1) * rows, n_model + k * n_block:n_model + (k + 1) * n_block] = rng.normal(size=(rows, n_block))
    r = rng.normal(size=m)
    names = [f"z{i}" for i in range(J.shape[1])]
    scale = rng.uniform(0.5, 2.0, J.shape[1])
    dense = parameter_uncertainty(J, r, names, scale)
    block = block_uncertainty(sp.csr_matrix(J), r, names, scale, n_model, np.arange(segments + 1) * rows, n_block)
    se_d = np.array([dense["standard_error"][n] for n in names])
    se_b = np.array([block["standard_error"][n] for n in names])
    np.testing.assert_allclose(se_b, se_d, rtol=1e-10)
    np.testing.assert_allclose(np.array(block["correlation"]), np.array(dense["correlation"])[:n_model, :n_model],
                               atol=1e-12)
    assert block["names"] == names[:n_model]
    assert np.isclose(block["residual_variance_rad2"], dense["residual_variance_rad2"])
