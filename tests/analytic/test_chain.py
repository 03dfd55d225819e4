"""Closed-form chain: lumped <-> physical, realisability, eq. 2 for N = 3, Jacobian."""

from __future__ import annotations

import numpy as np
import pytest

from analytic import (
    ChainModel,
    JointResistance,
    LumpedChain,
    RealisabilityError,
    SineForcing,
    chain_jacobian,
    chain_rhs,
    check_realisable,
    lumped_from_physical,
    mass_matrix,
    physical_from_lumped,
    velocity_matrix,
)
from tests.conftest import c1_lumped, random_chain


@pytest.mark.parametrize("n", [1, 2, 3, 5, 10])
def test_lumped_physical_round_trip(n: int) -> None:
    phys = random_chain(n, n)
    L = lumped_from_physical(phys)
    check_realisable(L)
    # lengths are recovered exactly (l_i = N_{i,i+1}/a_{i+1}); the masses are free
    np.testing.assert_allclose(L.length_m[:-1], phys.length_m[:-1], rtol=1e-12)
    back = physical_from_lumped(L)
    L2 = lumped_from_physical(back)
    np.testing.assert_allclose(L2.K, L.K, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(L2.M, L.M, rtol=1e-12)
    # with the original masses given, the original chain comes back
    same = physical_from_lumped(L, phys.length_m[-1], phys.mass_kg)
    np.testing.assert_allclose(same.com_m, phys.com_m, rtol=1e-10)
    np.testing.assert_allclose(same.inertia_com_kgm2, phys.inertia_com_kgm2, rtol=1e-8, atol=1e-14)


def test_c1_lengths_match_engine_notes() -> None:
    L = c1_lumped()
    # l1 = g N12/M2, l2 = l1 N23/N13 (17.24 cm, 22.17 cm for C1)
    assert L.length_m[0] == pytest.approx(0.1724, abs=5e-5)
    assert L.length_m[1] == pytest.approx(0.2217, abs=5e-5)
    # M3 = M2 N13/N12 (paper, eq. 2)
    assert L.M[2] == pytest.approx(6.3313 * 199.92 / 1112.6, rel=1e-12)
    phys = physical_from_lumped(L)
    assert np.all(phys.inertia_com_kgm2 > 0) and np.all(phys.com_m > 0)


def test_realisability_rejects_non_positive_definite() -> None:
    L = c1_lumped()
    K = L.K.copy()
    K[0, 1] = K[1, 0] = 1.2 * np.sqrt(K[0, 0] * K[1, 1])  # |N12| > sqrt(B1 B2)
    with pytest.raises(RealisabilityError, match="positive definite"):
        check_realisable(LumpedChain(K, L.M))
    with pytest.raises(RealisabilityError, match="M_2"):
        check_realisable(LumpedChain(L.K, L.M * np.array([1, -1, 1])))


def test_realisability_rejects_inconsistent_structure() -> None:
    L = c1_lumped()
    M = L.M.copy()
    M[2] *= 1.3  # violates M3 = M2 N13/N12
    with pytest.raises(RealisabilityError, match="chain form"):
        check_realisable(LumpedChain(L.K, M))


def test_matrices_are_the_paper_eq2() -> None:
    L = c1_lumped()
    B, N12, N13, N23 = L.B, L.N(1, 2), L.N(1, 3), L.N(2, 3)
    psi = np.array([0.3, -1.1, 2.0])
    c = lambda i, j: np.cos(psi[i] - psi[j])  # noqa: E731
    s = lambda i, j: np.sin(psi[i] - psi[j])  # noqa: E731
    M_paper = np.array([[B[0], N12 * c(0, 1), N13 * c(0, 2)],
                        [N12 * c(0, 1), B[1], N23 * c(1, 2)],
                        [N13 * c(0, 2), N23 * c(1, 2), B[2]]])
    S_paper = np.array([[0, N12 * s(0, 1), N13 * s(0, 2)],
                        [-N12 * s(0, 1), 0, N23 * s(1, 2)],
                        [-N13 * s(0, 2), -N23 * s(1, 2), 0]])
    np.testing.assert_allclose(mass_matrix(L.K, psi), M_paper, rtol=1e-15)
    np.testing.assert_allclose(velocity_matrix(L.K, psi), S_paper, rtol=1e-15, atol=1e-18)


def test_rhs_is_eq2_with_eq3_resistance() -> None:
    L = c1_lumped()
    res = JointResistance.paper([0.09753, 0.01377, 0.00661], 6.77, 0.532e-3)
    model = ChainModel(L, res)
    x = np.array([0.2, -0.4, 0.9, 1.5, -0.7, 2.2])
    tau1 = 1.718
    f = chain_rhs(0.0, x, model.packed(tau1))
    psi, w = x[:3], x[3:]
    T, eps, c = res.dry_torque_nm, 6.77, 0.532e-3
    at = lambda v: (2 / np.pi) * np.arctan(eps * v)  # noqa: E731
    MR1 = T[0] * at(w[0]) + 2 * c * w[0]
    MR2 = T[1] * at(w[1] - w[0]) + c * (w[1] - w[0])
    MR3 = T[2] * at(w[2] - w[1]) + c * (w[2] - w[1])
    G = np.array([L.M[0] * np.sin(psi[0]), L.M[1] * np.sin(psi[1]), L.M[1] * L.N(1, 3) / L.N(1, 2) * np.sin(psi[2])])
    rhs = np.array([tau1, 0, 0]) - velocity_matrix(L.K, psi) @ w**2 - np.array([MR1 - MR2, MR2 - MR3, MR3]) - G
    np.testing.assert_allclose(f[3:], np.linalg.solve(mass_matrix(L.K, psi), rhs), rtol=1e-12)
    np.testing.assert_array_equal(f[:3], w)


@pytest.mark.parametrize("n", [1, 2, 3, 5])
def test_analytic_jacobian_matches_finite_differences(n: int) -> None:
    rng = np.random.default_rng(10 + n)
    L = lumped_from_physical(random_chain(n, n))
    res = JointResistance(rng.uniform(0, 0.1, n), rng.uniform(1, 50, n), rng.uniform(0, 1e-2, n))
    model = ChainModel(L, res, SineForcing(1.3, 2.1, 0.4))
    args = model.packed(0.3)
    for _ in range(5):
        x = np.concatenate([rng.uniform(-np.pi, np.pi, n), rng.uniform(-5, 5, n)])
        t = float(rng.uniform(0, 10))
        J, dt = chain_jacobian(t, x, args)
        h = 1e-6
        fd = np.column_stack([(chain_rhs(t, x + h * e, args) - chain_rhs(t, x - h * e, args)) / (2 * h)
                              for e in np.eye(2 * n)])
        fdt = (chain_rhs(t + h, x, args) - chain_rhs(t - h, x, args)) / (2 * h)
        scale = max(1.0, np.abs(J).max())
        assert np.abs(J - fd).max() / scale < 1e-7
        assert np.abs(dt - fdt).max() < 1e-6 * max(1.0, np.abs(dt).max())
