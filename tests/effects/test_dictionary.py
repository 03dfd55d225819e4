"""The dictionary's terms (``mbs_pendulum.effects.dictionary``) are effects like the library's:
compiled into the kernels, the same in Exudyn, and their equation-error columns are the
shapes the dictionary documents."""

from __future__ import annotations

import numpy as np
import pytest

from analytic import ChainModel, SquareWave, physical_from_lumped
from analytic.dynamics import Effects
from mbs_pendulum.effects import REGISTRY
from mbs_pendulum.effects.dictionary import FEATURES
from mbs_pendulum.engines.exudyn import ExudynChain
from mbs_pendulum.residuals.equation_error import chain_lhs
from tests.conftest import c1_model


def with_all_terms(seed: int) -> ChainModel:
    """C1 with every dictionary term on at every joint/link, random coefficients [N m]."""
    rng = np.random.default_rng(seed)
    base = c1_model(0.35)
    fields = {f"discovered_{f.key}_nm": rng.uniform(-0.01, 0.01, 3) for f in FEATURES}
    forcing = SquareWave(1.2, 2.0, 0.3, 0.5, 0.0)
    return ChainModel(base.lumped, base.resistance, forcing, Effects(3, **fields))


@pytest.mark.parametrize("symbolic", [True, False], ids=["symbolic", "python"])
def test_exudyn_rhs_equals_the_kernels(symbolic: bool) -> None:
    """The tree's mass matrix and user force with all 14 x 3 terms against ChainModel.rhs at
    random states (psi, psi_dot) and times: <= 1e-12 relative."""
    model = with_all_terms(1)
    ex = ExudynChain(model, physical_from_lumped(model.lumped), symbolic=symbolic)
    assert ex.symbolic is symbolic
    rng = np.random.default_rng(2)
    for _ in range(20):
        x, t = rng.uniform(-3.0, 3.0, 6), float(rng.uniform(0.0, 10.0))
        ref = model.rhs(t, x)
        assert np.abs(ex.rhs(t, x) - ref).max() <= 1e-12 * np.abs(ref).max()


def test_equation_error_columns_are_the_documented_shapes() -> None:
    """A unit coefficient of a joint term adds its shape to link j's row and subtracts it from
    link j-1's (D^T); a link term's -tau_i enters link i's row only."""
    base = c1_model(0.35)
    rng = np.random.default_rng(4)
    psi, pd, pdd = rng.uniform(-2, 2, (50, 3)), rng.uniform(-3, 3, (50, 3)), rng.uniform(-9, 9, (50, 3))
    t = np.linspace(0.0, 5.0, 50)
    lhs0 = chain_lhs(base, psi, pd, pdd, t)
    phi, w = np.diff(psi, axis=1, prepend=0.0), np.diff(pd, axis=1, prepend=0.0)
    sg = (2 / np.pi) * np.arctan(base.resistance.eps_s * w)
    expect = {"w_abs_w": np.abs(w) * w, "cos2phi_sgn": np.cos(2 * phi) * sg, "sin2phi": np.sin(2 * phi),
              "cos_psi": np.cos(psi), "psi_dot": pd, "drift": 0.01 * np.repeat(t[:, None], 3, axis=1)}
    for key, shape in expect.items():
        effect = REGISTRY[f"discovered_{key}"]
        for j in (1, 2):
            vec = np.zeros(3)
            vec[j - 1] = 1.0
            model = ChainModel(base.lumped, base.resistance, base.forcing, Effects(3, **{f"discovered_{key}_nm": vec}))
            col = chain_lhs(model, psi, pd, pdd, t) - lhs0
            want = np.zeros((50, 3))
            if effect.kernel_term == "joint":
                want[:, j - 1] += shape[:, j - 1]
                if j > 1:
                    want[:, j - 2] -= shape[:, j - 1]
            else:
                want[:, j - 1] -= shape[:, j - 1]
            np.testing.assert_allclose(col, want, atol=1e-12)


def test_closed_form_jacobian_with_every_joint_and_link_term() -> None:
    """chain_jacobian with Stribeck, stiffness, air drag, asymmetric friction and all 14 x 3
    dictionary terms on (their derivatives generated from each effect's torque) against
    central differences of the kernels: measured 8.5e-10 (d/dx) and 2.1e-10 (d/dt) relative,
    the differences' own truncation error."""
    from analytic import SineForcing
    from analytic.dynamics import chain_jacobian, chain_rhs, smooth_effects

    base = c1_model(0.35)
    rng = np.random.default_rng(0)
    fields = {"stribeck_torque_nm": [0.05, 0.02, 0.0], "stribeck_velocity_rad_s": [0.1, 0.2, 0.3],
              "joint_stiffness_nm_per_rad": [0.0, 0.05, 0.02], "joint_rest_angle_rad": [0.1, -0.2, 0.0],
              "air_drag_nms2": [1e-3, 0.0, 2e-3], "asymmetric_friction_nm": [0.01, -0.005, 0.0]}
    fields.update({f"discovered_{f.key}_nm": rng.uniform(-0.01, 0.01, 3) for f in FEATURES})
    model = ChainModel(base.lumped, base.resistance, SineForcing(1.0, 2.0, 0.3), Effects(3, **fields))
    p = model.packed(0.0)
    assert smooth_effects(p)
    for _ in range(10):
        x, t = rng.uniform(-2, 2, 6), float(rng.uniform(0, 5))
        J, Jt = chain_jacobian(t, x, p)
        h = 1e-6 * np.maximum(1.0, np.abs(x))
        fd = np.column_stack([(chain_rhs(t, x + hk * e, p) - chain_rhs(t, x - hk * e, p)) / (2 * hk)
                              for hk, e in zip(h, np.eye(6))])
        assert np.abs(J - fd).max() <= 1e-8 * np.abs(fd).max()
        fdt = (chain_rhs(t + 1e-5, x, p) - chain_rhs(t - 1e-5, x, p)) / 2e-5
        assert np.abs(Jt - fdt).max() <= 1e-8 * np.abs(fdt).max()
    lagged = ChainModel(base.lumped, base.resistance, base.forcing, Effects(3, motor_lag_s=0.02))
    assert not smooth_effects(lagged.packed(0.0))  # a drive lag adds a state: differenced
