"""Rigid limiters of motion: unilateral constraints g(psi) >= 0 on the chain (no engine imports).

Geometry (absolute angles psi_i from the downward vertical, joint 1 at the origin, x to
the right, y up, e(psi) = (sin psi, -cos psi) the unit vector along a link): the point at
distance d [m] along link i from its joint (d < 0: behind the joint) is

    P(psi) = sum_{k<i} l_k e(psi_k) + d e(psi_i),

l_k the joint->joint lengths of the physical chain.

Every contact of this module is ONE scalar gap of the common form

    g(psi) = a . psi + sum_k r_k (n_x sin psi_k - n_y cos psi_k) + b        [rad or m]

    J_k(psi)   = dg/dpsi_k = a_k + r_k (n_x cos psi_k + n_y sin psi_k)
    Jdot psi_dot = sum_k r_k (-n_x sin psi_k + n_y cos psi_k) psi_dot_k^2

so that d^2 g / dt^2 = J psi_ddot + Jdot psi_dot. g >= 0 is the admissible side; the
obstacle's impulse / reaction acts along +J^T (it pushes g up).

* angle stop on the absolute angle psi_i (``link``) or on the relative joint angle
  phi_j = psi_j - psi_{j-1} (``joint``, phi_1 = psi_1): side ``max``: g = angle - phi >= 0;
  side ``min``: g = phi - angle >= 0 (a: +-1 entries, r = 0).
* point against a line {x : n . x = offset} (n normalised, pointing into the free side):
  g = n . P - offset >= 0 (a = 0, r_k = l_k for k < i, r_i = d). The horizontal barrier of
  Fig. 3 below the end of link 3 is normal (0, 1), offset -h (y_O4 >= -h).
* slot (the piston pin in the cylinder): a point kept within two parallel lines, the
  slot's axis through ``center`` (along ``direction``), clearance ``half_width`` each side:
  the lateral coordinate u = m . P with m = (-dir_y, dir_x), two contacts
  g_lo = u - (center - w) >= 0 and g_hi = (center + w) - u >= 0.

Each contact carries its Newton restitution coefficient e in [0, 1]: the normal velocity
after an impact is -e times the one before (see ``analytic.events``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .chain import Array

#: packed row layout: a (n) | r (n) | n_x | n_y | b   ->  2n + 3 floats
def row_size(n: int) -> int:
    return 2 * n + 3


class LimiterError(ValueError):
    """Bad limiter geometry or restitution (the message names the offending quantity)."""


@dataclass(frozen=True)
class Contact:
    """One unilateral constraint g(psi) >= 0 of the common form (module docstring)."""

    name: str
    a: Array
    r: Array
    normal: tuple[float, float]
    b: float
    restitution: float
    kind: str = "angle"  # angle | line | slot (informational)

    def __post_init__(self) -> None:
        object.__setattr__(self, "a", np.asarray(self.a, float).copy())
        object.__setattr__(self, "r", np.asarray(self.r, float).copy())
        if self.a.shape != self.r.shape or self.a.ndim != 1:
            raise LimiterError(f"{self.name}: a and r must be vectors of one length")
        e = float(self.restitution)
        if not (0.0 <= e <= 1.0) or not np.isfinite(e):
            raise LimiterError(f"{self.name}: restitution {e!r} is outside [0, 1]")

    @property
    def n_links(self) -> int:
        return int(self.a.size)

    def gap(self, psi: ArrayLike) -> float:
        psi = np.asarray(psi, float)[: self.n_links]
        nx, ny = self.normal
        return float(self.a @ psi + self.r @ (nx * np.sin(psi) - ny * np.cos(psi)) + self.b)

    def jacobian(self, psi: ArrayLike) -> Array:
        """dg/dpsi, shape (n,)."""
        psi = np.asarray(psi, float)[: self.n_links]
        nx, ny = self.normal
        return self.a + self.r * (nx * np.cos(psi) + ny * np.sin(psi))

    def jdot_psidot(self, psi: ArrayLike, omega: ArrayLike) -> float:
        """Jdot psi_dot [rad/s^2 or m/s^2]: the velocity part of d^2g/dt^2."""
        psi = np.asarray(psi, float)[: self.n_links]
        omega = np.asarray(omega, float)[: self.n_links]
        nx, ny = self.normal
        return float(self.r @ ((-nx * np.sin(psi) + ny * np.cos(psi)) * omega**2))

    def normal_velocity(self, psi: ArrayLike, omega: ArrayLike) -> float:
        return float(self.jacobian(psi) @ np.asarray(omega, float)[: self.n_links])

    def row(self) -> Array:
        return np.concatenate([self.a, self.r, [self.normal[0], self.normal[1], self.b]])


def pack(contacts: list[Contact], n: int) -> Array:
    """(m, 2n+3) array of the contacts' rows (the compiled integrator's input)."""
    out = np.zeros((max(len(contacts), 0), row_size(n)))
    for k, c in enumerate(contacts):
        if c.n_links != n:
            raise LimiterError(f"{c.name}: built for {c.n_links} links, chain has {n}")
        out[k] = c.row()
    return out


def _check_e(e: float, name: str) -> float:
    e = float(e)
    if not np.isfinite(e) or not (0.0 <= e <= 1.0):
        raise LimiterError(f"{name}: restitution {e!r} is outside [0, 1]")
    return e


def _check_index(i: int, n: int, what: str, name: str) -> int:
    if not (1 <= int(i) <= n):
        raise LimiterError(f"{name}: {what} {i} is not in 1..{n}")
    return int(i)


def angle_stop(n: int, side: str, angle_rad: float, restitution: float, *, link: int | None = None,
               joint: int | None = None, name: str = "angle_stop") -> Contact:
    """Stop on psi_link (absolute) or on phi_joint = psi_j - psi_{j-1} (relative), 1-based.

    side 'max': g = angle - phi >= 0 (phi <= angle); side 'min': g = phi - angle >= 0.
    """
    if (link is None) == (joint is None):
        raise LimiterError(f"{name}: give exactly one of link or joint")
    if side not in ("min", "max"):
        raise LimiterError(f"{name}: side must be 'min' or 'max', got {side!r}")
    e = _check_e(restitution, name)
    a = np.zeros(n)
    if link is not None:
        i = _check_index(link, n, "link", name) - 1
        a[i] = 1.0
    else:
        j = _check_index(joint, n, "joint", name) - 1
        a[j] = 1.0
        if j > 0:
            a[j - 1] = -1.0
    sgn = 1.0 if side == "min" else -1.0
    return Contact(name, sgn * a, np.zeros(n), (0.0, 0.0), -sgn * float(angle_rad), e, "angle")


def point_radii(lengths_m: ArrayLike, link: int, point_m: float) -> Array:
    """r with P = sum_k r_k e(psi_k): r_k = l_k (k < link), r_link = point_m, 0 beyond."""
    ell = np.nan_to_num(np.asarray(lengths_m, float))
    n = ell.size
    i = _check_index(link, n, "link", "point") - 1
    r = np.zeros(n)
    r[:i] = ell[:i]
    r[i] = float(point_m)
    return r


def point_position(lengths_m: ArrayLike, link: int, point_m: float, psi: ArrayLike) -> Array:
    """P (x, y) [m] of the point at point_m along link `link` (1-based); psi may be (..., n)."""
    r = point_radii(lengths_m, link, point_m)
    psi = np.asarray(psi, float)[..., : r.size]
    return np.stack([np.sin(psi) @ r, -np.cos(psi) @ r], axis=-1)


def _unit(v: ArrayLike, what: str, name: str) -> tuple[float, float]:
    v = np.asarray(v, float).ravel()
    if v.size != 2 or not np.all(np.isfinite(v)) or np.hypot(*v) == 0.0:
        raise LimiterError(f"{name}: {what} must be a non-zero 2-vector, got {v.tolist()}")
    v = v / np.hypot(*v)
    return float(v[0]), float(v[1])


def point_line(lengths_m: ArrayLike, link: int, point_m: float, normal: ArrayLike, offset_m: float,
               restitution: float, name: str = "line") -> Contact:
    """The point at point_m along `link` stays on the side n . P >= offset_m of a line."""
    e = _check_e(restitution, name)
    nx, ny = _unit(normal, "normal", name)
    r = point_radii(lengths_m, link, point_m)
    return Contact(name, np.zeros(r.size), r, (nx, ny), -float(offset_m), e, "line")


def slot(lengths_m: ArrayLike, link: int, point_m: float, direction: ArrayLike, center_m: float,
         half_width_m: float, restitution: float, name: str = "slot") -> list[Contact]:
    """The point stays within |m . P - center| <= half_width, m = direction rotated by +90 deg.

    Two contacts: ``name:lo`` (u >= center - w) and ``name:hi`` (u <= center + w).
    """
    if not (half_width_m > 0) or not np.isfinite(half_width_m):
        raise LimiterError(f"{name}: half_width_m must be > 0, got {half_width_m!r}")
    dx, dy = _unit(direction, "direction", name)
    m = (-dy, dx)
    w = float(half_width_m)
    lo = point_line(lengths_m, link, point_m, m, center_m - w, restitution, f"{name}:lo")
    hi = point_line(lengths_m, link, point_m, (-m[0], -m[1]), -(center_m + w), restitution, f"{name}:hi")
    return [Contact(lo.name, lo.a, lo.r, lo.normal, lo.b, lo.restitution, "slot"),
            Contact(hi.name, hi.a, hi.r, hi.normal, hi.b, hi.restitution, "slot")]


def gaps(contacts: list[Contact], psi: ArrayLike) -> Array:
    return np.array([c.gap(psi) for c in contacts])


def check_admissible(contacts: list[Contact], psi: ArrayLike, tol: float = 0.0) -> None:
    """Raise LimiterError naming the first contact with g(psi) < -tol (a start inside an obstacle)."""
    for c in contacts:
        g = c.gap(psi)
        if g < -tol:
            raise LimiterError(f"{c.name}: the initial state is inside the obstacle (gap {g:.4g})")
