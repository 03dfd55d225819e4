"""Residual analysis after identification: MATLAB-style ``compare`` / ``resid`` plus
pendulum-specific diagnostics that point at a missing physical effect.

Conventions (all functions):

* signals are arrays of shape (n_samples,) or (n_samples, n_channels); channels are
  columns (one per link); samples are uniformly spaced in time;
* the output residual is e = psi_meas - psi_model [rad];
* the torque-space ("equation error") residual is
  tau_res = M(psi) psi_ddot + S(psi) psi_dot^2 + tau_R(psi_dot) + G(psi) - e_1 M_e  [N m],
  the left-hand side of the equations of motion (see README, "The model") evaluated on
  the measured motion; it is zero for a perfect model and noise-free data;
* correlation bands are 99 % bands, 2.576 / sqrt(N), valid when the residual is white;
* everything is vectorised over samples (numpy / scipy only); 10^5 samples take
  milliseconds per function.

Functions
---------
fit_percent        NRMSE fit per channel [%] (MATLAB ``compare``)
fcr                mean squared residual F_cr [rad^2]
autocorrelation    normalised autocorrelation, lags 0..L, with band
cross_correlation  normalised residual-input cross-correlation, lags -L..L, with band
whiteness          band count and Ljung-Box portmanteau test
binned             residual against a state variable (mean, std, count per bin, structure)
noise_floor        measurement-noise variance per sample from the data alone [rad^2]
state_bins         residual of every link against relative joint velocities, angles, forcing phase
equation_error     torque-space residual from the measured motion [N m]
run_diagnostics    all of the above for one run, as a JSON-serialisable dict

and helpers: noise_floor_report (per-channel details), chain_lhs (vectorised left-hand
side of the equations of motion, with the model's optional effects), lagged_drive
(motor-lag filter of a sampled drive torque), to_jsonable.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy import fft as sp_fft
from scipy import stats
from scipy.signal import lfilter, savgol_coeffs, savgol_filter

from analytic.chain import gravity_torque
from analytic.resistance import TWO_OVER_PI, joint_torque, relative_velocity

if TYPE_CHECKING:
    from analytic.dynamics import ChainModel

Array = np.ndarray

#: two-sided 99 % quantile of the standard normal distribution
Z99 = 2.5758293035489004

__all__ = [
    "Z99", "autocorrelation", "binned", "chain_lhs", "cross_correlation", "equation_error", "fcr",
    "fit_percent", "lagged_drive", "noise_floor", "noise_floor_report", "run_diagnostics", "state_bins",
    "to_jsonable", "whiteness",
]


# ----------------------------------------------------------------------------- helpers


def _as_2d(x: Array, name: str = "array") -> Array:
    """(n,) -> (n, 1); (n, c) unchanged; float copy-free where possible."""
    a = np.asarray(x, dtype=float)
    if a.ndim == 1:
        return a[:, None]
    if a.ndim != 2:
        raise ValueError(f"{name} must be 1-D or 2-D (samples x channels), got shape {a.shape}")
    return a


def _sample_step(t: Array, rtol: float = 0.01) -> float:
    """The uniform sample step of t [s]; ValueError if the spacing varies by more than rtol."""
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise ValueError("t must be 1-D with at least two samples")
    d = np.diff(t)
    dt = float(np.median(d))
    if not dt > 0:
        raise ValueError("t must increase")
    if np.max(np.abs(d - dt)) > rtol * dt:
        raise ValueError(
            f"samples are not uniformly spaced (step {d.min():.6g}..{d.max():.6g} s); resample first"
        )
    return dt


def _xcorr_sums(a: Array, b: Array, max_lag: int) -> tuple[Array, Array]:
    """Raw lagged sums by FFT, columnwise: c[k] = sum_t a[t+k] b[t] for k = 0..L and for
    k = -L..-1 (returned separately as neg[k'] for k = -k', k' = 1..L). a, b: (N, c)."""
    n = a.shape[0]
    nfft = sp_fft.next_fast_len(2 * n - 1, real=True)
    A = sp_fft.rfft(a, nfft, axis=0)
    B = sp_fft.rfft(b, nfft, axis=0)
    c = sp_fft.irfft(A * np.conj(B), nfft, axis=0)
    pos = c[: max_lag + 1]
    neg = c[nfft - max_lag:][::-1] if max_lag > 0 else c[:0]
    return pos, neg


def _check_lag(max_lag: int, n: int) -> int:
    max_lag = int(max_lag)
    if max_lag < 0 or max_lag >= n:
        raise ValueError(f"max_lag must be in 0..{n - 1} (n_samples - 1), got {max_lag}")
    return max_lag


def to_jsonable(obj: Any) -> Any:
    """Numpy scalars/arrays -> Python floats/ints/lists; NaN and inf -> None (strict JSON)."""
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if math.isfinite(v) else None
    return obj


# ----------------------------------------------------------------------------- compare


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


# ----------------------------------------------------------------------------- noise floor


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


def noise_floor_report(psi: np.ndarray, dt: float, k_max: int = 8, tol: float = 0.05) -> dict:
    """Per-channel details of ``noise_floor`` (see there): ``variance`` [rad^2] per channel,
    ``k`` (difference order used), ``s_k`` (the normalised estimates for k = 1..k_max,
    channels x k), ``quantum`` (lattice step q [rad] or None), ``quantisation_variance``
    (q^2/12 or None), ``psd_rad2_per_hz`` (one-sided white-noise density 2 sigma^2 dt),
    ``noise_floor`` (mean over channels) and ``dt_s``.
    """
    y = _as_2d(psi, "psi")
    if not dt > 0:
        raise ValueError("dt must be > 0")
    n, c = y.shape
    k_max = int(min(k_max, max(1, (n - 2) // 4)))
    if n < 8:
        raise ValueError("noise_floor needs at least 8 samples")
    s = np.empty((c, k_max))
    d = y
    for k in range(1, k_max + 1):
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


def noise_floor(psi: np.ndarray, dt: float) -> float:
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
    or (n_samples, n_links) [rad], uniform samples.
    """
    return noise_floor_report(psi, dt)["noise_floor"]


# ----------------------------------------------------------------------------- state bins


def _wrap(a: Array) -> Array:
    """Angle into [-pi, pi)."""
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def state_bins(run_t: np.ndarray, psi: np.ndarray, omega: np.ndarray, u: np.ndarray | None,
               e: np.ndarray, forcing_period: float | None, n_bins: int = 20,
               e_unit: str = "rad") -> dict:
    """Residual of every link binned against the state, to point at a missing effect.

    Variables (n links):

    * ``w1..wn``: relative joint velocities w_j [rad/s], w_1 = omega_1,
      w_j = omega_j - omega_{j-1} (the arguments of the joint laws): structure at w = 0
      or odd in w means a joint friction law (dry T_j, eps_j, viscous c_j) is off;
      bins over the 0.5..99.5 percentile range;
    * ``psi1..psin``: absolute angles wrapped to [-pi, pi) [rad]: gravity / mass / offset
      terms (M_i, a sensor zero);
    * ``phase``: forcing phase (t mod T)/T in [0, 1) when forcing_period T [s] is given
      (forcing law referenced to t = 0): amplitude, duty ratio or a delay of the drive;
    * ``u``: the recorded control level (-1, 0, 1; bins of width 1) when u varies.

    The variables of one run are correlated (w_2 = omega_2 - omega_1 moves against w_1 in
    the first mode), so a term in w_1 also scores on w_2: compare the scores and look at
    the curves (a step at w = 0 of the right joint), not only at the top one. The torque
    residual of ``equation_error`` localises better than the angle residual, which the
    dynamics integrate and mix over links.

    e: (n_samples, n_links) residual (unit e_unit: "rad" for psi residuals, "N m" for
    ``equation_error``); run_t [s], psi [rad], omega [rad/s] of the same samples.
    Returns {"variables": {name: {"label", "unit"}}, "bins": {"link<i>": {name: binned()}},
    "structure": {"link<i>": {name: eta^2}}, "dominant": {"link<i>": {"variable", "structure"}},
    "e_unit": ...}; eta^2 is ``binned``'s between-bin share of the residual variance.
    """
    t = np.asarray(run_t, dtype=float).reshape(-1)
    P = _as_2d(psi, "psi")
    W = _as_2d(omega, "omega")
    E = _as_2d(e, "e")
    n = P.shape[1]
    if not (P.shape[0] == W.shape[0] == E.shape[0] == t.size):
        raise ValueError("t, psi, omega and e must have the same number of samples")
    if W.shape[1] != n or E.shape[1] != n:
        raise ValueError("psi, omega and e must have one column per link")
    rel = relative_velocity(W)
    variables: dict[str, dict[str, Any]] = {}
    xs: dict[str, tuple[Array, tuple | None, int]] = {}
    for j in range(n):
        name = f"w{j + 1}"
        x = rel[:, j]
        lo, hi = np.nanpercentile(x, [0.5, 99.5]) if np.isfinite(x).any() else (0.0, 1.0)
        variables[name] = {"label": f"w_{j + 1}" + (" = omega_1" if j == 0 else f" = omega_{j + 1} - omega_{j}"),
                           "unit": "rad/s"}
        xs[name] = (x, (float(lo), float(hi)), n_bins)
    for j in range(n):
        name = f"psi{j + 1}"
        variables[name] = {"label": f"psi_{j + 1} (wrapped)", "unit": "rad"}
        xs[name] = (_wrap(P[:, j]), None, n_bins)
    if forcing_period is not None and forcing_period > 0:
        variables["phase"] = {"label": f"forcing phase (t mod {forcing_period:g} s) / period", "unit": "-"}
        xs["phase"] = (np.mod(t, forcing_period) / forcing_period, (0.0, 1.0), n_bins)
    if u is not None:
        uu = np.asarray(u, dtype=float).reshape(-1)
        if uu.size != t.size:
            raise ValueError("u must have one value per sample")
        if np.ptp(uu) > 0:
            variables["u"] = {"label": "control u", "unit": "-"}
            xs["u"] = (uu, (-1.5, 1.5), 3)
    bins: dict[str, dict[str, dict]] = {}
    structure: dict[str, dict[str, float]] = {}
    dominant: dict[str, dict[str, Any]] = {}
    for i in range(n):
        key = f"link{i + 1}"
        bins[key] = {name: binned(E[:, i], x, nb, rng) for name, (x, rng, nb) in xs.items()}
        structure[key] = {name: b["structure"] for name, b in bins[key].items()}
        finite = {k: v for k, v in structure[key].items() if np.isfinite(v)}
        best = max(finite, key=finite.get) if finite else None
        dominant[key] = {"variable": best, "structure": finite.get(best, float("nan")) if best else float("nan")}
    return {"variables": variables, "bins": bins, "structure": structure, "dominant": dominant,
            "e_unit": e_unit}


# ----------------------------------------------------------------------------- equation error


def _odd_window(window_s: float, dt: float, polyorder: int) -> int:
    """window_s [s] -> odd number of samples > polyorder."""
    w = int(round(window_s / dt))
    if w % 2 == 0:
        w += 1
    if w <= polyorder:
        w = polyorder + 1 + (polyorder % 2 == 0)
        w += (w % 2 == 0)
    return w


def _effect_vec(effects, name: str, n: int, default: float = 0.0) -> Array:
    v = getattr(effects, name, None)
    return np.full(n, default) if v is None else np.broadcast_to(np.asarray(v, dtype=float), (n,)).copy()


def chain_lhs(model: ChainModel, psi: Array, psi_dot: Array, psi_ddot: Array) -> Array:
    """Left-hand side of the equations of motion without the drive, per sample [N m], (N, n):

        M(psi) psi_ddot + S(psi) psi_dot^2 + D^T M_R(D psi_dot) + G(psi)   (+ effects)

    from model.lumped (K, M) and model.resistance (eq. 3), plus the optional terms of
    ``model.effects`` (analytic.dynamics.Effects) when they are on: Stribeck
    Ts_j exp(-(w_j/vs_j)^2)(2/pi) arctan(eps_j w_j), joint stiffness k_j (phi_j - phi0_j),
    load-dependent friction mu_j |F_j| (2/pi) arctan(eps_j w_j) (all added to M_Rj), and air
    drag kd_i |psi_dot_i| psi_dot_i on link i. The reaction force F_j is evaluated with the
    given psi_ddot (exactly; the simulation kernel takes one fixed-point step, O(mu^2) off).
    The motor lag acts on the drive and is handled in ``equation_error``.

    Vectorised without n x n arrays per sample: with c = cos psi, s = sin psi,
    M_ij = K_ij (c_i c_j + s_i s_j) and S_ij = K_ij (s_i c_j - c_i s_j), so
    (M a)_i = c_i (K (c a))_i + s_i (K (s a))_i and (S v)_i = s_i (K (c v))_i - c_i (K (s v))_i
    (K symmetric, products elementwise): four (N, n) x (n, n) products.
    """
    K, Mg = model.lumped.K, model.lumped.M
    psi, psi_dot, psi_ddot = (np.atleast_2d(np.asarray(v, dtype=float)) for v in (psi, psi_dot, psi_ddot))
    n = K.shape[0]
    c, s = np.cos(psi), np.sin(psi)
    v2 = psi_dot * psi_dot
    Ma = c * ((c * psi_ddot) @ K) + s * ((s * psi_ddot) @ K)
    Sv = s * ((c * v2) @ K) - c * ((s * v2) @ K)
    w = relative_velocity(psi_dot)
    mr = joint_torque(model.resistance, w)  # per joint, (N, n)
    tau_abs = Ma + Sv + gravity_torque(Mg, psi)
    eff = getattr(model, "effects", None)
    if eff is not None and eff.active:
        dry_shape = TWO_OVER_PI * np.arctan(model.resistance.eps_s * w)
        ts = _effect_vec(eff, "stribeck_torque_nm", n)
        if np.any(ts):
            vs = _effect_vec(eff, "stribeck_velocity_rad_s", n, 0.1)
            mr = mr + ts * np.exp(-((w / vs) ** 2)) * dry_shape
        k = _effect_vec(eff, "joint_stiffness_nm_per_rad", n)
        if np.any(k):
            phi0 = _effect_vec(eff, "joint_rest_angle_rad", n)
            mr = mr + k * (relative_velocity(psi) - phi0)  # phi = D psi (same difference)
        mu = _effect_vec(eff, "load_friction_m", n)
        if np.any(mu):
            if eff.tail_mass_kg is None or eff.length_m is None:
                raise ValueError("load-dependent friction needs tail_mass_kg and length_m (a physical chain)")
            g = float(eff.gravity_mps2)
            tail = _effect_vec(eff, "tail_mass_kg", n)
            ell = np.nan_to_num(_effect_vec(eff, "length_m", n))
            ex = psi_ddot * c - v2 * s  # e''_i, world x and y (y up)
            ey = psi_ddot * s + v2 * c
            # F_j = sum_i coef_ji e''_i + tail_j (0, g), coef_ji = a_i (i >= j) else tail_j l_i
            coef = np.where(np.arange(n)[None, :] >= np.arange(n)[:, None], (Mg / g)[None, :],
                            tail[:, None] * ell[None, :])
            fx = ex @ coef.T
            fy = ey @ coef.T + tail * g
            mr = mr + mu * np.hypot(fx, fy) * dry_shape
        kd = _effect_vec(eff, "air_drag_nms2", n)
        if np.any(kd):
            tau_abs = tau_abs + kd * np.abs(psi_dot) * psi_dot
    tau_r = mr - np.concatenate([mr[:, 1:], np.zeros((mr.shape[0], 1))], axis=1)  # D^T M_R
    return tau_abs + tau_r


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
    the commanded torque on link 1 at the samples, or None for no forcing.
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
    tau = chain_lhs(model, ps, pd, pdd)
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


# ----------------------------------------------------------------------------- one run


def _safe_ratio(a, b):
    """a / b elementwise, inf where b = 0 (None in JSON)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.divide(np.asarray(a, dtype=float), np.asarray(b, dtype=float))


def _default_max_lag(n: int, dt: float) -> int:
    """25 lags (MATLAB resid), or 0.5 s if that is more, at most n/5."""
    return int(max(1, min(n // 5, max(25, round(0.5 / dt)))))


def run_diagnostics(t, psi_meas, psi_model, omega, u, torque_nm, model, forcing_period=None,
                    max_lag=None, window_s: float = 0.05, polyorder: int = 3) -> dict:
    """Every diagnostic of this module for one run, as a JSON-serialisable dict.

    t [s] (N,), uniform; psi_meas, psi_model [rad] (N, n); omega [rad/s] (N, n) measured
    velocities or None (then Savitzky-Golay estimates of psi_meas, 0.05 s cubic); u (N,)
    recorded control or None; torque_nm [N m] (N,) applied link-1 torque or None (no
    forcing); model: analytic.ChainModel for the equation error, or None to skip it;
    forcing_period [s] for the phase bins; max_lag [samples] (default: 25 or 0.5 s,
    whichever is longer, at most N/5); window_s [s], polyorder: the equation error's
    Savitzky-Golay filter (see ``equation_error`` for choosing them).

    Keys: n_links, n_samples, dt_s, max_lag, fcr_rad2 (``fcr``), noise_floor_rad2
    (``noise_floor`` of psi_meas), fcr_over_noise_floor (about 1 for a perfect model),
    links: [{link, fit_percent, rms_rad, mean_rad, max_abs_rad, whiteness{...},
    autocorrelation{lags, r, band}, cross_correlation{lags, r, band} | None}],
    noise_floor (per-channel report of ``noise_floor_report``), state_bins (``state_bins``
    of e [rad]), equation_error ({rms_nm, rms_nm_all, noise_rms_nm (expected from the
    noise floor), rms_over_noise, window_samples, polyorder, state_bins of tau_res [N m]
    away from drive jumps} | None). Lists, floats, ints, bools, None only (NaN and inf
    become None), so json.dumps(..., allow_nan=False) works.
    """
    tt = np.asarray(t, dtype=float).reshape(-1)
    Pm = _as_2d(psi_meas, "psi_meas")
    Ps = _as_2d(psi_model, "psi_model")
    if Pm.shape != Ps.shape:
        raise ValueError(f"psi_meas {Pm.shape} and psi_model {Ps.shape} differ in shape")
    n_s, n = Pm.shape
    dt = _sample_step(tt)
    e = Pm - Ps
    if omega is None:
        w = _odd_window(0.05, dt, 3)
        W = savgol_filter(Pm, w, 3, deriv=1, delta=dt, axis=0)
    else:
        W = _as_2d(omega, "omega")
    L = _default_max_lag(n_s, dt) if max_lag is None else int(max_lag)
    lags, r_auto, band = autocorrelation(e, L)
    uu = None if u is None else np.asarray(u, dtype=float).reshape(-1)
    have_u = uu is not None and np.ptp(uu) > 0
    if have_u:
        xl, r_x, xband = cross_correlation(e, uu, L)
    fits = fit_percent(Pm, Ps)
    links = []
    for i in range(n):
        links.append({
            "link": i + 1,
            "fit_percent": fits[i],
            "rms_rad": float(np.sqrt(np.mean(e[:, i] ** 2))),
            "mean_rad": float(np.mean(e[:, i])),
            "max_abs_rad": float(np.max(np.abs(e[:, i]))),
            "whiteness": whiteness(e[:, i], L),
            "autocorrelation": {"lags": lags, "r": r_auto[:, i], "band": band},
            "cross_correlation": ({"lags": xl, "r": r_x[:, i], "band": xband} if have_u else None),
        })
    nf = noise_floor_report(Pm, dt)
    F = fcr(e)
    out: dict[str, Any] = {
        "n_links": n, "n_samples": n_s, "dt_s": dt, "max_lag": L,
        "fcr_rad2": F, "noise_floor_rad2": nf["noise_floor"],
        "fcr_over_noise_floor": _safe_ratio(F, nf["noise_floor"]),
        "links": links,
        "noise_floor": {k: nf[k] for k in ("variance", "k", "quantum", "quantisation_variance", "psd_rad2_per_hz")},
        "state_bins": state_bins(tt, Pm, W, uu, e, forcing_period, e_unit="rad"),
        "equation_error": None,
    }
    if model is not None:
        ee = equation_error(model, tt, Pm, torque_nm, window_s=window_s, polyorder=polyorder,
                            noise_var=nf["variance"])
        idx = ee["index"]
        good = ~ee["near_jump"]
        sb = state_bins(ee["t"][good], ee["psi"][good], ee["psi_dot"][good],
                        None if uu is None else uu[idx][good], ee["tau_residual"][good], forcing_period,
                        e_unit="N m")
        out["equation_error"] = {
            "rms_nm": ee["rms_nm"], "rms_nm_all": ee["rms_nm_all"], "noise_rms_nm": ee["noise_rms_nm"],
            "rms_over_noise": _safe_ratio(ee["rms_nm"], ee["noise_rms_nm"]), "window_samples": ee["window_samples"],
            "polyorder": int(polyorder), "state_bins": sb,
        }
    return to_jsonable(out)
