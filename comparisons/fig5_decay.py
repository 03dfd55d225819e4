"""Fig. 5 analogue: models C1 and A1 against the decaying run, with a zoom of its tail.

Uses the identifications written by comparisons/table1_virtual.py (run it first; --quick
is enough), simulates the decaying run with the identified A1 and C1 models from their
estimated initial states, and writes comparisons/output/fig5_decay.png.

    python comparisons/fig5_decay.py [--quick]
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

from analytic import ChainModel, RecordedForcing, integrate
from mbs_pendulum.config import load_config
from mbs_pendulum.data import read_experiments

OUT = Path(__file__).resolve().parent / "output"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)
    table = OUT / "table1"
    data = read_experiments(table / ("data_quick" if args.quick else "data"))
    run = next(r for r in data.runs if r.kind == "decaying")
    fig, axes = plt.subplots(2, 1, figsize=(10, 7))
    k0 = int(0.7 * run.t.size)
    for ax, sl in ((axes[0], slice(None)), (axes[1], slice(k0, None))):
        ax.plot(run.t[sl], run.psi[sl, 0], ".", ms=2, color="k", label="data $\\psi_1$")
    for name, style in (("C1", "-"), ("A1", "--")):
        cfg = load_config(table / name / "identified_model.yaml")
        rep = json.loads((table / name / "report.json").read_text())
        x0 = np.array(next(r["x0"] for r in rep["runs"] if r["name"] == run.name))
        m = cfg.model
        model = ChainModel(m.lumped, m.resistance, RecordedForcing(run.t, run.u, data.amplitude_nm), m.effects)
        psi = integrate(model, x0, run.t).psi
        for ax, sl in ((axes[0], slice(None)), (axes[1], slice(k0, None))):
            ax.plot(run.t[sl], psi[sl, 0], style, lw=1, label=f"model {name} $\\psi_1$")
    axes[0].set_title(f"{run.name}: the forcing is switched off after {np.nonzero(run.u)[0][-1] * (run.t[1] - run.t[0]):.1f} s")
    axes[1].set_title("final phase of the decay (zoom)")
    for ax in axes:
        ax.set_xlabel("t [s]")
        ax.set_ylabel("angle [rad]")
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(OUT / "fig5_decay.png", dpi=120)
    print(f"wrote {OUT / 'fig5_decay.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
