"""The generated variational fields of the free chain are what the generator writes, and equal
the general field (``sensitivity.sensitivity_field``, loop form) for every n they cover."""

from __future__ import annotations

import numpy as np
import pytest

from analytic import ChainModel, JointResistance, SineForcing, lumped_from_physical
from analytic._sensitivity_free import sensitivity_free
from analytic.codegen_sensitivity import MODULE_PATH, module_source
from analytic.dynamics import base_size, work_size
from analytic.sensitivity import sensitivity_buffers, sensitivity_field
from tests.conftest import random_chain


def test_committed_module_is_up_to_date() -> None:
    assert MODULE_PATH.read_text() == module_source(), "run: python -m analytic.codegen"


@pytest.mark.parametrize("driven", [False, True])
@pytest.mark.parametrize("m_p", [0, 3])
@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_generated_field_equals_general(n: int, m_p: int, driven: bool) -> None:
    """Random chains, states, sensitivity blocks and parameter directions (m_p columns of d p /
    d z on random base rows, then the 2n state columns): the same x' and S' to round-off;
    ``driven``: with rotor couplings and a joint-torque input piece on (``analytic.layout``)."""
    rng = np.random.default_rng(10 * n + m_p + 100 * driven)
    L = lumped_from_physical(random_chain(n, 200 + n))
    res = JointResistance(rng.uniform(0, 0.1, n), rng.uniform(1, 1000, n), rng.uniform(0, 1e-2, n))
    # couplings well inside the smallest eigenvalue of M(psi) over psi: M stays positive definite
    small = min(np.linalg.eigvalsh(ChainModel(L, res).mass_matrix(rng.uniform(-7, 7, n)))[0] for _ in range(50))
    coupling = np.concatenate([[0.0], rng.uniform(-0.2, 0.2, n - 1) * small]) if driven else None
    piece = (float(rng.uniform(0, 50)), rng.normal(size=2 * n)) if driven else None
    p = ChainModel(L, res, SineForcing(0.7, 3.0, 0.2), coupling_kgm2=coupling).packed(0.0, piece)
    ns, m = 2 * n, m_p + 2 * n
    V = np.zeros((p.size, max(m_p, 1)))
    rows = np.sort(rng.choice(base_size(n), size=min(6, base_size(n)), replace=False)).astype(np.int64)
    V[rows, :m_p] = rng.normal(size=(rows.size, m_p))  # the general field reads these rows only
    # the general field's effects test reads p's switch, off here: it runs its loop form
    fx = np.empty(work_size(n))
    for _ in range(30):
        x = np.concatenate([rng.uniform(-7, 7, n), rng.uniform(-10, 10, n)])
        y = np.concatenate([x, rng.normal(size=ns * m)])
        t = float(rng.uniform(0, 100))
        a, b = np.full(y.size, np.nan), np.full(y.size, np.nan)
        sensitivity_free(t, y, a, p, m, m_p, V)
        buf = sensitivity_buffers(p)
        sensitivity_field(t, y, b, p, fx, V, m_p, rows, buf)
        assert np.all(np.isfinite(a))
        scale = np.abs(b[ns:]).max()
        np.testing.assert_allclose(a[:ns], b[:ns], rtol=1e-12, atol=1e-12 * np.abs(b[:ns]).max())
        np.testing.assert_allclose(a[ns:], b[ns:], rtol=1e-11, atol=1e-12 * scale)
