"""Presliding friction: a Dahl element in each joint, with a state of its own.

    z_j' = w_j - |w_j| z_j / delta_j          z_j [rad], w_j the joint's rate [rad/s]
    M_Rj += (F_j / delta_j) z_j               F_j [N m], delta_j [rad]

Before a joint slides its friction is a spring: the bristles (the contact's asperities, a
gear's teeth, a seal) deflect by z and push back with stiffness F_j / delta_j; after about
delta_j of travel z saturates at delta_j sign(w) and the term is a Coulomb torque F_j
sign(w). So at a reversal the friction does not jump but passes through zero over a travel of
a few delta_j, and a joint oscillating by less than delta_j is held elastically rather than by
a regularised sign law: what eq. 3's arctan cannot show (hysteresis, presliding drift). The
Dahl model's memory is z; eq. 3 stays beside it (the fit shares the sliding friction between
T_j and F_j). A segment starts with z = 0 (relaxed); z relaxes within a travel of ~delta_j.

In the kernels it is the term kind ``joint_state``: z_1..z_n are states behind (psi, psi_dot,
[tau_m]) (``analytic.dynamics``); the variational equations do not cover it (forward
differences); Exudyn carries z as ODE1 coordinates (``engines.exudyn.presliding``).

The state relaxes at the rate |w| / delta: for a small delta and a fast joint it is stiff
for the explicit integrators (1 mrad at 5 rad/s: 5000 /s, steps of ~0.7 ms), so a term
added from 'off' starts at delta = 10 mrad (the fit may take it down to 1e-5 rad).
"""

from __future__ import annotations

from ..spec_types import PerJoint, PerJointNonNeg, Strict
from .base import Coefficient, Effect


class PreslidingSpec(Strict):
    """Dahl presliding friction per joint: the sliding level F_j [N m] and the deflection delta_j [rad]."""

    torque_nm: PerJointNonNeg
    deflection_rad: PerJoint = 1e-2


class PreslidingFriction(Effect):
    name = "presliding_friction"
    offer_order = 25
    key = "joint"
    equation = "z' = w - |w| z / delta,  M_Rj += (F_j / delta_j) z_j"
    spec = PreslidingSpec
    coefficients = (
        Coefficient("Fd", "N m", "torque_nm", "presliding_torque_nm", lower=0.0, upper=lambda t: 5.0 * t + 0.1,
                    scale=lambda t: 0.1 * t),
        Coefficient("dz", "rad", "deflection_rad", "presliding_deflection_rad", off=1e-2, lower=1e-5, upper=0.2,
                    scale=1e-2, amplitude=False),
    )
    kernel_term = "joint_state"

    def torque(self, s, c, ops):
        return c.Fd / c.dz * s.z

    def state_rate(self, s, c, ops):
        """z_j' [rad/s] (module docstring)."""
        return s.w - ops.abs(s.w) * s.z / c.dz
