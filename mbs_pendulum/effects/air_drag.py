"""Quadratic air drag on each link's absolute rotation (per link i).

    tau_i += -kd_i |psi_dot_i| psi_dot_i      [N m],  kd_i [N m s^2]
"""

from __future__ import annotations

import numpy as np

from ..spec_types import PerJointNonNeg, Strict
from .base import Coefficient, Effect, Motion


class AirDragSpec(Strict):
    """Quadratic drag on each link's absolute rotation: -kd_i |psi_dot_i| psi_dot_i."""

    kd_nms2: PerJointNonNeg


class AirDrag(Effect):
    name = "air_drag"
    key = "link"
    equation = "tau_i += -kd_i |psi_dot_i| psi_dot_i"
    spec = AirDragSpec
    coefficients = (Coefficient("kd", "N m s^2", "kd_nms2", "air_drag_nms2", upper=0.05, scale=1e-4),)

    def lhs_torques(self, eff, m: Motion):
        kd = eff.vector("air_drag_nms2")
        if not np.any(kd):
            return None, None
        return None, kd * np.abs(m.psi_dot) * m.psi_dot
