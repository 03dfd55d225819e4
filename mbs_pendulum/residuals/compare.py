"""MATLAB-style ``compare`` and ``resid``: fit per channel, F_cr, auto- and cross-correlation with
99 % bands, whiteness (band count, Ljung-Box), residual binned against a state variable."""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

from .signals import Z99, _as_2d, _check_lag, _xcorr_sums


def fit_percent(y_meas: np.ndarray, y_model: np.ndarray) -> np.ndarray:
    """Normalised-RMSE fit per channel [%], as MATLAB's ``compare``:

        fit_c = 100 (1 - ||y_c - yhat_c||_2 / ||y_c - mean(y_c)||_2)

    100 for a perfect model, 0 for a model no better than the measured mean, negative for
    worse; unbounded below. Arrays (n_samples,) or (n_samples, n_channels) in any common
    unit; returns shape (n_channels,) (shape (1,) for 1-D input). A constant measured
    channel gives NaN (the fit is undefined).
    """
    y = _as_2d(y_meas, "y_meas")
    yh = _as_2d(y_model, "y_model")
    if y.shape != yh.shape:
        raise ValueError(f"y_meas {y.shape} and y_model {yh.shape} differ in shape")
    num = np.linalg.norm(y - yh, axis=0)
    den = np.linalg.norm(y - y.mean(axis=0), axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = 100.0 * (1.0 - num / den)
    return np.where(den > 0, out, np.nan)


def fcr(residual: np.ndarray) -> float:
    """Mean squared residual F_cr [rad^2] over all samples and channels:

        F_cr = sum_{k=1..N} sum_{i=1..n} e_{k,i}^2 / (N n)

    with N samples and n channels (links). This is the per-sample, per-channel mean, so
    that it is directly comparable with the noise variance of one channel
    (``noise_floor``). The paper's criterion sums the squared deviations of the three
    psi signals and divides by the number of samples only; that value is n * F_cr here
    (3 F_cr for the triple pendulum). NaNs are not allowed.
    """
    e = _as_2d(residual, "residual")
    if e.size == 0:
        raise ValueError("empty residual")
    return float(np.mean(e * e))


# ----------------------------------------------------------------------------- resid


def autocorrelation(e: np.ndarray, max_lag: int) -> tuple[np.ndarray, np.ndarray, float]:
    """Normalised (biased) autocorrelation of the residual, lags 0..max_lag [samples]:

        r(k) = sum_{t=1..N-k} (e_t - ebar)(e_{t+k} - ebar) / sum_{t=1..N} (e_t - ebar)^2,  r(0) = 1

    computed by FFT (O(N log N)). e: (N,) -> r (max_lag+1,); (N, c) -> r (max_lag+1, c).
    Returns (lags, r, band) with the 99 % band 2.576/sqrt(N) for k >= 1 under whiteness.
    The mean is removed (a residual bias shows in ``run_diagnostics`` as mean_rad); a
    constant channel gives NaN.
    """
    x = _as_2d(e, "e")
    n = x.shape[0]
    max_lag = _check_lag(max_lag, n)
    x = x - x.mean(axis=0)
    pos, _ = _xcorr_sums(x, x, max_lag)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = pos / pos[0]
    r = np.where(pos[0] > 0, r, np.nan)
    if np.ndim(e) == 1:
        r = r[:, 0]
    return np.arange(max_lag + 1), r, Z99 / math.sqrt(n)


def cross_correlation(e: np.ndarray, u: np.ndarray, max_lag: int) -> tuple[np.ndarray, np.ndarray, float]:
    """Normalised cross-correlation of residual and input, lags -max_lag..max_lag [samples]:

        r_eu(k) = sum_t (e_{t+k} - ebar)(u_t - ubar) / sqrt(sum (e - ebar)^2 sum (u - ubar)^2)

    (sums over the overlapping samples). A positive lag k correlates the residual with the
    input k samples EARLIER (e(t) with u(t-k)), as MATLAB's ``resid``; a residual that is
    a delayed copy of the input peaks at k = +delay. Correlation at negative lags means
    feedback or a non-causal effect. The 99 % band 2.576/sqrt(N) holds when e is white
    (whatever the colour of u). e: (N,) or (N, c); u: (N,). Returns (lags, r, band),
    r shape (2 max_lag + 1,) or (2 max_lag + 1, c); NaN when u or e is constant.
    """
    x = _as_2d(e, "e")
    uu = np.asarray(u, dtype=float).reshape(-1)
    n = x.shape[0]
    if uu.size != n:
        raise ValueError(f"e has {n} samples, u has {uu.size}")
    max_lag = _check_lag(max_lag, n)
    x = x - x.mean(axis=0)
    uu = (uu - uu.mean())[:, None]
    pos, neg = _xcorr_sums(x, uu, max_lag)
    full = np.concatenate([neg[::-1], pos], axis=0)
    den = np.sqrt(np.sum(x * x, axis=0) * np.sum(uu * uu))
    with np.errstate(divide="ignore", invalid="ignore"):
        r = full / den
    r = np.where(den > 0, r, np.nan)
    if np.ndim(e) == 1:
        r = r[:, 0]
    return np.arange(-max_lag, max_lag + 1), r, Z99 / math.sqrt(n)


def whiteness(e: np.ndarray, max_lag: int = 25, alpha: float = 0.01) -> dict:
    """Whiteness of a 1-D residual over lags 1..max_lag.

    * ``fraction_outside_band``: share of lags 1..L with |r(k)| > 2.576/sqrt(N)
      (about 1 % for white noise);
    * Ljung-Box portmanteau statistic Q = N (N + 2) sum_{k=1..L} r(k)^2 / (N - k), which is
      chi^2 with L degrees of freedom for white noise; ``p_value`` = P(chi^2_L > Q);
    * ``white`` = p_value >= alpha (default 0.01, the level of the band).

    Also returns ``max_abs_r``, ``band``, ``max_lag``, ``n_samples``. With 10^4..10^5
    samples the test is very sensitive: a deterministic model error of a few percent of
    the noise already makes the residual "not white".
    """
    x = np.asarray(e, dtype=float)
    if x.ndim != 1:
        raise ValueError("whiteness takes one channel (1-D residual)")
    n = x.size
    max_lag = int(max_lag)
    if max_lag < 1:
        raise ValueError("max_lag must be >= 1")
    _, r, band = autocorrelation(x, max_lag)
    rk = r[1:]
    k = np.arange(1, max_lag + 1)
    q = float(n * (n + 2) * np.sum(rk * rk / (n - k)))
    p = float(stats.chi2.sf(q, max_lag)) if np.isfinite(q) else float("nan")
    return {
        "fraction_outside_band": float(np.mean(np.abs(rk) > band)),
        "ljung_box_q": q,
        "p_value": p,
        "white": bool(p >= alpha),
        "max_abs_r": float(np.nanmax(np.abs(rk))) if np.any(np.isfinite(rk)) else float("nan"),
        "band": band,
        "max_lag": max_lag,
        "n_samples": n,
    }


# ----------------------------------------------------------------------------- binning


def binned(e: np.ndarray, x: np.ndarray, n_bins: int = 20, range_: tuple | None = None,
           min_count: int = 5) -> dict:
    """Residual e (1-D, any unit) against a variable x (1-D, same length), in n_bins equal
    bins over range_ (default [min x, max x]); samples outside range_ or non-finite are left out.

    Returns numpy arrays ``centers``, ``edges`` (n_bins + 1), ``mean``, ``std`` (ddof 1),
    ``count``; bins with fewer than min_count (5) samples have NaN mean and std. Also

        ``structure`` = eta^2 = sum_b n_b (mean_b - ebar)^2 / sum_i (e_i - ebar)^2

    over the samples in the valid bins (ebar their mean): the share of the residual's
    variance that is a function of x at the bin resolution (0..1; 1 = e is a function of
    x, ~0 = independent). For independent e and x it is about (B - 1)/(N - 1) for B valid
    bins and N samples, returned as ``structure_if_independent``.
    """
    ev = np.asarray(e, dtype=float).reshape(-1)
    xv = np.asarray(x, dtype=float).reshape(-1)
    if ev.size != xv.size:
        raise ValueError(f"e has {ev.size} samples, x has {xv.size}")
    n_bins = int(n_bins)
    if n_bins < 1:
        raise ValueError("n_bins must be >= 1")
    ok = np.isfinite(ev) & np.isfinite(xv)
    if range_ is None:
        if not ok.any():
            lo, hi = 0.0, 1.0
        else:
            lo, hi = float(xv[ok].min()), float(xv[ok].max())
    else:
        lo, hi = float(range_[0]), float(range_[1])
    if not hi > lo:
        hi = lo + (abs(lo) * 1e-9 + 1e-12)
    ok &= (xv >= lo) & (xv <= hi)
    edges = np.linspace(lo, hi, n_bins + 1)
    centers = 0.5 * (edges[1:] + edges[:-1])
    xs, es = xv[ok], ev[ok]
    idx = np.minimum(((xs - lo) * (n_bins / (hi - lo))).astype(np.int64), n_bins - 1)
    count = np.bincount(idx, minlength=n_bins)
    s1 = np.bincount(idx, weights=es, minlength=n_bins)
    with np.errstate(divide="ignore", invalid="ignore"):
        mean = s1 / count
    dev = es - mean[idx]
    s2 = np.bincount(idx, weights=dev * dev, minlength=n_bins)
    with np.errstate(divide="ignore", invalid="ignore"):
        std = np.sqrt(s2 / (count - 1))
    valid = count >= min_count
    mean = np.where(valid, mean, np.nan)
    std = np.where(valid, std, np.nan)
    # correlation ratio over the samples in valid bins
    in_valid = valid[idx]
    nv = int(in_valid.sum())
    structure = float("nan")
    null = float("nan")
    if nv >= 2:
        ebar = float(es[in_valid].mean())
        total = float(np.sum((es[in_valid] - ebar) ** 2))
        between = float(np.sum(count[valid] * (mean[valid] - ebar) ** 2))
        structure = between / total if total > 0 else 0.0
        null = (int(valid.sum()) - 1) / (nv - 1)
    return {
        "centers": centers, "edges": edges, "mean": mean, "std": std, "count": count,
        "structure": structure, "structure_if_independent": null,
    }
