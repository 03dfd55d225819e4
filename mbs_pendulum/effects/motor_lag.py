"""Motor lag: a first-order lag of the drive torque (an extra state tau_m [N m] of the kernels
for the square-wave drive on link 1; a filter of the record for measured joint torques).

    tau_m' = (M_e(t) - tau_m) / T_lag      T_lag [s]

With measured joint torques (``analytic.joint_torque``) every motor's recorded torque passes
the same lag, solved exactly from sample to sample (``TorqueDrive``): the record is known, so
the lag is a filter of the input, not a state of the chain.

The ODE is linear; on a segment [a, b] between switches M_e = tau_seg + q sin(omega t + phi)
and its solution is closed,

    tau_m(t) = tau_seg + A sin(omega t + phi - delta) + C exp(-(t - a) / T_lag),
    A = q / sqrt(1 + (omega T_lag)^2),  delta = atan(omega T_lag),
    C = tau_m(a) - tau_seg - A sin(omega a + phi - delta),

the form an engine without the extra state uses (``steady_sine``, ``transient``): the
kernels integrate tau_m as a state, the Exudyn chain evaluates it as a time function.

'Off' is 0.1 ms, not 0: a vanishing time constant is a stiff state, and the
finite-difference step must be a lag the integrator resolves.
"""

from __future__ import annotations

import math
from typing import Any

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
    drives = ("square", "torque")
    spec = MotorLagSpec
    coefficients = (Coefficient("T_lag", "s", "time_constant_s", "motor_lag_s", off=1e-4, lower=1e-4, upper=0.5,
                                scale=5e-3, fd_step=2e-4),)
    #: the drive torque tau_m is a state of the kernels (``analytic.dynamics``); the Exudyn
    #: chain carries it in closed form per segment (``steady_sine``, ``transient``)
    kernel_term = "drive_lag"

    def declared(self, cfg: Any) -> list[tuple[int, dict[str, float]]]:
        """With a recorded joint-torque drive the lag is the drive's filter (``cfg.torque_drive``)."""
        drive = getattr(cfg, "torque_drive", None)
        if drive is not None:
            if getattr(cfg.spec.effects, self.name, None) is None or not drive.lag_s > 0:
                return []
            return [(1, {"T_lag": float(drive.lag_s)})]
        return super().declared(cfg)

    @staticmethod
    def steady_sine(q: float, omega: float, phi: float, lag_s: float) -> tuple[float, float, float]:
        """Steady response (A [N m], omega [rad/s], phi - delta [rad]) of the lag to the drive's
        sine q sin(omega t + phi): A = q / sqrt(1 + (omega T_lag)^2), delta = atan(omega T_lag)."""
        wt = omega * lag_s
        return q / math.sqrt(1.0 + wt * wt), omega, phi - math.atan(wt)

    @staticmethod
    def transient(c: Any, a: Any, inv_lag: Any, t: Any, ops: Any) -> Any:
        """The decaying part of tau_m on a segment from t = a [s]: C exp(-(t - a) / T_lag) [N m],
        with ``inv_lag`` = 1 / T_lag [1/s] and the arithmetic of ``ops`` (floats, symbols)."""
        return c * ops.exp(-(t - a) * inv_lag)
