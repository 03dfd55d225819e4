"""A recorded cylinder pressure p(theta) over the four-stroke cycle, interpolated periodically.

The alternative to the pressure law of ``analytic.gas_load``: K nodes (theta_k, p_k), the
cycle phase 0 <= theta_0 < ... < theta_{K-1} < 4 pi [rad] (0 the gas-exchange TDC, 2 pi the
firing TDC) and absolute pressures p_k > 0 [Pa]. Between nodes p is linear in theta, and
across the cycle's end between theta_{K-1} and theta_0 + 4 pi (periodic):

    p(theta) = p_k + (p_{k+1} - p_k) (th - theta_k) / (theta_{k+1} - theta_k),
    th = theta mod 4 pi,  theta_k <= th < theta_{k+1}  (theta_K = theta_0 + 4 pi, p_K = p_0)

The table's block in the kernels' parameter vector follows the gas load's scalars
(``gas_load.packed``): the K phases, then the K pressures; ``table_pressure`` reads it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

FOUR_PI = 4.0 * math.pi


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True)
def table_pressure(theta, p, o, k):
    """p [Pa] at cycle phase theta [rad] from the table block p[o:o+2k] (module docstring):
    the k phases (increasing, in [0, 4 pi)), then the k pressures."""
    th = theta % FOUR_PI
    if th < p[o] or th >= p[o + k - 1]:  # across the cycle's end
        t0, t1 = p[o + k - 1], p[o] + FOUR_PI
        if th < p[o]:
            th += FOUR_PI
        p0, p1 = p[o + 2 * k - 1], p[o + k]
    else:
        lo, hi = 0, k - 1  # p[o + lo] <= th < p[o + hi]
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if p[o + mid] <= th:
                lo = mid
            else:
                hi = mid
        t0, t1 = p[o + lo], p[o + hi]
        p0, p1 = p[o + k + lo], p[o + k + hi]
    return p0 + (p1 - p0) * (th - t0) / (t1 - t0)


@dataclass(frozen=True, eq=False)
class PressureTable:
    """Recorded cylinder pressures (module docstring): ``theta_rad`` the cycle phases [rad],
    increasing within [0, 4 pi), ``pressure_pa`` the absolute pressures [Pa] there."""

    theta_rad: np.ndarray
    pressure_pa: np.ndarray

    def __post_init__(self) -> None:
        th = np.array(self.theta_rad, float).ravel()
        pr = np.array(self.pressure_pa, float).ravel()
        if th.size != pr.size or th.size < 3:
            raise ValueError(f"pressure table: needs matching phases and pressures, at least 3 (got "
                             f"{th.size} and {pr.size})")
        if not (np.all(np.isfinite(th)) and np.all(np.isfinite(pr))):
            raise ValueError("pressure table: phases and pressures must be finite")
        if th[0] < 0.0 or th[-1] >= FOUR_PI or np.any(np.diff(th) <= 0.0):
            raise ValueError("pressure table: the phases must increase within [0, 4 pi)")
        if np.any(pr <= 0.0):
            raise ValueError("pressure table: the pressures must be positive (absolute)")
        th.flags.writeable = False
        pr.flags.writeable = False
        object.__setattr__(self, "theta_rad", th)
        object.__setattr__(self, "pressure_pa", pr)

    @property
    def size(self) -> int:
        return int(self.theta_rad.size)

    def packed(self) -> np.ndarray:
        """The table's block: the K phases, then the K pressures."""
        return np.concatenate([self.theta_rad, self.pressure_pa])

    def __call__(self, theta: np.ndarray) -> np.ndarray:
        """p [Pa] at cycle phases theta [rad] (periodic linear interpolation)."""
        th = np.mod(np.atleast_1d(np.asarray(theta, float)), FOUR_PI)
        nodes = np.concatenate([self.theta_rad, [self.theta_rad[0] + FOUR_PI]])
        values = np.concatenate([self.pressure_pa, [self.pressure_pa[0]]])
        th = np.where(th < nodes[0], th + FOUR_PI, th)
        return np.interp(th, nodes, values)

    def breakpoints(self) -> np.ndarray:
        """The nodes' phases and the cycle's ends [rad] (the interpolant's kinks, for quadrature)."""
        return np.unique(np.concatenate([[0.0], self.theta_rad, [FOUR_PI]]))
