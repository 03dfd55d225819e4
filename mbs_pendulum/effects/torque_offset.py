"""Torque offset of a motor: a constant added to the torque the rig records.

    tau_j = tau_rec,j + o_j      o_j [N m]

The zero of a current sensor drifts; a cable or the gear's preload pulls one way. It acts on
the recorded input (``analytic.joint_torque.TorqueDrive``), offered at joints with a measured
torque.
"""

from __future__ import annotations

from typing import Any

from ..spec_types import PerJoint, Strict
from .base import BuildContext, Coefficient, Effect, per_index


class TorqueOffsetSpec(Strict):
    """Offset of each motor's recorded torque: tau_j = tau_rec,j + o_j [N m]."""

    offset_nm: PerJoint


class TorqueOffset(Effect):
    name = "torque_offset"
    offer_order = 56
    key = "joint"
    equation = "tau_j = tau_rec,j + o_j"
    spec = TorqueOffsetSpec
    drives = ("torque",)
    driven_joints_only = True
    coefficients = (Coefficient("tau_off", "N m", "offset_nm", None, lower=-1.0, upper=1.0, scale=1e-2, group="drive"),)

    def build(self, block: Any, ctx: BuildContext) -> None:
        ctx.drive["offset_nm"] = per_index(block.offset_nm, ctx.n, "effects.torque_offset.offset_nm", ctx.source)

    def declared(self, cfg: Any) -> list[tuple[int, dict[str, float]]]:
        drive = getattr(cfg, "torque_drive", None)
        if getattr(cfg.spec.effects, self.name, None) is None or drive is None or drive.offset_nm is None:
            return []
        return [(j, {f"tau_off{j}": float(drive.offset_nm[j - 1])}) for j in range(1, cfg.n_links + 1)
                if drive.offset_nm[j - 1] != 0.0]

    def kernel_fields(self, values: dict[str, float], indices: list[int], n: int) -> dict[str, Any]:
        return {}
