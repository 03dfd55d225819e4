"""Figures of the three-view cross-check for a config (default: the C1 preset).

Writes into comparisons/output/crosscheck_<name>/ (ignored by git):
  trajectories.png  Exudyn and analytic angles overlaid
  difference.png    |psi_exudyn - psi_analytic| per link on a log scale
  pinocchio_hist.png  histogram of Pinocchio-vs-closed-form relative errors (mass, Coriolis, gravity)
  summary.json      the crosscheck JSON

    python comparisons/crosscheck_figures.py [CONFIG] [--set forcing.frequency_hz=0.6]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from analytic import physical_from_lumped
from mbs_pendulum.agreement import crosscheck
from mbs_pendulum.config import load_config, parse_set
from mbs_pendulum.engines.pinocchio import closed_form_errors

OUT = Path(__file__).resolve().parent / "output"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config", nargs="?", default="c1")
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    cfg = load_config(args.config, parse_set(args.set))
    out = Path(args.out) if args.out else OUT / f"crosscheck_{cfg.name}"
    out.mkdir(parents=True, exist_ok=True)

    physical = cfg.physical or physical_from_lumped(cfg.model.lumped)
    check = crosscheck(cfg)
    ref, ex = check.analytic, check.exudyn
    n = cfg.n_links

    fig, ax = plt.subplots(figsize=(9, 4))
    for k in range(n):
        ax.plot(ref.t, ref.psi[:, k], lw=2.2, alpha=0.45, label=f"analytic $\\psi_{k + 1}$")
        ax.plot(ex.t, ex.psi[:, k], "--", lw=0.9, color="k" if k == 0 else None, label=f"Exudyn $\\psi_{k + 1}$")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("angle [rad]")
    ax.set_title(f"{cfg.name}: Exudyn kinematic tree over the closed form")
    ax.legend(ncol=2, fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "trajectories.png", dpi=120)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(9, 3.6))
    for k in range(n):
        ax.semilogy(ref.t[1:], np.abs(ex.psi[1:, k] - ref.psi[1:, k]) + 1e-18, lw=0.8, label=f"link {k + 1}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("|psi_Exudyn - psi_analytic| [rad]")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "difference.png", dpi=120)
    plt.close(fig)

    errs = closed_form_errors(physical, n_states=1000)
    fig, ax = plt.subplots(figsize=(7, 3.6))
    bins = np.logspace(-18, -11, 50)
    for key, v in errs.items():
        ax.hist(np.maximum(v, 1e-18), bins=bins, histtype="step", lw=1.5, label=key.replace("_", " "))
    ax.set_xscale("log")
    ax.axvline(1e-12, color="r", ls=":", label="1e-12 bound")
    ax.set_xlabel("relative error, Pinocchio vs closed form")
    ax.set_ylabel("states")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "pinocchio_hist.png", dpi=120)
    plt.close(fig)

    summary = check.to_json()
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    print(json.dumps(summary, indent=2))
    print(f"figures in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
