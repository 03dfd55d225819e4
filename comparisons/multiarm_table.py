"""The Multi-Arm table: published viscous-only model vs ours (close-loop) on real data.

For each set in <data>/multiarm/{single,double,triple}: close-loop with the last quarter
of the pieces held out, then the open-loop prediction RMS on the held-out pieces for the
published model and for ours. Writes comparisons/output/multiarm/{table.md,table.json}
and each set's close-loop report.

    python comparisons/multiarm_table.py [--data ../shared/data] [--sets single,double,triple]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "comparisons" / "output" / "multiarm"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=os.environ.get("MBS_PENDULUM_DATA", str(REPO.parent / "shared" / "data")))
    ap.add_argument("--sets", default="single,double,triple")
    ap.add_argument("--reuse", action="store_true", help="use existing reports in the output folder")
    args = ap.parse_args(argv)
    rows = []
    for name in args.sets.split(","):
        folder = Path(args.data) / "multiarm" / name
        if not folder.is_dir():
            print(f"{folder} not found: skipped", file=sys.stderr)
            continue
        out = OUT / name
        if not (args.reuse and (out / "report.json").is_file()):
            subprocess.run([sys.executable, "-m", "mbs_pendulum.cli", "close-loop", str(folder), "--out", str(out),
                            "--holdout", "0.25", "--quiet"], check=True)
        doc = json.loads((out / "report.json").read_text())
        hold = doc["holdout"]
        pub, ours = hold["published"]["rms_rad"], hold["final"]["rms_rad"]
        rows.append({"set": name, "published_rms_rad": pub, "ours_rms_rad": ours, "base_rms_rad": hold["base"]["rms_rad"],
                     "reduction_percent": 100 * (1 - ours / pub), "verdict": doc["verdict"],
                     "effect_added": doc["effect_added"], "partial_effects": doc["partial_effects"],
                     "fcr_before": doc["fcr_before"], "fcr_after": doc["fcr_after"],
                     "noise_floor": doc["noise_floor_estimate"], "held_out": doc["holdout_runs"]})
    OUT.mkdir(parents=True, exist_ok=True)
    lines = ["| rig | held-out pieces | published RMS [rad] | ours, C1 structure [rad] | ours, after close-loop [rad] "
             "| change (C1 / close-loop) | verdict (effects tried) |",
             "| --- | ---: | ---: | ---: | ---: | ---: | --- |"]
    for r in rows:
        eff = ", ".join(f"{e['name']} {next(v for k, v in e.items() if k != 'name')}" for e in
                        (r["effect_added"] or r["partial_effects"])) or "-"
        base_change = 100 * (r["base_rms_rad"] / r["published_rms_rad"] - 1)
        lines.append(f"| {r['set']} | {len(r['held_out'])} | {r['published_rms_rad']:.3e} | {r['base_rms_rad']:.3e} | "
                     f"{r['ours_rms_rad']:.3e} | {base_change:+.0f} % / {-r['reduction_percent']:+.0f} % | "
                     f"{r['verdict']} ({eff}) |")
    (OUT / "table.md").write_text("\n".join(lines) + "\n")
    (OUT / "table.json").write_text(json.dumps(rows, indent=2))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
