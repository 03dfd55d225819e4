"""Fig. 3 spectra: Lyapunov exponents of the periodic, quasi-periodic and chaotic attractors
of the triple pendulum (C1) with the horizontal barrier under the end of link 3 (e = 0).

For each bundled preset (``fig3_periodic``, ``fig3_quasiperiodic``, ``fig3_chaotic``, and the
impacts-only torus ``fig3_quasiperiodic_impacts``) the
7 exponents (state + forcing phase) are computed through the impacts and the stretches of
permanent contact (``mbs-pendulum lyapunov`` does the same for one config), the running
estimates are plotted, and the spectrum's signature is checked:

* periodic: the phase exponent 0, all other finite exponents < 0;
* quasi-periodic: a second exponent near 0 (|lambda| < ``--zero-tol``, default 0.01 1/s);
* chaotic: one positive exponent (> ``--zero-tol``);
* two exponents -inf when the attractor slides on the barrier (one -inf for plastic
  impacts without sliding).

The seed paper's values (Fig. 3 caption) are printed next to ours for reference: its
attractors come from its own rig model and forcing, ours from the presets' scan
(comparisons/fig3_barrier.py), so only the signatures are comparable.

    python comparisons/fig3_spectra.py [--json] [--periods 500] [--transient 100]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from mbs_pendulum.analysis.lyapunov import lyapunov_spectrum
from mbs_pendulum.config import load_config

OUT = Path(__file__).resolve().parent / "output"
PRESETS = {"fig3_periodic": "periodic", "fig3_quasiperiodic": "quasi-periodic", "fig3_chaotic": "chaotic",
           "fig3_quasiperiodic_impacts": "quasi-periodic"}
#: Fig. 3 caption of the seed paper (b: quasi-periodic, c: chaotic; (a) has no values there),
#: both with sliding stretches
PAPER = {"fig3_quasiperiodic": [0.00, 0.0, -0.10, -1.05, -2.0, -math.inf, -math.inf],
         "fig3_chaotic": [0.01, 0.0, -0.12, -0.74, -1.92, -math.inf, -math.inf]}


def signature(exponents: np.ndarray, zero_tol: float) -> dict:
    """Counts of positive / ~zero / negative / -inf exponents and the class they imply."""
    lam = np.asarray(exponents, float)
    fin = lam[np.isfinite(lam)]
    pos = int(np.sum(fin > zero_tol))
    zero = int(np.sum(np.abs(fin) <= zero_tol))
    kind = "chaotic" if pos else ("quasi-periodic" if zero >= 2 else "periodic")
    return {"positive": pos, "zero": zero, "negative": int(np.sum(fin < -zero_tol)),
            "minus_inf": int(np.sum(np.isneginf(lam))), "class": kind}


def _fmt(v: float) -> str:
    return "-inf" if v == -math.inf else f"{v:.3g}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--periods", type=int, default=500)
    ap.add_argument("--transient", type=int, default=100)
    ap.add_argument("--zero-tol", type=float, default=0.01, help="|lambda| below this counts as zero [1/s]")
    a = ap.parse_args(argv)
    OUT.mkdir(parents=True, exist_ok=True)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(PRESETS), figsize=(5 * len(PRESETS), 4))
    rows = []
    for ax, (name, expected) in zip(axes, PRESETS.items()):
        cfg = load_config(name)
        contacts = cfg.limiters
        t = time.perf_counter()
        r = lyapunov_spectrum(cfg.model, cfg.x0, periods=a.periods, transient_periods=a.transient,
                              contacts=contacts, rtol=cfg.rtol, atol=cfg.atol)
        wall = time.perf_counter() - t
        sig = signature(r.exponents, a.zero_tol)
        rows.append({"config": name, "expected": expected, **r.to_json(), "signature": sig,
                     "signature_ok": sig["class"] == expected, "paper": [_fmt(v) for v in PAPER.get(name, [])],
                     "wall_s": wall})
        for i in range(r.running.shape[1]):
            if np.isfinite(r.exponents[i]):
                ax.plot(r.times, r.running[:, i], lw=0.8, label=f"{r.exponents[i]:.3g}")
        ax.axhline(0.0, color="k", lw=0.4)
        ax.set_ylim(-3, 1.5)
        ax.set_title(f"{name}: {sig['class']}, {sig['minus_inf']} x -inf", fontsize=9)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("running estimate [1/s]")
        ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    png = OUT / "fig3_spectra.png"
    fig.savefig(png, dpi=130)
    plt.close(fig)
    report = {"attractors": rows, "periods": a.periods, "transient_periods": a.transient, "figure": str(png)}
    (OUT / "fig3_spectra.json").write_text(json.dumps(report, indent=2))
    if a.json:
        print(json.dumps(report, indent=2))
    else:
        for row in rows:
            ok = "ok" if row["signature_ok"] else "MISMATCH"
            print(f"{row['config']:20s} {row['signature']['class']:15s} [{ok}] "
                  + ", ".join(_fmt(v) if isinstance(v, float) else v for v in row["exponents"])
                  + f"  ({row['events']['impacts']} impacts, {row['events']['sticks']} contact onsets, "
                  f"{row['wall_s']:.1f} s)")
            if row["paper"]:
                print(f"{'':20s} paper Fig. 3:   " + ", ".join(row["paper"]))
        print(f"wrote {png} and {OUT / 'fig3_spectra.json'}")
    return 0 if all(r["signature_ok"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
