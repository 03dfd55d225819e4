"""Quasi-static wall forces on the piston of the ideal crank-slider (no clearance), with a pin offset.

An estimate independent of the chain's equations of motion, for checking the piston-slap runs
(``piston_slap``): the crank turns at a constant speed omega, the piston pin O3 runs on the
line x = delta (the pin line; the piston's axis and the gas force on the cylinder axis x = 0)
and the piston stays upright (psi_3 = 0), guided by the wall forces N_c at its crown and N_s
at its skirt (horizontal, positive towards +x, i.e. from the -x wall). Kinematics, with
e(psi) = (sin psi, -cos psi) and psi_1 = omega t:

    sin psi_2 = (delta - r sin psi_1) / L,    psi_2' = -r omega cos psi_1 / (L cos psi_2),
    psi_2''   = (r omega^2 sin psi_1 / L + psi_2'^2 sin psi_2) / cos psi_2,
    a_O2 = -r omega^2 e(psi_1),   a = a_O2 + l (psi_2'' e'(psi_2) - psi_2'^2 e(psi_2))  (l = s_2, L)

Forces: the gas F = (p - p_cc) A along +y (towards the crank) on the piston's axis, gravity
-g y, R the rod's force on the piston at O3. Piston (mass m_3, translating):

    R_y = m_3 (a_O3,y + g) - F,      N = N_c + N_s = -R_x,
    z_c N_c + z_s N_s = delta F      (moments about O3; z the points' distances from O3 along
                                      the piston, towards the head: crown z_c > 0, skirt z_s < 0)

Rod (mass m_2, centre of mass s_2 from the big end O2, J_2 about it), moments about O2:

    -L (R_x cos psi_2 + R_y sin psi_2) - m_2 g s_2 sin psi_2 = J_2 psi_2'' + m_2 s_2 e(psi_2) x a_G2

so N_c = (delta F - z_s N) / (z_c - z_s) and N_s = (z_c N - delta F) / (z_c - z_s) [N]. A
point changes walls when its force changes sign; the total N changes sign where the rod's
line passes the pin's vertical (psi_1 = 2 pi + asin(delta / r) at the firing TDC, plus the
rod's inertia), while the gas moment delta F shares it unequally between crown and skirt.
The pressure is the gas law's on the ideal crank-slider (``GasLoad.pressure``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from analytic import PhysicalChain
from analytic.gas_load import GasLoad


@dataclass(frozen=True)
class SideForces:
    """The quasi-static wall forces [N] at crank angles psi_1 [rad] (module docstring)."""

    psi1: np.ndarray
    crown_n: np.ndarray
    skirt_n: np.ndarray
    gas_n: np.ndarray

    @property
    def total_n(self) -> np.ndarray:
        return self.crown_n + self.skirt_n


def side_forces(physical: PhysicalChain, law: GasLoad | None, omega_rad_s: float, psi1: np.ndarray,
                crown_m: float, skirt_m: float, delta_m: float = 0.0) -> SideForces:
    """N_c, N_s, F [N] of the ideal crank-slider at crank angles ``psi1`` [rad] (module
    docstring): links 1-3 of ``physical`` the crank, rod and piston, the gas ``law`` (None: no
    gas force) at cycle phase psi_1 + theta_0, crank speed ``omega_rad_s`` [rad/s], the
    crown's and skirt's distances ``crown_m`` > 0 > ``skirt_m`` from the pin, pin offset
    ``delta_m`` [m]."""
    if not crown_m > skirt_m:
        raise ValueError("the crown must lie beyond the skirt (towards the head)")
    p1 = np.atleast_1d(np.asarray(psi1, float))
    r, L = float(physical.length_m[0]), float(physical.length_m[1])
    m2, m3 = float(physical.mass_kg[1]), float(physical.mass_kg[2])
    s2, J2 = float(physical.com_m[1]), float(physical.inertia_com_kgm2[1])
    g, w, d = float(physical.gravity_mps2), float(omega_rad_s), float(delta_m)
    sin2 = (d - r * np.sin(p1)) / L
    cos2 = np.sqrt(1.0 - sin2 ** 2)
    w2 = -r * w * np.cos(p1) / (L * cos2)
    al2 = (r * w * w * np.sin(p1) / L + w2 * w2 * sin2) / cos2
    a_o2 = -r * w * w * np.stack([np.sin(p1), -np.cos(p1)])
    e2, de2 = np.stack([sin2, -cos2]), np.stack([cos2, sin2])
    a_g2 = a_o2 + s2 * (al2 * de2 - w2 * w2 * e2)
    a_o3 = a_o2 + L * (al2 * de2 - w2 * w2 * e2)
    if law is None:
        F = np.zeros_like(p1)
    else:
        # the law's volume is the upright piston's: s = r cos psi_1 + L cos psi_2
        F = (law.pressure(p1 + law.firing_offset_rad) - law.crankcase_pa) * law.area_m2
    Ry = m3 * (a_o3[1] + g) - F
    e_x_a = e2[0] * a_g2[1] - e2[1] * a_g2[0]
    Rx = -(J2 * al2 + m2 * s2 * e_x_a + m2 * g * s2 * sin2) / (L * cos2) - Ry * sin2 / cos2
    N = -Rx
    span = crown_m - skirt_m
    return SideForces(p1, (d * F - skirt_m * N) / span, (crown_m * N - d * F) / span, F)


def sign_changes(f: Callable[[np.ndarray], np.ndarray], lo: float, hi: float, step: float = 1e-3,
                 iterations: int = 60) -> list[float]:
    """Arguments in [lo, hi) [rad] where f changes sign: sampled every ``step``, each bracket
    bisected ``iterations`` times."""
    x = np.arange(lo, hi, step)
    v = np.sign(f(x))
    out = []
    for k in np.nonzero(v[:-1] * v[1:] < 0)[0]:
        a, b, fa = x[k], x[k + 1], v[k]
        for _ in range(iterations):
            m = 0.5 * (a + b)
            if np.sign(f(np.array([m])))[0] == fa:
                a = m
            else:
                b = m
        out.append(0.5 * (a + b))
    return out
