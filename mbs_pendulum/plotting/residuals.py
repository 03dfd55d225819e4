"""Figures of the residual analysis (``mbs_pendulum.residuals``), matplotlib Agg.

* ``plot_residuals``: residual e_i(t) per link [rad], with its RMS;
* ``plot_whiteness``: autocorrelation with the 99 % band and cross-correlation with the
  input, per link, from ``run_diagnostics``;
* ``plot_state_bins``: binned residual (mean +- std) against relative joint velocity,
  angle, forcing phase and control level, per link, with the structure score eta^2.

Each function writes one PNG and returns its path.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["plot_residuals", "plot_state_bins", "plot_whiteness"]


def _arr(x) -> np.ndarray:
    """Array or list (None for a JSON NaN) -> 1-D float array."""
    if x is None:
        return np.array([])
    return np.array([np.nan if v is None else v for v in np.ravel(np.asarray(x, dtype=object))], dtype=float)


def plot_residuals(t: np.ndarray, e: np.ndarray, path: str | Path, title: str = "residuals",
                   unit: str = "rad") -> Path:
    """Residual e_i(t) = psi_i,meas - psi_i,model per link against t [s], one panel each,
    with its RMS and mean in the panel label. e: (n_samples,) or (n_samples, n_links)."""
    t = np.asarray(t, dtype=float)
    E = np.asarray(e, dtype=float)
    if E.ndim == 1:
        E = E[:, None]
    n = E.shape[1]
    fig, axes = plt.subplots(n, 1, figsize=(9, 1.9 * n + 1.0), sharex=True, squeeze=False)
    for i in range(n):
        ax = axes[i, 0]
        y = E[:, i]
        ax.plot(t, y, lw=0.7, color=f"C{i}")
        ax.axhline(0.0, color="k", lw=0.5)
        rms = float(np.sqrt(np.mean(y * y)))
        ax.set_ylabel(f"$e_{i + 1}$ [{unit}]")
        ax.text(0.01, 0.95, f"link {i + 1}: RMS {rms:.3g} {unit}, mean {np.mean(y):.3g} {unit}",
                transform=ax.transAxes, va="top", fontsize=8,
                bbox={"facecolor": "white", "alpha": 0.7, "lw": 0})
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def plot_whiteness(diag: dict, path: str | Path) -> Path:
    """Autocorrelation r_ee (lags 0..L) and cross-correlation r_eu (lags -L..L) of each
    link's residual, against lag [s], with the 99 % band +-2.576/sqrt(N).
    diag: the dict of ``run_diagnostics``."""
    links = diag["links"]
    dt = float(diag.get("dt_s") or 1.0)
    n = len(links)
    has_x = any(lk.get("cross_correlation") for lk in links)
    ncol = 2 if has_x else 1
    fig, axes = plt.subplots(n, ncol, figsize=(5.2 * ncol, 2.2 * n + 0.9), squeeze=False)
    for i, lk in enumerate(links):
        ac = lk["autocorrelation"]
        lags = _arr(ac["lags"]) * dt
        r = _arr(ac["r"])
        band = float(ac["band"])
        ax = axes[i, 0]
        ax.vlines(lags, 0.0, r, lw=0.8, color=f"C{i}")
        ax.axhspan(-band, band, color="0.85", zorder=0, label="99 % band")
        ax.axhline(0.0, color="k", lw=0.5)
        w = lk["whiteness"]
        p = w.get("p_value")
        ax.set_title(f"link {i + 1}: autocorrelation of e  (Ljung-Box p = "
                     f"{'n/a' if p is None else f'{p:.2g}'}, "
                     f"{100 * (w.get('fraction_outside_band') or 0):.0f} % of lags outside)", fontsize=8)
        ax.set_ylabel("$r_{ee}$ [-]")
        ax.set_xlabel("lag [s]")
        ax.grid(alpha=0.3)
        if i == 0:
            ax.legend(fontsize=7, loc="upper right")
        if has_x:
            ax = axes[i, 1]
            xc = lk.get("cross_correlation")
            if xc:
                xl = _arr(xc["lags"]) * dt
                ax.vlines(xl, 0.0, _arr(xc["r"]), lw=0.8, color=f"C{i}")
                b = float(xc["band"])
                ax.axhspan(-b, b, color="0.85", zorder=0)
                ax.axhline(0.0, color="k", lw=0.5)
                ax.axvline(0.0, color="k", lw=0.5, ls=":")
            ax.set_title(f"link {i + 1}: cross-correlation e(t) with u(t - lag)", fontsize=8)
            ax.set_ylabel("$r_{eu}$ [-]")
            ax.set_xlabel("lag [s]")
            ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def plot_state_bins(diag: dict, path: str | Path, which: str = "output") -> Path:
    """Binned residual (mean +- std per bin) against the state, one row per link:
    relative joint velocities w_j [rad/s] (all joints), wrapped angles psi_j [rad],
    forcing phase [-] and control level u [-] when present; each legend entry carries the
    structure score eta^2 (share of the residual variance explained by the bin means).

    diag: the dict of ``run_diagnostics`` (which = "output" plots its ``state_bins`` of
    the angle residual, which = "equation" those of the torque residual), or directly a
    ``state_bins`` result."""
    if "bins" in diag:
        sb = diag
    elif which == "equation":
        if not diag.get("equation_error"):
            raise ValueError("diag has no equation_error (run_diagnostics was given no model)")
        sb = diag["equation_error"]["state_bins"]
    else:
        sb = diag["state_bins"]
    unit = sb.get("e_unit", "rad")
    links = list(sb["bins"].keys())
    names = list(next(iter(sb["bins"].values())).keys()) if links else []
    groups = [("relative joint velocity $w_j$ [rad/s]", [v for v in names if v.startswith("w")]),
              ("absolute angle $\\psi_j$ (wrapped) [rad]", [v for v in names if v.startswith("psi")]),
              ("forcing phase (t mod T)/T [-]", [v for v in names if v == "phase"]),
              ("control u [-]", [v for v in names if v == "u"])]
    groups = [g for g in groups if g[1]]
    n = len(links)
    ncol = len(groups)
    fig, axes = plt.subplots(n, ncol, figsize=(4.3 * ncol, 2.5 * n + 0.8), squeeze=False)
    for i, key in enumerate(links):
        for c, (xlabel, vars_) in enumerate(groups):
            ax = axes[i, c]
            for k, v in enumerate(vars_):
                b = sb["bins"][key][v]
                x = _arr(b["centers"])
                m = _arr(b["mean"])
                s = _arr(b["std"])
                eta = sb["structure"][key][v]
                lab = f"{v} ($\\eta^2$ = {'n/a' if eta is None else f'{eta:.2f}'})"
                color = f"C{k}"
                ax.plot(x, m, "o-", ms=3, lw=1, color=color, label=lab)
                ax.fill_between(x, m - s, m + s, color=color, alpha=0.15, lw=0)
            ax.axhline(0.0, color="k", lw=0.5)
            ax.set_xlabel(xlabel, fontsize=8)
            ax.set_ylabel(f"link {key[4:]}: residual [{unit}]", fontsize=8)
            ax.legend(fontsize=6.5, loc="best")
            ax.grid(alpha=0.3)
    kind = "torque (equation-error) residual" if unit != "rad" else "angle residual"
    fig.suptitle(f"binned {kind}: bin mean $\\pm$ std", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)
