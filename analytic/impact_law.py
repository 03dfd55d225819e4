"""The impact law: generalised Newton restitution by an LCP (Moreau's form).

Impact law (generalised Newton, Moreau's form)
----------------------------------------------
At an impact the closed set C holds the contacts with |g| <= ``close_tol`` (the crossing one,
the active ones, any other touching simultaneously). With A = J_C M^-1 J_C^T and the normal
velocities before, v_n- = J_C psi_dot-, the inelastic impulse Lambda_0 solves the LCP

    w = A Lambda_0 + v_n- >= 0,  Lambda_0 >= 0,  w . Lambda_0 = 0

(small active-set enumeration), and the impulse and jump are

    Lambda = (1 + e_k) Lambda_0,k,   Delta psi_dot = M^-1 J_C^T Lambda.

For one contact this is Newton's law Delta psi_dot = -(1+e) M^-1 J^T (J M^-1 J^T)^-1 J psi_dot-
(v_n+ = -e v_n-). With a common e the kinetic energy never increases (v+ = P(v-) - e (v- - P(v-)),
P the M-orthogonal projection on the cone {J_C v >= 0}); with different e_k the rule is used
if it does not increase the energy, otherwise the common e = min_k e_k is taken; if the
rebound of one contact then drives another closed one in (v_n < 0), inelastic corrections
(the same LCP at the new velocities, again energy decreasing) follow until none does.
"""

from __future__ import annotations

import itertools

import numpy as np

from .chain import Array


def solve_lcp(A: Array, b: Array) -> Array:
    """x >= 0 with w = A x + b >= 0, x . w = 0 (A symmetric positive semi-definite, small):
    enumeration of the support, smallest supports first; projected Gauss-Seidel fallback."""
    m = b.size
    if m == 0:
        return np.zeros(0)
    scale = max(float(np.abs(A).max()), 1e-300)
    tol_w = 1e-12 * max(float(np.abs(b).max()), 1e-300)
    if np.all(b >= -tol_w):
        return np.zeros(m)
    for size in range(1, m + 1):
        for S in itertools.combinations(range(m), size):
            S = list(S)
            As = A[np.ix_(S, S)]
            if np.linalg.cond(As) > 1e12:
                continue
            xs = np.linalg.solve(As, -b[S])
            if np.any(xs < -1e-14 * max(1.0, np.abs(xs).max())):
                continue
            x = np.zeros(m)
            x[S] = np.maximum(xs, 0.0)
            w = A @ x + b
            if np.all(w >= -1e-10 * max(scale * np.abs(x).max(), np.abs(b).max())):
                return x
    x = np.zeros(m)  # projected Gauss-Seidel
    for _ in range(10000):
        for i in range(m):
            if A[i, i] > 0:
                x[i] = max(0.0, x[i] - (A[i] @ x + b[i]) / A[i, i])
    return x


def _kinetic(M: Array, v: Array) -> float:
    return 0.5 * float(v @ M @ v)


def impact_map(M: Array, Jc: Array, v: Array, e: Array) -> tuple[Array, Array]:
    """Generalised Newton impact (module docstring): (v+, Lambda) for closed contacts Jc (m, n)."""
    Minv_Jt = np.linalg.solve(M, Jc.T)
    A = Jc @ Minv_Jt
    L0 = solve_lcp(A, Jc @ v)
    L = (1.0 + e) * L0
    vp = v + Minv_Jt @ L
    if _kinetic(M, vp) > _kinetic(M, v) * (1 + 1e-13) + 1e-300:
        L = (1.0 + float(np.min(e))) * L0
        vp = v + Minv_Jt @ L
    # different e_k: the rebound of one contact may drive another one in; an inelastic
    # correction (a further projection, energy decreasing) removes that
    scale = 1e-12 * max(float(np.abs(Jc @ v).max()), 1e-300)
    for _ in range(10):
        vn = Jc @ vp
        if vn.min() >= -scale:
            break
        dL = solve_lcp(A, vn)
        L = L + dL
        vp = vp + Minv_Jt @ dL
    return vp, L
