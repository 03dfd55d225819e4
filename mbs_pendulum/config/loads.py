"""The ``loads:`` block of a chain YAML file: the cylinder gas load on the piston pin.

```yaml
loads:
  gas:                          # analytic.gas_load: four-stroke pressure law on the pin O3
    bore_m: 0.068               # cylinder bore D [m]; crank r and rod L are links 1 and 2
    compression_ratio: 8.5      # r_c = (V_d + V_c) / V_c
    imep_pa: 9.4e5              # indicated mean effective pressure [Pa] (net), or instead
    # heat_release_j: 365.0     #   the heat release per cycle Q [J]
    intake_pa: 0.95e5           # intake pressure p_in (and at the intake valve closing, BDC)
    exhaust_pa: 1.05e5          # exhaust pressure p_ex
    crankcase_pa: 1.013e5       # pressure under the piston p_cc
    polytropic_exponent: 1.3    # n of compression and expansion
    wiebe_a: 5.0                # Wiebe efficiency parameter a
    wiebe_m: 2.0                # Wiebe form factor m
    combustion_start_deg: -20.0 # start of combustion, crank degrees from the firing TDC
    combustion_duration_deg: 60.0
    exhaust_open_deg_bbdc: 50.0 # exhaust valve opening before the expansion BDC
    blowdown_deg: 60.0          # span of the blowdown to p_ex
    overlap_deg: 20.0           # valve overlap about the gas-exchange TDC
    firing_offset_deg: 0.0      # theta = psi_1 + offset: 0 starts at the gas-exchange TDC
    load_torque: balanced       # the crank's load torque [N m], or balanced: W_i / (4 pi)
    pin_offset_m: 0.0           # gudgeon-pin offset delta from the piston's axis [m]
```

Or, instead of the law, a recorded pressure over the cycle (``config.pressure_table``: CSV
with the header ``crank_angle_deg,pressure_bar`` or ``crank_angle_deg,pressure_pa``, the
cycle phase 0-720 deg, 360 the firing TDC; read relative to the YAML file's folder):

```yaml
loads:
  gas:
    bore_m: 0.068
    pressure_table: p_theta.csv # recorded p(theta), interpolated linearly and periodically
    crankcase_pa: 1.013e5
    firing_offset_deg: 0.0
    load_torque: balanced       # the table's indicated work / (4 pi)
    pin_offset_m: 0.0
```

With a table the law's fields (compression ratio, imep or heat release, gas exchange,
polytrope, Wiebe, valve events) are not used and giving one is a ``ConfigError``.

With a pin offset the piston's axis runs at -delta from the pin line (across link 3) and
stays on the cylinder axis x = 0, so the slots that guide the piston (``limiters`` of link
3, points on the pin line) run on x = delta (``center_m = -delta`` for direction [0, 1]) and
the initial state puts the pin there; ``build_gas_load`` checks the slots.

``build_gas_load`` turns the block into ``analytic.gas_load.GasLoad`` with the physical
chain's crank and rod lengths; a defect is a ``ConfigError`` naming the field.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, model_validator

from analytic import PhysicalChain
from analytic.gas_load import GasLoad

from ..errors import ConfigError, DataError
from ..spec_types import Finite, NoBool, NonNegFloat, PosFloat, Strict
from .pressure_table import read_pressure_table

Degrees = Annotated[float, Field(ge=-360.0, le=720.0, allow_inf_nan=False), NoBool]
#: an absolute gas pressure [Pa] (up to 100 bar)
Pressure = Annotated[float, Field(gt=0.0, le=1e7, allow_inf_nan=False), NoBool]


class GasLoadSpec(Strict):
    """The four-stroke cylinder-pressure law (``analytic.gas_load``), SI, angles in degrees."""

    bore_m: Annotated[float, Field(ge=1e-3, le=2.0, allow_inf_nan=False), NoBool]
    compression_ratio: Annotated[float, Field(gt=1.0, le=30.0, allow_inf_nan=False), NoBool] | None = None
    pressure_table: Annotated[str, Field(min_length=1), NoBool] | None = Field(
        None, description="a recorded p(theta) CSV instead of the law (config.pressure_table)")
    imep_pa: Annotated[float, Field(ge=-1e7, le=1e8, allow_inf_nan=False), NoBool] | None = Field(
        None, description="indicated mean effective pressure (net) [Pa]")
    heat_release_j: Annotated[float, Field(ge=0.0, le=1e9, allow_inf_nan=False), NoBool] | None = Field(
        None, description="heat release per cycle Q [J]")
    intake_pa: Pressure = 0.95e5
    exhaust_pa: Pressure = 1.05e5
    crankcase_pa: Annotated[float, Field(ge=0.0, le=1e7, allow_inf_nan=False), NoBool] = 1.013e5
    polytropic_exponent: Annotated[float, Field(gt=1.0, le=1.67, allow_inf_nan=False), NoBool] = 1.3
    wiebe_a: PosFloat = 5.0
    wiebe_m: NonNegFloat = 2.0
    combustion_start_deg: Annotated[float, Field(ge=-90.0, le=90.0, allow_inf_nan=False), NoBool] = -20.0
    combustion_duration_deg: Annotated[float, Field(gt=0.0, le=180.0, allow_inf_nan=False), NoBool] = 60.0
    exhaust_open_deg_bbdc: Annotated[float, Field(ge=0.0, lt=180.0, allow_inf_nan=False), NoBool] = 50.0
    blowdown_deg: Annotated[float, Field(gt=0.0, le=180.0, allow_inf_nan=False), NoBool] = 60.0
    overlap_deg: Annotated[float, Field(ge=0.0, lt=180.0, allow_inf_nan=False), NoBool] = 20.0
    firing_offset_deg: Degrees = 0.0
    load_torque: Literal["balanced"] | Finite = "balanced"
    pin_offset_m: Annotated[float, Field(ge=-0.01, le=0.01, allow_inf_nan=False), NoBool] = 0.0

    @model_validator(mode="after")
    def _one(self) -> GasLoadSpec:
        if self.pressure_table is not None:
            for name in LAW_FIELDS:
                if name in self.model_fields_set:
                    raise ValueError(f"{name}: not used with pressure_table (the table gives the pressure)")
            return self
        if self.compression_ratio is None:
            raise ValueError("compression_ratio: missing required field (or give a pressure_table)")
        if (self.imep_pa is None) == (self.heat_release_j is None):
            raise ValueError("imep_pa: give exactly one of 'imep_pa' or 'heat_release_j'")
        return self


#: the pressure law's fields (not used with a pressure table)
LAW_FIELDS = ("compression_ratio", "imep_pa", "heat_release_j", "intake_pa", "exhaust_pa", "polytropic_exponent",
              "wiebe_a", "wiebe_m", "combustion_start_deg", "combustion_duration_deg", "exhaust_open_deg_bbdc",
              "blowdown_deg", "overlap_deg")


class LoadsSpec(Strict):
    """Loads on the chain beyond the forcing; all off when absent."""

    gas: GasLoadSpec | None = None


def build_gas_load(spec: GasLoadSpec, physical: PhysicalChain | None, limiters: list[Any],
                   source: str | None, base: Path | None = None) -> GasLoad:
    """The gas law of ``spec`` on the crank (link 1) and rod (link 2) of ``physical``;
    ``limiters`` the config's limiter specs (the piston's slots are checked against the pin
    offset); ``base`` the folder a relative ``pressure_table`` is read from (default: the
    working directory)."""
    if physical is None or len(physical.length_m) < 2:
        raise ConfigError("loads.gas", "needs a physical chain (chain.links) with a crank and a rod", source)
    for k, lim in enumerate(limiters):
        if getattr(lim, "type", None) != "slot" or lim.link != 3:
            continue
        dx, dy = lim.direction
        if abs(dx) > 1e-12 * abs(dy):
            raise ConfigError(f"limiters[{k}].direction", "the gas load acts along a vertical cylinder axis: "
                              "the piston's slots need direction [0, 1]", source)
        axis_x = -lim.center_m * math.copysign(1.0, dy)  # the slot's axis: center_m along (-dy, dx)
        if abs(axis_x - spec.pin_offset_m) > 1e-12:
            raise ConfigError("loads.gas.pin_offset_m", f"{spec.pin_offset_m:g} m, but the axis of the piston's "
                              f"slot limiters[{k}] is at x = {axis_x:g} m: the slots must run on the pin line "
                              "x = pin_offset_m (center_m = -pin_offset_m for direction [0, 1])", source)
    r, L = float(physical.length_m[0]), float(physical.length_m[1])
    table = None
    if spec.pressure_table is not None:
        path = Path(spec.pressure_table)
        if not path.is_absolute():
            path = (base or Path.cwd()) / path
        try:
            table = read_pressure_table(path)
        except DataError as exc:
            raise ConfigError("loads.gas.pressure_table", str(exc), source) from None
    try:
        law = GasLoad(
            bore_m=spec.bore_m, compression_ratio=spec.compression_ratio, crank_m=r, rod_m=L,
            heat_release_j=spec.heat_release_j if spec.heat_release_j is not None else 0.0,
            intake_pa=spec.intake_pa, exhaust_pa=spec.exhaust_pa, crankcase_pa=spec.crankcase_pa,
            polytropic_exponent=spec.polytropic_exponent, wiebe_a=spec.wiebe_a, wiebe_m=spec.wiebe_m,
            combustion_start_rad=math.radians(spec.combustion_start_deg),
            combustion_duration_rad=math.radians(spec.combustion_duration_deg),
            exhaust_open_rad=math.radians(540.0 - spec.exhaust_open_deg_bbdc),
            blowdown_rad=math.radians(spec.blowdown_deg), overlap_rad=math.radians(spec.overlap_deg),
            firing_offset_rad=math.radians(spec.firing_offset_deg),
            load_torque_nm=0.0 if spec.load_torque == "balanced" else float(spec.load_torque),
            pin_offset_m=spec.pin_offset_m, table=table,
        )
    except ValueError as exc:
        raise ConfigError("loads.gas", str(exc).removeprefix("gas load: "), source) from None
    if spec.imep_pa is not None:
        try:
            law = law.for_imep(float(spec.imep_pa))
        except ValueError as exc:
            raise ConfigError("loads.gas.imep_pa", str(exc).removeprefix("gas load: "), source) from None
        if law.heat_release_j < 0.0:
            motored = replace(law, heat_release_j=0.0).imep_pa
            raise ConfigError("loads.gas.imep_pa", f"{spec.imep_pa:g} Pa is below the motored cycle's "
                              f"{motored:.4g} Pa (no heat release)", source)
    return law.balanced() if spec.load_torque == "balanced" else law
