"""The compare figure of a fit (MATLAB's ``compare`` layout): for every run, each link's
measured angle (dots) under the model's (line), with the fit % (NRMSE) per link in the
legend, and below them the input that drove the run -- the measured torque of each driven
joint [N m], or the square-wave drive u x q on link 1. Under multiple shooting the model's
curve is the fitted segments' (each from its fitted state), drawn with a break at every
segment start (a dotted vertical line)."""

from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from ..residuals import fit_percent  # noqa: E402

#: most runs drawn in one compare figure (more go to compare_2.png, ...)
RUNS_PER_FIGURE = 4


def compare_series(problem, z: np.ndarray) -> list[dict]:
    """Per parent run: t [s], psi_meas, psi_model (segments joined, NaN between them), the
    segment starts [s], and the input (``input_t`` [s], ``input`` (samples, k), ``input_labels``)
    of the fitted ``problem`` (``ident.problem.IdentificationProblem``) at unknowns z."""
    values, x0s = problem.unpack(z)
    series = problem.per_run(z)
    runs: dict[str, dict] = {}
    for s, run, x0 in zip(series, problem.runs, x0s):
        r = runs.setdefault(run.parent, {"name": run.parent, "t": [], "psi_meas": [], "psi_model": [], "starts": [],
                                         "run": run})
        gap = np.full((1, s["psi_meas"].shape[1]), np.nan)
        r["t"] += [s["t"], [np.nan]]
        r["psi_meas"] += [s["psi_meas"], gap]
        r["psi_model"] += [s["psi_model"], gap]
        r["starts"].append(float(s["t"][0]))
    out = []
    for r in runs.values():
        run = r.pop("run")
        t_in, u_in, labels = _input_of(problem.structure, values, run)
        out.append({**r, "t": np.concatenate(r["t"]), "psi_meas": np.concatenate(r["psi_meas"]),
                    "psi_model": np.concatenate(r["psi_model"]), "input_t": t_in, "input": u_in,
                    "input_labels": labels})
    return out


def _input_of(structure, values: dict[str, float], run) -> tuple[np.ndarray | None, np.ndarray | None, list[str]]:
    """(t [s], the input (samples, k) [N m], labels) of a run: its driven joints' torques as the
    model applies them, or the square wave's u x q; (None, None, []) for a free run."""
    if run.tau is not None:
        joints = [j for j in range(1, structure.n + 1) if np.any(run.tau[:, j - 1] != 0.0)]
        model = structure.model_for(values, run)
        tau = model.forcing.joint_torques(run.tau_t)
        return run.tau_t, tau[:, [j - 1 for j in joints]], [f"$\\tau_{j}$" for j in joints]
    if run.u_full is not None and structure.amplitude_nm is not None:
        return run.u_t, (structure.amplitude_nm * run.u_full)[:, None], ["$u\\,q$ (link 1)"]
    return None, None, []


def plot_compare(series: list[dict], path: Path, title: str) -> list[Path]:
    """The compare figure(s) (module docstring); ``RUNS_PER_FIGURE`` runs a figure: ``path``,
    then ``<stem>_2.png``, ... Returns the files."""
    files = []
    for k in range(0, len(series), RUNS_PER_FIGURE):
        chunk = series[k:k + RUNS_PER_FIGURE]
        target = path if k == 0 else path.with_name(f"{path.stem}_{k // RUNS_PER_FIGURE + 1}{path.suffix}")
        files.append(_one_figure(chunk, target, title))
    return files


def _one_figure(series: list[dict], path: Path, title: str) -> Path:
    n = series[0]["psi_meas"].shape[1]
    has_input = any(s["input"] is not None for s in series)
    rows = n + int(has_input)
    fig, axes = plt.subplots(rows, len(series), figsize=(4.4 * len(series) + 0.8, 1.9 * rows + 0.9),
                             squeeze=False, sharex="col")
    for c, s in enumerate(series):
        ok = np.isfinite(s["t"])
        fit = fit_percent(s["psi_meas"][ok], s["psi_model"][ok])
        for i in range(n):
            ax = axes[i, c]
            ax.plot(s["t"], s["psi_meas"][:, i], ".", ms=1.6, color="0.45", label="data")
            ax.plot(s["t"], s["psi_model"][:, i], "-", lw=0.9, color=f"C{i}", label=f"model, fit {fit[i]:.1f} %")
            for t0 in s["starts"][1:]:
                ax.axvline(t0, color="0.85", lw=0.5, ls=":")
            ax.legend(fontsize=7, loc="upper right", frameon=False)
            if c == 0:
                ax.set_ylabel(f"$\\psi_{i + 1}$ [rad]")
        axes[0, c].set_title(s["name"], fontsize=9)
        if has_input:
            ax = axes[n, c]
            if s["input"] is not None:
                for j, label in enumerate(s["input_labels"]):
                    ax.plot(s["input_t"], s["input"][:, j], lw=0.7, color=f"C{n + j}", label=label)
                ax.legend(fontsize=7, loc="upper right", frameon=False, ncol=2)
            if c == 0:
                ax.set_ylabel("input [N m]")
        axes[-1, c].set_xlabel("t [s]")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
