"""Load-dependent dry friction: a bearing torque growing with the joint's reaction force.

    M_Rj += mu_j |F_j| (2/pi) arctan(eps_j w_j)      [N m],  mu_j [m]

F_j [N] the reaction force in joint j (closed form in ``analytic.dynamics``), which needs
the tail masses m_j^tail [kg] and lengths l_i [m] of a physical chain. On a measured motion
(equation error) F_j is evaluated with the measured psi_ddot exactly (the simulation kernel
takes one fixed-point step, O(mu^2) off).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..spec_types import PerJointNonNeg, Strict
from .base import BuildContext, Coefficient, Effect, Motion


class LoadFrictionSpec(Strict):
    """Dry torque growing with the bearing load: mu_j |F_j| (2/pi) arctan(eps_j w), mu_j [m]."""

    mu_m: PerJointNonNeg


class LoadDependentFriction(Effect):
    name = "load_dependent_friction"
    key = "joint"
    equation = "M_Rj += mu_j |F_j| (2/pi) arctan(eps_j w_j)"
    spec = LoadFrictionSpec
    coefficients = (Coefficient("mu", "m", "mu_m", "load_friction_m", upper=0.01, scale=1e-3),)

    def build(self, block: Any, ctx: BuildContext) -> None:
        from analytic import physical_from_lumped

        super().build(block, ctx)
        if ctx.physical is None:
            ctx.physical = physical_from_lumped(ctx.lumped)
        ctx.kernel["tail_mass_kg"] = np.cumsum(ctx.physical.mass_kg[::-1])[::-1]
        ctx.kernel["length_m"] = ctx.physical.length_m

    def lhs_torques(self, eff, m: Motion):
        mu = eff.vector("load_friction_m")
        if not np.any(mu):
            return None, None
        if eff.tail_mass_kg is None or eff.length_m is None:
            raise ValueError("load-dependent friction needs tail_mass_kg and length_m (a physical chain)")
        n, g = m.n, float(eff.gravity_mps2)
        tail = eff.vector("tail_mass_kg")
        ell = np.nan_to_num(eff.vector("length_m"))
        ex = m.psi_ddot * m.c - m.v2 * m.s  # e''_i, world x and y (y up)
        ey = m.psi_ddot * m.s + m.v2 * m.c
        # F_j = sum_i coef_ji e''_i + tail_j (0, g), coef_ji = a_i (i >= j) else tail_j l_i
        coef = np.where(np.arange(n)[None, :] >= np.arange(n)[:, None], (m.Mg / g)[None, :],
                        tail[:, None] * ell[None, :])
        fx = ex @ coef.T
        fy = ey @ coef.T + tail * g
        return mu * np.hypot(fx, fy) * m.dry_shape, None
