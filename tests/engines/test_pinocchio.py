"""Pinocchio model of the physical chain vs the closed form of ``analytic.chain``.

Absolute angles psi [rad] from the downward vertical; Pinocchio uses relative angles.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import analytic
from analytic import LumpedChain
from mbs_pendulum.engines.pinocchio import (
    PinocchioChain,
    build_model,
    compare_with_closed_form,
)

TOL = 1e-12
N_STATES = 1000


def random_chain(n: int, seed: int) -> analytic.PhysicalChain:
    """A seeded random physical chain: m [kg], s [m], J [kg m^2], l [m]."""
    rng = np.random.default_rng(seed)
    length = rng.uniform(0.1, 1.0, n)
    return analytic.PhysicalChain(
        mass_kg=rng.uniform(0.1, 3.0, n),
        com_m=rng.uniform(0.05, 1.0, n) * length,
        inertia_com_kgm2=rng.uniform(1e-4, 0.1, n),
        length_m=length,
    )


def c1_chain() -> analytic.PhysicalChain:
    lumped = LumpedChain.from_paper_set(
        [1641.3e-4, 1390.9e-4, 164.5e-4],
        {(1, 2): 1112.6e-4, (1, 3): 199.92e-4, (2, 3): 257.15e-4},
        [8.75, 6.3313],
    )
    return analytic.physical_from_lumped(lumped)


CHAINS = {
    "N1": lambda: random_chain(1, 101),
    "N2": lambda: random_chain(2, 102),
    "N3": lambda: random_chain(3, 103),
    "N5": lambda: random_chain(5, 105),
    "C1": c1_chain,
}


@pytest.fixture(scope="module", params=list(CHAINS))
def chain(request: pytest.FixtureRequest) -> analytic.PhysicalChain:
    return CHAINS[request.param]()


def test_model_structure(chain: analytic.PhysicalChain) -> None:
    model = build_model(chain)
    assert model.nq == model.nv == chain.n_links
    np.testing.assert_array_equal(model.gravity.linear, [0.0, -chain.gravity_mps2, 0.0])
    np.testing.assert_allclose(
        [model.inertias[i + 1].mass for i in range(chain.n_links)], chain.mass_kg, rtol=0, atol=0
    )


def test_matches_closed_form(chain: analytic.PhysicalChain) -> None:
    errs = compare_with_closed_form(chain, n_states=N_STATES, seed=7)
    assert errs["n_states"] == N_STATES
    assert errs["mass_matrix"] <= TOL, errs
    assert errs["coriolis"] <= TOL, errs
    assert errs["gravity"] <= TOL, errs


def test_inverse_dynamics_matches_closed_form(chain: analytic.PhysicalChain) -> None:
    """RNEA (mapped to absolute angles) = M(psi) alpha + S(psi) omega^2 + G(psi)."""
    L = analytic.lumped_from_physical(chain)
    pc = PinocchioChain(chain)
    rng = np.random.default_rng(11)
    n = chain.n_links
    for _ in range(200):
        psi = rng.uniform(-np.pi, np.pi, n)
        omega = rng.uniform(-10.0, 10.0, n)
        alpha = rng.uniform(-50.0, 50.0, n)
        Ma = analytic.mass_matrix(L.K, psi) @ alpha
        Sw = analytic.velocity_matrix(L.K, psi) @ omega**2
        G = analytic.gravity_torque(L.M, psi)
        scale = np.abs(Ma).max() + np.abs(Sw).max() + np.abs(G).max()
        tau = pc.inverse_dynamics(psi, omega, alpha)
        assert np.abs(tau - (Ma + Sw + G)).max() <= TOL * scale
        # and it is consistent with the three separate terms
        rebuilt = pc.mass_matrix(psi) @ alpha + pc.coriolis_matrix(psi, omega) @ omega + pc.gravity(psi)
        assert np.abs(tau - rebuilt).max() <= TOL * scale


def test_gravity_is_not_trivially_zero(chain: analytic.PhysicalChain) -> None:
    """Catches Pinocchio's default gravity (0, 0, -g), parallel to the joint axes."""
    pc = PinocchioChain(chain)
    L = analytic.lumped_from_physical(chain)
    psi = np.linspace(0.3, 1.2, chain.n_links)
    G = pc.gravity(psi)
    assert np.all(np.abs(G) > 0.1 * np.abs(L.M) * np.abs(np.sin(psi)))
    np.testing.assert_allclose(G, L.M * np.sin(psi), rtol=1e-12)
    # the pitfall itself: with the default gravity every torque vanishes, and the
    # comparison metric would report a relative error of 1.
    pc.model.gravity = pin.Model().gravity
    assert np.abs(pc.gravity(psi)).max() < 1e-12 * np.abs(L.M).max()
    assert np.abs(pc.gravity(psi) - G).max() / np.abs(G).max() == pytest.approx(1.0)


def test_comparison_detects_a_parameter_error() -> None:
    """A 1e-6 relative change of one COM offset is far above the 1e-12 threshold."""
    chain = random_chain(3, 103)
    wrong = analytic.PhysicalChain(
        chain.mass_kg, chain.com_m * np.array([1.0, 1.0 + 1e-6, 1.0]), chain.inertia_com_kgm2, chain.length_m
    )
    L = analytic.lumped_from_physical(chain)
    pc = PinocchioChain(wrong)
    psi = np.array([0.4, -1.1, 2.0])
    omega = np.array([3.0, -2.0, 5.0])
    for a_pin, a_closed in [
        (pc.mass_matrix(psi), analytic.mass_matrix(L.K, psi)),
        (pc.coriolis_matrix(psi, omega), analytic.coriolis_matrix(L.K, psi, omega)),
        (pc.gravity(psi), analytic.gravity_torque(L.M, psi)),
    ]:
        assert np.abs(a_pin - a_closed).max() / np.abs(a_closed).max() > 1e3 * TOL


def single_pendulum() -> analytic.PhysicalChain:
    return analytic.PhysicalChain(mass_kg=[2.0], com_m=[0.3], inertia_com_kgm2=[0.01], length_m=[0.6])


def test_reaction_single_pendulum_at_rest() -> None:
    ch = single_pendulum()
    m, g = float(ch.mass_kg[0]), ch.gravity_mps2
    F = PinocchioChain(ch).joint_reaction_forces([0.0], [0.0], [0.0])
    assert F.shape == (1, 2)
    np.testing.assert_allclose(F, [[0.0, m * g]], rtol=0, atol=1e-12 * m * g)


def test_reaction_single_pendulum_swinging() -> None:
    """Through the bottom: pivot pulls up with m g + m s omega^2 (centripetal, towards the pivot).

    At a general state, F = m (a_COM - g_vec) in the world frame, with
    a_COM = s alpha (cos psi, sin psi) + s omega^2 (-sin psi, cos psi).
    """
    ch = single_pendulum()
    m, s, g = float(ch.mass_kg[0]), float(ch.com_m[0]), ch.gravity_mps2
    pc = PinocchioChain(ch)
    omega = 3.0
    F = pc.joint_reaction_forces([0.0], [omega], [0.0])
    np.testing.assert_allclose(F, [[0.0, m * g + m * s * omega**2]], rtol=0, atol=1e-12 * m * g)
    for psi, w, a in [(0.5, 3.0, 1.0), (-2.0, -4.0, 7.0), (np.pi / 2, 0.0, 0.0)]:
        c, sn = np.cos(psi), np.sin(psi)
        a_com = s * a * np.array([c, sn]) + s * w**2 * np.array([-sn, c])
        expected = m * a_com + m * np.array([0.0, g])
        np.testing.assert_allclose(pc.joint_reaction_forces([psi], [w], [a])[0], expected, rtol=0, atol=1e-12 * m * g)


def test_reaction_forces_chain_newton() -> None:
    """N = 3: force at joint i = sum_{k>=i} m_k (a_COM,k - g_vec) (Newton for the subtree)."""
    ch = random_chain(3, 103)
    m, s, ell, g = ch.mass_kg, ch.com_m, ch.length_m, ch.gravity_mps2
    pc = PinocchioChain(ch)
    rng = np.random.default_rng(5)
    n = ch.n_links

    def acc(psi: np.ndarray, w: np.ndarray, a: np.ndarray, r: float, j: int) -> np.ndarray:
        """Acceleration [m/s^2] of the point at distance r along link j, excluding its parent links."""
        c, sn = np.cos(psi[j]), np.sin(psi[j])
        return r * a[j] * np.array([c, sn]) + r * w[j] ** 2 * np.array([-sn, c])

    for _ in range(50):
        psi = rng.uniform(-np.pi, np.pi, n)
        w = rng.uniform(-10.0, 10.0, n)
        a = rng.uniform(-50.0, 50.0, n)
        a_com = [sum(acc(psi, w, a, ell[j], j) for j in range(k)) + acc(psi, w, a, s[k], k) for k in range(n)]
        expected = np.array(
            [sum(m[k] * (a_com[k] + np.array([0.0, g])) for k in range(i, n)) for i in range(n)]
        )
        F = pc.joint_reaction_forces(psi, w, a)
        assert F.shape == (n, 2)
        np.testing.assert_allclose(F, expected, rtol=0, atol=1e-12 * np.abs(expected).max())


def test_outputs_are_copies() -> None:
    """Returned arrays must not alias pinocchio.Data (the next call would overwrite them)."""
    pc = PinocchioChain(random_chain(2, 102))
    M1 = pc.mass_matrix(np.array([0.1, 0.2]))
    M1_saved = M1.copy()
    C1 = pc.coriolis_matrix(np.array([0.1, 0.2]), np.array([1.0, -1.0]))
    C1_saved = C1.copy()
    pc.mass_matrix(np.array([2.0, -1.0]))
    pc.coriolis_matrix(np.array([2.0, -1.0]), np.array([5.0, 3.0]))
    np.testing.assert_array_equal(M1, M1_saved)
    np.testing.assert_array_equal(C1, C1_saved)
