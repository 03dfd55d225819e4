"""Discovery on free runs of C1 holding a term outside the library.

Writes free-swing runs (large random starting angles, 0.5 mrad noise, 12-bit encoders) of
C1 plus one extra torque, then runs close-loop (discovery on) from C1 several per cent off
and prints the verdict, the terms kept, F_cr / floor before and after and the held-out RMS.

    python comparisons/discovery_free_rig.py detent      # 0.04 sin(2 phi_3) N m on joint 3
    python comparisons/discovery_free_rig.py sqrt-damping  # 0.004 |w_2|^0.5 w_2 N m on joint 2

(--rate, --runs, --seconds, --out.) The detent torque is a term of the dictionary; the
square-root damping is in neither library nor dictionary (scipy DOP853 integrates it).
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from analytic import ChainModel, mass_matrix
from analytic.dynamics import Effects
from mbs_pendulum.api import close_loop
from mbs_pendulum.config import load_config
from mbs_pendulum.data import write_manifest, write_run_csv
from mbs_pendulum.ident.closeloop import CloseLoopSettings

START = {"resistance.dry_torque": [90.0, 14.5, 7.0], "resistance.viscous": 0.56, "resistance.eps_s": 7.2,
         "chain.lumped.B": [1690.0, 1350.0, 170.0]}


def truth_rhs(case: str):
    c1 = load_config("c1").model
    if case == "detent":
        model = ChainModel(c1.lumped, c1.resistance, effects=Effects(3, discovered_sin2phi_nm=[0.0, 0.0, 0.04]))
        return lambda t, x: model.rhs(t, x)
    model = ChainModel(c1.lumped, c1.resistance)

    def rhs(t: float, x: np.ndarray) -> np.ndarray:  # + 0.004 |w2|^0.5 w2 in joint 2 (D^T: links 2 and 1)
        f = model.rhs(t, x)
        w2 = x[4] - x[3]
        m = 0.004 * math.sqrt(abs(w2)) * w2
        f[3:] += np.linalg.solve(mass_matrix(model.lumped.K, x[:3]), np.array([m, -m, 0.0]))
        return f

    return rhs


def write_rig(folder: Path, case: str, runs: int, seconds: float, rate_hz: float, seed: int = 0) -> Path:
    rhs = truth_rhs(case)
    rng = np.random.default_rng(seed)
    q = 2 * math.pi / 4096
    entries = []
    for k in range(runs):
        t = np.arange(0.0, seconds, 1.0 / rate_hz)
        x0 = np.concatenate([rng.uniform(-2.0, 2.0, 3), np.zeros(3)])
        sol = solve_ivp(rhs, (0.0, t[-1]), x0, method="DOP853", t_eval=t, rtol=1e-10, atol=1e-12)
        psi = sol.y[:3].T + rng.normal(0.0, 5e-4, (t.size, 3))
        write_run_csv(folder / f"free{k}.csv", t, np.round(psi / q) * q)
        entries.append({"name": f"free{k}", "file": f"free{k}.csv", "kind": "free"})
    write_manifest(folder, 3, entries, rig=f"free-run rig ({case})", sample_rate_hz=rate_hz, amplitude_nm=None)
    return folder


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("case", choices=["detent", "sqrt-damping"])
    ap.add_argument("--rate", type=float, default=200.0)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    root = Path(args.out or tempfile.mkdtemp())
    (root / "rig").mkdir(parents=True, exist_ok=True)
    folder = write_rig(root / "rig", args.case, args.runs, args.seconds, args.rate)
    t0 = time.perf_counter()
    res = close_loop(str(folder), load_config("c1", START), root / "out", CloseLoopSettings(max_effects=2))
    doc = json.loads((root / "out" / "report.json").read_text())
    print(json.dumps({"case": args.case, "verdict": res.verdict, "effect_added": doc["effect_added"],
                      "partial_effects": doc["partial_effects"],
                      "fcr_over_floor_before": res.base.fcr / res.noise_floor,
                      "fcr_over_floor_after": res.final.fcr / res.noise_floor,
                      "heldout_rms_before": res.heldout_before, "heldout_rms_after": res.heldout_after,
                      "seconds": time.perf_counter() - t0, "out": str(root / "out")}, indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
