"""Right-hand side of the chain's first-order equations and its analytic Jacobian.

State x = (psi, psi_dot) in R^{2n} [rad, rad/s]. With the closed-form matrices of
``analytic.chain`` and the joint resistance of ``analytic.resistance``,

    psi_ddot = M(psi)^{-1} ( e_1 M_e(t) - S(psi) psi_dot^2 - D^T M_R(D psi_dot) - G(psi) ).

Jacobian (alpha = psi_ddot, C = K o cos(dpsi), S = K o sin(dpsi)):

    d psi_ddot / d psi   = M^{-1} ( -diag(C w^2) + C diag(w^2) - diag(M_i cos psi_i)
                                    - S diag(alpha) + diag(S alpha) )        (w = psi_dot)
    d psi_ddot / d psi_dot = M^{-1} ( -2 S diag(psi_dot) - D^T diag(M_R'(D psi_dot)) D )
    d psi_ddot / d t       = M^{-1} e_1 dM_e/dt

The kernels are compiled with numba; ``ChainModel`` bundles the parameter arrays they take.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numba as nb
import numpy as np

from .chain import Array, LumpedChain
from .forcing import Forcing, NoForcing
from .resistance import JointResistance

TWO_OVER_PI = 2.0 / np.pi


@nb.njit(cache=True)
def _cholesky_solve(A: Array, b: Array) -> Array:
    """Solve A x = b for symmetric positive definite A (in-place Cholesky on a copy)."""
    n = b.size
    L = np.zeros((n, n))
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        L[j, j] = np.sqrt(s)
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / L[j, j]
    y = np.empty(n)
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * y[k]
        y[i] = s / L[i, i]
    x = np.empty(n)
    for i in range(n - 1, -1, -1):
        s = y[i]
        for k in range(i + 1, n):
            s -= L[k, i] * x[k]
        x[i] = s / L[i, i]
    return x


@nb.njit(cache=True)
def _generalised_force(t, x, K, Mg, T, eps, c, force):
    """Return (M(psi), r, C, S, slope) with M psi_ddot = r. ``force`` = (tau_const, q, omega, phi)."""
    n = Mg.size
    psi = x[:n]
    om = x[n:]
    Mm = np.empty((n, n))
    C = np.empty((n, n))
    S = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            d = psi[i] - psi[j]
            cd = np.cos(d)
            sd = np.sin(d)
            C[i, j] = K[i, j] * cd
            S[i, j] = K[i, j] * sd
            Mm[i, j] = C[i, j]
    r = np.empty(n)
    for i in range(n):
        s = Mg[i] * np.sin(psi[i])
        for j in range(n):
            s += S[i, j] * om[j] * om[j]
        r[i] = -s
    # joint resistance on relative velocities, mapped by D^T
    slope = np.empty(n)
    prev = 0.0
    mr_prev = 0.0
    for j in range(n):
        w = om[j] - prev
        prev = om[j]
        ew = eps[j] * w
        mr = T[j] * TWO_OVER_PI * np.arctan(ew) + c[j] * w
        slope[j] = T[j] * TWO_OVER_PI * eps[j] / (1.0 + ew * ew) + c[j]
        r[j] -= mr
        if j > 0:
            r[j - 1] += mr
        mr_prev = mr
    r[0] += force[0] + force[1] * np.sin(force[2] * t + force[3])
    return Mm, r, C, S, slope


@nb.njit(cache=True)
def chain_rhs(t, x, K, Mg, T, eps, c, force):
    """dx/dt for x = (psi, psi_dot)."""
    n = Mg.size
    Mm, r, C, S, slope = _generalised_force(t, x, K, Mg, T, eps, c, force)
    acc = _cholesky_solve(Mm, r)
    out = np.empty(2 * n)
    out[:n] = x[n:]
    out[n:] = acc
    return out


@nb.njit(cache=True)
def chain_jacobian(t, x, K, Mg, T, eps, c, force):
    """(d f/d x [2n x 2n], d f/d t [2n]) of ``chain_rhs``."""
    n = Mg.size
    psi = x[:n]
    om = x[n:]
    Mm, r, C, S, slope = _generalised_force(t, x, K, Mg, T, eps, c, force)
    acc = _cholesky_solve(Mm, r)
    Rp = np.zeros((n, n))  # d r / d psi (including -dM/dpsi alpha)
    Rw = np.zeros((n, n))  # d r / d psi_dot
    Sa = S @ acc
    Cw2 = C @ (om * om)
    for i in range(n):
        for k in range(n):
            Rp[i, k] = C[i, k] * om[k] * om[k] - S[i, k] * acc[k]
            Rw[i, k] = -2.0 * S[i, k] * om[k]
        Rp[i, i] += -Cw2[i] - Mg[i] * np.cos(psi[i]) + Sa[i]
    # D^T diag(slope) D : tridiagonal
    for j in range(n):
        Rw[j, j] -= slope[j]
        if j > 0:
            Rw[j - 1, j - 1] -= slope[j]
            Rw[j - 1, j] += slope[j]
            Rw[j, j - 1] += slope[j]
    Jf = np.zeros((2 * n, 2 * n))
    for i in range(n):
        Jf[i, n + i] = 1.0
    for k in range(n):
        colp = _cholesky_solve(Mm, Rp[:, k].copy())
        colw = _cholesky_solve(Mm, Rw[:, k].copy())
        for i in range(n):
            Jf[n + i, k] = colp[i]
            Jf[n + i, n + k] = colw[i]
    e1 = np.zeros(n)
    e1[0] = force[1] * force[2] * np.cos(force[2] * t + force[3])
    dt = np.zeros(2 * n)
    dt[n:] = _cholesky_solve(Mm, e1)
    return Jf, dt


@dataclass
class ChainModel:
    """Everything the compiled kernels need: lumped chain, joint resistance, forcing.

    ``arrays(tau_const)`` returns the argument tuple (K, Mg, T, eps, c, force) of
    ``chain_rhs``/``chain_jacobian`` with a constant torque tau_const [N m] on link 1 added
    to the forcing's sine term.
    """

    lumped: LumpedChain
    resistance: JointResistance
    forcing: Forcing = field(default_factory=NoForcing)

    def __post_init__(self) -> None:
        if self.resistance.n_joints != self.lumped.n_links:
            raise ValueError(
                f"resistance has {self.resistance.n_joints} joints, chain has {self.lumped.n_links} links"
            )

    @property
    def n_links(self) -> int:
        return self.lumped.n_links

    def arrays(self, tau_const: float = 0.0) -> tuple:
        q, w, p = self.forcing.sine_parameters()
        r = self.resistance
        return (
            np.ascontiguousarray(self.lumped.K),
            np.ascontiguousarray(self.lumped.M),
            np.ascontiguousarray(r.dry_torque_nm),
            np.ascontiguousarray(r.eps_s),
            np.ascontiguousarray(r.viscous_nms),
            np.array([tau_const, q, w, p]),
        )

    def rhs(self, t: float, x: Array) -> Array:
        """dx/dt at time t [s] (forcing evaluated at t)."""
        return chain_rhs(t, np.asarray(x, float), *self.arrays(self.forcing.segment_value(t, t)))

    def jacobian(self, t: float, x: Array) -> Array:
        """d f / d x at time t (away from switching instants)."""
        return chain_jacobian(t, np.asarray(x, float), *self.arrays(self.forcing.segment_value(t, t)))[0]
