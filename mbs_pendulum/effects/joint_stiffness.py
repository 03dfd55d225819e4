"""Joint stiffness: a torsional spring in each joint (cables, potentiometer wires).

    M_Rj += k_j (phi_j - phi0_j)      [N m],  phi_j = psi_j - psi_{j-1} [rad]

k_j [N m/rad] (either sign), phi0_j [rad] the rest angle.
"""

from __future__ import annotations

import math

from ..spec_types import PerJoint, Strict
from .base import Coefficient, Effect


class StiffnessSpec(Strict):
    """Torsional spring in each joint (cables, potentiometer wires): k_j (phi_j - phi0_j)."""

    k_nm_per_rad: PerJoint
    rest_angle_rad: PerJoint = 0.0


class JointStiffness(Effect):
    name = "joint_stiffness"
    offer_order = 30
    key = "joint"
    equation = "M_Rj += k_j (phi_j - phi0_j)"
    spec = StiffnessSpec
    coefficients = (
        Coefficient("k", "N m/rad", "k_nm_per_rad", "joint_stiffness_nm_per_rad", lower=-1.0, upper=1.0, scale=1e-2),
        Coefficient("phi0_", "rad", "rest_angle_rad", "joint_rest_angle_rad", lower=-math.pi, upper=math.pi,
                    scale=0.05, amplitude=False),
    )

    kernel_term = "joint"

    def torque(self, s, c, ops):
        return c.k * (s.phi - c.phi0)
