"""One simulation interface in front of the interchangeable engines (``engines``).

``simulate(config, backend)`` returns a ``RunResult`` whatever the engine: the compiled
closed form (``analytic``, event-driven with limiters) or the Exudyn kinematic tree
(``exudyn``, penalty contact with limiters).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from analytic import IntegrationError, Trajectory, energy
from analytic.joint_torque import JointTorqueInput

from .config import ChainConfig
from .engines import ENGINES, EngineRun, engine
from .errors import SimulationError

if TYPE_CHECKING:
    from analytic.events import EventLog

BACKENDS = tuple(ENGINES)


@dataclass
class RunResult:
    """A simulated run: samples t [s], psi [rad], omega [rad/s], control u [-] and drive
    torque [N m]; ``wall_s`` [s] the engine's wall time, ``n_fev`` its right-hand-side
    evaluations. With limiters: ``contact_names``, ``in_contact`` (samples x contacts, True
    where closed or penetrated) and, from the event-driven engine, the ``events`` log."""

    name: str
    backend: str
    t: np.ndarray
    psi: np.ndarray
    omega: np.ndarray
    u: np.ndarray
    torque_nm: np.ndarray
    wall_s: float
    n_fev: int = 0
    events: "EventLog | None" = None
    in_contact: np.ndarray | None = None
    contact_names: list[str] = field(default_factory=list)
    #: a recorded joint-torque drive: the torques on the joints [N m] (samples, n), else None
    joint_torques_nm: np.ndarray | None = None

    @property
    def n_links(self) -> int:
        return int(self.psi.shape[1])

    def energy_j(self, config: ChainConfig) -> np.ndarray:
        L = config.model.lumped
        return np.array([energy(L.K, L.M, p, w) for p, w in zip(self.psi, self.omega)])


def run_engine(config: ChainConfig, backend: str | None = None,
               progress: bool = False) -> tuple[EngineRun, float]:
    """Integrate with the chosen engine; (its run, wall time [s]). A failed or diverged run
    is a ``SimulationError`` carrying the samples computed before it (``partial``).
    ``progress``: a bar of the simulated time on stderr while an engine that reports it
    runs (Exudyn; ``mbs_pendulum.progress.time_bar``: a terminal only, not with --quiet)."""
    from .progress import time_bar

    backend = backend or config.backend
    try:
        run = engine(backend)
    except ValueError as exc:
        raise SimulationError(str(exc)) from None
    t0 = time.perf_counter()
    try:
        with time_bar(float(config.t_eval[0]), float(config.t_eval[-1]), f"{config.name} ({backend})",
                      progress and backend == "exudyn") as report:
            result = run(config, report)
    except IntegrationError as exc:
        raise SimulationError(f"{config.name}: {exc}", partial=exc.partial) from None
    wall = time.perf_counter() - t0
    traj = result.trajectory
    if not np.all(np.isfinite(traj.x)):
        bad = int(np.argmax(~np.all(np.isfinite(traj.x), axis=1)))
        raise SimulationError(
            f"{config.name}: the {backend} run diverged at t = {traj.t[bad]:.6g} s",
            partial=Trajectory(traj.t[:bad], traj.x[:bad]),
        )
    return result, wall


def run_trajectory(config: ChainConfig, backend: str | None = None) -> tuple[Trajectory, float]:
    """Integrate with the chosen engine; return the trajectory and the wall time [s]."""
    result, wall = run_engine(config, backend)
    return result.trajectory, wall


def simulate(config: ChainConfig, backend: str | None = None, progress: bool = False) -> RunResult:
    """Simulate a configuration; the forcing is sampled into u and torque alongside
    (``progress``: as ``run_engine``)."""
    backend = backend or config.backend
    result, wall = run_engine(config, backend, progress)
    traj = result.trajectory
    f = config.model.forcing
    u = np.array([f.control(t) for t in traj.t])
    tau = np.array([f.value(t) for t in traj.t])
    joint = f.joint_torques(traj.t) if isinstance(f, JointTorqueInput) else None
    return RunResult(config.name, backend, traj.t, traj.psi.copy(), traj.omega.copy(), u, tau, wall, traj.n_fev,
                     result.events, result.in_contact, [c.name for c in config.limiters], joint)


def write_run(result: RunResult, config: ChainConfig, out: str | Path) -> Path:
    """Write the run as an experiment folder (experiments.yaml + <name>.csv in the data format)."""
    from .data import write_manifest, write_run_csv

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    stem = "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in result.name) or "run"
    csv = out / f"{stem}.csv"
    torques = result.joint_torques_nm
    forced = config.spec.forcing.type != "none" and torques is None
    tau = None if torques is None else {f"tau{j + 1}": torques[:, j] for j in range(torques.shape[1])
                                        if np.any(torques[:, j] != 0.0)}
    write_run_csv(csv, result.t, result.psi, result.omega, result.u.astype(int) if forced else None,
                  comment=f"simulated by mbs-pendulum ({result.backend}) from {config.source}"
                  + ("; tau: the torques on the joints (after the model's motor model)" if tau else ""), tau=tau)
    fspec = config.spec.forcing
    entry: dict = {"name": stem, "file": csv.name, "kind": "periodic" if forced else "free"}
    if getattr(fspec, "frequency_hz", None) is not None or getattr(fspec, "omega_rad_s", None) is not None:
        entry["frequency_hz"] = float(fspec.omega / (2 * np.pi))
    write_manifest(out, result.n_links, [entry], rig=f"simulated: {config.spec.description or config.name}",
                   sample_rate_hz=config.spec.simulation.sample_rate_hz,
                   amplitude_nm=getattr(fspec, "amplitude_nm", None) if forced else None,
                   alpha=getattr(fspec, "duty", 0.5), source="mbs-pendulum simulate")
    if result.events is not None:
        result.events.write_csv(out / f"{stem}_events.csv")
    return csv
