"""Benchmark: identification of the paper-style design, default optimiser vs the paper's method.

Data: the virtual rig (C1 as the truth) writes the paper's design — five periodic runs
(0.2, 0.35, 0.6, 0.85, 1.1 Hz, or the nearest periodic frequency), 20 s each after the
transient, and a 24 s decaying run from the 0.5 Hz attractor — at 100 Hz with noise and
quantisation: 6 runs, 124 s. Unknowns: the paper's 13 parameters (B1..B3, N12, N13, N23,
M1, M2, T1..T3, c, eps), the 6 initial states and drive shifts (48 more; more with multiple
shooting). Start: every parameter off by +-10..20 % (seeded), initial states from the data.
Each row is the fit `identify` makes (``shooting.plan_stages``: the horizon chosen from the
data by continuation, multiple shooting where a run is not predictable over its length),
run in this process on the same data and start:

    least_squares     (default) TRF, Jacobian by the forward sensitivity equations
    least_squares_fd  TRF, Jacobian by block forward differences
    paper_simplex     Nelder-Mead with random-search restarts (budget --simplex-evaluations)

    python comparisons/bench_identify.py [--json] [--simplex-evaluations 1500] [--rows least_squares,...]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from mbs_pendulum.config import load_config
from mbs_pendulum.data import read_experiments
from mbs_pendulum.ident.fitting import build_structure, fit_structure, initial_fcr
from mbs_pendulum.ident.jacobian import jacobian_method
from mbs_pendulum.ident.parameters import values_from_lumped
from mbs_pendulum.ident.problem import estimate_noise_floor, prepare_runs
from mbs_pendulum.ident.shooting import plan_stages
from mbs_pendulum.residuals import noise_floor
from mbs_pendulum.virtual_rig import RigDesign, write_virtual_rig


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--simplex-evaluations", type=float, default=1500.0)
    ap.add_argument("--data", default=None, help="reuse/keep the virtual-rig folder here")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--rows", default="least_squares,least_squares_fd,paper_simplex",
                    help="comma-separated rows to run (default: all three)")
    args = ap.parse_args(argv)
    args.rows = args.rows.split(",")

    truth = load_config("c1")
    folder = Path(args.data) if args.data else Path(tempfile.mkdtemp(prefix="bench_identify_"))
    design = RigDesign(transient_s=200.0)
    if not (folder / "experiments.yaml").is_file():
        write_virtual_rig(truth, folder, design)
    data = read_experiments(folder)
    runs = prepare_runs(data, 100.0)

    rng = np.random.default_rng(args.seed)
    true_values = values_from_lumped(truth.model.lumped)
    structure, _ = build_structure(truth, data)
    start = {p.name: p.value * (1 + rng.choice([-1, 1]) * rng.uniform(0.1, 0.2)) for p in structure.parameters}
    structure = structure.with_values(start)
    f0 = initial_fcr(structure, runs)
    floor = float(np.mean([noise_floor(r.psi, 0.01) for r in runs]))

    out = {"design": {"runs": [r.name for r in runs], "seconds_of_data": sum(r.duration_s for r in runs),
                      "sample_rate_hz": 100.0, "parameters": len(structure.free),
                      "initial_condition_unknowns": 2 * structure.n * len(runs)},
           "fcr_start": f0, "noise_floor_estimate": floor}
    rows = (("least_squares", "least_squares", {"max_iterations": 60, "jacobian": "auto"}),
            ("least_squares_fd", "least_squares", {"max_iterations": 60, "jacobian": "fd"}),
            ("paper_simplex", "paper_simplex", {"max_evaluations": args.simplex_evaluations}))
    fit_floor = estimate_noise_floor(runs)
    for row, method, kw in rows:
        if row not in args.rows:
            continue
        t0 = time.perf_counter()
        cpu0 = time.process_time()
        res, _, plan = plan_stages(structure, data, None, 100.0, fit_floor,
                                   lambda s, r, **o: fit_structure(s, r, method, uncertainty=False, **kw, **o),
                                   jacobian=kw.get("jacobian", "auto"))
        sec, cpu = time.perf_counter() - t0, time.process_time() - cpu0
        err = {k: abs(res.values[k] / v - 1) for k, v in true_values.items()}
        out[row] = {"seconds": sec, "cpu_seconds": cpu, "fcr": res.fcr,
                    "evaluations": round(res.fit.evaluations, 6),
                    "iterations": res.fit.iterations, "fcr_over_floor": res.fcr / floor,
                    "jacobian": jacobian_method(res.problem)[0] if method == "least_squares" else None,
                    "horizon_s": plan.horizon_s, "max_rel_error_inertial": max(err.values())}
    if "least_squares" in out:
        best = out["least_squares"]
        out.update(seconds=best["seconds"], fcr=best["fcr"], evaluations=best["evaluations"],
                   jacobian=best["jacobian"])
    if "least_squares" in out and "least_squares_fd" in out:
        out["speedup_vs_fd"] = out["least_squares_fd"]["seconds"] / out["least_squares"]["seconds"]
    if "least_squares" in out and "paper_simplex" in out:
        out["speedup_vs_paper"] = out["paper_simplex"]["seconds"] / out["least_squares"]["seconds"]
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(f"{len(runs)} runs, {out['design']['seconds_of_data']:.0f} s of data; start F_cr {f0:.3e}, floor {floor:.3e}")
        for m in ("least_squares", "least_squares_fd", "paper_simplex"):
            if m in out:
                r = out[m]
                print(f"  {m:16s} {r['seconds']:7.1f} s  F_cr {r['fcr']:.3e} ({r['fcr_over_floor']:.2f} x floor)  "
                      f"{r['evaluations']:.0f} evaluations  jacobian {r['jacobian']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
