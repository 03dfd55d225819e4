"""The schema of a chain YAML file: pydantic models of every block, limiters included.

Validation only: numbers stay in the file's units (``units: paper`` or SI) and are turned
into the SI model by ``config.build``. Every block forbids unknown keys.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal, Optional, Union

from pydantic import Field, create_model, field_validator, model_validator

PAPER_INERTIA = 1e-4  # kg cm^2 -> kg m^2
PAPER_MOMENT = 1e-2  # N cm -> N m
PAPER_TORQUE = 1e-3  # N mm -> N m
PAPER_DAMPING = 1e-3  # N mm s -> N m s

from ..effects import REGISTRY
from ..spec_types import Finite, NonNegFloat, PosFloat, Strict
from .loads import LoadsSpec


Restitution = Annotated[float, Field(ge=0, le=1, allow_inf_nan=False,
                                     description="Newton's restitution coefficient e in [0, 1]")]
Index = Annotated[int, Field(ge=1)]
Vec2 = Annotated[list[Finite], Field(min_length=2, max_length=2)]




_Strict = Strict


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
                raise ValueError(f"key {str(k)!r} must name a pair i<j like '12'")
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
    frequency_hz: Annotated[PosFloat, Field(le=1e4)] | None = None
    omega_rad_s: Annotated[PosFloat, Field(le=2 * math.pi * 1e4)] | None = None
    #: bounded: a phase of 1e300 rad would leave the switch times without digits
    phase_rad: Annotated[Finite, Field(ge=-1e3, le=1e3)] = 0.0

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


class JointTorqueSpec(_Strict):
    """Measured motor torques drive the joints (``analytic.joint_torque``): the ``tau1..tauN``
    columns of a CSV in the data format, interpolated between its samples."""

    type: Literal["joint_torque"]
    file: str | None = Field(None, description="CSV in the data format with tau columns; relative to the config "
                                               "file. None: the torques recorded with the data that `predict`, "
                                               "`identify` and `close-loop` read")
    interpolation: Literal["linear", "zoh"] = Field("linear", description="between samples: linear, or held "
                                                                          "from each sample (zero-order hold)")


ForcingSpec = Annotated[Union[NoForcingSpec, SquareSpec, SineSpec, RecordedSpec, JointTorqueSpec],
                        Field(discriminator="type")]




#: the ``effects:`` block: one optional sub-block per effect of the library (``mbs_pendulum.effects``)
EffectsSpec = create_model(
    "EffectsSpec", __base__=Strict,
    __doc__="Switchable model terms beyond eq. 3 (the missing-effect library); all off when absent.",
    **{name: (Optional[e.spec], None) for name, e in REGISTRY.items() if e.spec is not None},
)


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
    jacobian: Literal["auto", "sensitivity", "fd"] = Field(
        "auto", description="least squares' Jacobian: forward sensitivity equations (auto: where they cover the "
                            "model, else forward differences) or forward differences")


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



# --- rigid limiters of motion (see config.limiters)

class AngleStopSpec(_Strict):
    type: Literal["angle_stop"]
    name: str | None = None
    link: Index | None = Field(None, description="absolute angle psi_link")
    joint: Index | None = Field(None, description="relative angle psi_j - psi_{j-1}")
    side: Literal["min", "max"]
    angle_rad: Finite | None = None
    angle_deg: Finite | None = None
    restitution: Restitution

    @model_validator(mode="after")
    def _one(self) -> "AngleStopSpec":
        if (self.link is None) == (self.joint is None):
            raise ValueError("link: give exactly one of 'link' (absolute angle) or 'joint' (relative angle)")
        if (self.angle_rad is None) == (self.angle_deg is None):
            raise ValueError("angle_rad: give exactly one of 'angle_rad' or 'angle_deg'")
        return self

    @property
    def angle(self) -> float:
        return float(self.angle_rad) if self.angle_rad is not None else math.radians(float(self.angle_deg))


def _nonzero(v: list[float], field: str) -> None:
    if math.hypot(*v) == 0.0:
        raise ValueError(f"{field}: must be a non-zero vector")


class LineSpec(_Strict):
    type: Literal["line"]
    name: str | None = None
    link: Index
    point_m: Finite = Field(description="distance along the link from its joint [m]")
    normal: Vec2 = Field(description="normal into the free side [x, y]")
    offset_m: Finite = Field(description="the line is n . x = offset_m [m]")
    restitution: Restitution

    @model_validator(mode="after")
    def _n(self) -> "LineSpec":
        _nonzero(self.normal, "normal")
        return self


class SlotSpec(_Strict):
    type: Literal["slot"]
    name: str | None = None
    link: Index
    point_m: Finite = Field(description="distance along the link from its joint [m]")
    direction: Vec2 = Field(default_factory=lambda: [0.0, 1.0], description="slot axis [x, y]")
    center_m: Finite = 0.0
    half_width_m: PosFloat = Field(description="clearance each side of the axis [m]")
    restitution: Restitution

    @model_validator(mode="after")
    def _d(self) -> "SlotSpec":
        _nonzero(self.direction, "direction")
        return self


LimiterSpec = Annotated[Union[AngleStopSpec, LineSpec, SlotSpec], Field(discriminator="type")]


class ContactModelSpec(_Strict):
    """The engine's penalty contact for the limiters (the event-driven reference needs none)."""

    stiffness: PosFloat = Field(1.0e6, description="N/m (points) or N m/rad (angle stops)")
    angle_stiffness: PosFloat | None = Field(None, description="N m/rad for angle stops (default: stiffness)")
    damping: Literal["restitution"] = "restitution"


class ConfigSpec(_Strict):
    """Top level of a chain YAML file."""

    name: str = "chain"
    description: str = ""
    gravity_mps2: PosFloat = 9.81
    chain: ChainSpec
    resistance: ResistanceSpec = ResistanceSpec()
    forcing: ForcingSpec = NoForcingSpec(type="none")
    effects: EffectsSpec = EffectsSpec()
    loads: LoadsSpec = LoadsSpec()
    identification: IdentificationSpec = IdentificationSpec()
    initial: InitialSpec = InitialSpec()
    simulation: SimulationSpec = SimulationSpec()
    limiters: list[LimiterSpec] = Field(default_factory=list)
    contact_model: ContactModelSpec = ContactModelSpec()


