"""Quadratic air drag on each link's absolute rotation (per link i).

    tau_i += -kd_i |psi_dot_i| psi_dot_i      [N m],  kd_i [N m s^2]
"""

from __future__ import annotations

from ..spec_types import PerJointNonNeg, Strict
from .base import Coefficient, Effect


class AirDragSpec(Strict):
    """Quadratic drag on each link's absolute rotation: -kd_i |psi_dot_i| psi_dot_i."""

    kd_nms2: PerJointNonNeg


class AirDrag(Effect):
    name = "air_drag"
    offer_order = 40
    key = "link"
    equation = "tau_i += -kd_i |psi_dot_i| psi_dot_i"
    spec = AirDragSpec
    coefficients = (Coefficient("kd", "N m s^2", "kd_nms2", "air_drag_nms2", upper=0.05, scale=1e-4),)

    kernel_term = "link"

    def torque(self, s, c, ops):
        return -c.kd * ops.abs(s.psi_dot) * s.psi_dot
