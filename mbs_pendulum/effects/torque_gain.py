"""Torque gain of a motor: the torque on the link is g_j times the torque the rig records.

    tau_j = g_j tau_rec,j      g_j [-] (1: the record is the torque on the link)

A current-based torque reading carries the motor constant's error, a gear its efficiency.
With every inertial parameter free the data fix only the ratios of the gains (a common factor
scales every torque of the model): the term is offered at a joint with a measured torque, on
data where another torque fixes the scale. It acts on the recorded input
(``analytic.joint_torque.TorqueDrive``); ``tau_gain_j`` - 1 is identified as ``dgain_j``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..spec_types import PerJoint, Strict
from .base import BuildContext, Coefficient, Effect, per_index


class TorqueGainSpec(Strict):
    """Gain of each motor's recorded torque: tau_j = g_j tau_rec,j (1: none)."""

    gain: PerJoint


class TorqueGain(Effect):
    name = "torque_gain"
    offer_order = 55
    key = "joint"
    equation = "tau_j = (1 + dgain_j) tau_rec,j"
    spec = TorqueGainSpec
    drives = ("torque",)
    driven_joints_only = True
    coefficients = (Coefficient("dgain", "-", "gain", None, lower=-0.5, upper=0.5, scale=1e-2, group="drive"),)

    def build(self, block: Any, ctx: BuildContext) -> None:
        ctx.drive["gain"] = per_index(block.gain, ctx.n, "effects.torque_gain.gain", ctx.source)

    def declared(self, cfg: Any) -> list[tuple[int, dict[str, float]]]:
        drive = getattr(cfg, "torque_drive", None)
        if getattr(cfg.spec.effects, self.name, None) is None or drive is None or drive.gain is None:
            return []
        return [(j, {f"dgain{j}": float(drive.gain[j - 1]) - 1.0}) for j in range(1, cfg.n_links + 1)
                if drive.gain[j - 1] != 1.0]

    def kernel_fields(self, values: dict[str, float], indices: list[int], n: int) -> dict[str, Any]:
        return {}

    def gains(self, values: dict[str, float], indices: list[int], n: int) -> np.ndarray:
        """g (n,) at identified ``values`` (1 outside ``indices``)."""
        return 1.0 + np.asarray(self.coefficient_values(self.coefficients[0], values, indices, n), float)

    def yaml_block(self, values: dict[str, float], indices: list[int], n: int) -> dict[str, Any]:
        return {"gain": [float(g) for g in self.gains(values, indices, n)]}
