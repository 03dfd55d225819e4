"""Angle-sensor offsets: the rig reads psi_k + delta_k [rad] (a measurement model, no force)."""

from __future__ import annotations

from typing import Any

from ..spec_types import PerJoint, Strict
from .base import BuildContext, Coefficient, Effect, per_index


class SensorOffsetSpec(Strict):
    """Angle-sensor offsets: the rig reads psi_k + delta_k [rad] (a measurement model)."""

    offset_rad: PerJoint


class SensorOffset(Effect):
    name = "sensor_offset"
    offer_order = 50
    key = "channel"
    equation = "y_k = psi_k + delta_k"
    spec = SensorOffsetSpec
    coefficients = (Coefficient("delta", "rad", "offset_rad", None, lower=-0.5, upper=0.5, scale=1e-3,
                                group="sensor"),)

    def build(self, block: Any, ctx: BuildContext) -> None:
        ctx.sensor_offset = per_index(block.offset_rad, ctx.n, "effects.sensor_offset.offset_rad", ctx.source)

    def declared(self, cfg: Any) -> list[tuple[int, dict[str, float]]]:
        off = cfg.sensor_offset_rad
        if off is None:
            return []
        return [(k, {f"delta{k}": float(off[k - 1])}) for k in range(1, cfg.n_links + 1) if off[k - 1] != 0]
