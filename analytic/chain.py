"""Chain parameters of a planar N-link physical pendulum and its closed-form matrices.

Absolute angles psi_i (rad) are measured from the downward vertical; link i hangs
from joint i, which sits at the end of link i-1 (joint 1 on the frame).

Physical set, per link i (SI):
    m_i  mass [kg], s_i pivot->COM distance [m], J_i inertia about the COM [kg m^2],
    l_i  joint->joint length [m] (unused for the last link's dynamics).

Lumped set (eq. 2 of Awrejcewicz & Kudra), with tail mass t_i = sum_{k>i} m_k and
a_i = m_i s_i + t_i l_i [kg m]:

    B_i  = J_i + m_i s_i^2 + t_i l_i^2          [kg m^2]
    N_ij = l_i a_j            (i < j)            [kg m^2]
    M_i  = g a_i                                 [N m]

so that, with K = M(psi=0) (K_ii = B_i, K_ij = K_ji = N_ij),

    mass matrix        M(psi)_ij = K_ij cos(psi_i - psi_j)
    velocity terms     S(psi)_ij = K_ij sin(psi_i - psi_j)     (S psi_dot^2)
    gravity            G_i       = M_i sin psi_i
    M psi_ddot + S psi_dot^2 + tau_R + G = tau_ext.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

STANDARD_GRAVITY_MPS2 = 9.81


class RealisabilityError(ValueError):
    """A lumped parameter set that no physical chain of rigid links realises."""


def _vec(x: ArrayLike) -> Array:
    return np.atleast_1d(np.asarray(x, dtype=float)).copy()


@dataclass(frozen=True)
class PhysicalChain:
    """Per-link physical parameters (SI). See the module docstring."""

    mass_kg: Array
    com_m: Array
    inertia_com_kgm2: Array
    length_m: Array
    gravity_mps2: float = STANDARD_GRAVITY_MPS2

    def __post_init__(self) -> None:
        for name in ("mass_kg", "com_m", "inertia_com_kgm2", "length_m"):
            object.__setattr__(self, name, _vec(getattr(self, name)))
        n = self.mass_kg.size
        for name in ("com_m", "inertia_com_kgm2", "length_m"):
            if getattr(self, name).size != n:
                raise ValueError(f"{name} has {getattr(self, name).size} entries, expected {n}")

    @property
    def n_links(self) -> int:
        return int(self.mass_kg.size)

    @property
    def tail_mass_kg(self) -> Array:
        """t_i = sum_{k>i} m_k [kg]."""
        m = self.mass_kg
        return np.concatenate([np.cumsum(m[::-1])[::-1][1:], [0.0]])

    @property
    def first_moment_kgm(self) -> Array:
        """a_i = m_i s_i + t_i l_i [kg m]."""
        return self.mass_kg * self.com_m + self.tail_mass_kg * self.length_m


@dataclass(frozen=True)
class LumpedChain:
    """Lumped closed-form parameters (SI): B [kg m^2], N (upper triangle) [kg m^2], M [N m].

    ``K`` is the symmetric matrix M(psi=0): diagonal B_i, off-diagonal N_ij.
    ``gravity_mps2`` is needed only to convert back to lengths (l_i = g N_{i,i+1} / M_{i+1}).
    """

    K: Array
    M: Array
    gravity_mps2: float = STANDARD_GRAVITY_MPS2
    _checked: bool = field(default=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        K = np.atleast_2d(np.asarray(self.K, dtype=float)).copy()
        M = _vec(self.M)
        n = M.size
        if K.shape != (n, n):
            raise ValueError(f"K has shape {K.shape}, expected ({n}, {n})")
        if not np.allclose(K, K.T, rtol=0, atol=1e-15 * max(1.0, np.abs(K).max())):
            raise ValueError("K must be symmetric")
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "M", M)

    @classmethod
    def from_paper_set(
        cls,
        B: ArrayLike,
        N: dict[tuple[int, int], float] | Array,
        M: ArrayLike,
        gravity_mps2: float = STANDARD_GRAVITY_MPS2,
    ) -> "LumpedChain":
        """Build from B_i, N_ij (i<j, 1-based keys or an upper-triangular array) and M_i.

        ``M`` may omit the last entry (n >= 3); it is then derived as the paper does for
        N = 3, M_n = M_{n-1} N_{1n} / N_{1,n-1}.
        """
        B = _vec(B)
        n = B.size
        K = np.diag(B)
        if isinstance(N, dict):
            for (i, j), v in N.items():
                K[i - 1, j - 1] = K[j - 1, i - 1] = float(v)
        else:
            Nu = np.triu(np.asarray(N, dtype=float), 1)
            K = K + Nu + Nu.T
        M = _vec(M)
        if M.size == n - 1 and n >= 3:
            if K[0, n - 2] == 0.0:
                raise ValueError(f"M has {n - 1} entries, so M{n} = M{n - 1} N1{n} / N1{n - 1} is derived, "
                                 f"but N1{n - 1} = 0: give all {n} entries of M")
            M = np.append(M, M[-1] * K[0, n - 1] / K[0, n - 2])
        if M.size != n:
            raise ValueError(f"M has {M.size} entries, expected {n} (or {n - 1} with n >= 3)")
        return cls(K=K, M=M, gravity_mps2=gravity_mps2)

    @property
    def n_links(self) -> int:
        return int(self.M.size)

    @property
    def B(self) -> Array:
        return np.diag(self.K).copy()

    def N(self, i: int, j: int) -> float:
        """N_ij with 1-based indices."""
        return float(self.K[i - 1, j - 1])

    @property
    def first_moment_kgm(self) -> Array:
        """a_i = M_i / g [kg m]."""
        return self.M / self.gravity_mps2

    @property
    def length_m(self) -> Array:
        """Joint->joint lengths l_i = N_{i,i+1} / a_{i+1} [m]; the last one is NaN (free)."""
        a = self.first_moment_kgm
        n = self.n_links
        ell = np.full(n, np.nan)
        for i in range(n - 1):
            ell[i] = self.K[i, i + 1] / a[i + 1]
        return ell

    def structure_residual(self) -> float:
        """max_{i<j} |N_ij - l_i a_j| / max|N|: 0 for a set that has the chain's rank-one structure."""
        n = self.n_links
        if n < 3:
            return 0.0
        a, ell = self.first_moment_kgm, self.length_m
        scale = max(np.abs(self.K[np.triu_indices(n, 1)]).max(), 1e-300)
        return max(abs(self.K[i, j] - ell[i] * a[j]) / scale for i in range(n) for j in range(i + 1, n))


def lumped_from_physical(chain: PhysicalChain) -> LumpedChain:
    """(m, s, J, l) -> (B, N, M): B_i = J_i + m_i s_i^2 + t_i l_i^2, N_ij = l_i a_j, M_i = g a_i."""
    m, s, J, ell = chain.mass_kg, chain.com_m, chain.inertia_com_kgm2, chain.length_m
    t, a = chain.tail_mass_kg, chain.first_moment_kgm
    n = chain.n_links
    K = np.diag(J + m * s**2 + t * ell**2)
    for i in range(n):
        for j in range(i + 1, n):
            K[i, j] = K[j, i] = ell[i] * a[j]
    return LumpedChain(K=K, M=chain.gravity_mps2 * a, gravity_mps2=chain.gravity_mps2)


def check_realisable(lumped: LumpedChain, structure_rtol: float = 1e-6) -> None:
    """Raise RealisabilityError unless M(0) is positive definite, all a_i > 0 and N_ij = l_i a_j."""
    try:
        np.linalg.cholesky(lumped.K)
    except np.linalg.LinAlgError:
        ev = np.linalg.eigvalsh(lumped.K)
        raise RealisabilityError(
            f"mass matrix M(psi=0) is not positive definite (smallest eigenvalue {ev[0]:.4g} kg m^2)"
        ) from None
    a = lumped.first_moment_kgm
    if np.any(a <= 0):
        k = int(np.argmax(a <= 0)) + 1
        raise RealisabilityError(f"M_{k} = {lumped.M[k - 1]:.4g} N m must be > 0 (a hanging chain)")
    res = lumped.structure_residual()
    if res > structure_rtol:
        raise RealisabilityError(
            f"N_ij is not of the chain form l_i a_j (relative mismatch {res:.3g} > {structure_rtol})"
        )


def physical_from_lumped(
    lumped: LumpedChain, last_length_m: float | None = None, mass_kg: ArrayLike | None = None
) -> PhysicalChain:
    """One physical chain realising a lumped set (the masses are free: an n-parameter family).

    Lengths follow from l_i = N_{i,i+1}/a_{i+1}. Given masses, s_i = (a_i - t_i l_i)/m_i and
    J_i = B_i - t_i l_i^2 - m_i s_i^2. Without masses, they are chosen to maximise
    min_i min(J_i, m_i s_i |s_i|) / B_i: the member farthest from both degenerate ends (a
    point mass, J_i = 0, and a link balanced on its pivot, s_i = 0), found by a small
    deterministic optimisation over log-masses. For one link this gives J = m s^2 = B/2. ``last_length_m`` sets l_n (it does
    not enter the dynamics; default 2 s_n).
    """
    check_realisable(lumped)
    a, B = lumped.first_moment_kgm, lumped.B
    ell = lumped.length_m.copy()

    def members(m: Array) -> tuple[Array, Array]:
        t = np.concatenate([np.cumsum(m[::-1])[::-1][1:], [0.0]])
        l_dyn = np.where(np.isnan(ell), 0.0, ell)
        s = (a - t * l_dyn) / m
        J = B - t * l_dyn**2 - m * s**2
        return s, J

    if mass_kg is None:
        m = _balanced_masses(a, B, np.where(np.isnan(ell), 0.0, ell), members)
    else:
        m = _vec(mass_kg)
    s, J = members(m)
    if np.any(J < 0) or np.any(m <= 0):
        raise RealisabilityError(
            "no chain with these masses realises the lumped set (negative inertia about the COM)"
        )
    if np.isnan(ell[-1]):
        ell[-1] = 2.0 * s[-1] if last_length_m is None else float(last_length_m)
    return PhysicalChain(m, s, J, ell, lumped.gravity_mps2)


def _balanced_masses(a: Array, B: Array, ell: Array, members) -> Array:
    """Masses maximising tau = min_i min(J_i, m_i s_i |s_i|)/B_i (see physical_from_lumped).

    Start: backward greedy, each link split evenly, J_i = m_i s_i^2 = (B_i - t_i l_i^2)/2;
    then SLSQP on (log m, tau) with the smooth constraints J_i/B_i >= tau, m_i s_i|s_i|/B_i >= tau.
    """
    from scipy.optimize import minimize

    n = a.size

    def score(m: Array) -> float:
        s, J = members(m)
        return float(np.min(np.minimum(J, m * s * np.abs(s)) / B))

    m0 = np.empty(n)
    t = 0.0
    for i in range(n - 1, -1, -1):
        b = a[i] - t * ell[i]
        room = B[i] - t * ell[i] ** 2
        m0[i] = 2.0 * b * b / room if room > 0 and b != 0 else max(a[i] ** 2 / B[i], 1e-6)
        t += m0[i]

    def cons(z: Array) -> Array:
        m = np.exp(z[:n])
        s, J = members(m)
        return np.concatenate([J / B - z[n], m * s * np.abs(s) / B - z[n]])

    z0 = np.append(np.log(m0), min(score(m0), 0.5))
    best = m0
    sol = minimize(lambda z: -z[n], z0, method="SLSQP", constraints=[{"type": "ineq", "fun": cons}],
                   options={"maxiter": 500, "ftol": 1e-12})
    if np.all(np.isfinite(sol.x)) and score(np.exp(sol.x[:n])) > score(best):
        best = np.exp(sol.x[:n])
    return best


def mass_matrix(K: Array, psi: Array) -> Array:
    """M(psi)_ij = K_ij cos(psi_i - psi_j) [kg m^2]."""
    d = psi[:, None] - psi[None, :]
    return K * np.cos(d)


def velocity_matrix(K: Array, psi: Array) -> Array:
    """S(psi)_ij = K_ij sin(psi_i - psi_j) [kg m^2]; generalised velocity force S psi_dot^2 [N m]."""
    d = psi[:, None] - psi[None, :]
    return K * np.sin(d)


def coriolis_matrix(K: Array, psi: Array, omega: Array) -> Array:
    """C(psi, psi_dot) with C psi_dot = S psi_dot^2, i.e. C = S diag(psi_dot) [kg m^2/s]."""
    return velocity_matrix(K, psi) * omega[None, :]


def gravity_torque(Mg: Array, psi: Array) -> Array:
    """G_i = M_i sin psi_i [N m]."""
    return Mg * np.sin(psi)


def kinetic_energy(K: Array, psi: Array, omega: Array) -> float:
    """T = 1/2 psi_dot^T M(psi) psi_dot [J]."""
    return 0.5 * float(omega @ mass_matrix(K, psi) @ omega)


def potential_energy(Mg: Array, psi: Array) -> float:
    """V = sum_i M_i (1 - cos psi_i) [J], zero hanging at rest."""
    return float(np.sum(Mg * (1.0 - np.cos(psi))))


def energy(K: Array, Mg: Array, psi: Array, omega: Array) -> float:
    """Mechanical energy T + V [J]."""
    return kinetic_energy(K, psi, omega) + potential_energy(Mg, psi)


def reaction_forces(chain: PhysicalChain, psi: Array, omega: Array, alpha: Array) -> Array:
    """Force F_j [N] (world x, y; y up) that link j-1 (or the frame) exerts on links j..n.

    With e(psi) = (sin psi, -cos psi), e'' = alpha (cos psi, sin psi) - omega^2 e and the tail
    mass m_j^tail = sum_{k>=j} m_k:
        F_j = sum_{i>=j} a_i e''_i + m_j^tail sum_{i<j} l_i e''_i + m_j^tail (0, g).
    Returns an (n, 2) array.
    """
    psi, omega, alpha = (np.asarray(v, float) for v in (psi, omega, alpha))
    a = chain.first_moment_kgm
    tail = np.cumsum(chain.mass_kg[::-1])[::-1]
    ell = np.nan_to_num(chain.length_m)
    e2 = np.column_stack([alpha * np.cos(psi) - omega**2 * np.sin(psi),
                          alpha * np.sin(psi) + omega**2 * np.cos(psi)])
    n = chain.n_links
    out = np.empty((n, 2))
    for j in range(n):
        coef = np.where(np.arange(n) >= j, a, tail[j] * ell)
        out[j] = coef @ e2 + tail[j] * np.array([0.0, chain.gravity_mps2])
    return out
