"""The equations of motion in integral (momentum, "weak") form, on measured motion [N m s].

With p(psi, psi_dot) = M(psi) psi_dot the generalized momentum (M_ij = K_ij cos(psi_i - psi_j))
and d/dt (M psi_dot)_i = (M psi_ddot)_i + (S psi_dot^2)_i - C_i, where

    C_i = psi_dot_i sum_j K_ij sin(psi_i - psi_j) psi_dot_j,

the equations M psi_ddot + S psi_dot^2 + D^T M_R + G (+ effects) = e_1 tau integrate over a
window [a, b] to

    r_w = p(b) - p(a) + int_a^b ( C + D^T M_R + G (+ effects) - e_1 tau ) dt = 0.

Only the angles and their first derivative enter (Savitzky-Golay, deriv 1): no second
derivative, whose noise grows like window^-2.5 and whose truncation error on a fast chaotic
motion is ~1 N m at 200 Hz. The integrals are trapezoidal over the samples; windows in which
the drive jumps are left out (the sampled drive smears the step). Every term is linear in
its coefficient, so a term's column is its integral with a unit coefficient, and the base
model's linear parameters (B_i, N_ij, M_i, T_j, c_j) have columns too (``base_columns``).
This is the weak formulation of sparse regression (PySINDy's weak libraries) for our chain.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from scipy.signal import savgol_filter

from analytic.resistance import TWO_OVER_PI

from .equation_error import _odd_window, chain_lhs, lagged_drive
from .signals import Array, _as_2d, _sample_step

if TYPE_CHECKING:
    from analytic.dynamics import ChainModel


def momentum(K: Array, psi: Array, psi_dot: Array) -> Array:
    """(M(psi) psi_dot)_i [N m s] per sample: c_i (K (c psi_dot))_i + s_i (K (s psi_dot))_i."""
    c, s = np.cos(psi), np.sin(psi)
    return c * ((c * psi_dot) @ K) + s * ((s * psi_dot) @ K)


def _k_sin(K: Array, psi: Array, v: Array) -> Array:
    """sum_j K_ij sin(psi_i - psi_j) v_j = s_i (K (c v))_i - c_i (K (s v))_i per sample."""
    c, s = np.cos(psi), np.sin(psi)
    return s * ((c * v) @ K) - c * ((s * v) @ K)


def coriolis(K: Array, psi: Array, psi_dot: Array) -> Array:
    """C_i = psi_dot_i sum_j K_ij sin(psi_i - psi_j) psi_dot_j [N m] per sample."""
    return psi_dot * _k_sin(K, psi, psi_dot)


def gyroscopic(K: Array, psi: Array, psi_dot: Array) -> Array:
    """C_i - (S psi_dot^2)_i [N m] per sample: what turns ``chain_lhs`` at psi_ddot = 0 into
    the weak form's integrand."""
    return coriolis(K, psi, psi_dot) - _k_sin(K, psi, psi_dot * psi_dot)


def window_integrals(values: Array, t: Array, windows: np.ndarray) -> Array:
    """Trapezoidal integrals of ``values`` (N, n) over the sample windows [a, b] (W, 2)."""
    dt = np.diff(t)
    seg = 0.5 * (values[1:] + values[:-1]) * dt[:, None]
    cum = np.vstack([np.zeros((1, values.shape[1])), np.cumsum(seg, axis=0)])
    return cum[windows[:, 1]] - cum[windows[:, 0]]


def weak_residual(model: "ChainModel", t: np.ndarray, psi: np.ndarray, torque_nm: np.ndarray | None,
                  window_s: float = 0.2, smooth_s: float = 0.05, polyorder: int = 3) -> dict:
    """Window residuals r_w [N m s] (W, n) of the model on the measured angles psi [rad]
    (module docstring), windows of ``window_s`` [s], derivatives by a Savitzky-Golay filter
    of ``smooth_s`` [s] and ``polyorder``. torque_nm: the drive on link 1 per sample (None:
    unforced; lagged by the model's motor lag if it has one), or (samples, n) the generalized
    forces D^T tau of measured joint torques on every link (as the model applies them).

    Returns ``residual``, ``windows`` (sample index pairs), ``psi``, ``psi_dot``, ``t`` (the
    smoothed samples) and ``drive_nm``.
    """
    tt = np.asarray(t, dtype=float).reshape(-1)
    P = _as_2d(psi, "psi")
    dt = _sample_step(tt)
    w = _odd_window(smooth_s, dt, polyorder)
    if P.shape[0] < w + 2:
        raise ValueError(f"need more than {w + 1} samples for the weak form")
    ps = savgol_filter(P, w, polyorder, deriv=0, axis=0)
    pd = savgol_filter(P, w, polyorder, deriv=1, delta=dt, axis=0)
    n_s, n = P.shape
    forces = None
    drive = np.zeros(n_s)
    if torque_nm is not None and np.ndim(torque_nm) == 2:  # measured joint torques: D^T tau on every link
        forces = np.asarray(torque_nm, dtype=float)
        drive = forces[:, 0]
    elif torque_nm is not None:
        drive = np.asarray(torque_nm, dtype=float).reshape(-1)
        lag = float(getattr(model.effects, "motor_lag_s", 0.0) or 0.0)
        if lag > 0:
            drive = lagged_drive(drive, dt, lag)
    m = max(int(round(window_s / dt)), 2)
    h = w // 2  # the filter's edge samples are less accurate: start and end inside
    starts = np.arange(h, n_s - h - m, m)
    windows = np.column_stack([starts, starts + m])
    span = float(np.ptp(drive))
    if span > 0 and forces is None:
        jump = np.abs(np.diff(drive)) > 0.1 * span
        cum = np.concatenate([[0], np.cumsum(jump)])
        windows = windows[cum[windows[:, 1]] == cum[windows[:, 0]]]
    # chain_lhs at psi_ddot = 0 is S psi_dot^2 + D^T M_R + G (+ effects); gyroscopic adds C - S psi_dot^2
    integrand = chain_lhs(model, ps, pd, np.zeros_like(ps), tt) + gyroscopic(model.lumped.K, ps, pd)
    if forces is not None:
        integrand -= forces
    else:
        integrand[:, 0] -= drive
    p = momentum(model.lumped.K, ps, pd)
    R = getattr(model, "coupling_kgm2", None)
    if R is not None:  # the rotor couplings' constant part of M psi_dot
        p[:, :-1] += R[1:] * pd[:, 1:]
        p[:, 1:] += R[1:] * pd[:, :-1]
    r = p[windows[:, 1]] - p[windows[:, 0]] + window_integrals(integrand, tt, windows)
    return {"residual": r, "windows": windows, "psi": ps, "psi_dot": pd, "t": tt, "drive_nm": drive}


def base_columns(psi: Array, psi_dot: Array, t: Array, windows: np.ndarray, eps_s: Array) -> Array:
    """Weak-form columns (W * n, p) of the base model's linear parameters, in
    ``data_start.theta_names`` order (per-joint viscous): B_i, N_ij (i < j), M_i, T_j, c_j."""
    n = psi.shape[1]
    cols = []
    basis = [(i, i) for i in range(n)] + [(i, j) for i in range(n) for j in range(i + 1, n)]
    for i, j in basis:
        E = np.zeros((n, n))
        E[i, j] = E[j, i] = 1.0
        p = momentum(E, psi, psi_dot)
        cols.append(p[windows[:, 1]] - p[windows[:, 0]] + window_integrals(coriolis(E, psi, psi_dot), t, windows))
    for i in range(n):
        g = np.zeros_like(psi)
        g[:, i] = np.sin(psi[:, i])
        cols.append(window_integrals(g, t, windows))
    w = np.diff(psi_dot, axis=1, prepend=0.0)
    sg = TWO_OVER_PI * np.arctan(np.broadcast_to(np.asarray(eps_s, float), (n,)) * w)
    for shape in (sg, w):
        for j in range(n):
            g = np.zeros_like(psi)
            g[:, j] = shape[:, j]
            if j > 0:
                g[:, j - 1] = -shape[:, j]
            cols.append(window_integrals(g, t, windows))
    return np.column_stack([c.reshape(-1) for c in cols])
