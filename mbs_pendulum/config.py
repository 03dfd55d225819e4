"""Chain configuration from YAML: one documented, validated schema (see README).

Everything is converted to SI on load; the presets may state their numbers in the
paper's units (``units: paper``), and the conversion is explicit here:

    inertia B, N   kg cm^2 -> kg m^2   (x 1e-4)
    moment  M      N cm    -> N m      (x 1e-2)
    dry torque T   N mm    -> N m      (x 1e-3)
    damping c      N mm s  -> N m s    (x 1e-3)

A defect raises ``ConfigError`` naming the dotted field path (``chain.lumped.B``) and
what was expected.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal, Union

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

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

from .errors import ConfigError, DataError
from .limiter_spec import ContactModelSpec, LimiterSpec, build_limiters

PAPER_INERTIA = 1e-4  # kg cm^2 -> kg m^2
PAPER_MOMENT = 1e-2  # N cm -> N m
PAPER_TORQUE = 1e-3  # N mm -> N m
PAPER_DAMPING = 1e-3  # N mm s -> N m s

PRESETS = ("a1", "b1", "c1")
#: bundled examples with rigid limiters (impacts, permanent contact)
LIMITER_PRESETS = ("piston", "fig3_periodic", "fig3_quasiperiodic", "fig3_chaotic", "fig3_quasiperiodic_impacts",
                   "c1_stop")

PosFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegFloat = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Finite = Annotated[float, Field(allow_inf_nan=False)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class LinkSpec(_Strict):
    """One link given physically (SI)."""

    mass_kg: PosFloat
    com_m: Finite = Field(description="pivot -> centre of mass distance along the link [m]")
    inertia_com_kgm2: NonNegFloat = Field(description="moment of inertia about the COM [kg m^2]")
    length_m: NonNegFloat = Field(description="joint -> next joint distance [m]")


class LumpedSpec(_Strict):
    """The lumped set of eq. 2: B_i, N_ij (i<j, keys like '12'), M_i (n or n-1 entries)."""

    units: Literal["si", "paper"] = "si"
    B: list[PosFloat]
    N: dict[str, Finite] = Field(default_factory=dict)
    M: list[PosFloat]
    masses_kg: list[PosFloat] | None = None
    last_length_m: PosFloat | None = None

    @field_validator("N")
    @classmethod
    def _keys(cls, v: dict[str, float]) -> dict[str, float]:
        for k in v:
            ks = str(k).replace(",", "")
            if not (len(ks) == 2 and ks.isdigit() and ks[0] < ks[1]):
                raise ValueError(f"key '{k}' must name a pair i<j like '12'")
        return v


class ChainSpec(_Strict):
    links: list[LinkSpec] | None = None
    lumped: LumpedSpec | None = None

    @model_validator(mode="after")
    def _one(self) -> "ChainSpec":
        if (self.links is None) == (self.lumped is None):
            raise ValueError("give exactly one of 'links' (physical) or 'lumped' (B, N, M)")
        return self


class ResistanceSpec(_Strict):
    """Eq. 3 per joint: T (2/pi) arctan(eps w) + c w."""

    units: Literal["si", "paper"] = "si"
    convention: Literal["paper", "per_joint"] = "paper"
    dry_torque: list[NonNegFloat] | None = None
    eps_s: PosFloat | list[PosFloat] = 1000.0
    viscous: NonNegFloat | list[NonNegFloat] = 0.0


class NoForcingSpec(_Strict):
    type: Literal["none"]


class _Periodic(_Strict):
    amplitude_nm: Finite
    frequency_hz: PosFloat | None = None
    omega_rad_s: PosFloat | None = None
    phase_rad: Finite = 0.0

    @model_validator(mode="after")
    def _freq(self) -> "_Periodic":
        if (self.frequency_hz is None) == (self.omega_rad_s is None):
            raise ValueError("give exactly one of 'frequency_hz' or 'omega_rad_s'")
        return self

    @property
    def omega(self) -> float:
        return self.omega_rad_s if self.omega_rad_s is not None else 2 * math.pi * float(self.frequency_hz)


class SquareSpec(_Periodic):
    type: Literal["square"]
    duty: Annotated[float, Field(gt=0, lt=1)] = 0.5
    asymmetry_nm: Finite = Field(0.0, description="dq: levels q + dq and -(q - dq) [N m]")


class SineSpec(_Periodic):
    type: Literal["sine"]


class RecordedSpec(_Strict):
    type: Literal["recorded"]
    file: str = Field(description="CSV in the data format with a 'u' column; relative to the config file")
    amplitude_nm: Finite
    asymmetry_nm: Finite = 0.0


ForcingSpec = Annotated[Union[NoForcingSpec, SquareSpec, SineSpec, RecordedSpec], Field(discriminator="type")]


PerJoint = Union[Finite, list[Finite]]
PerJointNonNeg = Union[NonNegFloat, list[NonNegFloat]]


class StribeckSpec(_Strict):
    """Extra dry torque at low relative velocity: Ts_j exp(-(w/vs_j)^2) (2/pi) arctan(eps_j w)."""

    torque_nm: PerJointNonNeg
    velocity_rad_s: Union[PosFloat, list[PosFloat]] = 0.1


class LoadFrictionSpec(_Strict):
    """Dry torque growing with the bearing load: mu_j |F_j| (2/pi) arctan(eps_j w), mu_j [m]."""

    mu_m: PerJointNonNeg


class AirDragSpec(_Strict):
    """Quadratic drag on each link's absolute rotation: -kd_i |psi_dot_i| psi_dot_i."""

    kd_nms2: PerJointNonNeg


class MotorLagSpec(_Strict):
    """First-order lag of the drive torque: tau_m' = (M_e - tau_m) / T_lag."""

    time_constant_s: NonNegFloat


class StiffnessSpec(_Strict):
    """Torsional spring in each joint (cables, potentiometer wires): k_j (phi_j - phi0_j)."""

    k_nm_per_rad: PerJoint
    rest_angle_rad: PerJoint = 0.0


class SensorOffsetSpec(_Strict):
    """Angle-sensor offsets: the rig reads psi_k + delta_k [rad] (a measurement model)."""

    offset_rad: PerJoint


class EffectsSpec(_Strict):
    """Switchable model terms beyond eq. 3 (the missing-effect library); all off when absent."""

    stribeck: StribeckSpec | None = None
    load_dependent_friction: LoadFrictionSpec | None = None
    air_drag: AirDragSpec | None = None
    motor_lag: MotorLagSpec | None = None
    joint_stiffness: StiffnessSpec | None = None
    sensor_offset: SensorOffsetSpec | None = None


class IdentificationSpec(_Strict):
    """How `identify` treats this model's parameters (names as in the report: B1, N12, T1, c, eps, ...)."""

    fixed: list[str] = Field(default_factory=list, description="held at their values in this file")
    free: list[str] | None = Field(None, description="if given, only these model parameters are free")
    bounds: dict[str, tuple[float, float]] = Field(default_factory=dict, description="[lower, upper] in SI")
    gauge: str | None = Field(None, description="unforced data: the parameter fixed to set the torque scale")
    initial_conditions: Literal["estimate", "data"] = "estimate"
    sample_rate_hz: PosFloat = 100.0
    optimizer: Literal["least_squares", "paper_simplex"] = "least_squares"
    max_iterations: Annotated[int, Field(ge=1, le=10000)] = 60


class InitialSpec(_Strict):
    psi_rad: list[Finite] | None = None
    psi_deg: list[Finite] | None = None
    omega_rad_s: list[Finite] | None = None

    @model_validator(mode="after")
    def _one(self) -> "InitialSpec":
        if self.psi_rad is not None and self.psi_deg is not None:
            raise ValueError("give at most one of 'psi_rad' or 'psi_deg'")
        return self


class SimulationSpec(_Strict):
    t_start_s: Finite = 0.0
    t_end_s: PosFloat = 20.0
    sample_rate_hz: PosFloat = 100.0
    backend: Literal["analytic", "exudyn"] = "analytic"
    rtol: Annotated[float, Field(gt=0, lt=1)] = 1e-10
    atol: Annotated[float, Field(gt=0, lt=1)] = 1e-12

    @model_validator(mode="after")
    def _span(self) -> "SimulationSpec":
        if self.t_end_s <= self.t_start_s:
            raise ValueError("t_end_s: must be greater than t_start_s")
        return self


class ConfigSpec(_Strict):
    """Top level of a chain YAML file."""

    name: str = "chain"
    description: str = ""
    gravity_mps2: PosFloat = 9.81
    chain: ChainSpec
    resistance: ResistanceSpec = ResistanceSpec()
    forcing: ForcingSpec = NoForcingSpec(type="none")
    effects: EffectsSpec = EffectsSpec()
    identification: IdentificationSpec = IdentificationSpec()
    initial: InitialSpec = InitialSpec()
    simulation: SimulationSpec = SimulationSpec()
    limiters: list[LimiterSpec] = Field(default_factory=list)
    contact_model: ContactModelSpec = ContactModelSpec()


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

    @property
    def n_links(self) -> int:
        return self.model.n_links


def _loc(loc: tuple[Any, ...]) -> str:
    parts: list[str] = []
    for p in loc:
        if isinstance(p, int):
            parts.append(f"[{p}]")
        elif p in ("none", "square", "sine", "recorded") and parts and parts[-1] == "forcing":
            continue  # the discriminated union's tag is not a field
        elif p in ("angle_stop", "line", "slot") and parts and parts[-1].startswith("["):
            continue  # the limiter union's tag
        else:
            parts.append(("." if parts else "") + str(p))
    return "".join(parts) or "(top level)"


def _from_validation(exc: ValidationError, source: str | None) -> ConfigError:
    e = exc.errors()[0]
    loc = tuple(e["loc"])
    msg = e["msg"]
    if e["type"] == "value_error":
        # model validators raise "field: message" to point below the model they check
        msg = msg.removeprefix("Value error, ")
        head, sep, tail = msg.partition(": ")
        if sep and head.isidentifier():
            loc, msg = loc + (head,), tail
    field = _loc(loc)
    if e["type"] == "value_error":
        pass
    elif e["type"] == "extra_forbidden":
        msg = "unknown key"
    elif e["type"] == "missing":
        msg = "missing required field"
    elif "input" in e and e["type"] not in ("union_tag_invalid",):
        msg = f"{msg} (got {e['input']!r})"[:200]
    more = len(exc.errors()) - 1
    if more:
        msg += f" (and {more} more error{'s' if more > 1 else ''})"
    return ConfigError(field, msg, source)


def _vector(values: float | list[float], n: int, field: str, source: str | None) -> np.ndarray:
    if isinstance(values, list):
        if len(values) != n:
            raise ConfigError(field, f"expected {n} entries (one per joint), got {len(values)}", source)
        return np.array(values, dtype=float)
    return np.full(n, float(values))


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
    T = np.zeros(n) if spec.dry_torque is None else _vector(spec.dry_torque, n, "resistance.dry_torque", source)
    eps = _vector(spec.eps_s, n, "resistance.eps_s", source)
    if spec.convention == "paper":
        if isinstance(spec.viscous, list):
            raise ConfigError("resistance.viscous", "convention 'paper' takes one c (joint 1 gets 2c); "
                              "use convention: per_joint for a list", source)
        c = np.full(n, float(spec.viscous))
        c[0] *= 2.0
    else:
        c = _vector(spec.viscous, n, "resistance.viscous", source)
    return JointResistance(T * f_t, eps, c * f_c)


def _forcing(spec: Any, n_links: int, source: str | None, base: Path) -> Forcing:
    if isinstance(spec, SquareSpec):
        return SquareWave(spec.amplitude_nm, spec.omega, spec.phase_rad, spec.duty, spec.asymmetry_nm)
    if isinstance(spec, SineSpec):
        return SineForcing(spec.amplitude_nm, spec.omega, spec.phase_rad)
    if isinstance(spec, RecordedSpec):
        from .data import read_run_csv

        path = Path(spec.file)
        if not path.is_absolute():
            path = base / path
        try:
            cols = read_run_csv(path, require_u=True)
        except DataError as exc:
            raise ConfigError("forcing.file", str(exc), source) from None
        return RecordedForcing(cols["t"], cols["u"], spec.amplitude_nm, spec.asymmetry_nm)
    return NoForcing()


def _effects(spec: EffectsSpec, lumped: LumpedChain, physical: PhysicalChain | None,
             source: str | None) -> tuple[Effects, PhysicalChain | None, np.ndarray | None]:
    """Effects for the kernels, the physical chain if load friction needed one, sensor offsets."""
    n = lumped.n_links
    kw: dict[str, Any] = {"gravity_mps2": lumped.gravity_mps2}
    if spec.stribeck is not None:
        kw["stribeck_torque_nm"] = _vector(spec.stribeck.torque_nm, n, "effects.stribeck.torque_nm", source)
        kw["stribeck_velocity_rad_s"] = _vector(spec.stribeck.velocity_rad_s, n, "effects.stribeck.velocity_rad_s",
                                                source)
    if spec.load_dependent_friction is not None:
        kw["load_friction_m"] = _vector(spec.load_dependent_friction.mu_m, n, "effects.load_dependent_friction.mu_m",
                                        source)
        if physical is None:
            physical = physical_from_lumped(lumped)
        kw["tail_mass_kg"] = np.cumsum(physical.mass_kg[::-1])[::-1]
        kw["length_m"] = physical.length_m
    if spec.air_drag is not None:
        kw["air_drag_nms2"] = _vector(spec.air_drag.kd_nms2, n, "effects.air_drag.kd_nms2", source)
    if spec.motor_lag is not None:
        kw["motor_lag_s"] = float(spec.motor_lag.time_constant_s)
    if spec.joint_stiffness is not None:
        kw["joint_stiffness_nm_per_rad"] = _vector(spec.joint_stiffness.k_nm_per_rad, n,
                                                   "effects.joint_stiffness.k_nm_per_rad", source)
        kw["joint_rest_angle_rad"] = _vector(spec.joint_stiffness.rest_angle_rad, n,
                                             "effects.joint_stiffness.rest_angle_rad", source)
    offset = None
    if spec.sensor_offset is not None:
        offset = _vector(spec.sensor_offset.offset_rad, n, "effects.sensor_offset.offset_rad", source)
    return Effects(n, **kw), physical, offset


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
    effects, physical, sensor_offset = _effects(spec.effects, lumped, physical, source)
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
    n_samples = int(round(samples)) + 1
    t_eval = sim.t_start_s + np.arange(n_samples) / sim.sample_rate_hz
    t_eval[-1] = min(t_eval[-1], sim.t_end_s)
    return ChainConfig(
        name=spec.name, model=ChainModel(lumped, resistance, forcing, effects), physical=physical,
        x0=np.concatenate([psi, omega]), t_eval=t_eval, backend=sim.backend, rtol=sim.rtol, atol=sim.atol,
        spec=spec, source=source, sensor_offset_rad=sensor_offset, limiters=contacts,
    )


def preset_path(name: str) -> Path:
    """Path of a bundled preset ('a1', 'b1', 'c1')."""
    return Path(str(resources.files("mbs_pendulum.presets") / f"{name.lower()}.yaml"))


def load_yaml(path_or_preset: str | Path) -> tuple[Any, str, Path]:
    """Read YAML from a file path or a preset name; return (document, source label, base folder)."""
    s = str(path_or_preset)
    if s.lower() in PRESETS + LIMITER_PRESETS and not Path(s).exists():
        path = preset_path(s)
    else:
        path = Path(s)
    source = str(path)
    if not path.is_file():
        raise ConfigError("(file)", f"no such config file or preset (presets: {', '.join(PRESETS + LIMITER_PRESETS)})",
                          source)
    try:
        doc = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "(unknown position)"
        raise ConfigError(where, f"not valid YAML: {getattr(exc, 'problem', exc)}", source) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError("(file)", f"cannot be read: {exc}", source) from None
    return doc, source, path.parent


def load_config(path_or_preset: str | Path, overrides: dict[str, Any] | None = None) -> ChainConfig:
    """Load and validate a YAML config (a path, or a bundled preset name: a1, b1, c1).

    ``overrides`` maps dotted paths to values (``{"forcing.frequency_hz": 0.6}``).
    """
    doc, source, base = load_yaml(path_or_preset)
    if overrides:
        doc = apply_overrides(doc, overrides, source)
    return build_config(doc, source, base)


def _path_tokens(path: str) -> list[str | int]:
    """'limiters[0].restitution' or 'limiters.0.restitution' -> ['limiters', 0, 'restitution']."""
    out: list[str | int] = []
    for part in path.split("."):
        name, _, rest = part.partition("[")
        if name:
            out.append(int(name) if name.isdigit() else name)
        while rest:
            idx, _, rest = rest.partition("]")
            if not idx.strip().isdigit():
                raise ValueError(f"bad index [{idx}]")
            out.append(int(idx))
            rest = rest[1:] if rest.startswith("[") else rest
    return out


def apply_overrides(doc: Any, overrides: dict[str, Any], source: str | None = None) -> dict[str, Any]:
    """Return a copy of a YAML document with dotted-path values replaced. A path may index
    lists: ``limiters[0].restitution``, ``limiters.0.restitution``, ``chain.lumped.B[2]``
    (ConfigError naming the path when the list is too short or the node is not a list)."""
    import copy

    out = copy.deepcopy(doc) if isinstance(doc, dict) else {}
    for path, value in overrides.items():
        try:
            keys = _path_tokens(path)
        except ValueError as exc:
            raise ConfigError(path, f"{exc}: use name[i] or name.i for list entries", source) from None
        node: Any = out
        for depth, k in enumerate(keys):
            last = depth == len(keys) - 1
            where = "".join(f"[{x}]" if isinstance(x, int) else (f".{x}" if i else x)
                            for i, x in enumerate(keys[:depth + 1]))
            if isinstance(k, int):
                if not isinstance(node, list):
                    raise ConfigError(where, "is not a list, so it cannot be indexed", source)
                if not -len(node) <= k < len(node):
                    raise ConfigError(where, f"index {k} is out of range ({len(node)} entries)", source)
            elif not isinstance(node, dict):
                raise ConfigError(where, "the parent is not a mapping", source)
            if last:
                node[k] = value
            else:
                if isinstance(k, str) and not isinstance(node.get(k), (dict, list)):
                    node[k] = {}
                node = node[k]
    return out
