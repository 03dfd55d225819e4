"""Figures of identification and close-loop: model against data per run, residual series,
the decaying run before and after (the paper's Fig. 5). Each writes one PNG, returns its path."""

from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def plot_runs(series: list[dict], path: Path, title: str) -> Path:
    n_runs = len(series)
    n = series[0]["psi_meas"].shape[1]
    fig, axes = plt.subplots(n_runs, 1, figsize=(10, 2.4 * n_runs), squeeze=False)
    for ax, s in zip(axes[:, 0], series):
        for i in range(n):
            ax.plot(s["t"], s["psi_meas"][:, i], ".", ms=1.5, color=f"C{i}")
            ax.plot(s["t"], s["psi_model"][:, i], "-", lw=0.9, color=f"C{i}", label=f"$\\psi_{i + 1}$")
        ax.set_ylabel("angle [rad]")
        ax.set_title(f"{s['name']}: data (dots), model (lines), F_cr {s['fcr']:.3e} rad$^2$", fontsize=9)
    axes[-1, 0].set_xlabel("t [s]")
    axes[0, 0].legend(ncol=n, fontsize=8, loc="upper right")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_residual_series(series: list[dict], path: Path, title: str) -> Path:
    n_runs = len(series)
    n = series[0]["psi_meas"].shape[1]
    fig, axes = plt.subplots(n_runs, 1, figsize=(10, 2.0 * n_runs), squeeze=False, sharex=False)
    for ax, s in zip(axes[:, 0], series):
        for i in range(n):
            ax.plot(s["t"], s["residual"][:, i], lw=0.6, label=f"link {i + 1}")
        ax.set_ylabel("residual [rad]")
        ax.set_title(s["name"], fontsize=9)
    axes[-1, 0].set_xlabel("t [s]")
    axes[0, 0].legend(ncol=n, fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_decay(base_series: dict, final_series: dict, path: Path, tail_fraction: float = 0.3) -> Path:
    """Fig. 5 analogue: a run (the decaying one if any) with both models, and a zoom of its tail."""
    t = base_series["t"]
    n = base_series["psi_meas"].shape[1]
    k0 = int((1 - tail_fraction) * t.size)
    fig, axes = plt.subplots(2, 1, figsize=(10, 6.5))
    for ax, sl, title in ((axes[0], slice(None), "whole run"), (axes[1], slice(k0, None), "tail (zoom)")):
        for i in range(n):
            ax.plot(t[sl], base_series["psi_meas"][sl, i], ".", ms=2, color=f"C{i}", label=f"data $\\psi_{i + 1}$")
            ax.plot(t[sl], base_series["psi_model"][sl, i], ":", lw=1.0, color=f"C{i}")
            ax.plot(t[sl], final_series["psi_model"][sl, i], "-", lw=0.9, color=f"C{i}")
        ax.set_title(f"{base_series['name']}: {title} — dots data, dotted base model, solid final model", fontsize=9)
        ax.set_ylabel("angle [rad]")
    axes[1].set_xlabel("t [s]")
    axes[0].legend(ncol=n, fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_discovered_term(before: np.ndarray, after: np.ndarray, term: np.ndarray, row: int, path: Path,
                         title: str) -> Path:
    """The weak-form residual [N m s] of link ``row`` (1-based) over the integration windows,
    of the final model without the discovered term and with it, and the term's contribution."""

    k = np.arange(before.shape[0])
    fig, ax = plt.subplots(1, 1, figsize=(10, 3.2))
    ax.plot(k, before[:, row - 1], lw=0.7, label="final model without the term")
    ax.plot(k, after[:, row - 1], lw=0.7, label="final model")
    ax.plot(k, term[:, row - 1], lw=0.9, ls="--", label="what the fitted term removes")
    ax.set_xlabel("integration window (all fitted runs)")
    ax.set_ylabel(f"weak-form residual, link {row} [N m s]")
    ax.legend(fontsize=8)
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
