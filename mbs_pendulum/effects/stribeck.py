"""Stribeck friction: extra dry torque at low relative velocity (per joint j).

    M_Rj += Ts_j exp(-(w_j / vs_j)^2) (2/pi) arctan(eps_j w_j)      [N m]

Ts_j [N m] the extra torque at rest, vs_j [rad/s] the Stribeck velocity. Note: a hump with
vs_j of the order of 1/eps_j is nearly a reshaping of the regularised sign, and trades
against T_j and eps_j (see the README's paper-design table).
"""

from __future__ import annotations

from typing import Union

from ..spec_types import PerJointNonNeg, PosFloat, Strict
from .base import Coefficient, Effect
from .terms import TWO_OVER_PI


class StribeckSpec(Strict):
    """Extra dry torque at low relative velocity: Ts_j exp(-(w/vs_j)^2) (2/pi) arctan(eps_j w)."""

    torque_nm: PerJointNonNeg
    velocity_rad_s: Union[PosFloat, list[PosFloat]] = 0.1


class Stribeck(Effect):
    name = "stribeck"
    offer_order = 10
    key = "joint"
    equation = "M_Rj += Ts_j exp(-(w_j/vs_j)^2) (2/pi) arctan(eps_j w_j)"
    spec = StribeckSpec
    coefficients = (
        Coefficient("Ts", "N m", "torque_nm", "stribeck_torque_nm", upper=lambda t: 5 * t + 0.05, scale=lambda t: t),
        Coefficient("vs", "rad/s", "velocity_rad_s", "stribeck_velocity_rad_s", off=0.1, lower=0.005, upper=2.0,
                    scale=0.1, amplitude=False),
    )

    kernel_term = "joint"

    def torque(self, s, c, ops):
        v = s.w / c.vs
        return c.Ts * ops.exp(-(v * v)) * TWO_OVER_PI * ops.atan(s.eps * s.w)
