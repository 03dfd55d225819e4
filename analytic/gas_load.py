"""The cylinder gas load of a four-stroke engine on the piston pin (crank-slider chain).

The chain is the piston - connecting rod - crankshaft of ``presets/piston.yaml``: link 1 the
crank (length r), link 2 the rod (length L), the piston pin O3 at the end of link 2, the
cylinder axis the vertical through joint 1 with the cylinder head below it (psi1 = 0 is top
dead centre). With e(psi) = (sin psi, -cos psi) the distance from the crank axis, along the
cylinder axis, of the point P of the piston's axis level with the pin is

    s(psi) = r cos psi_1 + L cos psi_2 + delta sin psi_3                               [m]

(delta the gudgeon pin's offset: the piston's axis runs a distance delta from the pin, on
the -n(psi_3) = -(cos psi_3, sin psi_3) side; delta = 0 by default; the slots that guide the
piston are then centred on x = delta, see ``config.loads``) and the cylinder volume, from the
pin's axial coordinate (not from psi_1 alone),

    V(psi) = V_c + A (s_TDC - s),   A = pi D^2 / 4,   V_c = V_d / (r_c - 1),   V_d = A (s_TDC - s_BDC),

s_TDC = sqrt((L + r)^2 - delta^2), s_BDC = sqrt((L - r)^2 - delta^2) (V_d = 2 r A for delta = 0).

Cycle phase: theta = (psi_1 + theta_0) mod 4 pi, theta = 0 the gas-exchange TDC, pi the
intake BDC (intake valve closes), 2 pi the firing TDC, 3 pi the expansion BDC; theta_0 the
firing offset (0: the chain starts at psi_1 = 0 at the gas-exchange TDC).

Pressure law (no extra state: a function of theta and V, smoothstep S(z) = z^2 (3 - 2 z)):

    p(theta, V)  = p_open(theta) + u(theta) (p_closed(theta, V) - p_open(theta))
    p_closed     = p_in (V_bdc / V)^n + x_b(theta) dp_c (V_c / V)^n,   dp_c = (n - 1) Q / V_c
    x_b(theta)   = 1 - exp(-a z^(m+1)),  z = (theta - theta_s) / dtheta_b > 0    (Wiebe)
    u(theta)     = 0 on the intake stroke, 1 from intake BDC, 1 - S((theta - theta_evo)/dtheta_bd)
                   over the blowdown after the exhaust valve opens, 0 after
    p_open       = p_ex, blended smoothly to p_in over the valve overlap about theta = 0 (4 pi)

i.e. polytropic compression from p_in at BDC, combustion as the Wiebe fraction of a heat
release Q [J], polytropic expansion, blowdown to p_ex, exhaust at p_ex and intake at p_in.
The combustion term is an algebraic stand-in for the single-zone first law
dp = -n p dV / V + (n - 1) dQ / V: the burned fraction x_b carries the pressure rise of Q at
V_c along the polytrope (as if each part of Q were released at V_c), exact for an
instantaneous burn at TDC (the Otto cycle with exponent n), an approximation of the
burn's finite duration otherwise. The gas force on the pin
acts along the cylinder axis towards the crank, F = (p - p_cc) A (p_cc the crankcase pressure),
and its generalised forces on the absolute angles are (y_P = -s, so Q = (p - p_cc) dV/dpsi)

    Q_i = F d y_P / d psi_i = F l_i sin psi_i   (i = 1, 2),   Q_3 = -F delta cos psi_3   [N m]

plus, on the crank, the engine's load torque -T_load [N m] (the brake load and the friction
the chain does not model; ``GasLoad.balanced`` sets it to the mean indicated torque W_i /
(4 pi), so the mean speed is steady).

Indicated work of the cycle: W_i = closed integral p dV over 0 <= theta < 4 pi with the ideal
crank-slider volume (``indicated_work``); it is affine in Q, so ``GasLoad.for_imep`` solves
Q for an indicated mean effective pressure imep = W_i / V_d exactly.

Recorded pressure (``table``, ``analytic.pressure_table``): instead of the law, p(theta)
interpolated periodically in a table of the cycle phase, the same generalised forces; the
indicated work is then the table's (no heat release or imep to set, no V_c needed).

Block of the kernels' parameter vector (after the effects' block, ``analytic.dynamics``):
``packed`` below, switched on by its first entry, then the n lengths, the scalars (the table's
size K last, 0 for the law) and, with a table, its 2 K entries; ``generalised_forces`` is the
kernels' term.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numba as nb
import numpy as np

from .chain import Array
from .pressure_table import PressureTable, table_pressure

FOUR_PI = 4.0 * math.pi

# offsets in the block (after the switch and the n link lengths)
(_A, _VC, _VBDC, _SMAX, _N, _PIN, _PEX, _PCC, _WA, _WM1, _THS, _DTH, _DPC, _TH0, _EVO, _BD, _OVL, _TLOAD,
 _OFF, _NTAB) = range(20)
N_SCALARS = 20
#: the scalars' names, in the block's order (for engines that name their parameters)
SCALAR_NAMES = ("area", "clearance_volume", "bdc_volume", "s_tdc", "polytropic_exponent", "intake", "exhaust",
                "crankcase", "wiebe_a", "wiebe_m1", "combustion_start", "combustion_duration", "combustion_dp",
                "firing_offset", "exhaust_open", "blowdown", "overlap", "load_torque", "pin_offset", "table_size")


def block_size(n: int, table_size: int = 0) -> int:
    """Length of the gas load's block of p for n links (switch, n lengths, the scalars, the
    table's 2 K entries)."""
    return 1 + n + N_SCALARS + 2 * table_size


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True, inline="always")
def _smooth(z):
    if z <= 0.0:
        return 0.0
    if z >= 1.0:
        return 1.0
    return z * z * (3.0 - 2.0 * z)


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True)
def cylinder_pressure(theta, V, p, o):
    """p [Pa] at cycle phase theta [rad] (reduced mod 4 pi here) and volume V [m^3]; p[o:] the
    block (``packed``) of n links, o pointing at its first scalar (after the lengths)."""
    th = theta % FOUR_PI
    pin = p[o + _PIN]
    pex = p[o + _PEX]
    # open cycle: exhaust pressure, blended into the intake pressure over the overlap at 0 / 4 pi
    half = 0.5 * p[o + _OVL]
    if th < math.pi:
        w = _smooth((th + half) / (2.0 * half)) if half > 0.0 else 1.0
    elif th < 2.0 * math.pi:
        w = 1.0
    else:
        d = th - FOUR_PI
        w = _smooth((d + half) / (2.0 * half)) if half > 0.0 else 0.0
    popen = pex + (pin - pex) * w
    if th < math.pi:
        return popen
    evo = p[o + _EVO]
    u = 1.0 - _smooth((th - evo) / p[o + _BD])
    if u == 0.0:
        return popen
    n_poly = p[o + _N]
    pc = pin * (p[o + _VBDC] / V) ** n_poly
    z = (th - p[o + _THS]) / p[o + _DTH]
    if z > 0.0:
        xb = 1.0 - np.exp(-p[o + _WA] * z ** p[o + _WM1])
        pc += xb * p[o + _DPC] * (p[o + _VC] / V) ** n_poly
    return popen + u * (pc - popen)


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True)
def generalised_forces(x, p, o, n, out, k):
    """Write the gas load's Q_i [N m] (module docstring) on the absolute angles into
    out[k:k+n]; p[o:] the block (``packed``), x = (psi, psi_dot)."""
    ol = o + 1
    os_ = ol + n
    s = 0.0
    for i in range(n):
        s += p[ol + i] * np.cos(x[i])
    off = p[os_ + _OFF]
    if n > 2:  # the piston's axis is the pin line shifted by -delta across link 3
        s += off * np.sin(x[2])
    A = p[os_ + _A]
    kt = int(p[os_ + _NTAB])
    if kt > 0:  # a recorded p(theta)
        pr = table_pressure(x[0] + p[os_ + _TH0], p, os_ + N_SCALARS, kt)
    else:
        V = p[os_ + _VC] + A * (p[os_ + _SMAX] - s)
        pr = cylinder_pressure(x[0] + p[os_ + _TH0], V, p, os_)
    F = (pr - p[os_ + _PCC]) * A
    for i in range(n):
        out[k + i] = F * p[ol + i] * np.sin(x[i])
    if n > 2:
        out[k + 2] -= F * off * np.cos(x[2])
    out[k] -= p[os_ + _TLOAD]


@dataclass(frozen=True)
class GasLoad:
    """The four-stroke cylinder-pressure law on the pin (module docstring), SI; angles in rad.

    Geometry: ``bore_m`` D, ``compression_ratio`` r_c, ``crank_m`` r and ``rod_m`` L (the
    chain's link lengths 1 and 2). Gas exchange: ``intake_pa`` p_in, ``exhaust_pa`` p_ex,
    ``crankcase_pa`` p_cc, ``overlap_rad`` (valve overlap about the gas-exchange TDC),
    ``exhaust_open_rad`` theta_evo (cycle phase of the exhaust valve opening) and
    ``blowdown_rad`` (its pressure drop's span). Closed cycle: ``polytropic_exponent`` n,
    Wiebe ``wiebe_a`` a, ``wiebe_m`` m, ``combustion_start_rad`` theta_s (relative to the
    firing TDC, negative before it), ``combustion_duration_rad``, ``heat_release_j`` Q.
    ``firing_offset_rad`` theta_0; ``load_torque_nm`` T_load on the crank; ``pin_offset_m``
    delta, the gudgeon pin's offset from the piston's axis (module docstring). ``table``: a
    recorded p(theta) in place of the law (the closed cycle's and gas exchange's fields are
    then unused; ``compression_ratio`` may be None, the volume is then undefined).
    """

    bore_m: float
    compression_ratio: float | None
    crank_m: float
    rod_m: float
    heat_release_j: float
    intake_pa: float = 0.95e5
    exhaust_pa: float = 1.05e5
    crankcase_pa: float = 1.013e5
    polytropic_exponent: float = 1.3
    wiebe_a: float = 5.0
    wiebe_m: float = 2.0
    combustion_start_rad: float = math.radians(-20.0)
    combustion_duration_rad: float = math.radians(60.0)
    exhaust_open_rad: float = math.radians(490.0)
    blowdown_rad: float = math.radians(60.0)
    overlap_rad: float = math.radians(20.0)
    firing_offset_rad: float = 0.0
    load_torque_nm: float = 0.0
    pin_offset_m: float = 0.0
    table: PressureTable | None = None

    def __post_init__(self) -> None:
        if self.compression_ratio is None and self.table is None:
            raise ValueError("gas load: compression_ratio is needed without a pressure table")
        for name in ("bore_m", "crank_m", "rod_m", "intake_pa", "exhaust_pa",
                     "polytropic_exponent", "wiebe_a", "combustion_duration_rad", "blowdown_rad"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"gas load: {name} must be positive, got {v!r}")
        if self.compression_ratio is not None and not (math.isfinite(self.compression_ratio)
                                                       and self.compression_ratio > 1.0):
            raise ValueError(f"gas load: compression_ratio must exceed 1, got {self.compression_ratio!r}")
        if self.rod_m <= self.crank_m + abs(self.pin_offset_m):
            raise ValueError("gas load: the rod must be longer than the crank (and the pin offset)")
        if not (0.0 <= self.overlap_rad < math.pi):
            raise ValueError("gas load: overlap_rad must lie in [0, pi)")
        if not (2.0 * math.pi < self.exhaust_open_rad
                and self.exhaust_open_rad + self.blowdown_rad <= FOUR_PI - 0.5 * self.overlap_rad):
            raise ValueError("gas load: the exhaust valve must open after the firing TDC (2 pi) and the "
                             "blowdown end before the valve overlap")

    # --- geometry [m^2, m^3]
    @property
    def area_m2(self) -> float:
        return math.pi * self.bore_m ** 2 / 4.0

    @property
    def _s_range(self) -> tuple[float, float]:
        """(s at TDC, s at BDC) [m] of the ideal (offset) crank-slider."""
        r, L, d = self.crank_m, self.rod_m, self.pin_offset_m
        return math.sqrt((L + r) ** 2 - d * d), math.sqrt((L - r) ** 2 - d * d)

    @property
    def displacement_m3(self) -> float:
        """V_d = A (s_TDC - s_BDC) [m^3] (2 r A without a pin offset)."""
        top, bottom = self._s_range
        return (top - bottom) * self.area_m2

    @property
    def clearance_volume_m3(self) -> float:
        """V_c = V_d / (r_c - 1) [m^3]."""
        if self.compression_ratio is None:
            raise ValueError("gas load: no compression ratio (a pressure table without one): no volume")
        return self.displacement_m3 / (self.compression_ratio - 1.0)

    def _s(self, psi1: Array) -> Array:
        r, L, d = self.crank_m, self.rod_m, self.pin_offset_m
        return r * np.cos(psi1) + np.sqrt(L * L - (d - r * np.sin(psi1)) ** 2)

    def volume(self, psi1: Array) -> Array:
        """V [m^3] of the ideal crank-slider (the pin on its line, the piston upright) at crank
        angle psi1 [rad]: s = r cos psi1 + sqrt(L^2 - (delta - r sin psi1)^2)."""
        return self.clearance_volume_m3 + self.area_m2 * (self._s_range[0] - self._s(psi1))

    def volume_rate(self, psi1: Array) -> Array:
        """dV / dpsi1 [m^3/rad] of the ideal crank-slider."""
        r, L, d = self.crank_m, self.rod_m, self.pin_offset_m
        u = d - np.sin(psi1) * r
        ds = -r * np.sin(psi1) + u * r * np.cos(psi1) / np.sqrt(L * L - u * u)
        return -self.area_m2 * ds

    # --- the kernels' block
    def packed(self, n: int) -> Array:
        """The block of p for an n-link chain (module docstring)."""
        if n < 2:
            raise ValueError("the gas load needs a crank and a connecting rod (n >= 2)")
        lengths = np.zeros(n)
        lengths[:2] = self.crank_m, self.rod_m
        vc = 1.0 if self.compression_ratio is None else self.clearance_volume_m3  # unused with a table
        sc = np.zeros(N_SCALARS)
        sc[_A], sc[_VC], sc[_VBDC] = self.area_m2, vc, vc + self.displacement_m3
        sc[_SMAX], sc[_N] = self._s_range[0], self.polytropic_exponent
        sc[_PIN], sc[_PEX], sc[_PCC] = self.intake_pa, self.exhaust_pa, self.crankcase_pa
        sc[_WA], sc[_WM1] = self.wiebe_a, self.wiebe_m + 1.0
        sc[_THS], sc[_DTH] = 2.0 * math.pi + self.combustion_start_rad, self.combustion_duration_rad
        sc[_DPC] = (self.polytropic_exponent - 1.0) * self.heat_release_j / vc
        sc[_TH0], sc[_EVO], sc[_BD] = self.firing_offset_rad, self.exhaust_open_rad, self.blowdown_rad
        sc[_OVL], sc[_TLOAD], sc[_OFF] = self.overlap_rad, self.load_torque_nm, self.pin_offset_m
        if self.table is None:
            return np.concatenate([[1.0], lengths, sc])
        sc[_NTAB] = self.table.size
        return np.concatenate([[1.0], lengths, sc, self.table.packed()])

    # --- the law on the ideal crank-slider
    def pressure(self, theta: Array, V: Array | None = None) -> Array:
        """p [Pa] at cycle phases theta [rad]; V [m^3] defaults to the ideal crank-slider's
        volume at psi1 = theta - theta_0 (with a table: p(theta), V unused)."""
        theta = np.atleast_1d(np.asarray(theta, float))
        if self.table is not None:
            return self.table(theta)
        V = self.volume(theta - self.firing_offset_rad) if V is None else np.broadcast_to(V, theta.shape)
        blk = self.packed(2)
        return np.array([cylinder_pressure(float(t), float(v), blk, 3) for t, v in zip(theta, V)])

    def breakpoints(self) -> Array:
        """Cycle phases [rad] where the law has a kink (for quadrature): a table's nodes."""
        if self.table is not None:
            return self.table.breakpoints()
        h = 0.5 * self.overlap_rad
        pts = [0.0, h, math.pi, 2 * math.pi, 2 * math.pi + self.combustion_start_rad,
               2 * math.pi + self.combustion_start_rad + self.combustion_duration_rad,
               self.exhaust_open_rad, self.exhaust_open_rad + self.blowdown_rad, FOUR_PI - h, FOUR_PI]
        return np.unique(np.clip(pts, 0.0, FOUR_PI))

    def indicated_work(self, pieces: int = 16, order: int = 24) -> float:
        """W_i [J]: the closed integral of p dV over one cycle (0 <= theta < 4 pi), ideal
        crank-slider, Gauss-Legendre of ``order`` on ``pieces`` sub-intervals between the
        law's kinks (converged to ~1e-12 relative); with a table on one piece between nodes
        (p linear there, dV/dpsi smooth)."""
        if self.table is not None:
            pieces = 1
        xg, wg = np.polynomial.legendre.leggauss(order)
        bp = self.breakpoints()
        total = 0.0
        for a, b in zip(bp[:-1], bp[1:]):
            if b <= a:
                continue
            edges = np.linspace(a, b, pieces + 1)
            for u, v in zip(edges[:-1], edges[1:]):
                th = 0.5 * (u + v) + 0.5 * (v - u) * xg
                psi1 = th - self.firing_offset_rad
                total += 0.5 * (v - u) * float(np.sum(wg * self.pressure(th) * self.volume_rate(psi1)))
        return total

    @property
    def imep_pa(self) -> float:
        """Indicated mean effective pressure W_i / V_d [Pa] (net: pumping loop included)."""
        return self.indicated_work() / self.displacement_m3

    def for_imep(self, imep_pa: float) -> GasLoad:
        """The same law with the heat release Q that gives ``imep_pa`` (W_i is affine in Q)."""
        if self.table is not None:
            raise ValueError("gas load: a recorded pressure table fixes the indicated work: no imep to set")
        w0 = replace(self, heat_release_j=0.0).indicated_work()
        w1 = replace(self, heat_release_j=1.0).indicated_work() - w0
        if not (math.isfinite(w1) and w1 > 0.0):
            raise ValueError("gas load: the indicated work does not grow with the heat release "
                             f"(dW/dQ = {w1:.3g}): no heat release gives imep {imep_pa:g} Pa")
        return replace(self, heat_release_j=(imep_pa * self.displacement_m3 - w0) / w1)

    def balanced(self) -> GasLoad:
        """The same law with the crank's load torque equal to the mean indicated torque W_i / (4 pi)."""
        return replace(self, load_torque_nm=self.indicated_work() / FOUR_PI)

    def peak_pressure(self, samples: int = 14401) -> tuple[float, float]:
        """(p_max [Pa], its cycle phase [rad]) on the ideal crank-slider."""
        th = np.linspace(0.0, FOUR_PI, samples)
        p = self.pressure(th)
        k = int(np.argmax(p))
        return float(p[k]), float(th[k])


def cycle_phase(psi1: Array, firing_offset_rad: float = 0.0) -> Array:
    """theta = (psi1 + theta_0) mod 4 pi [rad] (module docstring)."""
    return np.mod(np.asarray(psi1, float) + firing_offset_rad, FOUR_PI)
