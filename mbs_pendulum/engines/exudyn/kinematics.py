"""The Exudyn kinematic tree of a pendulum chain: coordinates, tree data, dense output.

Model
-----
Link i (SI: mass m_i [kg], pivot->COM distance s_i [m], inertia about the COM J_i [kg m^2],
joint->joint length l_i [m], from an ``analytic.PhysicalChain``) hangs from a
``RevoluteZ`` joint of one ``ObjectKinematicTree``. The tree's coordinates are the RELATIVE
joint angles q [rad]; the toolkit's absolute angles psi [rad] (from the downward vertical)
are

    psi = T q,  T lower-triangular ones:  q_1 = psi_1,  q_i = psi_i - psi_{i-1}.

Joint i sits at (0, -l_{i-1}, 0) of link i-1, the COM of link i at (0, -s_i, 0) of its own
frame, gravity is (0, -g, 0) [m/s^2].
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import exudyn as exu
import numpy as np
from numpy.typing import ArrayLike, NDArray

from analytic import ChainModel, PhysicalChain, lumped_from_physical

Array = NDArray[np.float64]

#: relative mismatch allowed between a given physical chain and the model's lumped set
PHYSICAL_MATCH_RTOL = 1e-8


def relative_from_absolute(psi: ArrayLike) -> Array:
    """q = T^{-1} psi: q_1 = psi_1, q_i = psi_i - psi_{i-1} (along the last axis) [rad or rad/s]."""
    psi = np.asarray(psi, dtype=float)
    return np.diff(psi, axis=-1, prepend=0.0)


def absolute_from_relative(q: ArrayLike) -> Array:
    """psi = T q: psi_i = q_1 + ... + q_i (along the last axis) [rad or rad/s]."""
    return np.cumsum(np.asarray(q, dtype=float), axis=-1)


def quintic_hermite(
    t: Array, tk: Array, y: Array, dy: Array, ddy: Array
) -> tuple[Array, Array]:
    """Value and first derivative at times t of the piecewise quintic Hermite interpolant.

    tk (m,) strictly increasing knot times [s]; y, dy, ddy (m, k) values and first and
    second derivatives at the knots. On [tk_i, tk_{i+1}], with h = tk_{i+1} - tk_i and
    s = (t - tk_i) / h,

        y(t) = H0 y_i + h H1 y'_i + h^2 H2 y''_i + H3 y_{i+1} + h H4 y'_{i+1} + h^2 H5 y''_{i+1}
        H0 = 1 - 10 s^3 + 15 s^4 - 6 s^5     H3 = 10 s^3 - 15 s^4 + 6 s^5
        H1 = s - 6 s^3 + 8 s^4 - 3 s^5       H4 = -4 s^3 + 7 s^4 - 3 s^5
        H2 = (s^2 - 3 s^3 + 3 s^4 - s^5)/2   H5 = (s^3 - 2 s^4 + s^5)/2

    and y'(t) is its exact derivative. Times outside [tk_0, tk_-1] use the end intervals.
    """
    t = np.asarray(t, dtype=float)
    i = np.clip(np.searchsorted(tk, t, side="right") - 1, 0, tk.size - 2)
    h = (tk[i + 1] - tk[i])[:, None]
    s = ((t - tk[i]) / h[:, 0])[:, None]
    s2 = s * s
    s3 = s2 * s
    s4 = s3 * s
    s5 = s4 * s
    h0 = 1.0 - 10.0 * s3 + 15.0 * s4 - 6.0 * s5
    h1 = s - 6.0 * s3 + 8.0 * s4 - 3.0 * s5
    h2 = 0.5 * (s2 - 3.0 * s3 + 3.0 * s4 - s5)
    h3 = 1.0 - h0
    h4 = -4.0 * s3 + 7.0 * s4 - 3.0 * s5
    h5 = 0.5 * (s3 - 2.0 * s4 + s5)
    d0 = -30.0 * s2 + 60.0 * s3 - 30.0 * s4
    d1 = 1.0 - 18.0 * s2 + 32.0 * s3 - 15.0 * s4
    d2 = 0.5 * (2.0 * s - 9.0 * s2 + 12.0 * s3 - 5.0 * s4)
    d4 = -12.0 * s2 + 28.0 * s3 - 15.0 * s4
    d5 = 0.5 * (3.0 * s2 - 8.0 * s3 + 5.0 * s4)
    ya, yb = y[i], y[i + 1]
    va, vb = dy[i], dy[i + 1]
    aa, ab = ddy[i], ddy[i + 1]
    val = h0 * ya + h3 * yb + h * (h1 * va + h4 * vb) + h * h * (h2 * aa + h5 * ab)
    der = d0 * (ya - yb) / h + d1 * va + d4 * vb + h * (d2 * aa + d5 * ab)
    return val, der


@dataclass(frozen=True)
class TreeParameters:
    """The kinematic-tree data of a physical chain (SI), in the forms Exudyn takes."""

    link_masses: list[float]
    link_coms: list[list[float]]
    link_inertias: list[Array]
    joint_offsets: list[list[float]]
    gravity: list[float]

    @classmethod
    def from_physical(cls, chain: PhysicalChain) -> "TreeParameters":
        """COM (0, -s_i, 0), inertia diag(0, 0, J_i) (only the z axis enters), joint i at
        (0, -l_{i-1}, 0) of link i-1, gravity (0, -g, 0)."""
        n = chain.n_links
        return cls(
            link_masses=[float(m) for m in chain.mass_kg],
            link_coms=[[0.0, -float(s), 0.0] for s in chain.com_m],
            link_inertias=[np.diag([0.0, 0.0, float(J)]) for J in chain.inertia_com_kgm2],
            joint_offsets=[[0.0, 0.0, 0.0]] + [[0.0, -float(chain.length_m[i]), 0.0] for i in range(n - 1)],
            gravity=[0.0, -float(chain.gravity_mps2), 0.0],
        )

    def item_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of ``ObjectKinematicTree`` / values for ``SetObjectParameter``."""
        return {
            "linkMasses": self.link_masses,
            "linkCOMs": exu.Vector3DList(self.link_coms),
            "linkInertiasCOM": exu.Matrix3DList(self.link_inertias),
            "jointOffsets": exu.Vector3DList(self.joint_offsets),
            "gravity": self.gravity,
        }


def check_physical(model: ChainModel, physical: PhysicalChain) -> None:
    """Raise ValueError unless the physical chain realises the model's lumped set (B, N, M)."""
    if physical.n_links != model.n_links:
        raise ValueError(f"physical chain has {physical.n_links} links, model has {model.n_links}")
    lp = lumped_from_physical(physical)
    K, M = model.lumped.K, model.lumped.M
    dK = np.abs(lp.K - K).max() / max(np.abs(K).max(), 1e-300)
    dM = np.abs(lp.M - M).max() / max(np.abs(M).max(), 1e-300)
    if max(dK, dM) > PHYSICAL_MATCH_RTOL:
        raise ValueError(
            f"the physical chain does not realise the model's lumped set (relative mismatch "
            f"{max(dK, dM):.3g} in B, N, M)"
        )
