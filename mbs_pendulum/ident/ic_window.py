"""Initial states estimated from a short window of measured angles.

As MATLAB's ``compare`` with an estimated initial condition: the state x0 = (psi_0,
psi_dot_0) [rad, rad/s] at the window's first sample is the least-squares fit of the
model's angles to the measured ones over the window,

    x0 = argmin sum_{t_k in [t_0, t_0 + S]} |psi_model(t_k; x0) + delta - psi_meas(t_k)|^2

(delta: the model's sensor offsets), started from the data's own estimate (the omega
columns, or a cubic fit through the first samples). Levenberg-Marquardt (MINPACK) with the
Jacobian d psi_model / d x0 from the forward sensitivity equations
(``analytic.sensitivity``; forward differences for a model they do not cover: a bearing
term or a drive lag). Used by ``predict --ic-window`` (those
samples are then not scored) and by the predictability horizon of multiple shooting.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

from analytic import ChainModel, IntegrationError, integrate
from analytic.dynamics import smooth_effects
from analytic.sensitivity import integrate_sensitivity

#: smallest number of samples a window must hold to fix 2n initial states
MIN_WINDOW_SAMPLES = 4


def window_samples(t: np.ndarray, window_s: float, n_links: int) -> int:
    """Samples of t inside [t_0, t_0 + window_s], at least max(MIN_WINDOW_SAMPLES, n_links + 2)."""
    k = int(np.searchsorted(t, t[0] + window_s, side="right"))
    return int(min(t.size, max(k, MIN_WINDOW_SAMPLES, n_links + 2)))


def fit_initial_state(model: ChainModel, t: np.ndarray, psi: np.ndarray, x_guess: np.ndarray,
                      offset_rad: np.ndarray | None = None, window_s: float = 0.05,
                      rtol: float = 1e-9, atol: float = 1e-11, jacobian: str = "auto") -> np.ndarray:
    """Initial state [rad, rad/s] (2n,) at t[0] fitted to psi [rad] over the first window_s [s].

    Parameters
    ----------
    model : ChainModel
        The model (its forcing already built for this record).
    t : ndarray, shape (N,)
        Sample times [s] of the record starting at the window.
    psi : ndarray, shape (N, n)
        Measured angles [rad].
    x_guess : ndarray, shape (2n,)
        Starting estimate (e.g. ``problem.initial_state_from_data``).
    offset_rad : ndarray, optional
        Sensor offsets delta [rad] (the sensors read psi + delta).
    window_s : float
        Window length S [s].
    jacobian : {"auto", "sensitivity", "fd"}
        d psi / d x0 by the sensitivity equations where they cover the model, or by
        forward differences ("fd").

    Returns
    -------
    ndarray, shape (2n,)
        The fitted state; the guess itself if the fit fails.
    """
    n = model.n_links
    k = window_samples(t, window_s, n)
    tw, yw = t[:k], psi[:k] - (0.0 if offset_rad is None else offset_rad)
    x_guess = np.asarray(x_guess, float)[: 2 * n]
    scale = np.concatenate([np.full(n, 1e-2), np.full(n, 1e-1)])

    covered = jacobian != "fd" and model.n_state == 2 * n and smooth_effects(model.packed(0.0))
    last: dict[bytes, np.ndarray] = {}

    def resid(z: np.ndarray) -> np.ndarray:
        last.clear()
        try:
            if covered:  # the states from the sensitivity run, its S kept for jac at the same z
                x, S = integrate_sensitivity(model, z * scale, np.diag(scale), tw, rtol=rtol, atol=atol,
                                             max_steps=200_000)
                last[z.tobytes()] = S
                sim = x[:, :n]
            else:
                sim = integrate(model, z * scale, tw, rtol=rtol, atol=atol, max_steps=200_000).psi
        except IntegrationError:
            return np.full(yw.size, 1.0)
        return (sim - yw).ravel()

    def jac(z: np.ndarray) -> np.ndarray:
        S = last.get(z.tobytes())
        if S is None:
            try:
                _, S = integrate_sensitivity(model, z * scale, np.diag(scale), tw, rtol=rtol, atol=atol,
                                             max_steps=200_000)
            except IntegrationError:
                return np.zeros((yw.size, 2 * n))
        return S[:, :n, :].reshape(yw.size, 2 * n)

    try:
        sol = least_squares(resid, x_guess / scale, jac=jac if covered else "2-point", method="lm", xtol=1e-10,
                            ftol=1e-12, max_nfev=40 if covered else 40 * (2 * n + 1))  # ~40 iterations
    except (ValueError, FloatingPointError):
        return x_guess
    x = sol.x * scale
    return x if np.all(np.isfinite(x)) else x_guess
