"""Joint resistance laws (eq. 3): dry friction smoothed by arctan plus viscous damping.

Relative joint velocities w = D psi_dot, with w_1 = psi_dot_1 and w_j = psi_dot_j - psi_dot_{j-1}
[rad/s]. Joint j resists with

    M_Rj(w_j) = T_j (2/pi) arctan(eps_j w_j) + c_j w_j        [N m]

(T_j [N m], eps_j [s], c_j [N m s]). In the paper's convention joint 1 has 2c
(four bearings) and joints 2, 3 have c. The torques act on the absolute angles as
tau_R = D^T M_R, i.e. tau_R,i = M_Ri - M_R(i+1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .chain import Array, _vec

TWO_OVER_PI = 2.0 / np.pi


@dataclass(frozen=True)
class JointResistance:
    """Per-joint parameters of eq. 3 (SI): dry_torque_nm T_j, eps_s, viscous_nms c_j."""

    dry_torque_nm: Array
    eps_s: Array
    viscous_nms: Array

    def __post_init__(self) -> None:
        for name in ("dry_torque_nm", "eps_s", "viscous_nms"):
            object.__setattr__(self, name, _vec(getattr(self, name)))
        n = self.dry_torque_nm.size
        for name in ("eps_s", "viscous_nms"):
            if getattr(self, name).size != n:
                raise ValueError(f"{name} has {getattr(self, name).size} entries, expected {n}")

    @classmethod
    def paper(cls, T: ArrayLike, eps_s: float, c_nms: float) -> "JointResistance":
        """The paper's convention: common eps and c, joint 1 damped by 2c."""
        T = _vec(T)
        c = np.full(T.size, float(c_nms))
        c[0] *= 2.0
        return cls(T, np.full(T.size, float(eps_s)), c)

    @classmethod
    def none(cls, n: int) -> "JointResistance":
        z = np.zeros(n)
        return cls(z, np.ones(n), z)

    @property
    def n_joints(self) -> int:
        return int(self.dry_torque_nm.size)


def relative_velocity(omega: Array) -> Array:
    """w = D psi_dot [rad/s]."""
    return np.diff(omega, prepend=0.0)


def joint_torque(res: JointResistance, w: Array) -> Array:
    """M_R(w) [N m] per joint."""
    return res.dry_torque_nm * TWO_OVER_PI * np.arctan(res.eps_s * w) + res.viscous_nms * w


def joint_torque_slope(res: JointResistance, w: Array) -> Array:
    """dM_R/dw [N m s]."""
    ew = res.eps_s * w
    return res.dry_torque_nm * TWO_OVER_PI * res.eps_s / (1.0 + ew * ew) + res.viscous_nms


def absolute_torque(joint_torques: Array) -> Array:
    """tau_abs = D^T tau_rel: tau_abs,i = tau_rel,i - tau_rel,i+1 [N m]."""
    return joint_torques - np.append(joint_torques[1:], 0.0)


def resistance_torque(res: JointResistance, omega: Array) -> Array:
    """tau_R(psi_dot) = D^T M_R(D psi_dot) on the absolute angles [N m]."""
    return absolute_torque(joint_torque(res, relative_velocity(omega)))


def dissipated_power(res: JointResistance, omega: Array) -> float:
    """P = sum_j M_Rj(w_j) w_j >= 0 [W]: the rate at which the joints take energy out."""
    w = relative_velocity(omega)
    return float(np.sum(joint_torque(res, w) * w))
