"""A virtual rig: paper-style experiment folders written from a (secret) true model.

The design follows section 5 of the paper: periodic runs at f = 0.2, 0.35, 0.6, 0.85 and
1.1 Hz recorded for 20 s after the transient, and one decaying run that starts on the
0.5 Hz attractor and has its forcing switched off after a few seconds (24 s in all);
q = 1.718 N m. Two drives (``RigDesign.drive``):

* "continuous" (default): eq. 4 runs in continuous time with a phase phi0 drawn per run (uniform in
  [0, 2 pi)), so its switches fall between samples; the recorded u_k is the drive's state
  at t_k (a switch shows at the first sample after it), as on a rig whose drive is not
  clocked by the sampler. The decaying run's switch-off falls a random fraction of a
  sample after decaying_forced_s;
* "clocked": the drive is digital, the control u is held on the sample clock, so the
  recorded u is exactly the signal that drove the (virtual) pendulum (identify such data
  with ``--drive-timing zoh``).

A listed frequency whose response is not periodic (checked with the clocked drive) is
replaced by the nearest one (steps of 0.01 Hz) that is.
The recorded angles get sensor offsets (if the true model has them), Gaussian noise and
quantisation; the effects of the true model are written nowhere but in what it does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from analytic import ChainModel, RecordedForcing, SquareWave, SwitchedForcing, integrate
from analytic.forcing import Forcing

from .config import ChainConfig
from .data import write_manifest, write_run_csv

PAPER_FREQUENCIES_HZ = (0.2, 0.35, 0.6, 0.85, 1.1)
DRIVES = ("clocked", "continuous")


@dataclass(frozen=True)
class RunTruth:
    """What moved the virtual pendulum in one run, in the record's time (t = 0 at its first
    sample): the torque law on link 1 [N m] and the state (psi [rad], psi_dot [rad/s])."""

    forcing: Forcing
    x0: np.ndarray


@dataclass
class RigDesign:
    periodic_hz: tuple[float, ...] = PAPER_FREQUENCIES_HZ
    record_s: float = 20.0
    transient_s: float = 60.0
    decaying_hz: float | None = 0.5
    decaying_record_s: float = 24.0
    decaying_forced_s: float = 4.0
    sample_rate_hz: float = 100.0
    noise_rad: float = 5e-4
    quantisation_rad: float = 2 * math.pi / 4096
    amplitude_nm: float = 1.718
    seed: int = 0
    periodicity_tol_rad: float = 1e-3
    max_shift_hz: float = 0.1
    # an effect outside the library (for tests of close-loop): a sinusoidal disturbance torque
    # on link 1 [N m] at disturbance_hz that the recorded control does not show
    disturbance_nm: float = 0.0
    disturbance_hz: float = 1.7
    #: "clocked" (u held on the sample clock) or "continuous" (eq. 4 in continuous time)
    drive: str = "continuous"
    notes: list[str] = field(default_factory=list)
    #: filled by write_virtual_rig: the true drive and initial state of each run (by name),
    #: written to no file (for tests of what the folder lets one recover)
    truth: dict[str, RunTruth] = field(default_factory=dict)


@dataclass(frozen=True)
class DisturbedForcing(Forcing):
    """A piecewise-constant law plus q_d sin(omega_d t) on link 1 (the kernels' sine slot)."""

    base: Forcing
    amplitude_nm: float
    omega_rad_s: float
    kind: int = 1
    phase_rad: float = 0.0

    def value(self, t: float) -> float:
        return self.base.value(t) + self.amplitude_nm * math.sin(self.omega_rad_s * t + self.phase_rad)

    def control(self, t: float) -> float:
        return self.base.control(t)

    def switch_times(self, t0: float, t1: float) -> np.ndarray:
        return self.base.switch_times(t0, t1)

    def segment_value(self, t0: float, t1: float) -> float:
        return self.base.segment_value(t0, t1)

    def sine_parameters(self) -> tuple[float, float, float]:
        return (self.amplitude_nm, self.omega_rad_s, self.phase_rad)


def _drive(design: "RigDesign", forcing: Forcing, t_start_s: float = 0.0) -> Forcing:
    """The torque law with the design's disturbance, in a time axis starting at t_start_s [s]."""
    if design.disturbance_nm:
        w = 2 * math.pi * design.disturbance_hz
        return DisturbedForcing(forcing, design.disturbance_nm, w, phase_rad=w * t_start_s)
    return forcing


def _with_forcing(model: ChainModel, forcing: Forcing) -> ChainModel:
    return ChainModel(model.lumped, model.resistance, forcing, model.effects)


def sampled_square(f_hz: float, q: float, dq: float, t: np.ndarray, t_offset: float) -> np.ndarray:
    """u_k of the digital drive at sample times t (+ offset into the forcing's time)."""
    sq = SquareWave(q, 2 * math.pi * f_hz)
    return np.array([sq.control(tk + t_offset + 1e-12) for tk in t])


def period_of_response(model: ChainModel, x0: np.ndarray, f_hz: float, transient_s: float, dt: float,
                       tol: float, max_period: int = 12) -> tuple[int | None, np.ndarray]:
    """Simulate the transient, then 3 max_period forcing periods; the smallest k <= max_period
    with |P^k(x) - x| < tol on the stroboscopic samples (None if none), and the final state."""
    T = 1.0 / f_hz
    n_per = 3 * max_period
    t = np.arange(0.0, transient_s + n_per * T + dt / 2, dt)
    u = sampled_square(f_hz, 1.0, 0.0, t, 0.0)
    q = getattr(model.forcing, "amplitude_nm", 1.718)
    dq = getattr(model.forcing, "asymmetry_nm", 0.0)
    m = _with_forcing(model, RecordedForcing(t, u, q, dq))
    strobe_t = transient_s + np.arange(n_per + 1) * T
    tr = integrate(m, x0, np.concatenate([t[:1], strobe_t]), rtol=1e-10, atol=1e-12)
    s = tr.psi[1:]
    for k in range(1, max_period + 1):
        if np.max(np.abs(s[k:] - s[:-k])) < tol:
            return k, tr.x[-1]
    return None, tr.x[-1]


def _measure(psi: np.ndarray, design: RigDesign, offset: np.ndarray | None, rng: np.random.Generator) -> np.ndarray:
    y = psi + (0.0 if offset is None else offset)
    if design.noise_rad > 0:
        y = y + rng.normal(0.0, design.noise_rad, y.shape)
    if design.quantisation_rad > 0:
        y = np.round(y / design.quantisation_rad) * design.quantisation_rad
    return y


def _check_drive(design: RigDesign) -> None:
    if design.drive not in DRIVES:
        raise ValueError(f"RigDesign.drive must be one of {DRIVES}, got {design.drive!r}")


def _continuous_wave(f_hz: float, q: float, dq: float, rng: np.random.Generator) -> SquareWave:
    """Eq. 4 at f_hz with duty 0.5 and a phase phi0 uniform in [0, 2 pi) [rad]."""
    return SquareWave(q, 2 * math.pi * f_hz, float(rng.uniform(0.0, 2 * math.pi)), 0.5, dq)


def _shifted(forcing: Forcing, t_start_s: float) -> Forcing:
    """A piecewise-constant drive of this module in a time axis starting at t_start_s [s]."""
    if isinstance(forcing, SquareWave):
        phase = (forcing.phase_rad + forcing.omega_rad_s * t_start_s) % (2 * math.pi)
        return SquareWave(forcing.amplitude_nm, forcing.omega_rad_s, phase, forcing.duty, forcing.asymmetry_nm)
    if isinstance(forcing, SwitchedForcing):
        return SwitchedForcing(forcing.switch_s - t_start_s, forcing.levels, forcing.amplitude_nm,
                               forcing.asymmetry_nm)
    assert isinstance(forcing, RecordedForcing)
    return RecordedForcing(forcing.t_s - t_start_s, forcing.u, forcing.amplitude_nm, forcing.asymmetry_nm)


def _simulate_record(model: ChainModel, design: RigDesign, base: Forcing, t_all: np.ndarray, u_all: np.ndarray,
                     rng: np.random.Generator, offset: np.ndarray | None
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, RunTruth]:
    """Simulate from rest under base (+ disturbance), keep the samples after the transient."""
    m = _with_forcing(model, _drive(design, base))
    tr = integrate(m, np.zeros(2 * model.n_links), t_all, rtol=1e-10, atol=1e-12)
    dt = 1.0 / design.sample_rate_hz
    k0 = int(round(design.transient_s / dt))
    t0 = float(t_all[k0])
    truth = RunTruth(_drive(design, _shifted(base, t0), t0), tr.x[k0].copy())
    return t_all[k0:] - t0, u_all[k0:], _measure(tr.psi[k0:], design, offset, rng), truth


def _record_periodic(model: ChainModel, f_hz: float, design: RigDesign, rng: np.random.Generator,
                     offset: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray, RunTruth]:
    _check_drive(design)
    dt = 1.0 / design.sample_rate_hz
    t_all = np.arange(0.0, design.transient_s + design.record_s + dt / 2, dt)
    q, dq = design.amplitude_nm, getattr(model.forcing, "asymmetry_nm", 0.0)
    if design.drive == "continuous":
        base: Forcing = _continuous_wave(f_hz, q, dq, rng)
        u_all = np.array([base.control(tk) for tk in t_all])
    else:
        u_all = sampled_square(f_hz, 1.0, 0.0, t_all, 0.0)
        base = RecordedForcing(t_all, u_all, q, dq)
    return _simulate_record(model, design, base, t_all, u_all, rng, offset)


def record_periodic(model: ChainModel, f_hz: float, design: RigDesign, rng: np.random.Generator,
                    offset: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, u, psi_measured) of a run recorded after the transient at f_hz (t from 0)."""
    return _record_periodic(model, f_hz, design, rng, offset)[:3]


def _record_decaying(model: ChainModel, design: RigDesign, rng: np.random.Generator,
                     offset: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray, RunTruth]:
    _check_drive(design)
    dt = 1.0 / design.sample_rate_hz
    f = float(design.decaying_hz)
    T_on = design.transient_s + design.decaying_forced_s
    t_all = np.arange(0.0, design.transient_s + design.decaying_record_s + dt / 2, dt)
    q, dq = design.amplitude_nm, getattr(model.forcing, "asymmetry_nm", 0.0)
    if design.drive == "continuous":
        wave = _continuous_wave(f, q, dq, rng)
        t_off = T_on + float(rng.uniform(0.0, 1.0)) * dt  # switch-off between two samples
        edges = wave.switch_times(t_all[0] - dt, t_off)
        cuts = np.concatenate([[t_all[0] - dt], edges, [t_off]])
        levels = [wave.control(0.5 * (lo + hi)) for lo, hi in zip(cuts[:-1], cuts[1:])] + [0.0]
        base: Forcing = SwitchedForcing(np.append(edges, t_off), np.array(levels), q, dq)
        u_all = np.array([base.control(tk) for tk in t_all])
    else:
        u_all = sampled_square(f, 1.0, 0.0, t_all, 0.0)
        u_all[t_all >= T_on] = 0.0
        base = RecordedForcing(t_all, u_all, q, dq)
    return _simulate_record(model, design, base, t_all, u_all, rng, offset)


def record_decaying(model: ChainModel, design: RigDesign, rng: np.random.Generator,
                    offset: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, u, psi_measured) of the decaying run: forced at decaying_hz, then switched off."""
    return _record_decaying(model, design, rng, offset)[:3]


def nearest_periodic_frequency(model: ChainModel, f_hz: float, design: RigDesign) -> tuple[float, int | None]:
    dt = 1.0 / design.sample_rate_hz
    steps = int(round(design.max_shift_hz / 0.01))
    for s in range(0, steps + 1):
        for f in ((f_hz,) if s == 0 else (f_hz - 0.01 * s, f_hz + 0.01 * s)):
            if f <= 0:
                continue
            k, _ = period_of_response(model, np.zeros(2 * model.n_links), f, design.transient_s, dt,
                                      design.periodicity_tol_rad)
            if k is not None:
                return round(f, 4), k
    return f_hz, None


def write_virtual_rig(truth: ChainConfig, out: str | Path, design: RigDesign | None = None) -> Path:
    """Write an experiment folder from the true model; returns the folder."""
    design = design or RigDesign()
    _check_drive(design)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(design.seed)
    model, offset = truth.model, truth.sensor_offset_rad
    entries = []
    for f in design.periodic_hz:
        f_used, period = nearest_periodic_frequency(model, f, design)
        if f_used != f:
            design.notes.append(f"{f} Hz is not periodic; used {f_used} Hz")
        if period is None:
            design.notes.append(f"no periodic response within {design.max_shift_hz} Hz of {f} Hz; recorded anyway")
        t, u, psi, truth_run = _record_periodic(model, f_used, design, rng, offset)
        name = f"periodic_{f_used:.2f}Hz"
        design.truth[name] = truth_run
        write_run_csv(out / f"{name}.csv", t, psi, None, u.astype(int), comment=f"virtual rig, period {period}")
        entries.append({"name": name, "file": f"{name}.csv", "kind": "periodic", "frequency_hz": f_used})
    if design.decaying_hz:
        t, u, psi, truth_run = _record_decaying(model, design, rng, offset)
        name = f"decaying_{design.decaying_hz:.2f}Hz"
        design.truth[name] = truth_run
        write_run_csv(out / f"{name}.csv", t, psi, None, u.astype(int), comment="virtual rig, forcing switched off")
        entries.append({"name": name, "file": f"{name}.csv", "kind": "decaying", "frequency_hz": design.decaying_hz})
    write_manifest(out, model.n_links, entries, rig="virtual rig: " + (truth.spec.description or truth.name),
                   sample_rate_hz=design.sample_rate_hz, amplitude_nm=design.amplitude_nm,
                   source="mbs-pendulum virtual rig" + ("; " + "; ".join(design.notes) if design.notes else ""))
    return out


def write_truth(out: str | Path, config: str | Path, overrides: dict | None, design) -> list[Path]:
    """Write what the folder was made from: ``true_model.yaml`` (the config document with
    the ``--set`` overrides; ``simulate`` accepts it) and ``rig.json`` (every setting of the
    design -- ``RigDesign`` or ``virtual_torque_rig.TorqueRigDesign``: noise level [rad],
    quantisation [rad], sample rate [Hz], record [s], drive, seed, the frequencies asked
    for [Hz], the notes, ...). Returns the files."""
    import dataclasses
    import json

    import yaml

    from .config import apply_overrides, load_yaml

    out = Path(out)
    doc, source, _ = load_yaml(config)
    if overrides:
        doc = apply_overrides(doc, overrides, source)
    model = out / "true_model.yaml"
    model.write_text(f"# the true model of this virtual rig (from {source})\n" + yaml.safe_dump(doc, sort_keys=False))
    rig = out / "rig.json"
    settings = {f.name: getattr(design, f.name) for f in dataclasses.fields(design) if f.name not in ("truth", "zeros")}
    if hasattr(design, "signal"):  # the torque rig (``virtual_torque_rig``)
        settings["drive"] = "torque"
    rig.write_text(json.dumps(settings, indent=1) + "\n")
    return [model, rig]
