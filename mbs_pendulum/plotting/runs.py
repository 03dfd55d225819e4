"""Figures of a run: angles against time and phase portraits (psi_i, psi_dot_i)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from ..simulation import RunResult  # noqa: E402


#: runs longer than this [s] get a second panel with their last ZOOM_S seconds
ZOOM_ABOVE_S = 40.0
ZOOM_S = 10.0


def plot_angles(result: RunResult, path: str | Path) -> Path:
    """psi_i(t) [rad] for every link, with the forcing torque [N m] below; a long run also
    gets a panel of its last ``ZOOM_S`` seconds, where the individual swings can be seen."""
    span = float(result.t[-1] - result.t[0])
    zoom = span > ZOOM_ABOVE_S
    rows = [3, 2, 1] if zoom else [3, 1]
    fig, axes = plt.subplots(len(rows), 1, figsize=(10.5, 5.5 + 2.5 * zoom), gridspec_kw={"height_ratios": rows})
    panels = [(axes[0], slice(None))]
    if zoom:
        panels.append((axes[1], result.t >= result.t[-1] - ZOOM_S))
    for ax, sel in panels:
        _mark_contacts(ax, result)
        for k in range(result.n_links):
            ax.plot(result.t[sel], result.psi[sel, k], lw=1, label=f"$\\psi_{k + 1}$", zorder=3)
        ax.set_ylabel("angle [rad]")
    if zoom:
        axes[1].set_xlim(result.t[-1] - ZOOM_S, result.t[-1])
        axes[1].set_title(f"last {ZOOM_S:g} s", fontsize=9)
    axes[0].legend(loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=8, borderaxespad=0.0)
    axes[0].set_title(f"{result.name} ({result.backend})")
    axes[-1].plot(result.t, result.torque_nm, lw=1, color="k")
    axes[-1].set_ylabel("$M_e$ [N m]")
    axes[-1].set_xlabel("t [s]")
    axes[-1].sharex(axes[0])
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


#: impacts drawn as lines across the panel up to this count, else as ticks at its bottom
FULL_LINES_UP_TO = 40


def _mark_contacts(ax, result: RunResult) -> None:
    """Impacts (thin red lines) and permanent contact / penetration (green spans) of a run with limiters."""
    import numpy as np

    ev = result.events
    if ev is not None and ev.impacts:
        times = [e.t for e in ev.impacts]
        if len(times) <= FULL_LINES_UP_TO:
            ax.vlines(times, 0, 1, transform=ax.get_xaxis_transform(), color="tab:red", lw=0.4, alpha=0.5,
                      label="impact", zorder=1)
        else:  # many impacts: ticks along the bottom instead of lines across the data
            ax.vlines(times, 0, 0.05, transform=ax.get_xaxis_transform(), color="tab:red", lw=0.6,
                      label=f"impact ({len(times)})", zorder=4)
    mask = result.in_contact
    if mask is not None and mask.size and np.any(mask):
        # every span of contiguous samples in contact, t[a]..t[b - 1], as one collection across the
        # panel's height (one axvspan per span took 0.6 s of the 1.0 s figure of fig3_periodic's 241)
        ax.fill_between(result.t, 0, 1, where=np.any(mask, axis=1), transform=ax.get_xaxis_transform(),
                        color="tab:green", alpha=0.2, lw=0,
                        label="sliding (permanent contact)" if ev is not None else "in contact")
