"""A virtual rig driven by motors that record their torque, as pendubots, acrobots and the
DFKI double pendulum are: experiment folders in the data format with ``tau`` columns.

The true torque acts in continuous time: each driven joint's measured signal s_j(t) is a
sine, a linear chirp or a multisine (random phases, Schroeder-flat), and the torque on the
link is the true model's motor model of it, tau_j(t) = (1 + dgain_j) lag(s_j)(t) + tau_off_j
(``analytic.joint_torque.TorqueDrive``: the gain, offset and lag of the true model's
``torque_gain``, ``torque_offset`` and ``motor_lag`` blocks). The pendulum is integrated with
that torque on a grid 20 times finer than the record (the torque between samples is the
signal's, not the record's interpolant). The rig then samples unlike the model's own
conventions: times jittered late by up to ``jitter_s`` with a share ``drop_fraction`` of
samples lost, angles with Gaussian noise and encoder quantisation, velocities (the motors'
reading) with noise, torques s_j(t_k) with noise ``torque_noise_nm``; with ``zero_spread_rad``
each run (its own record) reads its angles from its own zero. Runs start at rest.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from analytic import ChainModel, integrate
from analytic.joint_torque import JointTorqueInput, TorqueDrive

from .config import ChainConfig
from .data import write_manifest, write_run_csv

SIGNALS = ("sine", "chirp", "multisine")
#: the true torque's grid, per record sample
FINE = 20


@dataclass
class TorqueRigDesign:
    """What the torque rig records (module docstring), SI. ``amplitude_nm`` None: 0.3 x the
    chain's largest gravity moment M_i (about the DFKI rig's 0.4-0.8 N m); ``frequencies_hz``:
    sine frequencies, one per run and joint in turn (chirp: 0.2 to the largest, multisine:
    eight lines up to the largest)."""

    joints: tuple[int, ...] = (1, 2)
    signal: str = "sine"
    frequencies_hz: tuple[float, ...] = (0.5, 0.8, 1.6)
    runs: int = 4
    record_s: float = 7.0
    sample_rate_hz: float = 500.0
    amplitude_nm: float | None = None
    noise_rad: float = 2e-4
    quantisation_rad: float = 2 * math.pi / 2**14
    velocity_noise_rad_s: float = 0.05
    torque_noise_nm: float = 0.01
    jitter_s: float = 1.5e-3
    drop_fraction: float = 0.01
    #: each record's encoders zeroed where the pendulum rested: an angle offset per run and link,
    #: drawn normal with this spread [rad] (0: none; the DFKI rig's are ~0.03 rad)
    zero_spread_rad: float = 0.0
    seed: int = 0
    notes: list[str] = field(default_factory=list)
    #: filled by write_torque_rig: each run's zero offsets [rad] (by name; written to no file)
    zeros: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.signal not in SIGNALS:
            raise ValueError(f"signal must be one of {SIGNALS}, got {self.signal!r}")


def signal(design: TorqueRigDesign, run: int, joint_rank: int, amplitude: float, phase: float):
    """s_j as a function of t [s] -> [N m] for one joint in one run (module docstring); phase
    [rad] the run's random phase."""
    f = design.frequencies_hz
    if design.signal == "sine":
        fj = f[(run + joint_rank) % len(f)]
        return lambda t: amplitude * np.sin(2 * math.pi * fj * t + phase)
    f_max, T = max(f), design.record_s
    if design.signal == "chirp":
        f0 = min(0.2, f_max)
        a, b = (f0, f_max) if (run + joint_rank) % 2 == 0 else (f_max, f0)
        return lambda t: amplitude * np.sin(2 * math.pi * (a * t + 0.5 * (b - a) * t * t / T) + phase)
    lines = np.linspace(f_max / 8, f_max, 8)
    k = np.arange(1, lines.size + 1)
    phases = -math.pi * k * (k - 1) / lines.size + phase  # Schroeder's, shifted
    tt = np.linspace(0.0, T, 4001)
    peak = float(np.max(np.abs(np.sum(np.sin(2 * math.pi * lines[:, None] * tt[None, :] + phases[:, None]), axis=0))))
    return lambda t: amplitude / peak * np.sum(np.sin(2 * math.pi * lines[:, None] * np.atleast_1d(t)[None, :]
                                                      + phases[:, None]), axis=0)


def sample_times(design: TorqueRigDesign, rng: np.random.Generator) -> np.ndarray:
    """Record times [s]: the nominal clock, each sample late by up to jitter_s (never past the
    next one's nominal time), a share drop_fraction lost (not the first or last)."""
    dt = 1.0 / design.sample_rate_hz
    k = int(round(design.record_s * design.sample_rate_hz))
    t = dt * np.arange(k + 1) + rng.uniform(0.0, min(design.jitter_s, 0.9 * dt), k + 1)
    t[0] = 0.0
    keep = np.ones(t.size, bool)
    drop = rng.choice(np.arange(1, t.size - 1), size=int(design.drop_fraction * (t.size - 2)), replace=False)
    keep[drop] = False
    return t[keep]


def record_run(cfg: ChainConfig, design: TorqueRigDesign, run: int,
               rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(t, psi, omega, tau, the run's zero offsets [rad]) as the rig records one run (module docstring)."""
    model, n = cfg.model, cfg.n_links
    amplitude = design.amplitude_nm or 0.3 * float(np.max(model.lumped.M))
    t_fine = np.linspace(0.0, design.record_s, int(round(design.record_s * design.sample_rate_hz)) * FINE + 1)
    t_rec = sample_times(design, rng)
    s_fine = np.zeros((t_fine.size, n))
    s_rec = np.zeros((t_rec.size, n))
    for rank, j in enumerate(design.joints):
        s = signal(design, run, rank, amplitude, float(rng.uniform(0.0, 2 * math.pi)))
        s_fine[:, j - 1], s_rec[:, j - 1] = s(t_fine), s(t_rec)
    drive = cfg.torque_drive or TorqueDrive()
    true_input = JointTorqueInput.from_record(t_fine, s_fine, TorqueDrive(drive.gain, drive.offset_nm, drive.lag_s))
    truth = ChainModel(model.lumped, model.resistance, true_input, model.effects, model.loads, model.coupling_kgm2)
    tr = integrate(truth, np.zeros(2 * n), t_rec, rtol=1e-11, atol=1e-13)
    psi = tr.psi + (0.0 if cfg.sensor_offset_rad is None else cfg.sensor_offset_rad)
    zero = rng.normal(0.0, design.zero_spread_rad, n) if design.zero_spread_rad > 0 else np.zeros(n)
    psi = psi + zero  # the record's zero: where the encoders were zeroed
    psi = psi + rng.normal(0.0, design.noise_rad, psi.shape)
    if design.quantisation_rad > 0:
        psi = np.round(psi / design.quantisation_rad) * design.quantisation_rad
    omega = tr.omega + rng.normal(0.0, design.velocity_noise_rad_s, tr.omega.shape)
    tau = s_rec.copy()
    for j in design.joints:
        tau[:, j - 1] += rng.normal(0.0, design.torque_noise_nm, t_rec.size)
    return t_rec, psi, omega, tau, zero


def write_torque_rig(cfg: ChainConfig, out: str | Path, design: TorqueRigDesign | None = None) -> Path:
    """Write a torque-driven experiment folder from the true model ``cfg``; returns the folder."""
    design = design or TorqueRigDesign()
    if any(not 1 <= j <= cfg.n_links for j in design.joints):
        raise ValueError(f"joints {design.joints}: the chain has joints 1..{cfg.n_links}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(design.seed)
    entries = []
    for k in range(design.runs):
        t, psi, omega, tau, zero = record_run(cfg, design, k, rng)
        name = f"{design.signal}_{k + 1:02d}"
        design.zeros[name] = zero
        cols = {f"tau{j}": tau[:, j - 1] for j in design.joints}
        write_run_csv(out / f"{name}.csv", t, psi, omega, tau=cols,
                      comment=f"virtual torque rig, {design.signal} on joints {', '.join(map(str, design.joints))}")
        entry = {"name": name, "file": f"{name}.csv", "kind": "free"}
        if design.signal == "sine":
            entry.update(kind="periodic", frequency_hz=float(design.frequencies_hz[k % len(design.frequencies_hz)]))
        entries.append(entry)
    write_manifest(out, cfg.n_links, entries, rig="virtual torque rig: " + (cfg.spec.description or cfg.name),
                   sample_rate_hz=design.sample_rate_hz, amplitude_nm=None,
                   source="mbs-pendulum virtual torque rig" + ("; " + "; ".join(design.notes) if design.notes else ""))
    return out
