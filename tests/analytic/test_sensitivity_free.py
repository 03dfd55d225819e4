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


@pytest.mark.parametrize("m_p", [0, 3])
@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_generated_field_equals_general(n: int, m_p: int) -> None:
    """Random chains, states, sensitivity blocks and parameter directions (m_p columns of d p /
    d z on random base rows, then the 2n state columns): the same x' and S' to round-off."""
    rng = np.random.default_rng(10 * n + m_p)
    L = lumped_from_physical(random_chain(n, 200 + n))
    res = JointResistance(rng.uniform(0, 0.1, n), rng.uniform(1, 1000, n), rng.uniform(0, 1e-2, n))
    p = ChainModel(L, res, SineForcing(0.7, 3.0, 0.2)).packed(0.0)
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
