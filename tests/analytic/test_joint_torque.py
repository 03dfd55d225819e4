"""Recorded joint torques as the drive, and the rotor couplings of the mass matrix, in the
closed form: against an independent integration (scipy, the record interpolated by numpy at
the solver's times) and against kinetic energy written out by hand."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from analytic import ChainModel, JointResistance, integrate, lumped_from_physical
from analytic.joint_torque import JointTorqueInput, TorqueDrive, generalized_forces, lagged_record
from tests.conftest import random_chain


def jittered_record(seed: int, n: int, t_end: float = 2.0, rate_hz: float = 200.0) -> tuple[np.ndarray, np.ndarray]:
    """Sample times with jitter and a dropped sample, and sine-plus-noise torques on joints
    1 and n (the joints between without a motor)."""
    rng = np.random.default_rng(seed)
    t = np.cumsum(np.concatenate([[0.0], rng.uniform(0.7, 1.6, int(t_end * rate_hz)) / rate_hz]))
    t = np.delete(t, 37)  # a dropped sample: a gap of ~2 steps
    tau = np.zeros((t.size, n))
    tau[:, 0] = 0.6 * np.sin(5.0 * t) + 0.02 * rng.normal(size=t.size)
    tau[:, -1] += 0.3 * np.sin(11.0 * t + 0.4) + 0.02 * rng.normal(size=t.size)
    return t, tau


def test_input_interpolates_the_record_and_maps_joint_torques_to_links() -> None:
    t, tau = jittered_record(1, 3)
    f = JointTorqueInput.from_record(t, tau)
    tq = np.sort(np.random.default_rng(2).uniform(t[0] - 0.1, t[-1] + 0.1, 300))
    expect = np.column_stack([np.interp(tq, t, tau[:, j]) for j in range(3)])
    np.testing.assert_allclose(f.joint_torques(tq), expect, rtol=0, atol=1e-15)
    # Q_i = tau_i - tau_{i+1}: +tau_j on link j, -tau_j on link j-1
    np.testing.assert_array_equal(generalized_forces(np.array([[1.0, 2.0, 3.0]])), [[-1.0, -1.0, 3.0]])
    cuts = np.concatenate([[0.3], f.switch_times(0.3, 1.2), [1.2]])
    pieces = f.input_pieces(cuts, 3)
    mid = 0.5 * (cuts[:-1] + cuts[1:])
    Q_mid = pieces[:, :3] + pieces[:, 3:] * (mid - cuts[:-1])[:, None]
    np.testing.assert_allclose(Q_mid, generalized_forces(f.joint_torques(mid)), rtol=0, atol=1e-13)
    held = JointTorqueInput.from_record(t, tau, TorqueDrive(interpolation="zoh"))
    k = np.searchsorted(t, mid, side="right") - 1
    np.testing.assert_array_equal(held.input_pieces(cuts, 3)[:, :3], generalized_forces(tau[k]))
    assert not np.any(held.input_pieces(cuts, 3)[:, 3:])


@pytest.mark.parametrize("interpolation", ["linear", "zoh"])
def test_closed_form_follows_an_independent_integration_of_the_record(interpolation: str) -> None:
    """The compiled integrator (restarts at every sample) against scipy's DOP853 on the same
    equations written with numpy, the record interpolated at the solver's own times, each
    sample interval integrated on its own (the kinks of the interpolant)."""
    n = 3
    chain = random_chain(n, 5)
    model0 = ChainModel(lumped_from_physical(chain), JointResistance([0.05, 0.02, 0.01], [50.0] * n, [1e-3] * n))
    t, tau = jittered_record(3, n)
    drive = TorqueDrive(gain=np.array([1.1, 1.0, 0.9]), offset_nm=np.array([0.01, 0.0, -0.02]),
                        interpolation=interpolation)
    f = JointTorqueInput.from_record(t, tau, drive)
    model = ChainModel(model0.lumped, model0.resistance, f)
    x0 = np.array([0.2, -0.1, 0.4, 0.5, 0.0, -1.0])
    t_eval = np.linspace(0.0, 1.5, 151)
    ours = integrate(model, x0, t_eval, rtol=1e-12, atol=1e-14).psi
    K, Mg = model.lumped.K, model.lumped.M
    T, eps, c = model.resistance.dry_torque_nm, model.resistance.eps_s, model.resistance.viscous_nms
    applied = tau * drive.gain + drive.offset_nm

    def torque(s: float) -> np.ndarray:
        if interpolation == "linear":
            return np.array([np.interp(s, t, applied[:, j]) for j in range(n)])
        return applied[max(np.searchsorted(t, s, side="right") - 1, 0)]

    def rhs(s: float, x: np.ndarray, k: int) -> np.ndarray:
        psi, w = x[:n], x[n:]
        d = psi[:, None] - psi[None, :]
        rel = np.diff(w, prepend=0.0)
        mr = T * (2 / np.pi) * np.arctan(eps * rel) + c * rel
        tj = torque(min(max(s, t[k]), t[k + 1] - 1e-15) if interpolation == "zoh" else s)
        Q = np.append(tj[:-1] - tj[1:], tj[-1]) - (mr - np.append(mr[1:], 0.0))
        acc = np.linalg.solve(K * np.cos(d), Q - (K * np.sin(d)) @ (w * w) - Mg * np.sin(psi))
        return np.concatenate([w, acc])

    x = x0.copy()
    ref = np.empty_like(ours)
    ref[0] = x0[:n]
    edges = np.concatenate([[0.0], t[(t > 0.0) & (t < 1.5)], [1.5]])
    for k, (a, b) in enumerate(zip(edges[:-1], edges[1:])):
        inside = (t_eval > a) & (t_eval < b)
        sol = solve_ivp(rhs, (a, b), x, method="DOP853", rtol=1e-12, atol=1e-14, args=(k,),
                        t_eval=np.append(t_eval[inside], b))
        ref[inside] = sol.y[:n, :-1].T
        x = sol.y[:, -1]
        ref[t_eval == b] = x[:n]
    np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-9)


def test_lag_filter_is_exact_on_the_interpolated_record() -> None:
    """The record's lag from sample to sample equals an integration of T y' = u(t) - y over
    the linear interpolant (and over the held record)."""
    t, tau = jittered_record(4, 1, t_end=0.5)
    for linear in (True, False):
        y = lagged_record(t, tau, 0.02, linear)

        def u(s: float, k: int) -> float:
            return float(np.interp(s, t, tau[:, 0])) if linear else float(tau[k, 0])

        ref = [tau[0, 0]]
        for k in range(t.size - 1):
            sol = solve_ivp(lambda s, v, k=k: [(u(s, k) - v[0]) / 0.02], (t[k], t[k + 1]), [ref[-1]],
                            rtol=1e-12, atol=1e-14)
            ref.append(sol.y[0, -1])
        np.testing.assert_allclose(y[:, 0], ref, rtol=0, atol=1e-11)


def test_rotor_couplings_are_the_mass_matrix_of_the_rotors_kinetic_energy() -> None:
    """M(psi) with couplings R_j from ``rotor_constants`` equals the Hessian of the links' and
    rotors' kinetic energy, (1/2) J_j (psi_dot_{j-1} + r_j w_j)^2 per rotor, and the
    closed form's accelerations solve M(psi) alpha = r with it."""
    from mbs_pendulum.effects.rotor_inertia import rotor_constants

    n = 3
    chain = random_chain(n, 9)
    L = lumped_from_physical(chain)
    J, r = np.array([3e-4, 2e-4, 1e-4]), np.array([6.0, -6.0, 9.0])
    dB, R = rotor_constants(J, r)
    from analytic import LumpedChain

    model = ChainModel(LumpedChain(L.K + np.diag(dB), L.M, L.gravity_mps2), JointResistance.none(n),
                       coupling_kgm2=R)
    psi = np.array([0.3, -1.1, 2.0])
    E = np.zeros((n, n))  # the rotors' energy as a quadratic form of psi_dot
    for j in range(n):
        v = np.zeros(n)
        v[j] = r[j]
        if j > 0:
            v[j - 1] = 1.0 - r[j]
        E += J[j] * np.outer(v, v)
    expect = L.K * np.cos(psi[:, None] - psi[None, :]) + E
    np.testing.assert_allclose(model.mass_matrix(psi), expect, rtol=1e-14, atol=1e-16)
    x = np.concatenate([psi, [0.4, -0.2, 1.0]])
    d = psi[:, None] - psi[None, :]
    r_force = -(L.K * np.sin(d)) @ (x[n:] ** 2) - L.M * np.sin(psi)
    np.testing.assert_allclose(model.rhs(0.0, x)[n:], np.linalg.solve(expect, r_force), rtol=1e-12)
    from mbs_pendulum.residuals.equation_error import chain_lhs  # the equation error's left-hand side agrees

    lhs = chain_lhs(model, psi[None], x[None, n:], model.rhs(0.0, x)[None, n:])
    assert float(np.max(np.abs(lhs))) < 1e-12


def test_presliding_friction_against_an_independent_integration() -> None:
    """The Dahl element (``effects.presliding_friction``) in the compiled kernels against the
    same equations written here and integrated by scipy: one link, a sine torque, from rest
    (z relaxed), through reversals; and its saturation at delta sign(w)."""
    from analytic import LumpedChain
    from analytic.dynamics import Effects

    B, Mg, F, delta, c = 0.05, 1.5, 0.06, 2e-3, 1e-3
    t = np.linspace(0.0, 3.0, 1501)
    tau = 0.4 * np.sin(4.0 * t)[:, None]
    model = ChainModel(LumpedChain(np.array([[B]]), [Mg]), JointResistance([0.0], [100.0], [c]),
                       JointTorqueInput.from_record(t, tau),
                       Effects(1, presliding_torque_nm=[F], presliding_deflection_rad=[delta]))
    assert model.n_state == 3
    ours = integrate(model, np.array([0.1, 0.0]), t, rtol=1e-12, atol=1e-14)

    def rhs(s: float, y: np.ndarray) -> np.ndarray:
        psi, w, z = y
        u = np.interp(s, t, tau[:, 0])
        return np.array([w, (u - Mg * np.sin(psi) - c * w - F / delta * z) / B, w - abs(w) * z / delta])

    ref = solve_ivp(rhs, (0.0, 3.0), [0.1, 0.0, 0.0], method="LSODA", t_eval=t, rtol=1e-11, atol=1e-13,
                    max_step=2e-3)
    np.testing.assert_allclose(ours.x, ref.y.T, rtol=0, atol=2e-7)
    z = ours.x[:, 2]
    assert np.max(np.abs(z)) <= delta * (1 + 1e-9) and np.max(np.abs(z)) > 0.9 * delta  # saturates at delta
