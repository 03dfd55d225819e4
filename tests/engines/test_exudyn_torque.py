"""Recorded joint torques and rotor couplings: Exudyn and Pinocchio against the closed form.

Exudyn restarts at every sample of the record (the input's piece in the jointForceVector,
its slope in the user function) and carries the couplings as a constant ObjectGenericODE2
mass matrix; the closed form restarts at every sample too. The issue asks for <= 1e-6 rad;
measured here 4e-11 to 6e-11 rad (rtol 1e-10 in Exudyn), so the bound 1e-8 keeps a margin of
> 100 while failing for any error of the input's mapping or timing (a piece applied one
sample late moves the angles by ~1e-3 rad).
"""

from __future__ import annotations

import numpy as np
import pytest

from analytic import ChainModel, JointResistance, LumpedChain, integrate, lumped_from_physical
from analytic.dynamics import Effects
from analytic.joint_torque import JointTorqueInput, TorqueDrive, generalized_forces
from mbs_pendulum.effects.rotor_inertia import rotor_constants
from mbs_pendulum.engines.exudyn import ExudynChain
from mbs_pendulum.engines.pinocchio import PinocchioChain
from tests.analytic.test_joint_torque import jittered_record
from tests.conftest import REF_TOL, random_chain


def torque_model(n: int, seed: int, interpolation: str = "linear", effects: Effects | None = None,
                 rotor: bool = True) -> tuple[ChainModel, np.ndarray]:
    chain = random_chain(n, seed)
    L = lumped_from_physical(chain)
    coupling = None
    if rotor:
        dB, coupling = rotor_constants(np.full(n, 5e-5), np.array([6.0] + [-6.0] * (n - 1)))
        L = LumpedChain(L.K + np.diag(dB), L.M, L.gravity_mps2)
    res = JointResistance(np.full(n, 0.02), np.full(n, 80.0), np.full(n, 2e-3))
    t, tau = jittered_record(seed, n, t_end=1.0)
    forcing = JointTorqueInput.from_record(t, 3.0 * tau, TorqueDrive(interpolation=interpolation))
    return ChainModel(L, res, forcing, effects, coupling_kgm2=coupling), t


@pytest.mark.parametrize("n, interpolation, symbolic", [(2, "linear", True), (3, "zoh", True), (2, "linear", False)])
def test_exudyn_follows_the_closed_form_under_recorded_joint_torques(n: int, interpolation: str,
                                                                     symbolic: bool) -> None:
    effects = Effects(n, air_drag_nms2=np.full(n, 1e-3)) if not symbolic else None
    model, t = torque_model(n, 20 + n, interpolation, effects)
    x0 = np.concatenate([np.linspace(0.2, -0.3, n), np.zeros(n)])
    t_eval = t[t <= 0.8]  # the record's own, irregular sample times
    ref = integrate(model, x0, t_eval, **REF_TOL).psi
    chain = ExudynChain(model, symbolic=symbolic, rtol=1e-10)
    out = chain.simulate(x0, t_eval).psi
    assert chain.symbolic is symbolic
    assert chain.n_solves >= t_eval.size - 1  # one solver run per sample interval
    err = float(np.max(np.abs(out - ref)))
    assert err < 1e-8, err
    assert float(np.max(np.abs(ref - ref[0]))) > 0.05  # the torques move the chain


def test_exudyn_carries_the_presliding_states() -> None:
    """Presliding friction's states as Exudyn ODE1 coordinates (``engines.exudyn.presliding``):
    the angles follow the closed form (measured 1.9e-9 rad, the term's own effect 0.12 rad)."""
    model, t = torque_model(2, 22, rotor=False)
    eff = Effects(2, presliding_torque_nm=[0.05, 0.03], presliding_deflection_rad=[2e-3, 1e-3])
    model = ChainModel(model.lumped, model.resistance, model.forcing, eff)
    x0 = np.array([0.2, -0.3, 0.0, 0.0])
    t_eval = t[t <= 0.8]
    ref = integrate(model, x0, t_eval, **REF_TOL)
    plain = integrate(ChainModel(model.lumped, model.resistance, model.forcing), x0, t_eval, **REF_TOL).psi
    chain = ExudynChain(model, rtol=1e-10)
    err = float(np.max(np.abs(chain.simulate(x0, t_eval).psi - ref.psi)))
    assert err < 1e-7, err
    assert float(np.max(np.abs(ref.psi - plain))) > 1e-2


def test_exudyn_rhs_and_set_model_carry_the_input_and_the_couplings() -> None:
    """``rhs`` at a state inside a piece equals the closed form's; set_model to a model without
    couplings rebuilds the engine without the rotor's mass matrix, and back."""
    model, t = torque_model(2, 31)
    chain = ExudynChain(model, rtol=1e-10)
    x = np.array([0.4, -0.7, 1.0, -2.0])
    s = float(0.5 * (t[10] + t[11]))
    np.testing.assert_allclose(chain.rhs(s, x), model.rhs(s, x), rtol=1e-10, atol=1e-12)
    plain = ChainModel(model.lumped, model.resistance, model.forcing)
    chain.set_model(plain)
    np.testing.assert_allclose(chain.rhs(s, x), plain.rhs(s, x), rtol=1e-10, atol=1e-12)
    assert not np.allclose(plain.rhs(s, x), model.rhs(s, x), rtol=1e-4)


@pytest.mark.parametrize("n", [2, 3, 4])
def test_pinocchio_forward_dynamics_under_joint_torques(n: int) -> None:
    """Pinocchio's ABA (and CRBA + the couplings) with joint torques tau equals the closed
    form's accelerations with the input's generalized forces D^T tau (no joint resistance)."""
    rng = np.random.default_rng(n)
    chain = random_chain(n, 40 + n)
    L = lumped_from_physical(chain)
    pc = PinocchioChain(chain)
    for rotor in (False, True):
        coupling = np.concatenate([[0.0], rng.uniform(-2e-3, 2e-3, n - 1)]) if rotor else None
        model = ChainModel(L, JointResistance.none(n), coupling_kgm2=coupling)
        for _ in range(20):
            psi, omega, tau = rng.uniform(-3, 3, n), rng.uniform(-5, 5, n), rng.uniform(-1, 1, n)
            p = model.packed(0.0, (0.0, np.concatenate([generalized_forces(tau), np.zeros(n)])))
            from analytic import chain_rhs

            ours = chain_rhs(0.0, np.concatenate([psi, omega]), p)[n:]
            theirs = pc.forward_dynamics(psi, omega, tau, coupling)
            np.testing.assert_allclose(theirs, ours, rtol=1e-10, atol=1e-10 * np.abs(ours).max())
