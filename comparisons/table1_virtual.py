"""Table 1 analogue: the A1, B1 and C1 friction structures identified on virtual-rig data.

Truth: the C1 model of the paper (optionally with an undeclared effect, --effect). The virtual
rig records the paper's design (see mbs_pendulum.virtual_rig); each structure is identified
from the same start (C1 values, friction of the structure):

    A1  dry friction only       c = 0 (fixed), eps = 1000 s (fixed)
    B1  dry + viscous           eps = 1000 s (fixed)
    C1  dry + viscous, eps identified

Writes comparisons/output/table1/{table.md, table.json, <structure>/...}.

    python comparisons/table1_virtual.py [--quick] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from mbs_pendulum.config import (
    PAPER_DAMPING,
    PAPER_INERTIA,
    PAPER_MOMENT,
    PAPER_TORQUE,
    load_config,
)
from mbs_pendulum.data import read_experiments
from mbs_pendulum.ident.identify import identify
from mbs_pendulum.virtual_rig import RigDesign, write_virtual_rig

OUT = Path(__file__).resolve().parent / "output" / "table1"
STRUCTURES = {
    "A1": {"resistance.viscous": 0.0, "resistance.eps_s": 1000.0, "identification.fixed": ["c", "eps"]},
    "B1": {"resistance.eps_s": 1000.0, "identification.fixed": ["eps"]},
    "C1": {},
}
ROWS = [("B1", PAPER_INERTIA, "kg cm^2"), ("B2", PAPER_INERTIA, "kg cm^2"), ("B3", PAPER_INERTIA, "kg cm^2"),
        ("N12", PAPER_INERTIA, "kg cm^2"), ("N13", PAPER_INERTIA, "kg cm^2"), ("N23", PAPER_INERTIA, "kg cm^2"),
        ("M1", PAPER_MOMENT, "N cm"), ("M2", PAPER_MOMENT, "N cm"), ("T1", PAPER_TORQUE, "N mm"),
        ("T2", PAPER_TORQUE, "N mm"), ("T3", PAPER_TORQUE, "N mm"), ("c", PAPER_DAMPING, "N mm s"), ("eps", 1.0, "s")]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2 periodic runs + decay, 8 s each, 50 Hz")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    OUT.mkdir(parents=True, exist_ok=True)
    data_dir = OUT / ("data_quick" if args.quick else "data")
    if not (data_dir / "experiments.yaml").is_file():
        design = (RigDesign(periodic_hz=(0.2, 0.35), record_s=8, decaying_record_s=10, sample_rate_hz=50,
                            transient_s=100, max_shift_hz=0.0) if args.quick else RigDesign(transient_s=200.0))
        write_virtual_rig(load_config("c1"), data_dir, design)
    data = read_experiments(data_dir)
    rate = 50.0 if args.quick else 100.0
    results = {}
    for name, over in STRUCTURES.items():
        cfg = load_config("c1", {**over, "identification.sample_rate_hz": rate, "name": name})
        res = identify(cfg, data, OUT / name, quiet=True)
        results[name] = {"fcr": res.fcr, "values": res.values, "seconds": res.fit.seconds,
                         "evaluations": res.fit.evaluations}
        print(f"{name}: F_cr {res.fcr:.4e} rad^2 in {res.fit.seconds:.1f} s", file=sys.stderr)
    lines = ["| | " + " | ".join(results) + " |", "| --- |" + " ---: |" * len(results)]
    for key, factor, unit in ROWS:
        lines.append(f"| {key} [{unit}] | " + " | ".join(f"{r['values'][key] / factor:.4g}" for r in results.values())
                     + " |")
    lines.append("| 10^3 F_cr [rad^2] | " + " | ".join(f"{1e3 * r['fcr']:.4g}" for r in results.values()) + " |")
    table = "\n".join(lines)
    (OUT / "table.md").write_text(f"Table 1 analogue on {data_dir} (truth: C1)\n\n" + table + "\n")
    (OUT / "table.json").write_text(json.dumps(results, indent=2))
    print(json.dumps(results, indent=2) if args.json else table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
