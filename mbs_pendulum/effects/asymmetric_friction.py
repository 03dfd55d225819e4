"""Asymmetric dry friction: a joint whose dry torque differs with the direction of sliding.

    M_Rj += dT_j |(2/pi) arctan(eps_j w_j)|      [N m],  dT_j [N m] (either sign)

With eq. 3's T_j (2/pi) arctan(eps_j w_j), the dry torque is T_j + dT_j while w_j > 0 and
T_j - dT_j while w_j < 0 (a worn or preloaded bearing, a cable dragging one way); at rest it
is zero, so the term does not shift the equilibria.
"""

from __future__ import annotations

from ..spec_types import PerJoint, Strict
from .base import Coefficient, Effect
from .terms import TWO_OVER_PI


class AsymmetricFrictionSpec(Strict):
    """Direction-dependent dry torque: dT_j |(2/pi) arctan(eps_j w)|, dT_j [N m]."""

    torque_nm: PerJoint


class AsymmetricFriction(Effect):
    name = "asymmetric_friction"
    offer_order = 35
    key = "joint"
    equation = "M_Rj += dT_j |(2/pi) arctan(eps_j w_j)|"
    spec = AsymmetricFrictionSpec
    coefficients = (Coefficient("dT", "N m", "torque_nm", "asymmetric_friction_nm",
                                lower=lambda t: -t, upper=lambda t: t, scale=lambda t: 0.1 * t),)
    kernel_term = "joint"

    def torque(self, s, c, ops):
        return c.dT * ops.abs(TWO_OVER_PI * ops.atan(s.eps * s.w))
