"""Build a validated document into the SI model: ``ChainConfig`` (chain, resistance,
forcing, effects, loads, initial state, time grid, limiters' contacts).

Paper units (``units: paper``) are converted here:

    inertia B, N   kg cm^2 -> kg m^2   (x 1e-4)
    moment  M      N cm    -> N m      (x 1e-2)
    dry torque T   N mm    -> N m      (x 1e-3)
    damping c      N mm s  -> N m s    (x 1e-3)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

from analytic import (
    ChainModel,
    JointResistance,
    LumpedChain,
    NoForcing,
    PhysicalChain,
    RealisabilityError,
    RecordedForcing,
    SineForcing,
    SquareWave,
    check_realisable,
    lumped_from_physical,
    physical_from_lumped,
)
from analytic.dynamics import Effects
from analytic.forcing import Forcing
from analytic.joint_torque import JointTorqueInput, TorqueDrive

from ..errors import ConfigError, DataError
from ..effects.base import per_index
from .limiters import build_limiters
from .loads import build_gas_load
from .messages import _from_validation
from .schema import (
    PAPER_DAMPING,
    PAPER_INERTIA,
    PAPER_MOMENT,
    PAPER_TORQUE,
    ConfigSpec,
    ContactModelSpec,
    JointTorqueSpec,
    LumpedSpec,
    RecordedSpec,
    ResistanceSpec,
    SineSpec,
    SquareSpec,
)


@dataclass
class ChainConfig:
    """A validated configuration in SI: the model, its initial state and the time grid."""

    name: str
    model: ChainModel
    physical: PhysicalChain | None
    x0: np.ndarray
    t_eval: np.ndarray
    backend: str
    rtol: float
    atol: float
    spec: ConfigSpec
    source: str | None = None
    sensor_offset_rad: np.ndarray | None = None
    #: analytic.limiters.Contact objects of the `limiters:` list (empty: no limiters)
    limiters: list = field(default_factory=list)
    #: how recorded joint torques become the torques on the links (gain, offset, lag,
    #: interpolation; ``analytic.joint_torque``): set when the forcing is ``joint_torque``
    torque_drive: TorqueDrive | None = None
    #: the sensors' zero of each record the model has seen: record -> (n,) offsets [rad]
    #: (``effects.record_zero``); a run of another record gets none
    record_offsets: dict[str, np.ndarray] = field(default_factory=dict)

    def measurement_offset(self, record: str | None = None) -> np.ndarray:
        """What the sensors add to the angles [rad] (n,): the global offsets plus the zero of
        ``record`` where the model has one."""
        off = np.zeros(self.n_links) if self.sensor_offset_rad is None else np.array(self.sensor_offset_rad, float)
        if record is not None and record in self.record_offsets:
            off = off + self.record_offsets[record]
        return off

    def torque_input(self, t_s: np.ndarray, tau_nm: np.ndarray) -> JointTorqueInput:
        """The model's input from a torque record tau_nm (samples, n) at t_s [s]: through this
        config's motor model (``torque_drive``; gain 1, no offset, no lag where it has none)."""
        return JointTorqueInput.from_record(t_s, tau_nm, self.torque_drive or TorqueDrive())

    @property
    def n_links(self) -> int:
        return self.model.n_links

    def forcing_period_s(self) -> float:
        """The forcing's period T [s]; ConfigError naming ``forcing.type`` unless it is periodic."""
        if not hasattr(self.model.forcing, "period_s"):
            raise ConfigError("forcing.type", "a periodic forcing (square or sine) is needed", self.source)
        return float(self.model.forcing.period_s)

    @property
    def contact_model(self) -> "ContactModelSpec":
        """The ``contact_model`` block: the Exudyn penalty contact of the limiters."""
        return self.spec.contact_model


def _lumped(spec: LumpedSpec, g: float, source: str | None) -> LumpedChain:
    n = len(spec.B)
    f_in = PAPER_INERTIA if spec.units == "paper" else 1.0
    f_m = PAPER_MOMENT if spec.units == "paper" else 1.0
    needed = {f"{i}{j}" for i in range(1, n + 1) for j in range(i + 1, n + 1)}
    given = {str(k).replace(",", ""): v for k, v in spec.N.items()}
    for k in sorted(given):
        if k not in needed:
            raise ConfigError(f"chain.lumped.N.{k}", f"no such pair for a {n}-link chain", source)
    for k in sorted(needed):
        if k not in given:
            raise ConfigError(f"chain.lumped.N.{k}", "missing required field", source)
    if len(spec.M) not in (n, n - 1) or (len(spec.M) == n - 1 and n < 3):
        raise ConfigError("chain.lumped.M", f"expected {n} entries (or {n - 1} for n >= 3, M_n derived)", source)
    N = {(int(k[0]), int(k[1])): f_in * v for k, v in given.items()}
    try:
        L = LumpedChain.from_paper_set(np.array(spec.B) * f_in, N, np.array(spec.M) * f_m, gravity_mps2=g)
    except ValueError as exc:
        raise ConfigError("chain.lumped.M", str(exc), source) from None
    try:
        check_realisable(L)
    except RealisabilityError as exc:
        raise ConfigError("chain.lumped", f"no physical chain realises this set: {exc}", source) from None
    return L


def _resistance(spec: ResistanceSpec, n: int, source: str | None) -> JointResistance:
    f_t = PAPER_TORQUE if spec.units == "paper" else 1.0
    f_c = PAPER_DAMPING if spec.units == "paper" else 1.0
    T = np.zeros(n) if spec.dry_torque is None else per_index(spec.dry_torque, n, "resistance.dry_torque", source)
    eps = per_index(spec.eps_s, n, "resistance.eps_s", source)
    if spec.convention == "paper":
        if isinstance(spec.viscous, list):
            raise ConfigError("resistance.viscous", "convention 'paper' takes one c (joint 1 gets 2c); "
                              "use convention: per_joint for a list", source)
        c = np.full(n, float(spec.viscous))
        c[0] *= 2.0
    else:
        c = per_index(spec.viscous, n, "resistance.viscous", source)
    return JointResistance(T * f_t, eps, c * f_c)


def _torque_record(spec: JointTorqueSpec, n_links: int, source: str | None, base: Path) -> tuple[np.ndarray, np.ndarray]:
    """(t [s], tau (samples, n) [N m]) of a joint_torque forcing's file."""
    from ..data import joint_columns, read_run_csv

    path = Path(str(spec.file))
    if not path.is_absolute():
        path = base / path
    try:
        cols = read_run_csv(path, links=n_links)
    except DataError as exc:
        raise ConfigError("forcing.file", str(exc), source) from None
    tau, joints = joint_columns(cols, "tau", n_links)
    if tau is None:
        raise ConfigError("forcing.file", f"{path}: no joint torque column (tau1 .. tau{n_links})", source)
    return cols["t"], tau


def _forcing(spec: Any, n_links: int, source: str | None, base: Path) -> Forcing:
    if isinstance(spec, SquareSpec):
        return SquareWave(spec.amplitude_nm, spec.omega, spec.phase_rad, spec.duty, spec.asymmetry_nm)
    if isinstance(spec, SineSpec):
        return SineForcing(spec.amplitude_nm, spec.omega, spec.phase_rad)
    if isinstance(spec, RecordedSpec):
        from ..data import read_run_csv

        path = Path(spec.file)
        if not path.is_absolute():
            path = base / path
        try:
            cols = read_run_csv(path, require_u=True)
        except DataError as exc:
            raise ConfigError("forcing.file", str(exc), source) from None
        return RecordedForcing(cols["t"], cols["u"], spec.amplitude_nm, spec.asymmetry_nm)
    return NoForcing()


def _effects(spec: Any, lumped: LumpedChain, physical: PhysicalChain | None, source: str | None):
    """The effects' build context (``effects.BuildContext``): kernel fields, the physical chain
    if an effect needed one, sensor offsets, rotor couplings, the torque drive's motor model:
    every effect of the registry with a block under ``effects:`` builds its own part."""
    from ..effects import REGISTRY, BuildContext

    ctx = BuildContext(lumped.n_links, lumped, physical, source, {"gravity_mps2": lumped.gravity_mps2})
    for name, effect in REGISTRY.items():
        block = getattr(spec, name, None) if effect.spec is not None else None
        if block is not None:
            effect.build(block, ctx)
    return ctx


def build_config(raw: Any, source: str | None = None, base: Path | None = None) -> ChainConfig:
    """Validate a parsed YAML document and build the SI model."""
    if not isinstance(raw, dict):
        raise ConfigError("(top level)", "expected a mapping of fields", source)
    try:
        spec = ConfigSpec.model_validate(raw)
    except ValidationError as exc:
        raise _from_validation(exc, source) from None
    base = base or Path.cwd()
    g = spec.gravity_mps2
    physical: PhysicalChain | None = None
    if spec.chain.links is not None:
        ls = spec.chain.links
        physical = PhysicalChain(
            [l.mass_kg for l in ls], [l.com_m for l in ls], [l.inertia_com_kgm2 for l in ls],
            [l.length_m for l in ls], g,
        )
        lumped = lumped_from_physical(physical)
        try:
            check_realisable(lumped)
        except RealisabilityError as exc:
            raise ConfigError("chain.links", str(exc), source) from None
    else:
        lumped = _lumped(spec.chain.lumped, g, source)
        if spec.chain.lumped.masses_kg is not None:
            if len(spec.chain.lumped.masses_kg) != lumped.n_links:
                raise ConfigError("chain.lumped.masses_kg", f"expected {lumped.n_links} entries", source)
            try:
                physical = physical_from_lumped(lumped, spec.chain.lumped.last_length_m, spec.chain.lumped.masses_kg)
            except RealisabilityError as exc:
                raise ConfigError("chain.lumped.masses_kg", str(exc), source) from None
    n = lumped.n_links
    resistance = _resistance(spec.resistance, n, source)
    forcing = _forcing(spec.forcing, n, source, base)
    ctx = _effects(spec.effects, lumped, physical, source)
    physical, sensor_offset = ctx.physical, ctx.sensor_offset
    if ctx.inertia_diag is not None:  # a rotor given physically: its diagonal joins B (and J about the COM)
        lumped = LumpedChain(lumped.K + np.diag(ctx.inertia_diag), lumped.M, lumped.gravity_mps2)
        if physical is not None:
            physical = PhysicalChain(physical.mass_kg, physical.com_m, physical.inertia_com_kgm2 + ctx.inertia_diag,
                                     physical.length_m, physical.gravity_mps2)
    torque_drive = None
    if isinstance(spec.forcing, JointTorqueSpec):  # the motor model of the recorded torques
        torque_drive = TorqueDrive(ctx.drive.get("gain"), ctx.drive.get("offset_nm"),
                                   float(ctx.kernel.pop("motor_lag_s", 0.0) or 0.0), spec.forcing.interpolation)
        if spec.forcing.file is not None:
            forcing = JointTorqueInput.from_record(*_torque_record(spec.forcing, n, source, base), torque_drive)
    elif ctx.drive:
        name = "torque_gain" if "gain" in ctx.drive else "torque_offset"
        raise ConfigError(f"effects.{name}", "acts on recorded joint torques: needs forcing.type joint_torque", source)
    effects = Effects(ctx.n, **ctx.kernel)
    init = spec.initial
    psi = np.zeros(n)
    if init.psi_rad is not None or init.psi_deg is not None:
        key = "psi_rad" if init.psi_rad is not None else "psi_deg"
        vals = np.array(init.psi_rad if init.psi_rad is not None else np.deg2rad(init.psi_deg), dtype=float)
        if vals.size != n:
            raise ConfigError(f"initial.{key}", f"expected {n} entries (one per link), got {vals.size}", source)
        psi = vals
    omega = np.zeros(n)
    if init.omega_rad_s is not None:
        if len(init.omega_rad_s) != n:
            raise ConfigError("initial.omega_rad_s", f"expected {n} entries, got {len(init.omega_rad_s)}", source)
        omega = np.array(init.omega_rad_s, dtype=float)
    sim = spec.simulation
    samples = (sim.t_end_s - sim.t_start_s) * sim.sample_rate_hz
    if not np.isfinite(samples) or samples > 5e7:
        raise ConfigError("simulation.t_end_s", f"{samples:.3g} output samples "
                          "((t_end_s - t_start_s) x sample_rate_hz) is too many (limit 5e7)", source)
    if samples < 1.0:
        raise ConfigError("simulation.sample_rate_hz", f"the span t_end_s - t_start_s = "
                          f"{sim.t_end_s - sim.t_start_s:.3g} s holds fewer than two output samples", source)
    contacts: list = []
    if spec.limiters:
        if physical is None:
            last = spec.chain.lumped.last_length_m if spec.chain.lumped is not None else None
            physical = physical_from_lumped(lumped, last)
        contacts = build_limiters(spec.limiters, physical, np.concatenate([psi, omega]), source)
    loads = build_gas_load(spec.loads.gas, physical, spec.limiters, source, base) if spec.loads.gas is not None else None
    n_samples = int(round(samples)) + 1
    t_eval = sim.t_start_s + np.arange(n_samples) / sim.sample_rate_hz
    t_eval[-1] = min(t_eval[-1], sim.t_end_s)
    try:
        model = ChainModel(lumped, resistance, forcing, effects, loads, ctx.coupling)
    except ValueError as exc:
        raise ConfigError("effects.rotor_inertia", str(exc), source) from None
    return ChainConfig(
        name=spec.name, model=model, physical=physical,
        x0=np.concatenate([psi, omega]), t_eval=t_eval, backend=sim.backend, rtol=sim.rtol, atol=sim.atol,
        spec=spec, source=source, sensor_offset_rad=sensor_offset, limiters=contacts, torque_drive=torque_drive,
        record_offsets=ctx.record_offsets,
    )
