"""close-loop on paper-design virtual-rig data: clean data and each library effect alone.

The design of section 5 of the paper as an identification engineer would record it: five
periodic runs over 0.2-1.1 Hz and a decaying run, 20 s each at 100 Hz, a drive whose
square wave runs in continuous time with a random phase per run (switches between
samples), 1 mrad angle noise and 12-bit quantisation. The truth is C1 (plus one effect);
the start is C1 with every inertial and friction constant scattered by a few per cent
(log-normal, ``--spread``, a new draw per seed). close-loop runs with no other help. A
case passes when clean data answer ``none`` and an effect is named (the right kind at the
right place) with F_cr <= 1.5 x the floor; an effect that the base model without it already
fits to 1.5 x the floor is not in the data at this noise level, and is reported as
undetectable (``comparisons/detectability.py`` measures that for a range of sizes).

    python comparisons/paper_design_closeloop.py [--seeds 0,1] [--cases clean,air_drag,...] [--json]

Writes comparisons/output/paper_design/{table.md,table.json}; rows of earlier runs stay in
the table (a case and seed run again replace their row), so seeds can be added one at a time.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from mbs_pendulum.config import load_config
from mbs_pendulum.data import read_experiments
from mbs_pendulum.ident.closeloop import CloseLoopSettings, close_loop
from mbs_pendulum.virtual_rig import RigDesign, write_virtual_rig

OUT = Path(__file__).resolve().parent / "output" / "paper_design"
FLOOR_FACTOR = CloseLoopSettings().floor_factor
FREQUENCIES_HZ = (0.2, 0.5, 0.8, 0.93, 1.07)

#: case -> (overrides of the true model, the effect close-loop should name)
CASES = {
    "clean": ({}, None),
    "stribeck": ({"effects": {"stribeck": {"torque_nm": [0.05, 0.0, 0.0], "velocity_rad_s": 0.3}}},
                 {"name": "stribeck", "joint": 1}),
    "load_dependent_friction": ({"effects": {"load_dependent_friction": {"mu_m": [0.0, 2e-3, 0.0]}}},
                                {"name": "load_dependent_friction", "joint": 2}),
    "joint_stiffness": ({"effects": {"joint_stiffness": {"k_nm_per_rad": [0.0, 0.0, 0.01]}}},
                        {"name": "joint_stiffness", "joint": 3}),
    "air_drag": ({"effects": {"air_drag": {"kd_nms2": [0.0, 0.0, 2e-3]}}}, {"name": "air_drag", "link": 3}),
    "motor_lag": ({"effects": {"motor_lag": {"time_constant_s": 0.04}}}, {"name": "motor_lag", "channel": 1}),
    "forcing_asymmetry": ({"forcing.asymmetry_nm": 0.12}, {"name": "forcing_asymmetry", "channel": 1}),
    "sensor_offset": ({"effects": {"sensor_offset": {"offset_rad": [0.0, 0.03, 0.0]}}},
                      {"name": "sensor_offset", "channel": 2}),
}


def start_overrides(seed: int, spread: float) -> dict:
    """C1 with B, N, M, T, c, eps each scaled by exp(N(0, spread)) (paper units)."""
    rng = np.random.default_rng(1000 + seed)
    c1 = load_config("c1").spec

    def f() -> float:
        return float(np.exp(rng.normal(0.0, spread)))

    lumped = c1.chain.lumped
    return {"chain.lumped.B": [b * f() for b in lumped.B], "chain.lumped.M": [m * f() for m in lumped.M],
            "chain.lumped.N": {k: v * f() for k, v in lumped.N.items()},
            "resistance.dry_torque": [t * f() for t in c1.resistance.dry_torque],
            "resistance.viscous": float(c1.resistance.viscous) * f(), "resistance.eps_s": float(c1.resistance.eps_s) * f()}


def run_case(case: str, seed: int, spread: float, folder: Path, quiet: bool = True) -> dict:
    over, expected = CASES[case]
    truth = load_config("c1", over)
    design = RigDesign(periodic_hz=FREQUENCIES_HZ, record_s=20.0, transient_s=100.0, sample_rate_hz=100.0,
                       noise_rad=1e-3, seed=seed, max_shift_hz=0.0)
    write_virtual_rig(truth, folder, design)
    start = load_config("c1", start_overrides(seed, spread))
    t0 = time.perf_counter()
    res = close_loop(start, read_experiments(folder), CloseLoopSettings(max_effects=2), quiet=quiet)
    found = [t.to_json() for t in res.accepted]
    ok = (res.verdict == "none") if expected is None else (res.verdict == "effect_found" and expected in found)
    # an effect the base model (without it) already fits to the floor is not in the data:
    # 'none' is then the right answer, reported as undetectable (not as a pass)
    floor_eff = (res.floor_with_unknowns or res.noise_floor) / res.noise_floor
    detectable = expected is None or res.base.fcr / res.noise_floor > FLOOR_FACTOR * floor_eff
    return {"case": case, "seed": seed, "verdict": res.verdict, "effects": found,
            "partial": [t.to_json() for t in res.partial], "expected": expected, "pass": bool(ok),
            "detectable": bool(detectable), "floor_eff_over_floor": floor_eff,
            "fcr_base_over_floor": res.base.fcr / res.noise_floor, "fcr_final_over_floor": res.final.fcr / res.noise_floor,
            "horizon_s": res.plan.horizon_s if res.plan else None, "heldout_rms_before": res.heldout_before,
            "heldout_rms_after": res.heldout_after, "seconds": time.perf_counter() - t0}


def status(row: dict) -> str:
    """'yes' / 'no', or 'undetectable' when the base model without the effect already
    reached floor_factor x the floor (rows of older runs: against the floor itself)."""
    if row["pass"]:
        return "yes"
    detectable = row.get("detectable", row["expected"] is None or row["fcr_base_over_floor"] > FLOOR_FACTOR)
    return "no" if detectable else "undetectable"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0")
    ap.add_argument("--cases", default=",".join(CASES))
    ap.add_argument("--spread", type=float, default=0.05, help="log-normal scatter of the start (default 0.05)")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--verbose", action="store_true", help="print close-loop's progress")
    args = ap.parse_args(argv)
    OUT.mkdir(parents=True, exist_ok=True)
    table = OUT / "table.json"
    # rows of earlier runs are kept (a case re-run replaces its row): the table grows by seed
    earlier = json.loads(table.read_text()) if table.exists() else []
    rows = []
    for seed in (int(s) for s in args.seeds.split(",")):
        for case in args.cases.split(","):
            row = run_case(case, seed, args.spread, OUT / f"data_{case}_{seed}", not args.verbose)
            rows.append(row)
            print(f"{case:24s} seed {seed}: {row['verdict']:12s} {row['effects'] or ''} F_cr/floor "
                  f"{row['fcr_base_over_floor']:.2f} -> {row['fcr_final_over_floor']:.2f}, H {row['horizon_s']}, "
                  f"{row['seconds']:.0f} s {status(row)}", file=sys.stderr, flush=True)
    run_now = {(r["case"], r["seed"]) for r in rows}
    order = list(CASES)
    merged = [r for r in earlier if (r["case"], r["seed"]) not in run_now] + rows
    merged.sort(key=lambda r: (r["seed"], order.index(r["case"]) if r["case"] in order else len(order)))
    lines = ["| case | seed | verdict | effects named | F_cr / floor (base → final) | horizon | time | pass |",
             "| --- | ---: | --- | --- | ---: | --- | ---: | --- |"]
    for r in merged:
        eff = ", ".join(f"{e['name']} {next(v for k, v in e.items() if k != 'name')}" for e in r["effects"]) or "-"
        hz = "whole runs" if r["horizon_s"] is None else f"{r['horizon_s']:.2g} s"
        lines.append(f"| {r['case']} | {r['seed']} | {r['verdict']} | {eff} | {r['fcr_base_over_floor']:.2f} → "
                     f"{r['fcr_final_over_floor']:.2f} | {hz} | {r['seconds']:.0f} s | {status(r)} |")
    (OUT / "table.md").write_text("\n".join(lines) + "\n")
    table.write_text(json.dumps(merged, indent=2))
    print(json.dumps(rows, indent=2) if args.json else "\n".join(lines))
    return 0 if all(status(r) != "no" for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
