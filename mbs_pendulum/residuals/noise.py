"""The measurement-noise floor from the data alone: the F_cr a perfect model would reach [rad^2]."""

from __future__ import annotations

import math

import numpy as np

from .signals import Array, _as_2d


def _quantum(y: Array, rtol: float = 0.02) -> float | None:
    """The step q if the values of y lie on a lattice y0 + k q (an encoder, an ADC,
    rounding), else None. q from the gaps between distinct values, refined over the range."""
    u = np.unique(y[np.isfinite(y)])
    if u.size < 3:
        return None
    d = np.diff(u)
    q0 = float(d.min())
    if not q0 > 0 or q0 < 1e-12 * max(1.0, float(np.abs(u).max())):
        return None
    m = np.rint(d / q0)
    if np.max(np.abs(d / q0 - m)) > rtol:
        return None
    q = float((u[-1] - u[0]) / m.sum())
    r = (u - u[0]) / q
    if np.max(np.abs(r - np.rint(r))) > rtol:
        return None
    return q


def _clipped_mean_square(d: Array, n_sigma: float = 6.0, passes: int = 3) -> Array:
    """Columnwise mean of d^2 leaving out samples beyond n_sigma x the (remaining) RMS,
    repeated `passes` times: removes rare spikes (impacts, forcing jumps, glitches)
    without biasing Gaussian or bounded noise (P(|z| > 6) ~ 2e-9)."""
    d2 = d * d
    keep = np.ones(d.shape, dtype=bool)
    for _ in range(passes):
        ms = np.sum(np.where(keep, d2, 0.0), axis=0) / np.maximum(keep.sum(axis=0), 1)
        keep = d2 <= (n_sigma * n_sigma) * ms
    return np.sum(np.where(keep, d2, 0.0), axis=0) / np.maximum(keep.sum(axis=0), 1)


def divided_differences(t: Array, y: Array, k: int) -> Array:
    """The k-th divided differences of y (N, c) at the times t (N,), each window's weights
    scaled to unit norm: white noise of variance sigma^2 gives values of variance sigma^2,
    a polynomial of degree < k gives 0 (the irregular-time form of ``noise_floor``'s
    differences; weights w_j = 1 / prod_{m != j} (t_j - t_m) over k + 1 samples)."""
    m = t.size - k
    w = np.ones((m, k + 1))
    for j in range(k + 1):
        for q in range(k + 1):
            if q != j:
                w[:, j] /= t[j:j + m] - t[q:q + m]
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    return sum(w[:, j, None] * y[j:j + m] for j in range(k + 1))


def noise_floor_report(psi: np.ndarray, dt: float, k_max: int = 8, tol: float = 0.05,
                       t: np.ndarray | None = None) -> dict:
    """Per-channel details of ``noise_floor`` (see there): ``variance`` [rad^2] per channel,
    ``k`` (difference order used), ``s_k`` (the normalised estimates for k = 1..k_max,
    channels x k), ``quantum`` (lattice step q [rad] or None), ``quantisation_variance``
    (q^2/12 or None), ``psd_rad2_per_hz`` (one-sided white-noise density 2 sigma^2 dt),
    ``noise_floor`` (mean over channels) and ``dt_s``. ``t`` [s]: the sample times where
    they are irregular (late or dropped samples; steps differing by more than 1 %): divided
    differences at those times then replace the differences (``divided_differences``).
    """
    y = _as_2d(psi, "psi")
    if not dt > 0:
        raise ValueError("dt must be > 0")
    n, c = y.shape
    k_max = int(min(k_max, max(1, (n - 2) // 4)))
    if n < 8:
        raise ValueError("noise_floor needs at least 8 samples")
    irregular = t is not None and np.max(np.abs(np.diff(t) - dt)) > 0.01 * dt
    s = np.empty((c, k_max))
    d = y
    for k in range(1, k_max + 1):
        if irregular:
            s[:, k - 1] = _clipped_mean_square(divided_differences(np.asarray(t, float), y, k))
            continue
        d = np.diff(d, axis=0)
        s[:, k - 1] = _clipped_mean_square(d) / math.comb(2 * k, k)
    smin = s.min(axis=1)
    k_sel = np.argmax(s <= (1.0 + tol) * smin[:, None], axis=1)  # first k on the plateau
    var = s[np.arange(c), k_sel]
    quanta = [_quantum(y[:, j]) for j in range(c)]
    qvar = [None if q is None else q * q / 12.0 for q in quanta]
    var = np.array([max(v, qv) if qv is not None else v for v, qv in zip(var, qvar)])
    return {
        "variance": var, "k": k_sel + 1, "s_k": s, "quantum": quanta, "quantisation_variance": qvar,
        "psd_rad2_per_hz": 2.0 * var * dt, "noise_floor": float(np.mean(var)), "dt_s": float(dt),
    }


def noise_floor(psi: np.ndarray, dt: float, t: np.ndarray | None = None) -> float:
    """Measurement-noise variance per sample [rad^2] from the data alone (no model), mean
    over channels: the F_cr that a perfect model would reach.

    Method (per channel). The k-th forward difference of white noise of variance sigma^2
    has variance C(2k, k) sigma^2 (C(2,1) = 2, C(4,2) = 6, C(6,3) = 20, ... C(16,8) = 12870),
    while a smooth motion's contribution falls like (2 sin(pi f dt))^(2k) for each
    frequency f. So

        s_k = mean((Delta^k psi)^2) / C(2k, k),   k = 1..8,

    decreases with k onto a plateau at sigma^2. The estimate is the first s_k within 5 %
    of min_k s_k, i.e. the lowest k whose smooth-motion contribution is negligible (for
    0.2-3 Hz motion of 0.5 rad: k = 3..5 at 100 Hz, 1..3 at 1 kHz, lower for larger noise;
    the report gives the choice). Rare spikes (impacts, forcing jumps) are left out of the
    mean squares by a 6-sigma clip. Quantisation: when the samples lie on a lattice
    y0 + k q (encoder counts, ADC steps, rounding in a file), the error is uniform with
    variance q^2/12 even where the motion is so slow that the staircase is not white and
    the differences under-read it, so the floor is max(plateau, q^2/12).

    The plateau assumes white noise; for coloured noise s_k drifts with k (high k reads
    the density near the Nyquist frequency); the report shows s_k.

    Accuracy measured on 10 s of three channels (0.2-3 Hz sums of sines of 0.5 rad total,
    or a single 3 Hz sine of 0.5 rad), 20 seeds each: estimate / sigma^2 in 0.95..1.08 at
    100 Hz and 0.97..1.05 at 1 kHz for sigma = 1e-4..1e-2 rad; pure 1e-3 rad quantisation
    reads 1.00..1.08 q^2/12 (the plateau alone, without the lattice, 0.80..1.05).
    dt [s] only scales the reported density (``noise_floor_report``); psi: (n_samples,)
    or (n_samples, n_links) [rad]; t [s]: the sample times of irregular samples (then the
    k-th divided differences at those times, each scaled to unit weight norm, replace the
    differences: on a jittered record the differences read the timing error as noise).
    """
    return noise_floor_report(psi, dt, t=t)["noise_floor"]
