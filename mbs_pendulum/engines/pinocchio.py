"""Pinocchio model of the planar N-link physical pendulum, and its check against the closed form.

Geometry (SI units throughout).  The chain rotates about the world z axis and hangs
along -y; gravity is g_vec = (0, -g, 0) [m/s^2].  Joint i is a revolute ``JointModelRZ``;
link i hangs from joint i along the -y axis of joint i's frame, with

    COM of link i        c_i = (0, -s_i, 0)     in joint i's frame           [m]
    inertia at the COM   diag(I_xx, I_yy, J_i)  (I_xx, I_yy: small, inert)   [kg m^2]
    joint i+1 at         p_i = (0, -l_i, 0)     in joint i's frame           [m]

Angles.  Pinocchio's coordinates are *relative* joint angles q (rotation of link i with
respect to link i-1, positive about +z), the closed form uses *absolute* angles psi from
the downward vertical.  With T the lower-triangular matrix of ones,

    psi = T q            (psi_i = q_1 + ... + q_i,   q_1 = psi_1,  q_i = psi_i - psi_{i-1})
    omega = T q_dot,     alpha = T q_ddot.

Since T is constant, kinetic energy and virtual work give the absolute-angle quantities

    M_abs = T^-T M_rel T^-1,   C_abs = T^-T C_rel T^-1,   G_abs = T^-T g_rel,
    tau_abs = T^-T tau_rel     ((T^-T x)_i = x_i - x_{i+1}, x_{n+1} = 0),

and the closed form reads M_abs alpha + S(psi) omega^2 + G(psi) = tau_abs, with
C_abs(psi, omega) = S(psi) diag(omega) (see ``analytic.chain``).

Pitfall: ``pinocchio.Model()`` defaults to gravity along -z, which is *parallel to the
joint axes*: every gravity torque would then be exactly zero.  ``build_model`` sets
gravity along -y explicitly.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

import analytic

Array = NDArray[np.float64]

__all__ = ["PinocchioChain", "build_model", "closed_form_errors", "compare_with_closed_form"]

# Transverse (x, y) principal inertias of each link about its COM [kg m^2]. They do not
# enter the planar dynamics (all angular velocities are along z); they only make the
# spatial inertia physically valid (positive, triangle inequality I_zz <= I_xx + I_yy).
_TRANSVERSE_INERTIA_FLOOR_KGM2 = 1e-9


def _transverse_inertia(J: float) -> float:
    """I_xx = I_yy = J/2 + floor [kg m^2] (a thin lamina plus a little thickness)."""
    return 0.5 * float(J) + _TRANSVERSE_INERTIA_FLOOR_KGM2


def build_model(chain: analytic.PhysicalChain) -> pin.Model:
    """Pinocchio model of ``chain``: N ``JointModelRZ`` joints in series, gravity (0, -g, 0).

    Joint 1 sits at the world origin; joint i+1 is placed at (0, -l_i, 0) in joint i's
    frame; link i has mass m_i [kg], COM at (0, -s_i, 0) [m] and inertia J_i [kg m^2]
    about z at the COM.  ``model.nq == model.nv == N`` and q are relative angles [rad].
    """
    model = pin.Model()
    model.name = f"physical_chain_{chain.n_links}"
    g = float(chain.gravity_mps2)
    # NOT the default (0, 0, -9.81): that is along the joint axes and gives zero torques.
    model.gravity = pin.Motion(np.array([0.0, -g, 0.0]), np.zeros(3))

    parent = 0  # universe
    placement = pin.SE3.Identity()
    for i in range(chain.n_links):
        m = float(chain.mass_kg[i])
        s = float(chain.com_m[i])
        J = float(chain.inertia_com_kgm2[i])
        jid = model.addJoint(parent, pin.JointModelRZ(), placement, f"joint_{i + 1}")
        I_t = _transverse_inertia(J)
        inertia = pin.Inertia(m, np.array([0.0, -s, 0.0]), np.diag([I_t, I_t, J]))
        model.appendBodyToJoint(jid, inertia, pin.SE3.Identity())
        joint_frame = model.addJointFrame(jid, -1)
        model.addBodyFrame(f"link_{i + 1}", jid, pin.SE3.Identity(), joint_frame)
        parent = jid
        placement = pin.SE3(np.eye(3), np.array([0.0, -float(chain.length_m[i]), 0.0]))
    return model


class PinocchioChain:
    """Absolute-angle dynamics of a physical chain evaluated with Pinocchio.

    All methods take absolute angles psi [rad], rates omega = psi_dot [rad/s] and
    accelerations alpha = psi_ddot [rad/s^2] (length-N arrays) and return fresh arrays
    (never views into ``pinocchio.Data``).
    """

    def __init__(self, chain: analytic.PhysicalChain) -> None:
        self.chain = chain
        self.model = build_model(chain)
        self.data = self.model.createData()
        n = chain.n_links
        self.n = n
        # T (psi = T q) and its inverse: q_1 = psi_1, q_i = psi_i - psi_{i-1}.
        self._T = np.tril(np.ones((n, n)))
        self._Tinv = np.eye(n) - np.eye(n, k=-1)

    # --- coordinate maps -----------------------------------------------------------
    def _rel(self, x: ArrayLike) -> Array:
        """Absolute -> relative: T^-1 x (angles, rates or accelerations)."""
        x = np.asarray(x, dtype=float).reshape(self.n)
        return self._Tinv @ x

    def _to_abs_force(self, tau_rel: Array) -> Array:
        """Relative -> absolute generalized force: T^-T tau, i.e. tau_i - tau_{i+1} [N m]."""
        return self._Tinv.T @ tau_rel

    def _to_abs_matrix(self, A_rel: Array) -> Array:
        """T^-T A T^-1 for a matrix acting on relative velocities."""
        return self._Tinv.T @ A_rel @ self._Tinv

    # --- dynamics terms ------------------------------------------------------------
    def mass_matrix(self, psi: ArrayLike) -> Array:
        """M_abs(psi) = T^-T M_rel(q) T^-1 [kg m^2], M_rel from CRBA (symmetrised)."""
        M = np.array(pin.crba(self.model, self.data, self._rel(psi)), dtype=float, copy=True)
        # CRBA is only guaranteed to fill the upper triangle.
        M = np.triu(M) + np.triu(M, 1).T
        return self._to_abs_matrix(M)

    def coriolis_matrix(self, psi: ArrayLike, omega: ArrayLike) -> Array:
        """C_abs(psi, omega) = T^-T C_rel(q, q_dot) T^-1 [kg m^2/s].

        C_abs omega is the vector of velocity terms S(psi) omega^2 [N m]; Pinocchio's C
        (Christoffel form, M_dot - 2C skew) maps to exactly S(psi) diag(omega).
        """
        C = pin.computeCoriolisMatrix(self.model, self.data, self._rel(psi), self._rel(omega))
        return self._to_abs_matrix(np.array(C, dtype=float, copy=True))

    def gravity(self, psi: ArrayLike) -> Array:
        """G_abs(psi) = T^-T g_rel(q) [N m]; equals M_i sin psi_i in the closed form."""
        g = pin.computeGeneralizedGravity(self.model, self.data, self._rel(psi))
        return self._to_abs_force(np.array(g, dtype=float, copy=True))

    def inverse_dynamics(self, psi: ArrayLike, omega: ArrayLike, alpha: ArrayLike) -> Array:
        """Absolute generalized torque tau_abs = T^-T RNEA(q, q_dot, q_ddot) [N m].

        Equals M(psi) alpha + S(psi) omega^2 + G(psi).  tau_abs,i is the torque conjugate
        to psi_i; the torque motor i applies across joint i is tau_rel,i = sum_{k>=i} tau_abs,k.
        """
        tau = pin.rnea(self.model, self.data, self._rel(psi), self._rel(omega), self._rel(alpha))
        return self._to_abs_force(np.array(tau, dtype=float, copy=True))

    def forward_dynamics(self, psi: ArrayLike, omega: ArrayLike, tau_joint: ArrayLike,
                         coupling_kgm2: ArrayLike | None = None) -> Array:
        """Absolute accelerations alpha [rad/s^2] under joint torques tau_joint [N m] (motor j
        between link j-1 and link j, Pinocchio's own joint torques): ABA, or with rotor
        couplings R_j [kg m^2] (``effects.rotor_inertia``; M_abs gains R_j at (j-1, j))
        (CRBA + T^T R T) q_ddot = tau - nle(q, q_dot): Pinocchio's ``armature`` is diagonal in
        joint space and cannot hold the coupling, so it is added to CRBA's matrix here."""
        q, v = self._rel(psi), self._rel(omega)
        tau = np.asarray(tau_joint, dtype=float).reshape(self.n)
        if coupling_kgm2 is None or not np.any(coupling_kgm2):
            qdd = np.array(pin.aba(self.model, self.data, q, v, tau), dtype=float, copy=True)
        else:
            M = np.array(pin.crba(self.model, self.data, q), dtype=float, copy=True)
            M = np.triu(M) + np.triu(M, 1).T
            R = np.zeros((self.n, self.n))
            c = np.asarray(coupling_kgm2, dtype=float)
            for j in range(1, self.n):
                R[j - 1, j] = R[j, j - 1] = c[j]
            nle = np.array(pin.nonLinearEffects(self.model, self.data, q, v), dtype=float, copy=True)
            qdd = np.linalg.solve(M + self._T.T @ R @ self._T, tau - nle)
        return self._T @ qdd

    def joint_reaction_forces(self, psi: ArrayLike, omega: ArrayLike, alpha: ArrayLike) -> Array:
        """(N, 2) planar force [N], world frame, that link i-1 (or the frame) exerts on link i at joint i.

        From RNEA's ``data.f[i]``: the spatial force transmitted through joint i to the
        subtree of links i..N, expressed in joint i's frame; its linear part rotated by
        the world rotation of that frame, R_z(psi_i) = prod_k liMi[k].rotation, gives
        world (x, y).  Newton for that subtree:
        F_i = sum_{k>=i} m_k (a_COM,k - g_vec).  For one link hanging at rest F = (0, m g);
        swinging through psi = 0 with rate omega, F = (0, m g + m s omega^2).
        Assumes no joint-axis forces besides the actuation (no external forces).
        """
        pin.rnea(self.model, self.data, self._rel(psi), self._rel(omega), self._rel(alpha))
        out = np.empty((self.n, 2))
        # RNEA updates data.liMi but NOT data.oMi (left stale, e.g. identity from
        # createData): compose the world rotations from liMi ourselves.
        R = np.eye(3)
        for i in range(self.n):
            jid = i + 1
            R = R @ self.data.liMi[jid].rotation
            f_world = R @ self.data.f[jid].linear
            out[i] = f_world[:2]
        return out


def _rel_err(A_pin: Array, A_closed: Array, floor: float) -> float:
    """||A_pin - A_closed||_max / max(||A_closed||_max, floor); 0 if both vanish."""
    num = float(np.max(np.abs(A_pin - A_closed)))
    den = max(float(np.max(np.abs(A_closed))), floor)
    return num / den if num > 0.0 else 0.0


def compare_with_closed_form(chain: analytic.PhysicalChain, **options: float | int) -> dict[str, float]:
    """Max relative errors of Pinocchio vs the closed form over random states: the largest of
    ``closed_form_errors(chain, **options)`` per term.

    Returns {"mass_matrix", "coriolis", "gravity", "n_states"}.
    """
    errs = closed_form_errors(chain, **options)
    n_states = next(iter(errs.values())).size
    return {**{k: float(v.max()) for k, v in errs.items()}, "n_states": int(n_states)}


def closed_form_errors(
    chain: analytic.PhysicalChain,
    n_states: int = 1000,
    seed: int = 0,
    angle_range: float = np.pi,
    speed_range: float = 10.0,
    norm_floor: float = 1e-3,
) -> dict[str, Array]:
    """Per-state relative errors of Pinocchio vs the closed form over random states.

    States: psi_i ~ U(-angle_range, angle_range) [rad], omega_i ~ U(-speed_range,
    speed_range) [rad/s], drawn with ``numpy.random.default_rng(seed)``.  For each term
    A in {mass matrix M(psi) [kg m^2], Coriolis matrix C(psi, omega) = S(psi) diag(omega)
    [kg m^2/s], gravity G(psi) [N m]} the relative error is

        err_A = ||A_pin - A_closed||_max / ||A_closed||_max   (one per state)

    with ||.||_max the largest absolute entry.  Zero-norm guard: the denominator is
    max(||A_closed||_max, norm_floor * scale_A, 1e-300), scale_A a state-independent size
    of the term (max|K|; max|K| * speed_range; max|M_g|).  This matters because both
    sides carry an *absolute* round-off ~ eps |psi| scale_A (from psi_i - psi_j), so the
    pure ratio diverges where the reference vanishes (C at psi_i ~ psi_j or omega ~ 0;
    G at psi ~ 0): e.g. 2e-10 at |psi_1 - psi_2| = 1e-6 for N = 2.  ``norm_floor = 0``
    gives the pure ratio (guarded only against exact zeros).

    Returns {"mass_matrix", "coriolis", "gravity"}: arrays of length n_states.
    """
    L = analytic.lumped_from_physical(chain)
    pc = PinocchioChain(chain)
    rng = np.random.default_rng(seed)
    n = chain.n_links
    K_scale = float(np.max(np.abs(L.K)))
    G_scale = float(np.max(np.abs(L.M)))
    tiny = 1e-300
    floors = {
        "mass_matrix": max(tiny, norm_floor * K_scale),
        "coriolis": max(tiny, norm_floor * K_scale * speed_range),
        "gravity": max(tiny, norm_floor * G_scale),
    }
    errs = {k: np.zeros(n_states) for k in ("mass_matrix", "coriolis", "gravity")}
    for k_state in range(n_states):
        psi = rng.uniform(-angle_range, angle_range, n)
        omega = rng.uniform(-speed_range, speed_range, n)
        pairs = {
            "mass_matrix": (pc.mass_matrix(psi), analytic.mass_matrix(L.K, psi)),
            "coriolis": (pc.coriolis_matrix(psi, omega), analytic.coriolis_matrix(L.K, psi, omega)),
            "gravity": (pc.gravity(psi), analytic.gravity_torque(L.M, psi)),
        }
        for key, (a_pin, a_closed) in pairs.items():
            errs[key][k_state] = _rel_err(a_pin, a_closed, floors[key])
    return errs
