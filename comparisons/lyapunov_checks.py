"""The Lyapunov checks of the analysis issue, at longer horizons than the CI tests.

1. smooth chain (C1, 0.2 Hz): the growth rate of one perturbation by the variational
   equations against two DOP853 trajectories (finite differences), same initial direction;
2. sum rule: sum lambda = <tr J> (smooth C1) and sum lambda = <tr J> + <log |det S|>
   through impacts (``c1_stop``: e = 0.8, log det S = 2 log e per impact);
3. textbook impacting system: the exact bouncing ball on a vibrating table, period-1 orbits
   with known exponents log |mu| / T (``analysis.bouncing_ball``), over a range of table
   amplitudes (complex and real multiplier pairs);
4. the phase exponent is 0 in every spectrum;
5. monodromy through impacts and sliding (saltation matrices) against central differences
   of the event-driven stroboscopic map (``fig3_periodic``, ``c1_stop``);
6. the growth of one perturbation through impacts over many periods, variational +
   saltation against central differences of the one-period map along the same reference
   trajectory, from a start off the obstacle (``c1_stop``, ``fig3_chaotic``,
   ``fig3_periodic``). (A two-trajectory run follows its own reference trajectory, which on
   a chaotic attractor is another one after a while: another finite-time sample.)

    python comparisons/lyapunov_checks.py [--json] [--impacts 4000]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from analytic.events import integrate_events
from analytic.integrate import integrate
from mbs_pendulum.analysis.benettin import basis_with_first
from mbs_pendulum.analysis.bouncing_ball import BouncingBall
from mbs_pendulum.analysis.hybrid import hybrid_monodromy
from mbs_pendulum.analysis.lyapunov import (
    finite_difference_largest,
    lyapunov_spectrum,
    two_trajectory_largest,
)
from mbs_pendulum.analysis.poincare import off_contact_start
from mbs_pendulum.config import load_config

OUT = Path(__file__).resolve().parent / "output"


def smooth_checks(periods: int) -> dict:
    cfg = load_config("c1")
    T = cfg.model.forcing.period_s
    x = integrate(cfg.model, cfg.x0, np.array([0.0, 20 * T]), 1e-12, 1e-14).x[-1]
    v0 = np.ones(6) / math.sqrt(6)
    Q = basis_with_first(v0)
    col = lyapunov_spectrum(cfg.model, x, periods=periods, phase=False, basis=Q).column_exponents[0]
    fd = two_trajectory_largest(cfg.model, x, periods=periods, v0=Q[:, 0])
    r = lyapunov_spectrum(cfg.model, x, periods=periods)
    return {"config": "c1", "periods": periods, "variational_first_column": col, "two_trajectory": fd,
            "difference": col - fd, "exponents": r.exponents.tolist(), "sum": float(r.exponents.sum()),
            "mean_divergence": r.mean_divergence, "sum_rule_residual": float(r.exponents.sum() - r.mean_divergence),
            "phase_exponent": float(np.min(np.abs(r.exponents)))}


def impact_sum_rule(periods: int) -> dict:
    cfg = load_config("c1_stop")
    contacts = cfg.limiters
    r = lyapunov_spectrum(cfg.model, cfg.x0, periods=periods, transient_periods=20, contacts=contacts)
    span = periods * r.period_s
    e = contacts[0].restitution
    return {"config": "c1_stop", "periods": periods, "exponents": r.exponents.tolist(), "impacts": r.impacts,
            "sum": float(r.exponents.sum()), "mean_divergence": r.mean_divergence,
            "mean_log_det_saltation": r.mean_log_det_saltation,
            "impacts_times_2_log_e_per_s": r.impacts * 2 * math.log(e) / span,
            "sum_rule_residual": float(r.exponents.sum() - r.mean_divergence - r.mean_log_det_saltation),
            "phase_exponent": float(np.min(np.abs(r.exponents)))}


def bouncing_ball(impacts: int) -> list[dict]:
    rows = []
    for A in (0.30, 0.36, 0.37, 0.375):
        ball = BouncingBall(A, 2 * math.pi, 0.5)
        orbit = next(o for o in ball.period_one_orbits() if o["stable"])
        lam = ball.lyapunov_spectrum(orbit["t_star"] + 1e-3, 1.01 * orbit["v_plus"], impacts, transient=200)
        ref = np.sort(orbit["exponents"])[::-1]
        rows.append({"amplitude_m": A, "multipliers": [[m.real, m.imag] for m in orbit["multipliers"]],
                     "exact": ref.tolist(), "numerical": lam.tolist(),
                     "max_error": float(np.max(np.abs(lam - ref))), "sum": float(lam.sum()),
                     "exact_sum": 2 * math.log(0.5) / ball.period_s})
    return rows


def monodromy_checks() -> list[dict]:
    rows = []
    for name in ("fig3_periodic", "c1_stop"):
        cfg = load_config(name)
        contacts = cfg.limiters
        T = cfg.model.forcing.period_s
        t0, x = off_contact_start(cfg.model, contacts, cfg.x0, 60)
        _, M = hybrid_monodromy(cfg.model, contacts, x, t0, 1, h_max=0.0005)

        def P(y):
            return integrate_events(cfg.model, contacts, y, np.array([t0, t0 + T]), 1e-12, 1e-14)[0].x[-1]

        d = 1e-5
        Mfd = np.column_stack([(P(x + d * e) - P(x - d * e)) / (2 * d) for e in np.eye(6)])
        mu = np.sort(np.abs(np.linalg.eigvals(M)))[::-1]
        rows.append({"config": name, "max_abs_difference": float(np.abs(M - Mfd).max()),
                     "max_abs_entry": float(np.abs(M).max()), "multiplier_moduli": mu.tolist(),
                     "multiplier_moduli_fd": np.sort(np.abs(np.linalg.eigvals(Mfd)))[::-1].tolist()})
    return rows


def along_trajectory(periods: int) -> list[dict]:
    """Growth of one perturbation through impacts: variational + saltation vs central
    differences of the one-period event-driven map along the same reference trajectory."""
    rows = []
    v0 = np.ones(6) / math.sqrt(6)
    basis = basis_with_first(v0, 7)
    for name in ("c1_stop", "fig3_chaotic", "fig3_periodic"):
        cfg = load_config(name)
        contacts = cfg.limiters
        t0, x = off_contact_start(cfg.model, contacts, cfg.x0, 50)
        fd = finite_difference_largest(cfg.model, x, periods, 0, v0, t0=t0, contacts=contacts)
        var = lyapunov_spectrum(cfg.model, x, periods=periods, t0=t0, contacts=contacts, basis=basis,
                                h_max=0.001).column_exponents[0]
        rows.append({"config": name, "periods": periods, "variational": float(var), "finite_differences": fd,
                     "relative_difference": float((var - fd) / abs(fd))})
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--periods", type=int, default=100)
    ap.add_argument("--impacts", type=int, default=4000, help="bouncing-ball impacts averaged")
    a = ap.parse_args(argv)
    report = {"smooth": smooth_checks(a.periods), "impacts": impact_sum_rule(a.periods),
              "bouncing_ball": bouncing_ball(a.impacts), "monodromy": monodromy_checks(),
              "along_trajectory": along_trajectory(a.periods)}
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "lyapunov_checks.json").write_text(json.dumps(report, indent=2))
    if a.json:
        print(json.dumps(report, indent=2))
        return 0
    s, im = report["smooth"], report["impacts"]
    print(f"1. smooth C1, {s['periods']} periods: variational {s['variational_first_column']:.6g} vs two "
          f"trajectories {s['two_trajectory']:.6g} 1/s (difference {s['difference']:.2g})")
    print(f"2. sum rule: smooth residual {s['sum_rule_residual']:.2g} 1/s (sum {s['sum']:.6g}); through "
          f"{im['impacts']} impacts residual {im['sum_rule_residual']:.2g} 1/s, <log|det S|> "
          f"{im['mean_log_det_saltation']:.6g} vs impacts x 2 log e / t {im['impacts_times_2_log_e_per_s']:.6g}")
    for row in report["bouncing_ball"]:
        print(f"3. bouncing ball A = {row['amplitude_m']} m: exact {np.round(row['exact'], 5).tolist()}, "
              f"numerical {np.round(row['numerical'], 5).tolist()} (max error {row['max_error']:.2g})")
    print(f"4. phase exponent: smooth {s['phase_exponent']:.2g}, impacts {im['phase_exponent']:.2g}")
    for row in report["monodromy"]:
        print(f"5. monodromy {row['config']}: max |M - M_fd| {row['max_abs_difference']:.2g} "
              f"(max |M| {row['max_abs_entry']:.3g}); |mu| {np.round(row['multiplier_moduli'], 6).tolist()}")
    for row in report["along_trajectory"]:
        print(f"6. through impacts, {row['config']}, {row['periods']} periods: variational "
              f"{row['variational']:.6g} vs finite differences {row['finite_differences']:.6g} 1/s "
              f"(relative {row['relative_difference']:.1e})")
    print(f"wrote {OUT / 'lyapunov_checks.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
