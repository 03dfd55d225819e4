"""Benchmark of the analysis tools (after a warm-up that compiles / loads the numba caches).

    sweep_seconds      400-value frequency sweep of C1 over 0.13-0.14 Hz, up AND down
                       (800 continuation steps: 20 transient periods + 10 stroboscopic
                       samples each), one branch per process, --workers processes (default 2)
    lyapunov_seconds   7-exponent spectrum (state + forcing phase) of C1 over 500 forcing
                       periods (0.2 Hz, RK4 h <= 3 ms, 20 transient periods). The SMOOTH
                       chain: no impacts (the event-driven part is not implemented yet).

    python comparisons/bench_analysis.py [--json] [--workers 2] [--steps 400] [--periods 500]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mbs_pendulum.analysis.bifurcation import sweep  # noqa: E402
from mbs_pendulum.analysis.lyapunov import lyapunov_spectrum  # noqa: E402
from mbs_pendulum.config import load_config  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--periods", type=int, default=500)
    a = ap.parse_args(argv)
    cfg = load_config("c1")
    lyapunov_spectrum(cfg.model, cfg.x0, periods=1)  # warm-up (compile / cache load)
    with tempfile.TemporaryDirectory() as d:
        sweep("c1", "forcing.frequency_hz", 0.13, 0.14, 3, Path(d) / "warm", workers=1)
        t = time.perf_counter()
        res = sweep("c1", "forcing.frequency_hz", 0.13, 0.14, a.steps, Path(d) / "bench", both_directions=True,
                    workers=a.workers, transient_periods=20, samples=10)
        sweep_s = time.perf_counter() - t
    n_steps = sum(len(r) for r in res.values())
    t = time.perf_counter()
    ly = lyapunov_spectrum(cfg.model, cfg.x0, periods=a.periods, transient_periods=20)
    ly_s = time.perf_counter() - t
    out = {"sweep_seconds": sweep_s, "sweep_steps": n_steps, "sweep_values": a.steps, "workers": a.workers,
           "lyapunov_seconds": ly_s, "lyapunov_periods": a.periods, "lyapunov_exponents": ly.exponents.tolist(),
           "lyapunov_with_impacts": False,
           "note": "lyapunov on the smooth C1 chain; spectra through impacts are not implemented yet"}
    if a.json:
        print(json.dumps(out, indent=2))
    else:
        print(f"sweep: {n_steps} steps ({a.steps} values up and down) on {a.workers} workers in {sweep_s:.1f} s")
        print(f"lyapunov: {ly.exponents.size} exponents over {a.periods} periods in {ly_s:.1f} s (no impacts)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
