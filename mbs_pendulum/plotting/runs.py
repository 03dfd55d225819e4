"""Figures of a run: angles against time and phase portraits (psi_i, psi_dot_i)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from ..simulation import RunResult  # noqa: E402


def plot_angles(result: RunResult, path: str | Path) -> Path:
    """psi_i(t) [rad] for every link, with the forcing torque [N m] below."""
    fig, axes = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    for k in range(result.n_links):
        axes[0].plot(result.t, result.psi[:, k], lw=1, label=f"$\\psi_{k + 1}$")
    _mark_contacts(axes[0], result)
    axes[0].set_ylabel("angle [rad]")
    axes[0].legend(loc="upper right", ncol=result.n_links)
    axes[0].set_title(f"{result.name} ({result.backend})")
    axes[1].plot(result.t, result.torque_nm, lw=1, color="k")
    axes[1].set_ylabel("$M_e$ [N m]")
    axes[1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def plot_phase(result: RunResult, path: str | Path) -> Path:
    """Phase portraits (psi_i [rad], psi_dot_i [rad/s]), one panel per link."""
    n = result.n_links
    fig, axes = plt.subplots(1, n, figsize=(3.6 * n, 3.4), squeeze=False)
    for k in range(n):
        ax = axes[0, k]
        ax.plot(result.psi[:, k], result.omega[:, k], lw=0.7)
        ax.set_xlabel(f"$\\psi_{k + 1}$ [rad]")
        ax.set_ylabel(f"$\\dot\\psi_{k + 1}$ [rad/s]")
    fig.suptitle(f"{result.name}: phase portraits")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def _mark_contacts(ax, result: RunResult) -> None:
    """Impacts (thin red lines) and permanent contact / penetration (green spans) of a run with limiters."""
    import numpy as np

    ev = result.events
    if ev is not None:
        for k, e in enumerate(ev.impacts):
            ax.axvline(e.t, color="tab:red", lw=0.4, alpha=0.5, label="impact" if k == 0 else None)
    mask = result.in_contact
    if mask is not None and mask.size:
        on = np.any(mask, axis=1)
        edges = np.flatnonzero(np.diff(np.concatenate([[0], on.astype(int), [0]])))
        for k, (a, b) in enumerate(zip(edges[::2], edges[1::2])):
            ax.axvspan(result.t[a], result.t[min(b, len(result.t)) - 1], color="tab:green", alpha=0.2, lw=0,
                       label=("sliding (permanent contact)" if ev is not None else "in contact") if k == 0 else None)
