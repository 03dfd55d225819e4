"""The generated unrolled kernels are what the generator writes, and equal the loop form."""

from __future__ import annotations

import numpy as np
import pytest

from analytic import ChainModel, JointResistance, SineForcing, lumped_from_physical
from analytic._unrolled import rhs_into
from analytic.codegen import EFFECT_MODULE_PATH, MODULE_PATH, effect_module_source, module_source
from analytic.dynamics import Effects, rhs_into_loops, work_size
from tests.conftest import random_chain


def test_committed_module_is_up_to_date() -> None:
    assert MODULE_PATH.read_text() == module_source(), "run: python -m analytic.codegen"


def test_committed_effect_terms_are_the_registry_s() -> None:
    assert EFFECT_MODULE_PATH.read_text() == effect_module_source(), "run: python -m analytic.codegen"


@pytest.mark.parametrize("effects", [False, True])
@pytest.mark.parametrize("n", [1, 2, 3, 4, 7])
def test_unrolled_equals_loops(n: int, effects: bool) -> None:
    rng = np.random.default_rng(n)
    L = lumped_from_physical(random_chain(n, 100 + n))
    res = JointResistance(rng.uniform(0, 0.1, n), rng.uniform(1, 1000, n), rng.uniform(0, 1e-2, n))
    eff = Effects(n, rng.uniform(0, 0.05, n), rng.uniform(0.05, 0.5, n), joint_stiffness_nm_per_rad=rng.uniform(0, 0.1, n),
                  joint_rest_angle_rad=rng.uniform(-0.2, 0.2, n), air_drag_nms2=rng.uniform(0, 1e-2, n),
                  motor_lag_s=0.03) if effects else None
    model = ChainModel(L, res, SineForcing(0.7, 3.0, 0.2), eff)
    p = model.packed(0.4)
    work = np.empty(work_size(n))
    for _ in range(50):
        x = np.concatenate([rng.uniform(-7, 7, n), rng.uniform(-10, 10, n), rng.uniform(-2, 2, model.n_state - 2 * n)])
        t = float(rng.uniform(0, 100))
        a, b = np.empty(x.size), np.empty(x.size)
        rhs_into(t, x, a, p, work)
        rhs_into_loops(t, x, b, p, work)
        np.testing.assert_allclose(a, b, rtol=1e-11, atol=1e-11 * np.abs(b).max())
