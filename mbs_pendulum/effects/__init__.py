"""The library of switchable model terms: one module per effect.

Each effect (``base.Effect``) declares its YAML block, its coefficients with their
identification parameters (names, units, bounds, start) and where they go in the kernels;
the config schema and build, the identification structure, the start from a config and the
identified model's YAML iterate over ``REGISTRY``. (The compiled generalized torque in
``analytic.dynamics``, the Exudyn term in ``engines.exudyn.forces`` and the equation-error
regressor in ``residuals.equation_error`` are still written per effect there.)

==========================  =======  ================================================
effect                      where    term [SI]
==========================  =======  ================================================
stribeck                    joint    M_Rj += Ts_j exp(-(w_j/vs_j)^2) (2/pi) arctan(eps_j w_j)
load_dependent_friction     joint    M_Rj += mu_j |F_j| (2/pi) arctan(eps_j w_j)
joint_stiffness             joint    M_Rj += k_j (phi_j - phi0_j)
air_drag                    link     tau_i += -kd_i |psi_dot_i| psi_dot_i
sensor_offset               channel  y_k = psi_k + delta_k
motor_lag                   drive    tau_m' = (M_e(t) - tau_m) / T_lag
forcing_asymmetry           drive    M_e = q u + dq |u|
==========================  =======  ================================================
"""

from __future__ import annotations

from .air_drag import AirDrag
from .base import BuildContext, Coefficient, Effect
from .forcing_asymmetry import ForcingAsymmetry
from .joint_stiffness import JointStiffness
from .load_dependent_friction import LoadDependentFriction
from .motor_lag import MotorLag
from .sensor_offset import SensorOffset
from .stribeck import Stribeck

#: name -> effect, in the order candidates are offered (joint, link, then channel terms)
REGISTRY: dict[str, Effect] = {e.name: e for e in (Stribeck(), LoadDependentFriction(), JointStiffness(), AirDrag(),
                                                   SensorOffset(), MotorLag(), ForcingAsymmetry())}

__all__ = ["REGISTRY", "BuildContext", "Coefficient", "Effect"]
