"""Optional model terms (the missing-effect library) in the compiled right-hand side."""

from __future__ import annotations

import numpy as np
import pytest

from analytic import (
    ChainModel,
    JointResistance,
    NoForcing,
    chain_rhs,
    energy,
    gravity_torque,
    integrate,
    mass_matrix,
    physical_from_lumped,
    resistance_torque,
    velocity_matrix,
)
from analytic.chain import reaction_forces
from analytic.dynamics import Effects
from tests.conftest import c1_lumped, c1_model

N = 3


def _model(**eff) -> ChainModel:
    base = c1_model(0.6)
    return ChainModel(base.lumped, base.resistance, base.forcing, Effects(N, **eff))


def _base_acc(model: ChainModel, x: np.ndarray, tau1: float, extra_joint=None, extra_abs=None) -> np.ndarray:
    L = model.lumped
    psi, w = x[:N], x[N:2 * N]
    r = -velocity_matrix(L.K, psi) @ w**2 - resistance_torque(model.resistance, w) - gravity_torque(L.M, psi)
    r[0] += tau1
    if extra_joint is not None:
        r -= extra_joint - np.append(extra_joint[1:], 0.0)
    if extra_abs is not None:
        r += extra_abs
    return np.linalg.solve(mass_matrix(L.K, psi), r)


X = np.array([0.4, -0.3, 1.1, 0.05, -1.2, 2.0])


def test_no_effect_is_base_model() -> None:
    a = chain_rhs(0.0, X, _model().packed(1.0))
    b = chain_rhs(0.0, X, _model(stribeck_torque_nm=0.0, air_drag_nms2=0.0).packed(1.0))
    np.testing.assert_array_equal(a, b)
    np.testing.assert_allclose(a[N:], _base_acc(_model(), X, 1.0), rtol=1e-12)


def test_stribeck_stiffness_drag_terms() -> None:
    ts, vs = np.array([0.05, 0.02, 0.01]), np.array([0.1, 0.2, 0.3])
    k, phi0 = np.array([0.0, 0.3, 0.1]), np.array([0.0, 0.1, -0.2])
    kd = np.array([1e-3, 2e-3, 5e-4])
    m = _model(stribeck_torque_nm=ts, stribeck_velocity_rad_s=vs, joint_stiffness_nm_per_rad=k,
               joint_rest_angle_rad=phi0, air_drag_nms2=kd)
    w = np.diff(X[N:], prepend=0.0)
    phi = np.diff(X[:N], prepend=0.0)
    extra = ts * np.exp(-(w / vs) ** 2) * (2 / np.pi) * np.arctan(6.77 * w) + k * (phi - phi0)
    expect = _base_acc(m, X, 1.0, extra_joint=extra, extra_abs=-kd * np.abs(X[N:]) * X[N:])
    np.testing.assert_allclose(chain_rhs(0.0, X, m.packed(1.0))[N:], expect, rtol=1e-12)


def test_reaction_forces_match_pinocchio() -> None:
    from mbs_pendulum.engines.pinocchio import PinocchioChain

    phys = physical_from_lumped(c1_lumped())
    pc = PinocchioChain(phys)
    rng = np.random.default_rng(3)
    for _ in range(20):
        psi, om, al = rng.uniform(-3, 3, N), rng.uniform(-5, 5, N), rng.uniform(-20, 20, N)
        np.testing.assert_allclose(reaction_forces(phys, psi, om, al), pc.joint_reaction_forces(psi, om, al),
                                   rtol=1e-10, atol=1e-10)


def test_load_dependent_friction_fixed_point() -> None:
    phys = physical_from_lumped(c1_lumped())
    tail = np.cumsum(phys.mass_kg[::-1])[::-1]
    mu = np.array([2e-3, 1e-3, 1e-3])
    m = _model(load_friction_m=mu, tail_mass_kg=tail, length_m=phys.length_m)
    acc0 = _base_acc(m, X, 1.0)
    F = np.linalg.norm(reaction_forces(phys, X[:N], X[N:], acc0), axis=1)
    w = np.diff(X[N:], prepend=0.0)
    extra = mu * F * (2 / np.pi) * np.arctan(6.77 * w)
    np.testing.assert_allclose(chain_rhs(0.0, X, m.packed(1.0))[N:], _base_acc(m, X, 1.0, extra_joint=extra),
                               rtol=1e-12)
    with pytest.raises(ValueError, match="tail_mass"):
        _model(load_friction_m=mu).packed(0.0)


def test_motor_lag_state_and_limit() -> None:
    lagged = _model(motor_lag_s=0.05)
    assert lagged.n_state == 7
    t = np.linspace(0, 6, 601)
    tr = integrate(lagged, np.zeros(6), t)
    assert tr.extra.shape == (601, 1) and tr.omega.shape == (601, 3)
    # the drive torque follows the square wave with time constant T_lag: after a jump at t_s,
    # tau_m = q - 2q exp(-(t - t_s)/T_lag) (it starts at +q in steady state)
    f = lagged.forcing
    ts = f.switch_times(0, 6)[0]
    k = np.searchsorted(t, ts + 0.1)
    expect = -1.718 + 2 * 1.718 * np.exp(-(t[k] - ts) / 0.05)
    assert tr.extra[k, 0] == pytest.approx(expect, rel=1e-6)
    # a vanishing lag approaches the unlagged model
    base = integrate(_model(), np.zeros(6), t)
    d = [np.abs(integrate(_model(motor_lag_s=T), np.zeros(6), t).psi - base.psi)[:200].max() for T in (1e-2, 1e-3)]
    assert d[1] < d[0] / 5


def test_air_drag_dissipates_energy() -> None:
    L = c1_lumped()
    free = ChainModel(L, JointResistance.none(N), NoForcing(), Effects(N, air_drag_nms2=[1e-3, 1e-3, 1e-3]))
    tr = integrate(free, np.array([1.0, 0.5, -0.5, 0, 0, 0]), np.linspace(0, 5, 501))
    E = np.array([energy(L.K, L.M, x[:N], x[N:]) for x in tr.x])
    assert np.all(np.diff(E) <= 1e-12) and E[-1] < 0.99 * E[0]


def test_jacobian_with_effects_is_numerical_and_consistent() -> None:
    tiny = _model(air_drag_nms2=[1e-14, 0, 0])  # active, so differenced, but negligible
    assert tiny.effects.active
    J, base = tiny.jacobian(0.1, X), _model().jacobian(0.1, X)  # numerical vs analytic
    assert np.abs(J - base).max() < 1e-6 * np.abs(base).max()
    dragged = _model(air_drag_nms2=[1e-2, 0, 0]).jacobian(0.1, X)
    assert np.abs(dragged - base)[:, N].max() > 1e-4
