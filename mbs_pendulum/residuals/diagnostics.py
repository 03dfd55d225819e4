"""All residual diagnostics of one run as a JSON-serialisable dict."""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.signal import savgol_filter

from .bins import state_bins
from .compare import autocorrelation, cross_correlation, fcr, fit_percent, whiteness
from .equation_error import _odd_window, equation_error
from .noise import noise_floor_report
from .signals import _as_2d, _sample_step, to_jsonable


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
