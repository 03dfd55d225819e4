"""Load-dependent dry friction: a bearing torque growing with the joint's reaction force.

    M_Rj += mu_j |F_j| (2/pi) arctan(eps_j w_j)      [N m],  mu_j [m]

F_j [N] the reaction force in joint j (closed form in ``analytic.dynamics``, ``s.load``
here), which needs the tail masses m_j^tail [kg] and lengths l_i [m] of a physical chain. On
a measured motion (equation error) F_j is evaluated with the measured psi_ddot exactly
(``Motion.bearing_force``; the simulation kernel takes one fixed-point step, O(mu^2) off).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..spec_types import PerJointNonNeg, Strict
from .base import BuildContext, Coefficient, Effect
from .terms import TWO_OVER_PI


class LoadFrictionSpec(Strict):
    """Dry torque growing with the bearing load: mu_j |F_j| (2/pi) arctan(eps_j w), mu_j [m]."""

    mu_m: PerJointNonNeg


class LoadDependentFriction(Effect):
    name = "load_dependent_friction"
    offer_order = 20
    key = "joint"
    equation = "M_Rj += mu_j |F_j| (2/pi) arctan(eps_j w_j)"
    spec = LoadFrictionSpec
    coefficients = (Coefficient("mu", "m", "mu_m", "load_friction_m", upper=0.01, scale=1e-3),)
    kernel_term = "bearing"
    #: the reaction force needs the tail masses m_j^tail [kg] and lengths l_i [m]
    context_fields = (("tail_mass_kg", 0.0), ("length_m", 0.0))

    def build(self, block: Any, ctx: BuildContext) -> None:
        from analytic import physical_from_lumped

        super().build(block, ctx)
        if ctx.physical is None:
            ctx.physical = physical_from_lumped(ctx.lumped)
        ctx.kernel["tail_mass_kg"] = np.cumsum(ctx.physical.mass_kg[::-1])[::-1]
        ctx.kernel["length_m"] = ctx.physical.length_m

    def torque(self, s, c, ops):
        return c.mu * s.load * TWO_OVER_PI * ops.atan(s.eps * s.w)
