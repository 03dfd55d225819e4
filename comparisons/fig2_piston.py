"""Fig. 2 analogue: piston slap of the piston - connecting rod - crankshaft (triple pendulum).

Simulates the ``piston`` preset (e = 0.5, the cylinder gas load of ``loads.gas`` at the
GX160 class's maximum-torque point) with the event-driven reference and counts the side
changes of the piston pin O3 per four-stroke cycle (720 deg of crank angle) after a start-up
cycle (``mbs_pendulum.analysis.piston_slap``). The figure is Fig. 2's picture: the pin's
lateral position x_O3 against the crank angle psi1 over the last cycle, the side changes and
impacts marked, with the cylinder pressure below. ``--sweep`` runs a grid of engine speeds and
loads (imep) and draws where the count is six and where it is not. ``--json`` prints the numbers,
with the gas load also each slot point's passage from wall to wall about the firing TDC and
the quasi-static sign changes of its wall force (``piston_side_force``; with a pin offset the
piston rocks across: crown and skirt change walls at different crank angles).

    python comparisons/fig2_piston.py [--config piston] [--cycles 3] [--skip 1] [--json]
    python comparisons/fig2_piston.py --sweep [--rpm 1500 2500 3600] [--imep 3e5 9.4e5] --json
    python comparisons/fig2_piston.py --pin-offset-mm -1.0 --json
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from mbs_pendulum.analysis.piston_slap import (
    SlapResult,
    at_operating_point,
    quasi_static_sign_changes,
    run_slap,
    wall_transfers,
    with_pin_offset,
    without_gas,
)
from mbs_pendulum.config import load_config

OUT = Path(__file__).resolve().parent / "output"
SWEEP_RPM = (500.0, 1000.0, 1500.0, 2000.0, 2500.0, 3000.0, 3600.0, 5000.0, 7500.0, 10000.0)
SWEEP_IMEP_PA = (2.0e5, 4.0e5, 6.0e5, 8.0e5, 9.4e5, 11.0e5)
#: the load rows of the sweep before the imep values: the gas load off, and motored (Q = 0)
NO_GAS, MOTORED = "no gas", "motored"


def operating_point(cfg) -> dict:
    """The engine's operating point: speed, gas law's imep, heat release, peak pressure, load."""
    rpm = float(cfg.x0[cfg.n_links] * 60 / (2 * np.pi))
    law = cfg.model.loads
    if law is None:
        return {"crank_speed_rpm_initial": rpm, "gas_load": False}
    p_max, th = law.peak_pressure()
    return {"crank_speed_rpm_initial": rpm, "gas_load": True, "pressure": "law" if law.table is None else "table",
            "pin_offset_m": law.pin_offset_m, "imep_pa": law.imep_pa,
            "heat_release_j": law.heat_release_j if law.table is None else None, "peak_pressure_pa": p_max,
            "peak_pressure_crank_angle_deg": float(np.degrees(th)), "load_torque_nm": law.load_torque_nm,
            "indicated_work_j": law.indicated_work()}


def run_case(cfg, cycles: int, skip: int) -> tuple[SlapResult, dict]:
    t0 = time.perf_counter()
    res = run_slap(cfg, cycles=cycles, skip_cycles=skip)
    out = {"config": cfg.name, **operating_point(cfg), **res.summary(), "wall_s": time.perf_counter() - t0}
    if cfg.model.loads is not None:
        # the piston's passage from one wall to the other about the firing TDC, point by point,
        # and the quasi-static wall forces' sign changes (ideal crank-slider, piston_side_force)
        out["firing_tdc_wall_transfer_deg"] = {k: [round(a, 2) for a in v]
                                               for k, v in wall_transfers(cfg, res, 330.0, 420.0).items()}
        out["quasi_static_sign_change_deg"] = {k: [round(a, 2) for a in v]
                                               for k, v in quasi_static_sign_changes(cfg).items()}
    return res, out


def sweep(cfg, rpms: list[float], imeps: list[float], cycles: int, skip: int) -> list[dict]:
    """Side changes per cycle on the grid rpm x load: the gas load off, motored (no heat
    release), then the imep values [Pa] (the heat release solved for each, load torque balanced)."""
    rows = []
    motored = replace(cfg.model.loads, heat_release_j=0.0).balanced()
    for rpm in rpms:
        for load in [NO_GAS, MOTORED, *imeps]:
            if load == NO_GAS:
                c = at_operating_point(without_gas(cfg), rpm=rpm)
            elif load == MOTORED:
                c = at_operating_point(replace(cfg, model=replace(cfg.model, loads=motored)), rpm=rpm)
            else:
                c = at_operating_point(cfg, rpm=rpm, imep_pa=load)
            res = run_slap(c, cycles=cycles, skip_cycles=skip)
            imep = load if not isinstance(load, str) else None if load == NO_GAS else motored.imep_pa
            rows.append({"rpm": rpm, "load": load if isinstance(load, str) else "imep", "imep_pa": imep,
                         "completed": res.completed, "crank_speed_range_rpm": list(res.crank_speed_range_rpm),
                         "side_changes_per_cycle": res.side_changes_per_cycle if res.completed else None,
                         "impacts_per_cycle": res.impacts_per_cycle,
                         "side_change_crank_angles_deg": res.side_change_crank_angles_deg})
            what = load if isinstance(load, str) else f"imep {load / 1e5:5.2f} bar"
            lo, hi = res.crank_speed_range_rpm
            count = f"{res.side_changes_per_cycle:g} side changes" if res.completed else "stalled"
            print(f"  {rpm:6.0f} rpm  {what:>16}: {count}, {res.impacts_per_cycle:g} impacts per cycle, "
                  f"speed {lo:.0f}-{hi:.0f} rpm", file=sys.stderr, flush=True)
    return rows


def plot_cycle(cfg, res: SlapResult, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    law = cfg.model.loads
    fig, axes = plt.subplots(2 if law is not None else 1, 1, figsize=(8, 5.6 if law is not None else 3.6),
                             sharex=True, squeeze=False)
    ax = axes[0, 0]
    last = res.t >= res.t[-1] - (res.t[-1] - res.counted_from) / res.cycles_counted  # the last cycle
    ang = np.degrees(res.theta)
    order = np.argsort(ang[last])
    ax.plot(ang[last][order], 1e6 * res.x_pin[last][order], "k-", lw=0.8, label="$x_{O3}$ (last cycle)")
    log = res.log
    ti = np.array([ev.t for ev in log.impacts if ev.t >= res.t[last][0]])
    if ti.size:
        th_i = np.interp(ti, res.t, np.unwrap(res.theta, period=4 * np.pi)) % (4 * np.pi)
        ax.plot(np.degrees(th_i), 1e6 * np.interp(ti, res.t, res.x_pin), "r.", ms=3, label="impacts")
    ch = [i for i in res.change_index if last[i]]
    ax.plot(ang[ch], 1e6 * res.x_pin[ch], "bo", mfc="none", ms=8, label="side changes")
    for i in ch:
        ax.axvline(ang[i], color="tab:blue", lw=0.5, alpha=0.5)
    ax.axhline(1e6 * res.clearance_m, color="0.6", lw=0.8)
    ax.axhline(-1e6 * res.clearance_m, color="0.6", lw=0.8)
    ax.set_ylabel(r"$x_{O3}$ [$\mu$m]")
    ax.set_title(f"piston slap, e = {res.restitution}: {res.side_changes_per_cycle:g} side changes per "
                 f"720$^\\circ$ cycle", fontsize=10)
    ax.legend(loc="upper right", fontsize=7)
    if law is not None:
        th = np.linspace(0.0, 4 * np.pi, 2881)
        bx = axes[1, 0]
        bx.plot(np.degrees(th), law.pressure(th) / 1e5, "k-", lw=0.8)
        for i in ch:
            bx.axvline(ang[i], color="tab:blue", lw=0.5, alpha=0.5)
        bx.set_ylabel("cylinder pressure [bar]")
        bx.set_yscale("log")
    axes[-1, 0].set_xlabel(r"$\psi_1$ [deg] over the cycle (0 gas-exchange TDC, 360 firing TDC)")
    axes[-1, 0].set_xticks(np.arange(0, 721, 90))
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def plot_sweep(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rpms = sorted({r["rpm"] for r in rows})
    labels = [NO_GAS, MOTORED] + sorted({r["imep_pa"] for r in rows if r["load"] == "imep"})
    grid = np.full((len(labels), len(rpms)), np.nan)
    for r in rows:
        v = r["side_changes_per_cycle"]
        grid[labels.index(r["load"] if r["load"] != "imep" else r["imep_pa"]), rpms.index(r["rpm"])] = \
            np.nan if v is None else v
    fig, ax = plt.subplots(figsize=(7, 4.2))
    im = ax.imshow(grid, origin="lower", aspect="auto", cmap="coolwarm", vmin=2, vmax=10)
    for i in range(len(labels)):
        for j in range(len(rpms)):
            v = grid[i, j]
            ax.text(j, i, "stall" if np.isnan(v) else f"{v:g}", ha="center", va="center", fontsize=9,
                    fontweight="bold" if v == 6 else "normal")
    ax.set_xticks(range(len(rpms)), [f"{r:g}" for r in rpms])
    ax.set_yticks(range(len(labels)), [v if isinstance(v, str) else f"{v / 1e5:g} bar" for v in labels])
    ax.set_xlabel("engine speed [rpm] (GX160 class: maximum torque at 2500, maximum power at 4000)")
    ax.set_ylabel("load (imep)")
    ax.set_title("side changes per 720$^\\circ$ cycle (e = 0.5)", fontsize=10)
    fig.colorbar(im, ax=ax, label="side changes per cycle")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="piston")
    ap.add_argument("--cycles", type=int, default=3, help="engine cycles (720 deg) simulated")
    ap.add_argument("--skip", type=int, default=1, help="cycles left out of the count (start-up)")
    ap.add_argument("--sweep", action="store_true", help="run the speed x load grid")
    ap.add_argument("--rpm", type=float, nargs="+", default=list(SWEEP_RPM), help="sweep speeds [rpm]")
    ap.add_argument("--imep", type=float, nargs="+", default=list(SWEEP_IMEP_PA),
                    help="sweep loads: imep [Pa] (rows 'no gas' and 'motored' come first)")
    ap.add_argument("--sweep-cycles", type=int, default=3, help="cycles per sweep point (one start-up)")
    ap.add_argument("--pin-offset-mm", type=float, default=0.0,
                    help="gudgeon-pin offset delta [mm] (slots and initial state follow; <0: towards -x)")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--no-plot", action="store_true")
    a = ap.parse_args(argv)
    cfg = with_pin_offset(a.config, 1e-3 * a.pin_offset_mm) if a.pin_offset_mm else load_config(a.config)
    if a.sweep and cfg.model.loads is not None and cfg.model.loads.table is not None:
        ap.error("--sweep varies the pressure law's load (imep): a pressure_table fixes it")
    res, out = run_case(cfg, a.cycles, a.skip)
    if not a.no_plot:
        OUT.mkdir(exist_ok=True)
        plot_cycle(cfg, res, OUT / "fig2_piston.png")
        res.log.write_csv(OUT / "fig2_piston_events.csv")
        out["figure"] = str(OUT / "fig2_piston.png")
    if a.sweep:
        rows = sweep(cfg, a.rpm, a.imep, a.sweep_cycles, 1)
        out["sweep"] = rows
        if not a.no_plot:
            plot_sweep(rows, OUT / "fig2_piston_sweep.png")
            out["sweep_figure"] = str(OUT / "fig2_piston_sweep.png")
    if a.json:
        print(json.dumps(out, indent=2))
    else:
        print("\n".join(f"{k}: {v}" for k, v in out.items() if k != "sweep"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
