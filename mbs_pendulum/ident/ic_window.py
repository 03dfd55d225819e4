"""Initial states estimated from a short window of measured angles.

As MATLAB's ``compare`` with an estimated initial condition: the state x0 = (psi_0,
psi_dot_0) [rad, rad/s] at the window's first sample is the least-squares fit of the
model's angles to the measured ones over the window,

    x0 = argmin sum_{t_k in [t_0, t_0 + S]} |psi_model(t_k; x0) + delta - psi_meas(t_k)|^2

(delta: the model's sensor offsets), started from the data's own estimate (the omega
columns, or a cubic fit through the first samples). Levenberg-Marquardt (MINPACK's lmder
through ``scipy.optimize.leastsq``, the algorithm and scaling of ``least_squares(method="lm")``
with less wrapping: a window fit is a few milliseconds) with the Jacobian d psi_model / d x0
from the forward sensitivity equations (``analytic.sensitivity``: one augmented run gives the
angles and their Jacobian, kept for the Jacobian call at the same state; forward differences
for a model they do not cover: a bearing term or a drive lag). Used by ``predict --ic-window`` (those
samples are then not scored) and by the predictability horizon of multiple shooting.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares, leastsq

from analytic import ChainModel, IntegrationError, integrate
from analytic.dynamics import smooth_effects
from analytic.sensitivity import SensitivityRun

#: smallest number of samples a window must hold to fix 2n initial states
MIN_WINDOW_SAMPLES = 4
#: MINPACK's stopping tests of a window fit: relative reduction of the sum of squares, and
#: relative step in the scaled state. The sum of a window of N samples is known only to
#: ~sqrt(2 / N) (its noise), and its state to ~sigma / sqrt(N): tighter tests (1e-12, 1e-10)
#: cost a sensitivity run more per fit (3 to 4 on average) and moved no fitted parameter
#: beyond 1e-6 relative on the identification benchmark
FTOL, XTOL = 1e-8, 1e-7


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
    return fit_initial_state_rms(model, t, psi, x_guess, offset_rad, window_s, rtol, atol, jacobian)[0]


def fit_initial_state_rms(model: ChainModel, t: np.ndarray, psi: np.ndarray, x_guess: np.ndarray,
                          offset_rad: np.ndarray | None = None, window_s: float = 0.05,
                          rtol: float = 1e-9, atol: float = 1e-11,
                          jacobian: str = "auto") -> tuple[np.ndarray, float | None]:
    """``fit_initial_state`` and the RMS angle error [rad] of the window at the fitted state,
    sqrt(mean |psi_model + delta - psi_meas|^2) over its samples and angles, from the fit's
    last residual (None where the fit failed and returned the guess)."""
    n = model.n_links
    k = window_samples(t, window_s, n)
    tw, yw = t[:k], psi[:k] - (0.0 if offset_rad is None else offset_rad)
    x_guess = np.asarray(x_guess, float)[: 2 * n]
    scale = np.concatenate([np.full(n, 1e-2), np.full(n, 1e-1)])
    covered = jacobian != "fd" and model.n_state == 2 * n and smooth_effects(model.packed(0.0))
    if not covered:
        return _fit_by_differences(model, tw, yw, x_guess, scale, rtol, atol)
    S_diag = np.diag(scale)
    sens = SensitivityRun(model, tw, 2 * n, rtol=rtol, atol=atol, max_steps=200_000)
    memo: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}

    def run(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(residual, d residual / d z) at z: one sensitivity run, kept for the next call at z."""
        key = z.tobytes()
        if key not in memo:
            memo.clear()
            try:
                x, S = sens(z * scale, S_diag)
                memo[key] = ((x[:, :n] - yw).ravel(), S[:, :n, :].reshape(yw.size, 2 * n))
            except IntegrationError:
                memo[key] = (np.full(yw.size, 1.0), np.zeros((yw.size, 2 * n)))
        return memo[key]

    try:
        z, _, info, _, _ = leastsq(lambda z: run(z)[0], x_guess / scale, Dfun=lambda z: run(z)[1],
                                     full_output=True, ftol=FTOL, xtol=XTOL, gtol=1e-8, maxfev=40)
    except (ValueError, TypeError, FloatingPointError):
        return x_guess, None
    x = z * scale
    if not np.all(np.isfinite(x)):  # any MINPACK status: its last iterate (maxfev reached, tolerances)
        return x_guess, None
    return x, float(np.sqrt(np.mean(info["fvec"] ** 2)))


def _fit_by_differences(model: ChainModel, tw: np.ndarray, yw: np.ndarray, x_guess: np.ndarray,
                        scale: np.ndarray, rtol: float, atol: float) -> tuple[np.ndarray, float | None]:
    """The window fit with a forward-difference Jacobian (a model the sensitivities do not cover)."""
    n = model.n_links

    def resid(z: np.ndarray) -> np.ndarray:
        try:
            sim = integrate(model, z * scale, tw, rtol=rtol, atol=atol, max_steps=200_000).psi
        except IntegrationError:
            return np.full(yw.size, 1.0)
        return (sim - yw).ravel()

    try:
        sol = least_squares(resid, x_guess / scale, jac="2-point", method="lm", xtol=1e-10, ftol=1e-12,
                            max_nfev=40 * (2 * n + 1))  # ~40 iterations
    except (ValueError, FloatingPointError):
        return x_guess, None
    x = sol.x * scale
    if not np.all(np.isfinite(x)):
        return x_guess, None
    return x, float(np.sqrt(np.mean(sol.fun ** 2)))
