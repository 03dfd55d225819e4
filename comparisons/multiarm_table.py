"""The Multi-Arm table: published viscous-only model vs ours (close-loop) on real data.

For each set in <data>/multiarm/{single,double,triple}: close-loop (no --model: the start
comes from the data) with the last quarter of the pieces held out, then the open-loop
prediction RMS on the held-out pieces for the published model and for ours (base and
after close-loop), under two protocols: from the first sample (angles and the rig's
filtered velocities) and with the state fitted to the first 0.05 s (``predict
--ic-window 0.05``; those samples not scored). Writes comparisons/output/multiarm/{table.md,table.json}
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
#: report.json holdout protocols -> the column text (see mbs_pendulum.ident.closeloop_report)
PROTOCOLS = {"default": "from the first sample", "ic_window_0.05": "--ic-window 0.05"}


def _e(x) -> str:
    return "-" if x is None else f"{x:.3e}"


def _steps(doc: dict) -> list[dict]:
    """Each step of close-loop: the term tried (library or discovered, with its expression
    as the dictionary proposed it), held-out RMS and F_cr before and after, kept or not."""
    out = []
    for r in doc.get("rounds", []):
        if "chosen" not in r:
            continue
        c = r["chosen"]
        term = f"{c['name']} {next((f'{k} {v}' for k, v in c.items() if k not in ('name', 'term')), '')}"
        if c["name"] == "discovered":
            props = {(p.get("term"), p.get("joint"), p.get("link")): p["expression"]
                     for p in r["discovery"]["candidates"]}
            term = props.get((c.get("term"), c.get("joint"), c.get("link")), term) + " (discovered)"
        out.append({"term": term, "heldout_before": r.get("heldout_rms_before"),
                    "heldout_after": r.get("heldout_rms_after"), "fcr_before": r.get("fcr_before"),
                    "fcr_after": r.get("fcr_chosen"), "kept": bool(r.get("kept"))})
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=os.environ.get("MBS_PENDULUM_DATA", str(REPO.parent / "shared" / "data")))
    ap.add_argument("--sets", default="single,double,triple")
    ap.add_argument("--reuse", action="store_true", help="use existing reports in the output folder")
    ap.add_argument("--no-discover", dest="discover", action="store_false",
                    help="close-loop --no-discover (no search of the dictionary)")
    ap.add_argument("--out", default=None, help="output folder (default comparisons/output/multiarm)")
    args = ap.parse_args(argv)
    out_root = Path(args.out) if args.out else OUT
    rows = []
    for name in args.sets.split(","):
        folder = Path(args.data) / "multiarm" / name
        if not folder.is_dir():
            print(f"{folder} not found: skipped", file=sys.stderr)
            continue
        out = out_root / name
        if not (args.reuse and (out / "report.json").is_file()):
            subprocess.run([sys.executable, "-m", "mbs_pendulum.cli", "close-loop", str(folder), "--out", str(out),
                            "--holdout", "0.25", "--quiet"] + ([] if args.discover else ["--no-discover"]), check=True)
        doc = json.loads((out / "report.json").read_text())
        hold = doc["holdout"]
        row = {"set": name, "verdict": doc["verdict"], "effect_added": doc["effect_added"],
               "partial_effects": doc["partial_effects"], "fcr_before": doc["fcr_before"],
               "fcr_after": doc["fcr_after"], "noise_floor": doc["noise_floor_estimate"],
               "held_out": doc["holdout_runs"], "seconds": doc["seconds"], "shooting": doc.get("shooting"),
               "validation": doc.get("validation"), "steps": _steps(doc)}
        for proto in PROTOCOLS:
            pub = hold["published"]["protocols"][proto]["rms_rad"]
            base = hold["base"]["protocols"][proto]["rms_rad"]
            ours = hold["final"]["protocols"][proto]["rms_rad"]
            row[proto] = {"published_rms_rad": pub, "base_rms_rad": base, "ours_rms_rad": ours,
                          "reduction_percent": 100 * (1 - ours / pub)}
        rows.append(row)
    out_root.mkdir(parents=True, exist_ok=True)
    lines = ["| rig | held-out pieces | protocol | published RMS [rad] | ours, base [rad] | ours, after close-loop [rad] "
             "| change vs published | verdict (effects kept) | close-loop time |",
             "| --- | ---: | --- | ---: | ---: | ---: | ---: | --- | ---: |"]
    for r in rows:
        eff = ", ".join(f"{e['name']}{' ' + e['term'] if 'term' in e else ''} "
                        f"{next((v for k, v in e.items() if k in ('joint', 'link', 'channel')), '')}".strip()
                        for e in (r["effect_added"] or r["partial_effects"])) or "-"
        for proto in PROTOCOLS:
            q = r[proto]
            lines.append(f"| {r['set']} | {len(r['held_out'])} | {PROTOCOLS[proto]} | {q['published_rms_rad']:.3e} | "
                         f"{q['base_rms_rad']:.3e} | {q['ours_rms_rad']:.3e} | {-q['reduction_percent']:+.0f} % | "
                         f"{r['verdict']} ({eff}) | {r['seconds']:.0f} s |")
    lines += ["", "| rig | step | term | held-out RMS before [rad] | after [rad] | F_cr before → after [rad²] | kept |",
              "| --- | ---: | --- | ---: | ---: | --- | --- |"]
    for r in rows:
        for k, st in enumerate(r["steps"], 1):
            lines.append(f"| {r['set']} | {k} | {st['term']} | {_e(st['heldout_before'])} | {_e(st['heldout_after'])} | "
                         f"{_e(st['fcr_before'])} → {_e(st['fcr_after'])} | {'yes' if st['kept'] else 'no'} |")
    (out_root / "table.md").write_text("\n".join(lines) + "\n")
    (out_root / "table.json").write_text(json.dumps(rows, indent=2))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
