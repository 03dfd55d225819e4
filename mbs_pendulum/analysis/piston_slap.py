"""Piston slap of the piston - connecting rod - crankshaft chain: side changes per engine cycle.

The piston (link 3) is kept in the bore by two slots (``presets/piston.yaml``); its pin O3
moves across the cylinder axis within the radial clearance c (x_O3 is measured from the
slots' axis, the pin line: the cylinder axis, or x = delta with a gudgeon-pin offset). A side
change is x_O3 going
from one wall to the other: with hysteresis at +-c/2 (x_O3 > c/2 one side, < -c/2 the
other, in between no side), counted at the instant the new side is reached. Counts are per
four-stroke cycle of 4 pi of crank angle (``side_changes_per_cycle``) after ``skip_cycles``
start-up cycles, and per revolution (half of it). The crank angles of the side changes are
the cycle phase theta = (psi_1 + theta_0) mod 4 pi in degrees (0 the gas-exchange TDC, 360
the firing TDC; theta_0 the gas law's firing offset, 0 without gas load).

Point by point (``wall_transfers``): where the crown and the skirt leave one wall and reach
the other; with a gudgeon-pin offset the gas moment about the pin rocks the piston across,
the two at different crank angles, as the quasi-static wall forces of the ideal crank-slider
say (``quasi_static_sign_changes``, ``piston_side_force``).

Impact velocities are the normal velocities before the impact |v_n-| [m/s] of the slots'
contacts (the crown's or skirt's lateral velocity into the wall).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from analytic.event_log import EventLog
from analytic.events import EventSettings, integrate_events
from analytic.gas_load import FOUR_PI, cycle_phase
from analytic.integrate import Trajectory
from analytic.limiters import point_position


def side_changes(t: np.ndarray, x: np.ndarray, clearance: float) -> list[int]:
    """Sample indices at which x reaches +clearance/2 coming from below -clearance/2, or back
    (the first side reached is not a change)."""
    side, out = 0, []
    for i, xi in enumerate(x):
        s = 1 if xi > 0.5 * clearance else (-1 if xi < -0.5 * clearance else 0)
        if s and s != side:
            if side:
                out.append(i)
            side = s
    return out


@dataclass
class SlapResult:
    """Side changes and impacts of a run over ``cycles_counted`` whole engine cycles."""

    cycles_counted: int
    side_changes: int
    side_change_crank_angles_deg: list[float]
    impacts: int
    impact_velocities_mps: list[float]
    sticks: int
    clearance_m: float
    restitution: float | list[float]
    crank_speed_rpm: tuple[float, float]
    #: (min, max) of the crank speed [rpm] over the counted cycles (cyclic irregularity, stalls)
    crank_speed_range_rpm: tuple[float, float]
    #: the crank turned through all the cycles (False: it stalled or reversed: no count)
    completed: bool
    #: the samples of the run (for the figure)
    t: np.ndarray = field(repr=False, default_factory=lambda: np.empty(0))
    theta: np.ndarray = field(repr=False, default_factory=lambda: np.empty(0))
    x_pin: np.ndarray = field(repr=False, default_factory=lambda: np.empty(0))
    #: the absolute angles of the samples [rad], shape (samples, n)
    psi: np.ndarray = field(repr=False, default_factory=lambda: np.empty((0, 0)))
    change_index: list[int] = field(repr=False, default_factory=list)
    log: EventLog | None = field(repr=False, default=None)
    counted_from: float = 0.0

    @property
    def side_changes_per_cycle(self) -> float:
        return self.side_changes / self.cycles_counted

    @property
    def side_changes_per_revolution(self) -> float:
        return 0.5 * self.side_changes_per_cycle

    @property
    def impacts_per_cycle(self) -> float:
        return self.impacts / self.cycles_counted

    def summary(self) -> dict[str, Any]:
        """The machine-readable numbers (keys of ``comparisons/fig2_piston.py --json``)."""
        return {
            "restitution": self.restitution,
            "cycles_counted": self.cycles_counted,
            "cycle": "four-stroke engine cycle (720 deg of crank angle)",
            "side_changes": self.side_changes,
            "side_changes_per_cycle": self.side_changes_per_cycle,
            "side_changes_per_revolution": self.side_changes_per_revolution,
            "side_change_crank_angles_deg": self.side_change_crank_angles_deg,
            "impacts_per_cycle": self.impacts_per_cycle,
            "impact_velocities_mps": self.impact_velocities_mps,
            "sticks": self.sticks,
            "clearance_m": self.clearance_m,
            "crank_speed_rpm": list(self.crank_speed_rpm),
            "crank_speed_range_rpm": list(self.crank_speed_range_rpm),
            "completed": self.completed,
        }


def _slots(cfg: Any) -> list[Any]:
    slots = [c for c in cfg.limiters if c.kind == "slot"]
    if len(slots) < 2:
        raise ValueError(f"{cfg.name}: the piston case needs the slot limiters of the piston")
    return slots


def slot_clearance(cfg: Any) -> float:
    """The radial clearance c [m] of the piston's slots (half the distance between the walls)."""
    lo, hi = _slots(cfg)[:2]
    return float(abs(lo.b + hi.b) / 2)


def slot_axis_x(cfg: Any) -> float:
    """x [m] of the slots' axis, the pin line (x = delta with a gudgeon-pin offset, else 0):
    ``analytic.limiters.slot`` gives lo b = -(center - w), hi b = center + w, lo normal m."""
    lo, hi = _slots(cfg)[:2]
    return float(0.5 * (hi.b - lo.b) * lo.normal[0])


def firing_offset(cfg: Any) -> float:
    """theta_0 [rad] of the config's gas law (0 without one)."""
    return 0.0 if cfg.model.loads is None else float(cfg.model.loads.firing_offset_rad)


def run_slap(cfg: Any, cycles: int = 3, skip_cycles: int = 1, samples_per_degree: int = 5,
             settings: EventSettings | None = None, rtol: float | None = None,
             atol: float | None = None) -> SlapResult:
    """Simulate ``cfg`` (event-driven reference) from its initial state over ``cycles`` engine
    cycles of 4 pi of crank angle (and a quarter more at the initial speed) and count the side
    changes in the last ``cycles - skip_cycles`` of them (module docstring); ``completed`` is
    False if the crank did not turn through them (a stall: the counts are then not per cycle)."""
    if cycles <= skip_cycles:
        raise ValueError("cycles must exceed skip_cycles")
    clearance = slot_clearance(cfg)
    w1 = float(cfg.x0[cfg.n_links])
    if w1 == 0.0:
        raise ValueError("the crank must turn (initial omega_rad_s[0] != 0)")
    period = FOUR_PI / abs(w1)
    # a quarter cycle more than the initial speed needs: the mean speed may drop a little
    t = np.arange(0.0, (cycles + 0.25) * period, period / (720 * samples_per_degree))
    traj, log = integrate_events(cfg.model, cfg.limiters, cfg.x0, t, rtol=cfg.rtol if rtol is None else rtol,
                                 atol=cfg.atol if atol is None else atol, settings=settings)
    return _result(cfg, traj, log, t, clearance, skip_cycles, cycles)


def _result(cfg: Any, traj: Trajectory, log: EventLog, t: np.ndarray, clearance: float, skip: int,
            cycles: int) -> SlapResult:
    x_pin = point_position(cfg.physical.length_m, 3, 0.0, traj.psi)[:, 0] - slot_axis_x(cfg)
    psi1 = traj.psi[:, 0]
    theta = cycle_phase(psi1, firing_offset(cfg))
    # count from the instant the crank has turned skip cycles (psi1 - psi1(0) = skip 4 pi)
    turned = (psi1 - psi1[0]) * np.sign(cfg.x0[cfg.n_links])
    start = float(np.interp(skip * FOUR_PI, turned, t))
    completed = bool(np.all(np.diff(turned) > 0.0) and turned[-1] >= cycles * FOUR_PI)
    end = float(np.interp(cycles * FOUR_PI, turned, t)) if completed else float(t[-1])
    counted = (t >= start) & (t < end)
    w_rpm = traj.omega[counted, 0] * 60.0 / (2.0 * math.pi) if counted.any() else np.array([np.nan])
    idx = [i for i in side_changes(t, x_pin, clearance) if start <= t[i] < end]
    slot_names = {c.name for c in cfg.limiters if c.kind == "slot"}
    impacts = [ev for ev in log.impacts if start <= ev.t < end and ev.name in slot_names]
    e = sorted({c.restitution for c in cfg.limiters})
    rpm = 60.0 / (2.0 * math.pi)
    return SlapResult(
        cycles_counted=cycles - skip, side_changes=len(idx),
        side_change_crank_angles_deg=[round(float(np.degrees(theta[i])), 2) for i in idx],
        impacts=len(impacts), impact_velocities_mps=[float(abs(ev.vn_before)) for ev in impacts],
        sticks=sum(1 for ev in log.of_kind("stick") if start <= ev.t < end), clearance_m=clearance,
        restitution=e[0] if len(e) == 1 else e,
        crank_speed_rpm=(float(traj.omega[0, 0] * rpm), float(traj.omega[-1, 0] * rpm)),
        crank_speed_range_rpm=(float(np.min(w_rpm)), float(np.max(w_rpm))), completed=completed,
        t=t, theta=theta, x_pin=x_pin, psi=traj.psi, change_index=idx, log=log, counted_from=start,
    )


def slot_points_m(cfg: Any) -> dict[str, float]:
    """The distance [m] from the pin O3 along the piston (towards the head) of each slot's
    point, by slot name (``crown`` > 0, ``skirt`` < 0 in the preset)."""
    return {c.name.split(":")[0]: float(c.r[2]) for c in _slots(cfg)}


def slot_point_x(cfg: Any, res: SlapResult) -> dict[str, np.ndarray]:
    """x [m] of each slot's point of the piston from the slots' axis at the samples of ``res``."""
    lengths = cfg.physical.length_m
    return {name: point_position(lengths, 3, z, res.psi)[:, 0] - slot_axis_x(cfg)
            for name, z in slot_points_m(cfg).items()}


def quasi_static_sign_changes(cfg: Any, lo_deg: float = 300.0, hi_deg: float = 420.0) -> dict[str, list[float]]:
    """Crank angles [deg] in [lo_deg, hi_deg) where the quasi-static wall force of each slot's
    point changes sign (``piston_side_force``: the ideal crank-slider at the initial crank
    speed, the config's gas law and pin offset); the piston's slots must be two (crown, skirt)."""
    from .piston_side_force import sign_changes, side_forces

    pts = slot_points_m(cfg)
    if len(pts) != 2:
        raise ValueError(f"{cfg.name}: the quasi-static forces need two slots on the piston")
    (crown, z_c), (skirt, z_s) = sorted(pts.items(), key=lambda kv: -kv[1])  # z_c > z_s: crown first
    law = cfg.model.loads
    delta = 0.0 if law is None else law.pin_offset_m
    w = float(cfg.x0[cfg.n_links])

    def force(which: str):
        return lambda p: getattr(side_forces(cfg.physical, law, w, p, z_c, z_s, delta), which)

    lo, hi = math.radians(lo_deg), math.radians(hi_deg)
    return {crown: [math.degrees(z) for z in sign_changes(force("crown_n"), lo, hi)],
            skirt: [math.degrees(z) for z in sign_changes(force("skirt_n"), lo, hi)]}


def wall_transfers(cfg: Any, res: SlapResult, lo_deg: float, hi_deg: float,
                   tol: float = 0.01) -> dict[str, tuple[float, float]]:
    """For each slot's point, (the crank angle where it leaves the wall it is on, where it
    reaches the other) [deg of the cycle phase] in the first stretch of the counted cycles with
    lo_deg <= theta < hi_deg (start it where the piston lies on a wall): the wall is the one
    nearer the point at the stretch's start, on a wall means within ``tol`` c of it (c the
    clearance); nan where it does not leave, or does not reach the other wall, in that stretch."""
    c = slot_clearance(cfg)
    th = np.degrees(res.theta)
    inside = (res.t >= res.counted_from) & (th >= lo_deg) & (th < hi_deg)
    idx = np.nonzero(inside)[0]
    if idx.size == 0:
        raise ValueError(f"no counted samples in [{lo_deg}, {hi_deg}) deg")
    gaps = np.nonzero(np.diff(idx) > 1)[0]
    idx = idx[: gaps[0] + 1] if gaps.size else idx
    out = {}
    for name, x in slot_point_x(cfg, res).items():
        x = x[idx]
        wall = math.copysign(c, x[0])
        off = np.nonzero(np.abs(x - wall) > tol * c)[0]
        on = np.nonzero(np.abs(x + wall) <= tol * c)[0]
        out[name] = (float(th[idx][off[0]]) if off.size else math.nan,
                     float(th[idx][on[0]]) if on.size else math.nan)
    return out


def at_operating_point(cfg: Any, rpm: float | None = None, imep_pa: float | None = None) -> Any:
    """``cfg`` at another crank speed (initial state at psi1 = 0, the gas-exchange TDC, with
    the pin on its line x = delta, the gas law's pin offset: sin psi2 = delta / L,
    psi2_dot = -r psi1_dot / (L cos psi2)) and/or indicated mean effective pressure (the gas
    law's heat release solved for it; its load torque balanced again)."""
    model, x0 = cfg.model, cfg.x0.copy()
    if rpm is not None:
        n = cfg.n_links
        r, L = cfg.physical.length_m[:2]
        w = rpm * 2.0 * math.pi / 60.0
        delta = 0.0 if model.loads is None else model.loads.pin_offset_m
        x0 = np.zeros(2 * n)
        x0[1] = math.asin(delta / L)
        x0[n], x0[n + 1] = w, -r * w / (L * math.cos(x0[1]))
    if imep_pa is not None:
        if model.loads is None:
            raise ValueError(f"{cfg.name} has no gas load to set an imep for")
        model = replace(model, loads=model.loads.for_imep(imep_pa).balanced())
    return replace(cfg, model=model, x0=x0)


def without_gas(cfg: Any) -> Any:
    """``cfg`` with the gas load (and its load torque) removed."""
    return replace(cfg, model=replace(cfg.model, loads=None))


def with_pin_offset(config: str, delta_m: float, overrides: dict[str, Any] | None = None) -> Any:
    """Load ``config`` (a piston YAML or preset) with a gudgeon-pin offset delta [m]: the gas
    law's ``pin_offset_m``, the piston's slots on the pin line x = delta, and the initial
    state at psi1 = 0 with the pin there at the file's crank speed (``at_operating_point``)."""
    from mbs_pendulum.config import load_config, load_yaml, resolve

    doc, _, _ = load_yaml(str(resolve(config)))
    ov = dict(overrides or {})
    ov["loads.gas.pin_offset_m"] = float(delta_m)
    L = float(doc["chain"]["links"][1]["length_m"])
    r = float(doc["chain"]["links"][0]["length_m"])
    for k, lim in enumerate(doc.get("limiters", [])):
        if lim.get("type") == "slot" and lim.get("link") == 3:
            ov[f"limiters[{k}].center_m"] = -float(delta_m)  # direction [0, 1]: the axis at x = -center
    w = float(ov.get("initial.omega_rad_s", doc["initial"]["omega_rad_s"])[0])
    p2 = math.asin(delta_m / L)
    ov["initial.psi_rad"] = [0.0, p2] + [0.0] * (len(doc["chain"]["links"]) - 2)
    ov["initial.omega_rad_s"] = [w, -r * w / (L * math.cos(p2))] + [0.0] * (len(doc["chain"]["links"]) - 2)
    return load_config(config, ov)
