"""The torque-space (equation-error) residual: the left-hand side of the equations of motion
evaluated on the measured, smoothed motion [N m]; zero for a perfect model and noise-free data."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from scipy.signal import lfilter, savgol_coeffs, savgol_filter

from analytic.chain import gravity_torque
from analytic.resistance import TWO_OVER_PI, joint_torque, relative_velocity

if TYPE_CHECKING:
    from collections.abc import Iterable

    from analytic.dynamics import ChainModel, Effects

    from ..effects.base import Effect, Motion

from .signals import Array, _as_2d, _sample_step


def _odd_window(window_s: float, dt: float, polyorder: int) -> int:
    """window_s [s] -> odd number of samples > polyorder."""
    w = int(round(window_s / dt))
    if w % 2 == 0:
        w += 1
    if w <= polyorder:
        w = polyorder + 1 + (polyorder % 2 == 0)
        w += (w % 2 == 0)
    return w


def _joint_rows(mr: Array) -> Array:
    """D^T M_R: the joint torques mr (N, n) as torques on the links' rows (joint j acts on
    link j, and reversed on link j - 1)."""
    return mr - np.concatenate([mr[:, 1:], np.zeros((mr.shape[0], 1))], axis=1)


def motion(model: ChainModel, psi: Array, psi_dot: Array, psi_ddot: Array, t: Array | None = None) -> "Motion":
    """The measured motion as the effects' equation-error regressors read it
    (``effects.base.Motion``), for ``effect_lhs``."""
    from ..effects.base import Motion

    psi, psi_dot, psi_ddot = (np.atleast_2d(np.asarray(v, dtype=float)) for v in (psi, psi_dot, psi_ddot))
    w = relative_velocity(psi_dot)
    eps = np.asarray(model.resistance.eps_s, float)
    return Motion(psi, psi_dot, psi_ddot, w, relative_velocity(psi), np.cos(psi), np.sin(psi), psi_dot * psi_dot,
                  TWO_OVER_PI * np.arctan(eps * w), model.lumped.K, model.lumped.M, eps,
                  None if t is None else np.asarray(t, float).reshape(-1, 1))


def effect_lhs(eff: "Effects", m: "Motion", effects: "Iterable[Effect] | None" = None) -> Array:
    """The terms of ``effects`` (default: every effect of the registry) with the values of
    ``eff`` in the left-hand side on the motion m [N m], (N, n): their joint torques through
    D^T, their link torques tau_i as -tau_i."""
    from ..effects import REGISTRY

    mr = np.zeros_like(m.psi)
    tau_abs = np.zeros_like(m.psi)
    for effect in REGISTRY.values() if effects is None else effects:
        joint, absolute = effect.lhs_torques(eff, m)
        if joint is not None:
            mr = mr + joint
        if absolute is not None:
            tau_abs = tau_abs + absolute
    return tau_abs + _joint_rows(mr)


def chain_lhs(model: ChainModel, psi: Array, psi_dot: Array, psi_ddot: Array, t: Array | None = None) -> Array:
    """Left-hand side of the equations of motion without the drive, per sample [N m], (N, n):

        M(psi) psi_ddot + S(psi) psi_dot^2 + D^T M_R(D psi_dot) + G(psi)   (+ effects)

    from model.lumped (K, M), the rotor couplings (``model.coupling_kgm2``) and
    model.resistance (eq. 3), plus the optional terms of
    ``model.effects`` (analytic.dynamics.Effects) when they are on (``effect_lhs``: each
    effect's ``torque`` on the samples), e.g. Stribeck Ts_j exp(-(w_j/vs_j)^2)(2/pi)
    arctan(eps_j w_j), joint stiffness k_j (phi_j - phi0_j), load-dependent friction mu_j
    |F_j| (2/pi) arctan(eps_j w_j) (all added to M_Rj), and air drag kd_i |psi_dot_i|
    psi_dot_i on link i. The reaction force F_j is evaluated with the given psi_ddot
    (exactly; the simulation kernel takes one fixed-point step, O(mu^2) off). The motor lag
    acts on the drive and is handled in ``equation_error``.

    Vectorised without n x n arrays per sample: with c = cos psi, s = sin psi,
    M_ij = K_ij (c_i c_j + s_i s_j) and S_ij = K_ij (s_i c_j - c_i s_j), so
    (M a)_i = c_i (K (c a))_i + s_i (K (s a))_i and (S v)_i = s_i (K (c v))_i - c_i (K (s v))_i
    (K symmetric, products elementwise): four (N, n) x (n, n) products.
    """
    K, Mg = model.lumped.K, model.lumped.M
    psi, psi_dot, psi_ddot = (np.atleast_2d(np.asarray(v, dtype=float)) for v in (psi, psi_dot, psi_ddot))
    c, s = np.cos(psi), np.sin(psi)
    v2 = psi_dot * psi_dot
    Ma = c * ((c * psi_ddot) @ K) + s * ((s * psi_ddot) @ K)
    R = getattr(model, "coupling_kgm2", None)
    if R is not None:  # the rotor couplings: M_{j-1,j} = M_{j,j-1} += R_j (``analytic.layout``)
        Ma[:, :-1] += R[1:] * psi_ddot[:, 1:]
        Ma[:, 1:] += R[1:] * psi_ddot[:, :-1]
    Sv = s * ((c * v2) @ K) - c * ((s * v2) @ K)
    mr = joint_torque(model.resistance, relative_velocity(psi_dot))  # per joint, (N, n)
    lhs = Ma + Sv + gravity_torque(Mg, psi) + _joint_rows(mr)
    eff = getattr(model, "effects", None)
    if eff is not None and eff.active:  # every effect of the library adds its own term
        lhs = lhs + effect_lhs(eff, motion(model, psi, psi_dot, psi_ddot, t))
    return lhs


def lagged_drive(torque_nm: Array, dt: float, lag_s: float) -> Array:
    """Drive torque tau_m [N m] of a first-order motor lag, tau_m' = (M_e - tau_m) / T_lag,
    at the samples, with M_e held constant between samples (zero-order hold) and
    tau_m(t_0) = M_e(t_0) (steady state, as ``analytic.integrate`` starts it):

        tau_m[k+1] = a tau_m[k] + (1 - a) M_e[k],   a = exp(-dt / T_lag).

    Exact for the hold; a square-wave switch between samples is off by at most one sample.
    """
    x = np.asarray(torque_nm, dtype=float).reshape(-1)
    if not lag_s > 0:
        return x.copy()
    a = math.exp(-dt / lag_s)
    y = lfilter([0.0, 1.0 - a], [1.0, -a], x, zi=[x[0]])[0]
    return y


def _jump_mask(drive: Array, h: int) -> Array:
    """Samples whose (2h+1)-sample window straddles a jump of the drive torque (a step
    larger than 10 % of its range between consecutive samples), with one sample margin."""
    n_s = drive.size
    span = float(np.ptp(drive)) if n_s else 0.0
    if not span > 0:
        return np.zeros(n_s, dtype=bool)
    jumps = np.nonzero(np.abs(np.diff(drive)) > 0.1 * span)[0]  # between samples j and j+1
    if jumps.size == 0:
        return np.zeros(n_s, dtype=bool)
    marks = np.zeros(n_s + 1, dtype=np.int64)
    np.add.at(marks, np.clip(jumps - h, 0, n_s), 1)  # samples j-h .. j+1+h
    np.add.at(marks, np.clip(jumps + h + 2, 0, n_s), -1)
    return np.cumsum(marks)[:n_s] > 0


def equation_error(model: ChainModel, t: np.ndarray, psi: np.ndarray, torque_nm: np.ndarray | None,
                   window_s: float = 0.05, polyorder: int = 3,
                   noise_var: float | np.ndarray | None = None) -> dict:
    """Torque-space residual of the measured motion [N m] per link:

        tau_res = M(psi) psi_ddot + S(psi) psi_dot^2 + tau_R(psi_dot) + G(psi) - e_1 tau_drive

    with M, S, G of ``analytic.chain`` (M_ij = K_ij cos(psi_i - psi_j), S_ij = K_ij
    sin(psi_i - psi_j), G_i = M_i sin psi_i) and tau_R = D^T M_R(D psi_dot) of
    ``analytic.resistance``, from model.lumped and model.resistance, plus the model's
    optional effects (``chain_lhs``). tau_drive = torque_nm, or its first-order lag
    (``lagged_drive``) when model.effects has a motor lag. psi, psi_dot and psi_ddot are
    Savitzky-Golay estimates (scipy.signal.savgol_filter, polynomial order polyorder,
    window window_s [s] rounded to an odd number of samples). Unlike the output residual,
    tau_res needs no simulation and separates the joints: a wrong joint-j law shows in
    links j-1 and j only (tau_R = D^T M_R), a wrong drive in link 1 only.

    Error budget. Truncation: the filter's psi_ddot is off by ~ (window/2)^2 psi'''' / 14
    for polyorder 2-3 (~ (window/2)^4 psi^(6) for 4-5); for the fast C1 motion at 200 Hz the
    defaults (11 samples, cubic) give ~0.01 N m RMS on exact data, 7 samples quintic
    ~6e-4 N m. Noise: white angle noise sigma_j^2 gives psi_ddot noise sigma_j G2 with
    G2 = ||savgol_coeffs(deriv=2)|| [1/s^2] (``ddot_noise_gain``), i.e. tau noise RMS
    <= sqrt(sum_j K_ij^2 sigma_j^2) G2 (``noise_rms_nm``, when noise_var [rad^2], scalar
    or per link, e.g. from ``noise_floor``, is given); G2 grows like window^-2.5 dt^-0.5,
    so choose the window from the noise and the sample rate. Where the drive jumps (square
    wave, recorded u) psi_ddot jumps and the filter smears it over a window: those samples
    are flagged (``near_jump``) and left out of ``rms_nm``.

    t [s] uniform (n_samples,); psi [rad] (n_samples, n); torque_nm [N m] (n_samples,)
    the commanded torque on link 1 at the samples, or (n_samples, n) the generalized forces
    D^T tau of measured joint torques on every link (``analytic.joint_torque``; no lag
    applied), or None for no forcing.
    Returns (h = window // 2 samples dropped at each end): ``tau_residual``
    (n_samples - 2h, n) [N m], ``psi`` [rad], ``psi_dot`` [rad/s], ``psi_ddot`` [rad/s^2],
    ``t`` [s], ``index`` (indices into the input), ``drive_nm`` (tau_drive), ``near_jump``
    (bool), ``rms_nm`` per link over the samples away from jumps, ``rms_nm_all`` over all
    kept samples, ``window_samples``, ``ddot_noise_gain``, ``noise_rms_nm`` (or None).
    """
    tt = np.asarray(t, dtype=float).reshape(-1)
    P = _as_2d(psi, "psi")
    n_s, n = P.shape
    if n != model.n_links:
        raise ValueError(f"psi has {n} columns, the model has {model.n_links} links")
    if tt.size != n_s:
        raise ValueError("t and psi differ in length")
    dt = _sample_step(tt)
    w = _odd_window(window_s, dt, polyorder)
    h = w // 2
    if n_s < w + 1:
        raise ValueError(f"need more than {w} samples for a {w}-sample window")
    ps = savgol_filter(P, w, polyorder, deriv=0, axis=0)
    pd = savgol_filter(P, w, polyorder, deriv=1, delta=dt, axis=0)
    pdd = savgol_filter(P, w, polyorder, deriv=2, delta=dt, axis=0)
    sl = slice(h, n_s - h)
    ps, pd, pdd = ps[sl], pd[sl], pdd[sl]
    tau = chain_lhs(model, ps, pd, pdd, tt[sl])
    if torque_nm is not None and np.ndim(torque_nm) == 2:  # generalized forces on every link (joint torques)
        forces = np.asarray(torque_nm, dtype=float)
        if forces.shape != (n_s, n):
            raise ValueError(f"torque_nm as generalized forces must have shape ({n_s}, {n})")
        drive = forces[:, 0]
        tau -= forces[sl]
        near = np.zeros(tau.shape[0], dtype=bool)
        for i in range(n):
            near |= _jump_mask(forces[:, i], h)[sl]
    else:
        if torque_nm is None:
            drive = np.zeros(n_s)
        else:
            drive = np.asarray(torque_nm, dtype=float).reshape(-1)
            if drive.size != n_s:
                raise ValueError("torque_nm must have one value per sample")
            eff = getattr(model, "effects", None)
            lag = float(getattr(eff, "motor_lag_s", 0.0) or 0.0)
            if lag > 0:
                drive = lagged_drive(drive, dt, lag)
        tau[:, 0] -= drive[sl]
        near = _jump_mask(drive, h)[sl]
    good = ~near
    rms = np.sqrt(np.mean(tau[good] ** 2, axis=0)) if good.any() else np.full(n, np.nan)
    gain = float(np.linalg.norm(savgol_coeffs(w, polyorder, deriv=2, delta=dt)))
    noise_rms = None
    if noise_var is not None:
        var = np.broadcast_to(np.asarray(noise_var, dtype=float), (n,))
        noise_rms = np.sqrt((model.lumped.K ** 2) @ var) * gain
    return {
        "tau_residual": tau, "psi": ps, "psi_dot": pd, "psi_ddot": pdd, "t": tt[sl],
        "index": np.arange(n_s)[sl], "drive_nm": drive[sl], "near_jump": near, "rms_nm": rms,
        "rms_nm_all": np.sqrt(np.mean(tau ** 2, axis=0)), "window_samples": w,
        "ddot_noise_gain": gain, "noise_rms_nm": noise_rms,
    }
