"""Fig. 3 analogue: periodic, quasi-periodic and chaotic attractors of the harmonically forced
triple pendulum (C1) with a horizontal barrier under the end of link 3 (e = 0).

For each preset (``fig3_periodic``, ``fig3_quasiperiodic``, ``fig3_chaotic``) the event-driven
reference is run, the first half of the span is dropped as transient, and the end of link 3,
(x_O4, y_O4), is plotted with the stretches of permanent contact (sliding on the barrier) in
green and the impacts as red crosses. Each attractor is classified from its stroboscopic
samples (once per forcing period) and a twin run from psi1 + 1e-8 rad:

* periodic: the samples repeat with a period k <= 24 periods (to 1e-6);
* chaotic: the twin run separates to > 1e-2 rad;
* quasi-periodic: neither (the twin stays close, the samples do not repeat).

``--scan`` runs the amplitude x frequency scan that found the presets.

    python comparisons/fig3_barrier.py [--json] [--scan]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from analytic.events import integrate_events
from analytic.limiters import point_position
from mbs_pendulum.config import load_config

OUT = Path(__file__).resolve().parent / "output"
PRESETS = ("fig3_periodic", "fig3_quasiperiodic", "fig3_chaotic")


def classify(model, contacts, x0, period_s: float, n_periods: int) -> dict:
    t = np.arange(n_periods + 1) * period_s
    a, log = integrate_events(model, contacts, x0, t)
    x1 = x0.copy()
    x1[0] += 1e-8
    b, _ = integrate_events(model, contacts, x1, t)
    half = n_periods // 2
    s = a.x[half:]
    period = next((k for k in range(1, 25) if np.abs(s[k:] - s[:-k]).max() < 1e-6), None)
    sep = float(np.abs(a.x[half:, :3] - b.x[half:, :3]).max())
    kind = "periodic" if period else ("chaotic" if sep > 1e-2 else "quasi-periodic")
    late = [e for e in log.events if e.t > t[half]]
    return {"class": kind, "period_T": period, "twin_separation_rad": sep,
            "impacts_per_period": sum(e.kind == "impact" for e in late) / (n_periods - half),
            "sticks_per_period": sum(e.kind == "stick" for e in late) / (n_periods - half)}


def attractor(name: str, plot_ax=None) -> dict:
    cfg = load_config(name)
    contacts = cfg.limiters
    f = cfg.model.forcing
    T = 2 * np.pi / f.omega_rad_s
    t0 = time.perf_counter()
    traj, log = integrate_events(cfg.model, contacts, cfg.x0, cfg.t_eval, rtol=cfg.rtol, atol=cfg.atol)
    wall = time.perf_counter() - t0
    n_periods = int(round((cfg.t_eval[-1] - cfg.t_eval[0]) / T))
    info = classify(cfg.model, contacts, cfg.x0, T, n_periods)
    ell = cfg.physical.length_m
    bar = contacts[0]
    P = point_position(ell, 3, float(bar.r[2]), traj.psi)
    keep = traj.t >= traj.t[-1] / 2
    slide = log.active_mask(traj.t)[:, 0] & keep
    if plot_ax is not None:
        ax = plot_ax
        ax.plot(P[keep, 0], P[keep, 1], "k-", lw=0.4)
        ax.plot(P[slide, 0], P[slide, 1], ".", color="tab:green", ms=2, label="sliding")
        ti = np.array([e.t for e in log.impacts if e.t >= traj.t[-1] / 2])
        if ti.size:
            ax.plot(np.interp(ti, traj.t, P[:, 0]), np.interp(ti, traj.t, P[:, 1]), "rx", ms=3, label="impacts")
        ax.axhline(-bar.b, color="0.4", lw=1.5)
        ax.set_title(f"{info['class']}: q = {f.amplitude_nm} N m, f = {f.omega_rad_s / 2 / np.pi:g} Hz", fontsize=9)
        ax.set_xlabel("$x_{O4}$ [m]")
        ax.set_ylabel("$y_{O4}$ [m]")
        ax.legend(fontsize=7, loc="upper right")
    return {"config": name, "amplitude_nm": f.amplitude_nm, "frequency_hz": f.omega_rad_s / 2 / np.pi,
            "restitution": bar.restitution, "barrier_y_m": -bar.b, **info, "wall_s": wall,
            "min_y_O4": float(P[:, 1].min())}


def scan(barrier_y: float, amplitudes: list[float], freqs: list[float]) -> list[dict]:
    cfg = load_config("fig3_periodic")
    from analytic import ChainModel, SineForcing
    from analytic.limiters import point_line

    bar = point_line(cfg.physical.length_m, 3, 0.2, [0, 1], barrier_y, 0.0, "barrier")
    out = []
    for q in amplitudes:
        for fr in freqs:
            model = ChainModel(cfg.model.lumped, cfg.model.resistance, SineForcing(q, 2 * np.pi * fr))
            try:
                r = classify(model, [bar], cfg.x0, 1 / fr, 200)
            except Exception as exc:  # noqa: BLE001 - report and go on
                r = {"class": f"failed: {exc}"}
            out.append({"q": q, "f": fr, **r})
            print(json.dumps(out[-1]), flush=True)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--scan", action="store_true")
    ap.add_argument("--barrier-y", type=float, default=-0.57)
    a = ap.parse_args(argv)
    if a.scan:
        scan(a.barrier_y, [1.5, 1.75, 2.0, 2.25, 2.5, 2.75, 3.0], list(np.round(np.arange(0.3, 1.51, 0.05), 3)))
        return 0
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    OUT.mkdir(exist_ok=True)
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.2))
    res = [attractor(name, ax) for name, ax in zip(PRESETS, axes)]
    fig.suptitle("triple pendulum C1 with a horizontal barrier under O4 (e = 0), harmonic forcing of link 1")
    fig.tight_layout()
    fig.savefig(OUT / "fig3_barrier.png", dpi=130)
    plt.close(fig)
    doc = {"attractors": res, "figure": str(OUT / "fig3_barrier.png")}
    print(json.dumps(doc, indent=2) if a.json else "\n".join(str(r) for r in res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
