"""Fig. 6 analogue: bifurcation diagram of the C1 model, forcing frequency 0.13-0.14 Hz,
swept upward and downward with continuation (stroboscopic samples of psi_1..3 after a
transient), as in the paper (increasing / decreasing frequency). Coexisting attractors
show up as hysteresis: values where the two branches differ.

    python comparisons/fig6_bifurcation.py [--steps 200] [--transient 40] [--samples 20]
        [--workers 2 | --scheduler tcp://host:8786] [--out comparisons/output/fig6]

Resumes an interrupted run from OUT/up.jsonl and OUT/down.jsonl. The bifurcations found
along each branch (period doublings, folds where a branch ends and the attractor jumps,
losses of periodicity; with --floquet also multiplier crossings) are printed and written
to OUT/bifurcations.json.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from mbs_pendulum.analysis.bifurcation import BIFURCATIONS, hysteresis, sweep
from mbs_pendulum.plotting.analysis import plot_diagram


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--transient", type=int, default=40)
    ap.add_argument("--samples", type=int, default=20)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--scheduler", default=None)
    ap.add_argument("--floquet", action="store_true", help="Floquet multipliers of every periodic step")
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent / "output" / "fig6"))
    a = ap.parse_args(argv)
    t = time.perf_counter()
    res = sweep("c1", "forcing.frequency_hz", 0.13, 0.14, a.steps, a.out, both_directions=True,
                workers=None if a.scheduler else a.workers, scheduler=a.scheduler,
                transient_periods=a.transient, samples=a.samples, floquet=a.floquet)
    png = Path(a.out) / "fig6_bifurcation.png"
    plot_diagram(res, png)
    h = hysteresis(res["up"], res["down"])
    print(f"C1, 0.13-0.14 Hz, {a.steps} values up and down in {time.perf_counter() - t:.1f} s")
    print(f"  up and down on different attractors at {len(h)} values"
          + (f" ({min(h):.5f}..{max(h):.5f} Hz)" if h else ""))
    found = json.loads((Path(a.out) / BIFURCATIONS).read_text())
    for ev in found:
        print(f"  {ev['branch']}: {ev['kind']} between {ev['between'][0]:.6g} and {ev['between'][1]:.6g} Hz"
              f" ({ev['detail']})")
    print(f"  wrote {png} and {Path(a.out) / BIFURCATIONS}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
