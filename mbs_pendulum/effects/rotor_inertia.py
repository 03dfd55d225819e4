"""Rotor inertia of a geared motor: a constant coupling in the mass matrix.

The rotor of the motor at joint j is mounted on link j-1 (on the frame for j = 1) and turns
at psi_dot_{j-1} + r_j w_j, w_j = psi_dot_j - psi_dot_{j-1} the joint's rate and r_j the
signed gear ratio (its sign is the rotor's sense against the joint's). Its kinetic energy
(1/2) J_j (psi_dot_{j-1} + r_j w_j)^2 adds the constant

    M_jj += J_j r_j^2,   M_{j-1,j-1} += J_j (1 - r_j)^2,   M_{j-1,j} = M_{j,j-1} += J_j r_j (1 - r_j)

to the mass matrix on the absolute angles [kg m^2] (DFKI's double pendulum, gr = 6 and their
M12 = ... - gr Ir: r_1 = 6, r_2 = -6, so the constant is Ir [[2 gr^2 + 2 gr + 1, -(gr^2 + gr)],
[-(gr^2 + gr), gr^2]]). The diagonal constants are indistinguishable from the links' own B_i
(they join them); what the data can see is the coupling R_j = J_j r_j (1 - r_j) between
links j-1 and j, negative for any gear ratio above 1. The term identified is R_j (j >= 2)
[kg m^2]; a YAML block may give it as ``coupling_kgm2`` or physically as ``inertia_kgm2``
with ``gear_ratio`` (the diagonal parts then join B). In the kernels it is the coupling
block of the base section (``analytic.layout``); in Exudyn a constant ``ObjectGenericODE2``
mass matrix T^T R T on the tree's relative coordinates.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from pydantic import model_validator

from ..errors import ConfigError
from ..spec_types import PerJoint, Strict
from .base import BuildContext, Coefficient, Effect, per_index


class RotorInertiaSpec(Strict):
    """Rotor inertia of geared motors: ``coupling_kgm2`` R_j, or ``inertia_kgm2`` J_j with ``gear_ratio`` r_j."""

    coupling_kgm2: PerJoint | None = None
    inertia_kgm2: PerJoint | None = None
    gear_ratio: PerJoint | None = None

    @model_validator(mode="after")
    def _one(self) -> "RotorInertiaSpec":
        physical = self.inertia_kgm2 is not None or self.gear_ratio is not None
        if (self.coupling_kgm2 is not None) == physical or (physical and None in (self.inertia_kgm2, self.gear_ratio)):
            raise ValueError("give either 'coupling_kgm2' or both 'inertia_kgm2' and 'gear_ratio'")
        return self


def rotor_constants(inertia_kgm2: np.ndarray, gear_ratio: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(diagonal constants dB_i (n,), couplings R_j (n,), R_1 = 0) [kg m^2] of rotors J_j with
    signed gear ratios r_j (module docstring)."""
    J, r = np.asarray(inertia_kgm2, float), np.asarray(gear_ratio, float)
    n = J.size
    dB, R = J * r * r, np.zeros(n)
    dB[:-1] += (J * (1.0 - r) ** 2)[1:]
    R[1:] = (J * r * (1.0 - r))[1:]
    return dB, R


class RotorInertia(Effect):
    name = "rotor_inertia"
    offer_order = 5
    key = "joint"
    equation = "M_{j-1,j} += R_j = J_j r_j (1 - r_j)"
    spec = RotorInertiaSpec
    drives = ("torque",)
    #: bounds generous for a bench rig; a set whose mass matrix would not stay positive definite
    #: is rejected by the fit (``ident.problem.couplings_keep_mass_positive``)
    coefficients = (Coefficient("Rc", "kg m^2", "coupling_kgm2", None, lower=-0.1, upper=0.1, scale=1e-3,
                                group="inertia"),)

    def indices(self, n: int) -> list[int]:
        """Joints 2..n: the rotor of joint 1 turns on the frame and adds to B_1 only."""
        return list(range(2, n + 1))

    def build(self, block: Any, ctx: BuildContext) -> None:
        where = "effects.rotor_inertia"
        if block.coupling_kgm2 is not None:
            R = per_index(block.coupling_kgm2, ctx.n, f"{where}.coupling_kgm2", ctx.source)
            if R[0] != 0.0:
                raise ConfigError(f"{where}.coupling_kgm2", "joint 1 has no coupling (its rotor turns on the frame): "
                                  "give 0 there", ctx.source)
        else:
            J = per_index(block.inertia_kgm2, ctx.n, f"{where}.inertia_kgm2", ctx.source)
            if np.any(J < 0):
                raise ConfigError(f"{where}.inertia_kgm2", "a rotor inertia must be >= 0", ctx.source)
            dB, R = rotor_constants(J, per_index(block.gear_ratio, ctx.n, f"{where}.gear_ratio", ctx.source))
            ctx.inertia_diag = dB if ctx.inertia_diag is None else ctx.inertia_diag + dB
        ctx.coupling = R if ctx.coupling is None else ctx.coupling + R

    def declared(self, cfg: Any) -> list[tuple[int, dict[str, float]]]:
        R = cfg.model.coupling_kgm2
        if getattr(cfg.spec.effects, self.name, None) is None or R is None:
            return []
        return [(j, {f"Rc{j}": float(R[j - 1])}) for j in self.indices(cfg.n_links) if R[j - 1] != 0.0]

    def kernel_fields(self, values: dict[str, float], indices: list[int], n: int) -> dict[str, Any]:
        return {}

    def couplings(self, values: dict[str, float], indices: list[int], n: int) -> np.ndarray:
        """R (n,) [kg m^2] at identified ``values`` (0 outside ``indices``)."""
        return np.asarray(self.coefficient_values(self.coefficients[0], values, indices, n), float)
