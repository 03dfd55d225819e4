"""The constrained field of a chain with active contacts (compiled).

Modes
-----
The contacts of ``analytic.limiters`` (gaps g_k(psi) >= 0, Jacobians J_k, velocity terms
Jdot_k psi_dot) are either FREE (watched for g_k crossing zero downwards) or ACTIVE
(permanent contact: the trajectory slides on g_k = 0). With the active set S,

    M psi_ddot = f(t, psi, psi_dot) + J_S^T lambda_S                          (1)
    J_S psi_ddot + Jdot_S psi_dot = -2 beta g_S_dot - beta^2 g_S                (2)

    lambda_S = -(J_S M^-1 J_S^T)^-1 (J_S a0 + Jdot_S psi_dot + 2 beta g_S_dot + beta^2 g_S),
    a0 = M^-1 f  (the unconstrained acceleration of ``analytic.dynamics``).

lambda_k >= 0 is the obstacle's reaction [N for a point contact, N m for an angle stop],
pushing along +J_k^T (the side where g grows); beta [1/s] is a small Baumgarte term that
only acts on drift (g_S and g_S_dot are zero on the exact solution). A contact DETACHES
when its lambda crosses zero downwards.

Kernels: ``gap`` (g, g_dot and Jdot psi_dot of one contact), ``constrained_rhs`` (the
right-hand side (1)-(2) with the reactions lambda_S), and the stages of a DOP853 step over
that field (``stages``, the tableau of ``dop853``): the step and its dense output.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ._dop853_steps import stage_sum
from .chain import Array
from .dop853 import N_STAGES
from .kernel_select import rhs_free_sized, rhs_sized
from .layout import coupling_offset, coupling_offset_nb


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True)
def gap(G, k, n, y, J):
    """(g, g_dot, Jdot psi_dot) of contact k at state y; J (n,) filled with dg/dpsi."""
    nx = G[k, 2 * n]
    ny = G[k, 2 * n + 1]
    g = G[k, 2 * n + 2]
    gd = 0.0
    jd = 0.0
    for i in range(n):
        s = np.sin(y[i])
        c = np.cos(y[i])
        r = G[k, n + i]
        a = G[k, i]
        g += a * y[i] + r * (nx * s - ny * c)
        ji = a + r * (nx * c + ny * s)
        J[i] = ji
        w = y[n + i]
        gd += ji * w
        jd += r * (-nx * s + ny * c) * w * w
    return g, gd, jd


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True)
def chol(A, n):
    """In-place Cholesky factor L (lower triangle) of the SPD matrix A (n x n)."""
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= A[j, k] * A[j, k]
        d = np.sqrt(s)
        A[j, j] = d
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= A[i, k] * A[j, k]
            A[i, j] = s / d


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True)
def chol_solve(L, n, b):
    """Solve L L^T x = b in place."""
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * b[k]
        b[i] = s / L[i, i]
    for i in range(n - 1, -1, -1):
        s = b[i]
        for k in range(i + 1, n):
            s -= L[k, i] * b[k]
        b[i] = s / L[i, i]


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True)
def constrained_rhs(t, y, out, p, work, G, act, beta, lam, n2=None):
    """Constrained right-hand side (1)-(2); lam[:len(act)] receives lambda_S. n2, where given,
    the state's ``dop853.state_token``: the free field then compiles its n's kernel only
    (``kernel_select.rhs_sized``)."""
    rhs_sized(n2, t, y, out, p, work)
    if G is not None:  # G None: no contacts (pruned at compile time)
        if act.size:
            add_reactions(y, out, p, G, act, beta, lam)


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True)
def add_reactions(y, out, p, G, act, beta, lam):
    """Add M^-1 J_S^T lambda_S to the free accelerations out[n:] (eqs. 1-2); lam[:m] = lambda_S.

    Callers evaluate ``rhs_into`` themselves and call this only when the active set is not
    empty: the free integrator's field is then ``rhs_into`` called directly (a compiled call
    carrying the contact arrays costs ~80 ns per evaluation, 2/3 of the free field itself)."""
    m = act.size
    n = int(p[0])
    M = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            M[i, j] = p[1 + i * n + j] * np.cos(y[i] - y[j])
    oR = coupling_offset_nb(n)
    for j in range(1, n):  # the rotor couplings (``analytic.layout``)
        M[j - 1, j] += p[oR + j]
        M[j, j - 1] += p[oR + j]
    Jt = np.empty((n, m))
    rv = np.empty(m)
    J = np.empty(n)
    for q in range(m):
        g, gd, jd = gap(G, act[q], n, y, J)
        acc = 0.0
        for i in range(n):
            Jt[i, q] = J[i]
            acc += J[i] * out[n + i]
        rv[q] = -(acc + jd + 2.0 * beta * gd + beta * beta * g)
    chol(M, n)
    Y = Jt.copy()
    for q in range(m):
        chol_solve(M, n, Y[:, q])
    A = np.empty((m, m))
    for a in range(m):
        for b in range(m):
            s = 0.0
            for i in range(n):
                s += Jt[i, a] * Y[i, b]
            A[a, b] = s
    chol(A, m)
    lv = rv.copy()
    chol_solve(A, m, lv)
    for q in range(m):
        lam[q] = lv[q]
    for i in range(n):
        s = 0.0
        for q in range(m):
            s += Y[i, q] * lv[q]
        out[n + i] += s


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True, _nrt=False)
def free_stages(s0, s1, t, y, h, Kst, ynew, ytmp, C, p, n2):
    """``stages`` over the free field without effects (``rhs_free``, the kernel of n = n2 / 2
    only where n2 is a ``dop853.state_token``: ``kernel_select``): no array allocated,
    compiled without reference counting (the rows K_s are then views at no cost)."""
    for s in range(s0, s1):
        arg = ynew if s == N_STAGES else ytmp  # no reference count to take here
        stage_sum(Kst, s, y, h, arg, n2)
        rhs_free_sized(n2, t + C[s] * h, arg, Kst[s], p)


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True)
def stages(s0, s1, t, y, h, Kst, ynew, ytmp, C, p, work, G, act, beta, lam, n2):
    """Stages s0 <= s < s1 of the DOP853 step from (t, y) over the field with the active set,

        K_s = f(t + C_s h, y + h sum_{j<s} A_sj K_j),

    stage 12 (A[12] = B, C[12] = 1: the step's end) into ``ynew``, the others into ``ytmp``;
    n2 the state's size. The one place a step and its dense output evaluate the field (the
    kernels are called from here only). Without effects and with no contact active, the
    stages are ``free_stages`` (the stepping loop calls that directly for the free field: this
    call's dozen array arguments cost two atomic reference-count operations each)."""
    if work is None:
        if G is None:
            free_stages(s0, s1, t, y, h, Kst, ynew, ytmp, C, p, n2)
            return
        if act.size == 0:
            free_stages(s0, s1, t, y, h, Kst, ynew, ytmp, C, p, n2)
            return
    for s in range(s0, s1):
        if s == N_STAGES:
            stage_sum(Kst, s, y, h, ynew, n2)
            rhs_sized(n2, t + h, ynew, Kst[s], p, work)
            if G is not None:
                if act.size:
                    add_reactions(ynew, Kst[s], p, G, act, beta, lam)
        else:
            stage_sum(Kst, s, y, h, ytmp, n2)
            rhs_sized(n2, t + C[s] * h, ytmp, Kst[s], p, work)
            if G is not None:
                if act.size:
                    add_reactions(ytmp, Kst[s], p, G, act, beta, lam)


def mass_matrix_p(p: Array, psi: Array) -> Array:
    """M(psi) [kg m^2] of the packed model p: K o cos(psi_i - psi_j) plus the rotor couplings."""
    n = int(p[0])
    K = p[1:1 + n * n].reshape(n, n)
    M = K * np.cos(psi[:n, None] - psi[None, :n])
    R = p[coupling_offset(n) + 1:coupling_offset(n) + n]
    M[np.arange(1, n), np.arange(n - 1)] += R
    M[np.arange(n - 1), np.arange(1, n)] += R
    return M
