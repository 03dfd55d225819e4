"""Benchmark of the analysis tools (after a warm-up that compiles / loads the numba caches).

    sweep_seconds      400-value frequency sweep of C1 over 0.13-0.14 Hz, up AND down
                       (800 continuation steps: 20 transient periods + 10 stroboscopic
                       samples each), one branch per process, --workers processes (default 2)
    lyapunov_seconds   7-exponent spectrum (state + forcing phase) over 500 forcing periods
                       WITH impacts and permanent contact: the chaotic Fig. 3 attractor
                       (``fig3_chaotic``, 0.6 Hz, 50 transient periods; saltation matrix at
                       every impact, -inf pair from the sliding)
    lyapunov_smooth_seconds   the same for the smooth C1 chain (0.2 Hz, 20 transient periods)

Ratios against baselines run in the same process: ``lyapunov_over_trajectory`` (the
spectrum against the event-driven trajectory alone over the same span: the cost of the
tangent dynamics and saltation matrices) and ``sweep_step_over_trajectory`` (one sweep step,
per worker, against one integration of its 30 periods).

    python comparisons/bench_analysis.py [--json] [--workers 2] [--steps 400] [--periods 500]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from analytic.events import integrate_events
from analytic.integrate import integrate
from mbs_pendulum.analysis.bifurcation import sweep
from mbs_pendulum.analysis.lyapunov import lyapunov_spectrum
from mbs_pendulum.config import load_config


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--periods", type=int, default=500)
    a = ap.parse_args(argv)
    cfg = load_config("c1")
    lyapunov_spectrum(cfg.model, cfg.x0, periods=1)  # warm-up (compile / cache load)
    fig3 = load_config("fig3_chaotic")
    contacts = fig3.limiters
    lyapunov_spectrum(fig3.model, fig3.x0, periods=2, transient_periods=1, contacts=contacts)
    with tempfile.TemporaryDirectory() as d:
        sweep("c1", "forcing.frequency_hz", 0.13, 0.14, 3, Path(d) / "warm", workers=1)
        t = time.perf_counter()
        res = sweep("c1", "forcing.frequency_hz", 0.13, 0.14, a.steps, Path(d) / "bench", both_directions=True,
                    workers=a.workers, transient_periods=20, samples=10)
        sweep_s = time.perf_counter() - t
    n_steps = sum(len(r) for r in res.values())
    t = time.perf_counter()
    T = cfg.model.forcing.period_s
    integrate(cfg.model, cfg.x0, T * np.arange(31), 1e-8, 1e-10)
    step_base_s = time.perf_counter() - t
    t = time.perf_counter()
    ly_smooth = lyapunov_spectrum(cfg.model, cfg.x0, periods=a.periods, transient_periods=20)
    ly_smooth_s = time.perf_counter() - t
    T3 = fig3.model.forcing.period_s
    t = time.perf_counter()
    integrate_events(fig3.model, contacts, fig3.x0, T3 * np.arange(50 + a.periods + 1), fig3.rtol, fig3.atol)
    traj_s = time.perf_counter() - t
    t = time.perf_counter()
    ly = lyapunov_spectrum(fig3.model, fig3.x0, periods=a.periods, transient_periods=50, contacts=contacts,
                           rtol=fig3.rtol, atol=fig3.atol)
    ly_s = time.perf_counter() - t
    num = ly.to_json()["exponents"]
    out = {"sweep_seconds": sweep_s, "sweep_steps": n_steps, "sweep_values": a.steps, "workers": a.workers,
           "sweep_step_over_trajectory": sweep_s * a.workers / n_steps / step_base_s,
           "lyapunov_seconds": ly_s, "lyapunov_periods": a.periods, "lyapunov_config": "fig3_chaotic",
           "lyapunov_exponents": num, "lyapunov_with_impacts": True, "lyapunov_impacts": ly.impacts,
           "lyapunov_contact_onsets": ly.sticks, "lyapunov_over_trajectory": ly_s / traj_s,
           "trajectory_seconds": traj_s, "lyapunov_smooth_seconds": ly_smooth_s,
           "lyapunov_smooth_exponents": ly_smooth.exponents.tolist()}
    if a.json:
        print(json.dumps(out, indent=2))
    else:
        print(f"sweep: {n_steps} steps ({a.steps} values up and down) on {a.workers} workers in {sweep_s:.1f} s "
              f"({out['sweep_step_over_trajectory']:.2f}x one plain integration per step)")
        print(f"lyapunov: {ly.exponents.size} exponents over {a.periods} periods of fig3_chaotic "
              f"({ly.impacts} impacts, {ly.sticks} contact onsets) in {ly_s:.1f} s "
              f"({out['lyapunov_over_trajectory']:.1f}x the event-driven trajectory alone)")
        print(f"lyapunov (smooth C1): {ly_smooth.exponents.size} exponents over {a.periods} periods in "
              f"{ly_smooth_s:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
