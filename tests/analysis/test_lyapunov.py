"""Checks of the Lyapunov spectrum of the smooth forced chain (short horizons)."""

import math

import numpy as np
import pytest

from analytic.chain import LumpedChain
from analytic.dynamics import ChainModel, chain_rhs
from analytic.forcing import SineForcing, SquareWave
from analytic.integrate import integrate
from analytic.resistance import JointResistance
from mbs_pendulum.analysis.benettin import basis_with_first
from mbs_pendulum.analysis.lyapunov import (
    Propagator,
    kaplan_yorke,
    lyapunov_spectrum,
    two_trajectory_largest,
)


@pytest.fixture(scope="module")
def c1_state(c1):
    """A state on C1's attractor (20 periods of transient from rest)."""
    T = c1.model.forcing.period_s
    return integrate(c1.model, c1.x0, np.array([0.0, 20 * T]), 1e-12, 1e-14).x[-1]


def pendulum(c=0.02, B=0.05, Mg=0.5, forcing=None):
    model = ChainModel(LumpedChain(np.array([[B]]), np.array([Mg])),
                       JointResistance([0.0], [1.0], [c]), forcing or SineForcing(0.0, 2.0))
    return model


def test_linear_damped_oscillator_exact():
    """At the bottom equilibrium of a viscously damped pendulum (no forcing) the
    variational equation is x' = A x with constant A: both exponents are -c / (2B)
    (underdamped), the phase exponent 0. Finite-time estimates differ by O(1/t)."""
    c, B = 0.02, 0.05
    r = lyapunov_spectrum(pendulum(c, B), np.zeros(2), periods=1000, h_max=0.01)
    assert r.exponents.size == 3
    assert r.exponents[0] == 0.0
    np.testing.assert_allclose(r.exponents[1:], -c / (2 * B), rtol=5e-3)
    assert r.exponents.sum() == pytest.approx(-c / B, rel=1e-6)  # RK4 det error O(h^4)


def test_driven_damped_pendulum_sum_is_divergence():
    """Damped driven pendulum (large sine forcing): tr J = -c/B exactly, so the
    exponents sum to -c/B whatever the attractor; phase exponent 0."""
    c, B = 0.02, 0.05
    model = pendulum(c, B, forcing=SineForcing(0.6, 2.0 / 3.0 * math.sqrt(0.5 / 0.05)))
    r = lyapunov_spectrum(model, np.array([0.2, 0.0]), periods=30, h_max=0.004)
    assert r.mean_divergence == pytest.approx(-c / B, rel=1e-12)
    assert r.exponents.sum() == pytest.approx(-c / B, rel=1e-8)
    assert np.min(np.abs(r.exponents)) < 1e-12


def test_c1_sum_equals_mean_divergence_and_zero_exponent(c1, c1_state):
    r = lyapunov_spectrum(c1.model, c1_state, periods=20)
    assert r.exponents.size == 7
    # the saltation matrices of the forcing switches are unipotent: log|det| = 0
    assert r.exponents.sum() == pytest.approx(r.mean_divergence, rel=1e-4)
    assert np.min(np.abs(r.exponents)) < 1e-12  # the phase direction
    assert r.running.shape == (20, 7)
    assert r.to_json()["exponents"][0] == 0.0
    # the state-only spectrum is the full one without the zero
    rs = lyapunov_spectrum(c1.model, c1_state, periods=20, phase=False)
    np.testing.assert_allclose(np.sort(rs.exponents), np.sort(r.exponents)[:-1] if r.exponents.max() == 0
                               else np.sort(np.delete(r.exponents, np.argmin(np.abs(r.exponents)))), atol=1e-10)


def test_c1_largest_against_two_trajectories(c1, c1_state):
    """The growth rate of one perturbation: variational equations vs finite differences of
    two DOP853 trajectories (same initial direction, same horizon)."""
    v0 = np.ones(6) / math.sqrt(6)
    Q = basis_with_first(v0)
    r = lyapunov_spectrum(c1.model, c1_state, periods=15, phase=False, basis=Q)
    fd = two_trajectory_largest(c1.model, c1_state, periods=15, v0=Q[:, 0])
    assert r.column_exponents[0] == pytest.approx(fd, abs=2e-4)
    assert r.column_exponents[0] <= r.exponents[0] + 1e-12


def test_monodromy_and_switch_saltation_against_finite_differences(c1, c1_state):
    """One period of Phi (with the square-wave switch inside and at the period boundary)
    against central differences in the state and in the forcing phase."""
    model = c1.model
    T = model.forcing.period_s
    prop = Propagator(model, 0.0, h_max=0.001, phase=True)  # no switch at the start
    x = c1_state.copy()
    Phi = np.eye(7)
    prop.advance(x, Phi)
    # the switch at t = T (to +q) belongs to the next period: apply its saltation here
    q = model.forcing.amplitude_nm
    jump = chain_rhs(T, x, model.packed(q)) - chain_rhs(T, x, model.packed(-q))
    Phi[:6] += np.outer(jump, Phi[6])

    def end(x0, shift=0.0):
        f = model.forcing
        m = ChainModel(model.lumped, model.resistance,
                       SquareWave(f.amplitude_nm, f.omega_rad_s, f.phase_rad + f.omega_rad_s * shift, f.duty))
        return integrate(m, x0, np.array([0.0, T]), 1e-13, 1e-15).x[-1]

    h = 1e-6
    fd = np.column_stack([(end(c1_state + h * e) - end(c1_state - h * e)) / (2 * h) for e in np.eye(6)])
    np.testing.assert_allclose(Phi[:6, :6], fd, atol=2e-4 * np.abs(fd).max())
    # phase column: the perturbed system feels F(t + dt), so both switches (T/2 - dt and
    # T - dt) fall inside the span for dt > 0 (one-sided difference, O(dt) error)
    dt = 1e-7
    col = (end(c1_state, dt) - end(c1_state)) / dt
    np.testing.assert_allclose(Phi[:6, 6], col, atol=1e-4 * np.abs(col).max())
    assert np.abs(jump).max() > 1.0  # the saltation term is not negligible
    np.testing.assert_array_equal(Phi[6], [0, 0, 0, 0, 0, 0, 1])


def test_kaplan_yorke():
    assert kaplan_yorke(np.array([0.1, 0.0, -0.5])) == pytest.approx(2.2)
    assert kaplan_yorke(np.array([0.0, -0.1, -1.0])) == pytest.approx(1.0)
    assert kaplan_yorke(np.array([-0.1, -1.0])) == 0.0


def test_sine_phase_column_against_finite_differences():
    """With a sine forcing the phase column is driven by f_t = d f / d t (no switches)."""
    model = pendulum(forcing=SineForcing(0.6, 2.0))
    T = model.forcing.period_s
    x0 = np.array([0.3, -0.2])
    prop = Propagator(model, 0.0, h_max=0.001, phase=True)
    x = x0.copy()
    Phi = np.eye(3)
    prop.advance(x, Phi)

    def end(shift):
        m = ChainModel(model.lumped, model.resistance, SineForcing(0.6, 2.0, 2.0 * shift))
        return integrate(m, x0, np.array([0.0, T]), 1e-13, 1e-15).x[-1]

    dt = 1e-6
    col = (end(dt) - end(-dt)) / (2 * dt)
    np.testing.assert_allclose(Phi[:2, 2], col, atol=1e-6 * np.abs(col).max() + 1e-9)


def test_json_minus_infinity():
    from mbs_pendulum.analysis.lyapunov import LyapunovResult

    r = LyapunovResult(np.array([0.0, -0.5, -np.inf]), np.zeros((1, 3)), np.ones(1), -1.0, 1, 0, 1.0, 0.003, True)
    out = r.to_json()
    assert out["exponents"] == [0.0, -0.5, "-inf"] and out["sum"] == "-inf"


def test_whirling_pendulum_steps_follow_the_rotation():
    """A pendulum whirling at 40 rad/s turns 0.12 rad in one 3 ms step; the RK4 steps are cut
    to <= 0.02 rad of rotation, so the one-period monodromy still matches finite differences
    of the DOP853 flow to ~1e-8."""
    model = pendulum(c=0.001, forcing=SineForcing(0.01, 2.0))
    T = model.forcing.period_s
    x0 = np.array([0.0, 40.0])
    prop = Propagator(model, 0.0, h_max=0.003, phase=False)
    x = x0.copy()
    Phi = np.eye(2)
    prop.advance(x, Phi)

    def end(y):
        return integrate(model, y, np.array([0.0, T]), 1e-13, 1e-15).x[-1]

    h = 1e-6
    fd = np.column_stack([(end(x0 + h * e) - end(x0 - h * e)) / (2 * h) for e in np.eye(2)])
    assert np.abs(Phi - fd).max() <= 1e-6 * np.abs(fd).max()
    assert np.abs(x - end(x0)).max() < 1e-8


@pytest.mark.slow  # ~60 s, most of it compiling the effects' variational field
def test_spectrum_with_optional_effects(c1, c1_state):
    """Optional effects go through the differenced Jacobian: a vanishing air drag reproduces
    the closed-form-Jacobian spectrum; with a real one (kd3 = 2e-3 N m s^2) the sum rule
    holds and the first column matches finite differences along the trajectory."""
    from analytic.dynamics import Effects
    from mbs_pendulum.analysis.lyapunov import finite_difference_largest

    base = c1.model
    tiny = ChainModel(base.lumped, base.resistance, base.forcing, Effects(3, air_drag_nms2=[0.0, 0.0, 1e-14]))
    assert tiny.effects.active
    ref = lyapunov_spectrum(base, c1_state, periods=6)
    r = lyapunov_spectrum(tiny, c1_state, periods=6)
    np.testing.assert_allclose(r.exponents, ref.exponents, atol=1e-7)
    drag = ChainModel(base.lumped, base.resistance, base.forcing, Effects(3, air_drag_nms2=[0.0, 0.0, 2e-3]))
    v0 = np.ones(6) / math.sqrt(6)
    basis = basis_with_first(v0, 7)
    r = lyapunov_spectrum(drag, c1_state, periods=8, basis=basis, h_max=0.002)
    no_drag = lyapunov_spectrum(base, c1_state, periods=8, basis=basis, h_max=0.002)
    assert r.exponents.sum() == pytest.approx(r.mean_divergence, rel=1e-4)
    assert abs(r.exponents - no_drag.exponents).max() > 1e-3  # the drag changes the spectrum
    fd = finite_difference_largest(drag, c1_state, 8, 0, v0)
    assert r.column_exponents[0] == pytest.approx(fd, rel=1e-3, abs=1e-5)


def test_motor_lag_is_refused(c1):
    from analytic.dynamics import Effects

    lag = ChainModel(c1.model.lumped, c1.model.resistance, c1.model.forcing, Effects(3, motor_lag_s=0.05))
    with pytest.raises(ValueError, match="motor-lag"):
        lyapunov_spectrum(lag, np.zeros(7), periods=1)
