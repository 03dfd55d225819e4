"""Motor lag: a first-order lag of the drive torque on link 1 (an extra state tau_m [N m]).

    tau_m' = (M_e(t) - tau_m) / T_lag      T_lag [s]

'Off' is 0.1 ms, not 0: a vanishing time constant is a stiff state, and the
finite-difference step must be a lag the integrator resolves.
"""

from __future__ import annotations

from ..spec_types import NonNegFloat, Strict
from .base import Coefficient, Effect


class MotorLagSpec(Strict):
    """First-order lag of the drive torque: tau_m' = (M_e - tau_m) / T_lag."""

    time_constant_s: NonNegFloat


class MotorLag(Effect):
    name = "motor_lag"
    offer_order = 60
    key = "channel"
    global_term = True
    equation = "tau_m' = (M_e(t) - tau_m) / T_lag"
    spec = MotorLagSpec
    coefficients = (Coefficient("T_lag", "s", "time_constant_s", "motor_lag_s", off=1e-4, lower=1e-4, upper=0.5,
                                scale=5e-3, fd_step=2e-4),)
    #: the drive torque tau_m is a state of the kernels (``analytic.dynamics``); the Exudyn
    #: chain carries it in closed form per segment (``engines.exudyn.forces``)
    kernel_term = "drive_lag"
