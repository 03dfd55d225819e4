"""The parameter forcing of the variational equations: d r / d p - (d M / d p) alpha.

For the base section of the kernels' parameter vector p (``dynamics`` module docstring),
with alpha = psi_ddot held, M alpha = r and w = psi_dot, the column e of Q is

    d alpha / d p_e = M^{-1} (d r / d p_e - (d M / d p_e) alpha) = M^{-1} Q_e

(the entries are listed in ``analytic.sensitivity``'s module docstring; the rotor coupling R_j
and the joint-torque input A_i, B_i of ``analytic.layout`` as well). Shared by the
general variational field (``sensitivity.sensitivity_field``) and the generated free ones
(``_sensitivity_free``).
"""

from __future__ import annotations

import numba as nb
import numpy as np

TWO_OVER_PI = 2.0 / np.pi


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True, _nrt=False)
def parameter_forces(t, x, p, acc, work, Q):
    """Q[:, e] = d r / d p_e - (d M / d p_e) alpha for the base entries e of p (see the module
    docstring); entries that never enter (n, the lower triangle of K) are left as they are
    (zero from the caller). work: the kernels' scratch after ``force_jacobian`` (cos psi at
    3n^2 + 2n, sin psi at 3n^2 + 3n)."""
    n = int(p[0])
    nn = n * n
    oK = 1
    oMg = oK + nn
    oT = oMg + n
    oE = oT + n
    oC = oE + n
    oF = oC + n
    wcp = 3 * nn + 2 * n
    wsp = wcp + n
    for i in range(n):
        ci = work[wcp + i]
        si = work[wsp + i]
        Q[i, oK + i * n + i] = -acc[i]
        for j in range(i + 1, n):
            cj = work[wcp + j]
            sj = work[wsp + j]
            cd = ci * cj + si * sj
            sd = si * cj - ci * sj
            e = oK + i * n + j
            Q[i, e] = -sd * x[n + j] * x[n + j] - cd * acc[j]
            Q[j, e] = sd * x[n + i] * x[n + i] - cd * acc[i]
        Q[i, oMg + i] = -si
    prev = 0.0
    for j in range(n):
        v = x[n + j] - prev
        prev = x[n + j]
        ev = p[oE + j] * v
        d_T = TWO_OVER_PI * np.arctan(ev)
        d_eps = p[oT + j] * TWO_OVER_PI * v / (1.0 + ev * ev)
        Q[j, oT + j] = -d_T
        Q[j, oE + j] = -d_eps
        Q[j, oC + j] = -v
        if j > 0:
            Q[j - 1, oT + j] = d_T
            Q[j - 1, oE + j] = d_eps
            Q[j - 1, oC + j] = v
    ph = p[oF + 2] * t + p[oF + 3]
    Q[0, oF] = 1.0
    Q[0, oF + 1] = np.sin(ph)
    Q[0, oF + 2] = p[oF + 1] * t * np.cos(ph)
    Q[0, oF + 3] = p[oF + 1] * np.cos(ph)
    oR = oF + 4
    for j in range(1, n):  # the rotor coupling R_j on M_{j-1,j}
        Q[j - 1, oR + j] = -acc[j]
        Q[j, oR + j] = -acc[j - 1]
    oI = oR + n  # the joint-torque input Q_in = A + B (t - t_ref), while it is on
    on = 1.0 if p[oI] != 0.0 else 0.0
    dt = on * (t - p[oI + 1])
    for i in range(n):
        Q[i, oI + 2 + i] = on
        Q[i, oI + 2 + n + i] = dt
