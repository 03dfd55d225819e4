"""Signal helpers shared by the residual diagnostics: shapes, sampling step, correlation sums, JSON."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy import fft as sp_fft

Array = np.ndarray

#: two-sided 99 % quantile of the standard normal distribution
Z99 = 2.5758293035489004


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


def on_uniform_grid(t: Array, *series: Array | None, rtol: float = 0.01) -> tuple[Array, ...]:
    """(t_u, series on t_u): t itself where its steps are uniform to rtol, else a uniform grid
    at the median step over the same span with every (N, ...) series through a cubic spline
    (None stays None) -- for the diagnostics that need equal steps; fits keep the record's times."""
    t = np.asarray(t, dtype=float)
    d = np.diff(t)
    dt = float(np.median(d))
    if np.max(np.abs(d - dt)) <= rtol * dt:
        return (t, *series)
    from scipy.interpolate import CubicSpline

    tu = t[0] + dt * np.arange(int(np.floor((t[-1] - t[0]) / dt + 1e-9)) + 1)
    return (tu, *(None if s is None else CubicSpline(t, np.asarray(s, float), axis=0)(tu) for s in series))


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
