"""The cylinder gas load (``analytic.gas_load``) as an ``exudyn.symbolic`` expression.

The same law as the compiled ``gas_load.cylinder_pressure`` and ``generalised_forces``, term by
term, on the absolute angles psi (sums of the tree's coordinates), with the law's scalars as
named variables ``gas.<name>`` (``gas_load.SCALAR_NAMES``; changed in place by
``set_model``). With theta = x - 4 pi floor(x / 4 pi), x = psi_1 + theta_0, and the
smoothstep S(z) = 0 (z <= 0), 1 (z >= 1), z^2 (3 - 2 z) otherwise:

    s   = r cos psi_1 + L cos psi_2 + delta sin psi_3,   V = V_c + A (s_TDC - s)     [m, m^3]
    w   = S((theta + h) / 2h) (theta < pi),  1 (pi <= theta < 2 pi),  S((theta - 4 pi + h) / 2h)
          (theta >= 2 pi),  h = overlap / 2 (h = 0: 1, 1, 0)
    p_o = p_ex + (p_in - p_ex) w
    p_c = p_in (V_bdc / V)^n + [z > 0] (1 - exp(-a z^(m+1))) dp_c (V_c / V)^n,
          z = (theta - theta_s) / dtheta_b
    p   = p_o (theta < pi),  p_o + (1 - S((theta - theta_evo) / dtheta_bd)) (p_c - p_o) otherwise
    Q_1 = F r sin psi_1 - T_load,  Q_2 = F L sin psi_2,  Q_3 = -F delta cos psi_3,
    F   = (p - p_cc) A                                                              [N, N m]

A recorded pressure table (``analytic.pressure_table``) is not written here: its search over
the nodes stays in the Python user function (``symbolic_gas_torques`` refuses it).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from analytic.gas_load import SCALAR_NAMES

FOUR_PI = 4.0 * math.pi


def gas_values(block: np.ndarray, n: int) -> dict[str, float]:
    """The named values ``gas.<scalar>`` of the gas load's block (``GasLoad.packed(n)``)."""
    o = 1 + n
    return {f"gas.{name}": float(block[o + k]) for k, name in enumerate(SCALAR_NAMES)} | {
        "gas.crank": float(block[1]), "gas.rod": float(block[2])}


def is_table(block: np.ndarray, n: int) -> bool:
    """Whether the block carries a recorded pressure table (not the law)."""
    return bool(block[1 + n + SCALAR_NAMES.index("table_size")] > 0)


def symbolic_gas_torques(esym: Any, v: dict[str, Any], psi: list[Any], n: int) -> list[Any]:
    """Q_i [N m] on the absolute angles psi (symbolic expressions) of the gas law with the
    named variables ``v["gas.<name>"]`` (module docstring); entries beyond link 3 are None."""
    if n < 2:
        raise ValueError("the gas load needs a crank and a connecting rod (n >= 2)")
    g = {name: v[f"gas.{name}"] for name in (*SCALAR_NAMES, "crank", "rod")}
    R = esym.Real
    zero, one = R(0.0), R(1.0)

    def smooth(z: Any) -> Any:
        return esym.IfThenElse(z <= 0.0, zero, esym.IfThenElse(z >= 1.0, one, z * z * (3.0 - 2.0 * z)))

    x = psi[0] + g["firing_offset"]
    th = x - FOUR_PI * esym.floor(x / FOUR_PI)
    half = 0.5 * g["overlap"]
    open_intake = esym.IfThenElse(half > 0.0, smooth((th + half) / (2.0 * half)), one)
    open_exhaust = esym.IfThenElse(half > 0.0, smooth((th - FOUR_PI + half) / (2.0 * half)), zero)
    w = esym.IfThenElse(th < math.pi, open_intake, esym.IfThenElse(th < 2.0 * math.pi, one, open_exhaust))
    p_open = g["exhaust"] + (g["intake"] - g["exhaust"]) * w
    s = g["crank"] * esym.cos(psi[0]) + g["rod"] * esym.cos(psi[1])
    if n > 2:
        s = s + g["pin_offset"] * esym.sin(psi[2])
    A = g["area"]
    V = g["clearance_volume"] + A * (g["s_tdc"] - s)
    n_poly = g["polytropic_exponent"]
    p_closed = g["intake"] * esym.pow(g["bdc_volume"] / V, n_poly)
    z = (th - g["combustion_start"]) / g["combustion_duration"]
    burned = (1.0 - esym.exp(-g["wiebe_a"] * esym.pow(z, g["wiebe_m1"]))) * g["combustion_dp"]
    p_closed = p_closed + esym.IfThenElse(z > 0.0, burned * esym.pow(g["clearance_volume"] / V, n_poly), zero)
    u = 1.0 - smooth((th - g["exhaust_open"]) / g["blowdown"])
    p = esym.IfThenElse(th < math.pi, p_open, p_open + u * (p_closed - p_open))
    F = (p - g["crankcase"]) * A
    out: list[Any] = [None] * n
    out[0] = F * g["crank"] * esym.sin(psi[0]) - g["load_torque"]
    out[1] = F * g["rod"] * esym.sin(psi[1])
    if n > 2:
        out[2] = -(F * g["pin_offset"] * esym.cos(psi[2]))
    return out
