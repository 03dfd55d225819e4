"""One simulation interface in front of the interchangeable backends.

``simulate(config, backend)`` returns a ``RunResult`` whatever the engine: the compiled
closed form (``analytic``) or the Exudyn kinematic tree (``exudyn``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from analytic import IntegrationError, Trajectory, energy, integrate

from .config import ChainConfig
from .errors import SimulationError

BACKENDS = ("analytic", "exudyn")


@dataclass
class RunResult:
    """A simulated run: samples t [s], psi [rad], omega [rad/s], control u and torque [N m]."""

    name: str
    backend: str
    t: np.ndarray
    psi: np.ndarray
    omega: np.ndarray
    u: np.ndarray
    torque_nm: np.ndarray
    wall_s: float
    info: dict = field(default_factory=dict)

    @property
    def n_links(self) -> int:
        return int(self.psi.shape[1])

    def energy_j(self, config: ChainConfig) -> np.ndarray:
        L = config.model.lumped
        return np.array([energy(L.K, L.M, p, w) for p, w in zip(self.psi, self.omega)])


def run_trajectory(config: ChainConfig, backend: str | None = None) -> tuple[Trajectory, float]:
    """Integrate with the chosen backend; return the trajectory and the wall time [s]."""
    traj, wall, _ = run_with_events(config, backend)
    return traj, wall


def run_with_events(config: ChainConfig, backend: str | None = None) -> tuple[Trajectory, float, Any]:
    """As ``run_trajectory``, plus the contact record of a config with limiters: the
    event log (``analytic.events.EventLog``) of the analytic backend, or for the exudyn
    backend (penalty contact) a bool array (samples x contacts) of penetration; else None."""
    backend = backend or config.backend
    if backend not in BACKENDS:
        raise SimulationError(f"backend: '{backend}' is not one of {', '.join(BACKENDS)}")
    contacts = getattr(config, "limiters", None) or []
    record: Any = None
    t0 = time.perf_counter()
    try:
        if backend == "analytic" and contacts:
            from analytic.events import integrate_events

            traj, record = integrate_events(config.model, contacts, config.x0, config.t_eval,
                                            rtol=config.rtol, atol=config.atol)
        elif backend == "analytic":
            traj = integrate(config.model, config.x0, config.t_eval, rtol=config.rtol, atol=config.atol)
        elif contacts:
            from .exudyn_contact import ExudynContactChain, penetration_mask

            cm = config.spec.contact_model
            traj = ExudynContactChain(config.model, config.physical, contacts, stiffness=cm.stiffness,
                                      angle_stiffness=cm.angle_stiffness, rtol=config.rtol).simulate(
                config.x0, config.t_eval)
            record = penetration_mask(contacts, traj)
        else:
            from .exudyn_model import ExudynChain

            traj = ExudynChain(config.model, config.physical, rtol=config.rtol).simulate(config.x0, config.t_eval)
    except IntegrationError as exc:
        raise SimulationError(f"{config.name}: {exc}", partial=getattr(exc, "partial", None)) from None
    wall = time.perf_counter() - t0
    if not np.all(np.isfinite(traj.x)):
        bad = int(np.argmax(~np.all(np.isfinite(traj.x), axis=1)))
        raise SimulationError(
            f"{config.name}: the {backend} run diverged at t = {traj.t[bad]:.6g} s",
            partial=Trajectory(traj.t[:bad], traj.x[:bad]),
        )
    return traj, wall, record


def simulate(config: ChainConfig, backend: str | None = None) -> RunResult:
    """Simulate a configuration; the forcing is sampled into u and torque alongside."""
    backend = backend or config.backend
    traj, wall, record = run_with_events(config, backend)
    f = config.model.forcing
    u = np.array([f.control(t) for t in traj.t])
    tau = np.array([f.value(t) for t in traj.t])
    info: dict = {"n_fev": traj.n_fev}
    if record is not None:
        from analytic.events import EventLog

        info["contact_names"] = [c.name for c in config.limiters]
        if isinstance(record, EventLog):
            info["events"] = record
            info["in_contact"] = record.active_mask(traj.t)
        else:
            info["in_contact"] = record
    return RunResult(config.name, backend, traj.t, traj.psi.copy(), traj.omega.copy(), u, tau, wall, info)


def write_run(result: RunResult, config: ChainConfig, out: str | Path) -> Path:
    """Write the run as an experiment folder (experiments.yaml + <name>.csv in the data format)."""
    from .data import write_manifest, write_run_csv

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    stem = "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in result.name) or "run"
    csv = out / f"{stem}.csv"
    forced = config.spec.forcing.type != "none"
    write_run_csv(csv, result.t, result.psi, result.omega, result.u.astype(int) if forced else None,
                  comment=f"simulated by mbs-pendulum ({result.backend}) from {config.source}")
    fspec = config.spec.forcing
    entry: dict = {"name": stem, "file": csv.name, "kind": "periodic" if forced else "free"}
    if getattr(fspec, "frequency_hz", None) is not None or getattr(fspec, "omega_rad_s", None) is not None:
        entry["frequency_hz"] = float(fspec.omega / (2 * np.pi))
    write_manifest(out, result.n_links, [entry], rig=f"simulated: {config.spec.description or config.name}",
                   sample_rate_hz=config.spec.simulation.sample_rate_hz,
                   amplitude_nm=getattr(fspec, "amplitude_nm", None) if forced else None,
                   alpha=getattr(fspec, "duty", 0.5), source="mbs-pendulum simulate")
    if "events" in result.info:
        result.info["events"].write_csv(out / f"{stem}_events.csv")
    return csv
