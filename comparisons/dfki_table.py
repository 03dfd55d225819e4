"""The DFKI table: the authors' model vs ours (close-loop from the data alone) on a real
torque-driven double pendulum, scored on data the fit did not see.

For each design folder (default <data>/dfki/design_C.1) and each validation fraction f:
close-loop with no --model and ``--validation f`` (the fit sees the first 1 - f of every
run), timed; then the later f of every run is cut into consecutive pieces of ``--piece-s``
(1 s), and every model -- the authors' ``published_model.yaml`` read in their
parameterisation, ours before (``base_model.yaml``) and after close-loop
(``final_model.yaml``) -- predicts each piece open loop from its first sample (its angles
and the motors' velocities, the measured torques as the input): the RMS angle error over all
pieces. The pieces are scored twice: with the manifest's ``record`` of each piece (a model
with ``record_zero`` then reads that record's zero) and without (a record it has not seen).
Writes comparisons/output/dfki/{table.md,table.json} and each run's close-loop report.

    python comparisons/dfki_table.py [--data ../shared/data] [--designs design_C.1] [--validation 0.25,0.5]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "comparisons" / "output" / "dfki"


def write_pieces(data, fraction: float, piece_s: float, folder: Path, with_record: bool) -> int:
    """The later ``fraction`` of every run as consecutive pieces of ``piece_s`` [s] (a shorter
    rest left out) in the data format; returns the number of pieces."""
    from mbs_pendulum.data import write_manifest, write_run_csv
    from mbs_pendulum.ident.validation import split_later_fraction

    _, held = split_later_fraction(data, fraction)
    folder.mkdir(parents=True, exist_ok=True)
    entries = []
    for r in held.runs:
        t0, k = float(r.t[0]), 0
        while t0 + (k + 1) * piece_s <= float(r.t[-1]) + 1e-9:
            a = int(np.searchsorted(r.t, t0 + k * piece_s))
            b = int(np.searchsorted(r.t, t0 + (k + 1) * piece_s, side="right"))
            name = f"{r.name}_piece{k}"
            write_run_csv(folder / f"{name}.csv", r.t[a:b], r.psi[a:b], r.omega[a:b] if r.omega is not None else None,
                          tau={f"tau{j}": r.tau[a:b, j - 1] for j in r.tau_joints})
            entry = {"name": name, "file": f"{name}.csv", "kind": "free"}
            if with_record:
                entry["record"] = r.record
            entries.append(entry)
            k += 1
    write_manifest(folder, data.links, entries, rig=f"held-out pieces of {data.folder}", sample_rate_hz=data.sample_rate_hz,
                   amplitude_nm=None, source=f"the later {fraction:g} of every run of {data.folder}")
    return len(entries)


def score(models: dict[str, Path], folder: Path, links: int) -> dict[str, float]:
    """RMS angle error [rad] of each model on the pieces of ``folder``, from each piece's first sample."""
    from mbs_pendulum.data import read_experiments
    from mbs_pendulum.prediction import load_model, predict

    data = read_experiments(folder)
    return {k: float(predict(load_model(p, links), data)["rms_rad"]) for k, p in models.items()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=os.environ.get("MBS_PENDULUM_DATA", str(REPO.parent / "shared" / "data")))
    ap.add_argument("--designs", default="design_C.1")
    ap.add_argument("--validation", default="0.25", help="comma-separated held-out fractions (default 0.25)")
    ap.add_argument("--piece-s", type=float, default=1.0, help="scored length of every piece [s] (default 1)")
    ap.add_argument("--reuse", action="store_true", help="use existing close-loop reports in the output folder")
    ap.add_argument("--out", default=None, help="output folder (default comparisons/output/dfki)")
    args = ap.parse_args(argv)
    from mbs_pendulum.data import read_experiments

    out = Path(args.out) if args.out else OUT
    rows = []
    for design in args.designs.split(","):
        folder = Path(args.data) / "dfki" / design
        if not (folder / "experiments.yaml").is_file():
            print(f"skipped {design}: no data at {folder} (set --data or MBS_PENDULUM_DATA)", file=sys.stderr)
            continue
        data = read_experiments(folder)
        for fraction in (float(x) for x in args.validation.split(",")):
            tag = f"{design}_v{fraction:g}"
            report = out / tag / "closeloop"
            seconds = None
            if not (args.reuse and (report / "report.json").is_file()):
                cmd = [sys.executable, "-m", "mbs_pendulum", "close-loop", str(folder), "--out", str(report),
                       "--overwrite", "--validation", str(fraction), "--quiet"]
                report.mkdir(parents=True, exist_ok=True)
                t0 = time.perf_counter()
                subprocess.run(cmd, check=True)
                seconds = time.perf_counter() - t0
            doc = json.loads((report / "report.json").read_text())
            models = {"published": folder / "published_model.yaml", "base": report / "base_model.yaml",
                      "final": report / "final_model.yaml"}
            row = {"design": design, "validation": fraction, "close_loop_s": seconds or doc.get("seconds"),
                   "verdict": doc["verdict"], "effects_kept": [e for e in doc.get("partial_effects", [])]
                   + [e for e in doc.get("effect_added", [])], "fcr_after": doc["fcr_after"]}
            for with_record in (True, False):
                pieces = out / tag / ("pieces_with_record" if with_record else "pieces")
                row["pieces"] = write_pieces(data, fraction, args.piece_s, pieces, with_record)
                rms = score(models, pieces, data.links)
                key = "with_record" if with_record else "without_record"
                row[key] = {**rms, "final_over_published": rms["final"] / rms["published"],
                            "base_over_published": rms["base"] / rms["published"]}
            rows.append(row)
            print(json.dumps(row), flush=True)
    out.mkdir(parents=True, exist_ok=True)
    (out / "table.json").write_text(json.dumps(rows, indent=1) + "\n")
    lines = ["| design | held out | pieces | published (authors') | ours, base | ours, final | final / published "
             "| the pieces' record | close-loop |", "| --- | ---: | ---: | ---: | ---: | ---: | ---: | --- | ---: |"]
    for r in rows:
        for key, label in (("with_record", "given"), ("without_record", "not given")):
            s = r[key]
            lines.append(f"| {r['design']} | later {r['validation']:g} | {r['pieces']} | {s['published']:.4f} rad | "
                         f"{s['base']:.4f} rad | {s['final']:.4f} rad | {s['final_over_published']:.2f} | {label} | "
                         f"{r['close_loop_s']:.0f} s |")
    (out / "table.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
