"""The pendulum chain in Exudyn: an ObjectKinematicTree run by the adaptive DOPRI5 solver.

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

Generalized forces on q (added to the right-hand side, like ``jointForceVector``): with
the relative velocities w = q_dot [rad/s] the joint resistance of eq. 3 acts on q_j
directly, and the torque M_e(t) [N m] on link 1 only maps through the Jacobian d psi / d q
= T to Q = T^T (M_e, 0, ..., 0) = (M_e, 0, ..., 0):

    Q_j = -M_Rj(w_j) + delta_{j1} M_e(t),
    M_Rj(w) = T_j (2/pi) arctan(eps_j w) + c_j w                  [N m]
    M_e(t)  = tau_seg + q_s sin(omega_s t + phi_s)                [N m]

The joint-resistance and sine terms are a symbolic (C++-evaluated) ``forceUserFunction``
whose parameters are named ``exudyn.symbolic.Real`` variables, changed in place by
``set_model``; a Python user function is the fallback. The piecewise-constant part tau_seg
(square wave, recorded control) is the tree's ``jointForceVector`` [tau_seg, 0, ...], set
per segment: the solver is restarted at every switching instant, so a jump costs no
accuracy.

Model effects (``analytic.dynamics.Effects``)
---------------------------------------------
With w_j = q_dot_j, phi_j = q_j and psi_dot_i = q_dot_1 + ... + q_dot_i, the effect terms
enter Q with the signs and definitions of ``analytic.dynamics``: joint torques act on q_j
directly, a torque tau_i on the ABSOLUTE angle i maps to Q = T^T tau, Q_j = sum_{i>=j} tau_i:

    Stribeck    Q_j -= Ts_j exp(-(w_j / vs_j)^2) (2/pi) arctan(eps_j w_j)     [symbolic]
    stiffness   Q_j -= k_j (q_j - phi0_j)                                     [symbolic]
    air drag    Q_j += sum_{i>=j} -kd_i |psi_dot_i| psi_dot_i                 [symbolic]
    motor lag   the drive torque on q_1 is tau_m(t) instead of M_e(t)       [symbolic, closed form]
    load fric.  Q_j -= mu_j |F_j| (2/pi) arctan(eps_j w_j)                    [Python]

An effect group that is on enters the expression for every joint/link (a zero parameter
gives a zero term; Ts_j = 0 uses vs_j = 1 to avoid 0/0); with no effect on, the user
function is exactly the one above.

Motor lag, tau_m' = (M_e(t) - tau_m) / T_lag, tau_m(t0) = M_e(t0) (or x0[2n]): the ODE is
linear and on a segment [a, b] between switches M_e = tau_seg + q sin(omega t + phi), so

    tau_m(t) = tau_seg + A sin(omega t + phi - delta) + C exp(-(t - a) / T_lag)
    A = q / sqrt(1 + (omega T_lag)^2),  delta = atan(omega T_lag),
    C = tau_m(a) - tau_seg - A sin(omega a + phi - delta)

for the square wave, the recorded control and the sine alike. It is a time function of the
user force (the sine variables hold A and phi - delta, plus the transient C exp(...) with C
and a set per segment), not an extra ODE1 coordinate; tau_m is carried exactly across
switches and returned as the last column of x (2n + 1 columns), like analytic's extra state.

Load-dependent friction takes analytic's one fixed-point step: Q0 = Q without the load term,
the accelerations without it q_ddot0 = -M(q)^{-1} LHS(q, q_dot, t) from the ENGINE
(``mbs.ComputeItem(tree, MassMatrix)`` and ``(tree, ODE2LHS)`` at the solver's stage state;
ODE2LHS calls the user function again, and that nested call returns Q0), psi_ddot0 = T q_ddot0,

    F_j = sum_{i>=j} a_i e''_i + m_j^tail sum_{i<j} l_i e''_i + m_j^tail (0, g),
    e''_i = psi_ddot0_i (cos psi_i, sin psi_i) - psi_dot_i^2 (sin psi_i, -cos psi_i),

with a_i = M_i / g (M_i of the lumped set), m_j^tail, l_i and g from ``Effects``, and then
Q_j = Q0_j - mu_j |F_j| (2/pi) arctan(eps_j w_j). It needs the mass matrix, so with load
friction on the whole user function is the Python one (``symbolic`` is then False).

Forcing asymmetry (``asymmetry_nm`` of the square wave / recorded control) is part of the
piecewise-constant level tau_seg = ``segment_value`` and needs nothing else.

Integration and output
----------------------
Each segment between switches is one DOPRI5 run. Sensors store (q, q_dot, q_ddot) after
every accepted step; samples at ``t_eval`` are taken from the quintic Hermite interpolant
of (psi, psi_dot, psi_ddot) on the solver's step containing them (error O(h^6) in psi,
O(h^5) in psi_dot, far below the step's own error at the tolerances used here). The
acceleration at a segment's first instant is computed from the engine's mass matrix and
right-hand side (the solver does not compute it), the end-of-step acceleration is the
DOPRI5 FSAL stage (``computeEndOfStepAccelerations = False`` saves one of eight
evaluations per step).

Tolerance: Exudyn scales the error of coordinate j by atol + rtol * max(x0_j, x1_j)
WITHOUT absolute values. With rtol > 0 negative coordinates shrink the scale (x0 and -x0
of the odd-symmetric unforced chain take different steps), and where rtol * x = -atol it
vanishes and the solver stalls at its minimum step (seen with atol 1e-10, rtol 1e-9 and
psi_0 = -(0.5, 0.6, 0.7) rad). The solver therefore always runs with relativeTolerance = 0
and absoluteTolerance = atol [rad, rad/s] on the RMS of the per-coordinate error estimates
(default atol = rtol: a tolerance relative to unit angle and angular velocity).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any, Callable

import exudyn as exu
import numpy as np
from exudyn.itemInterface import NodeGenericODE2, ObjectKinematicTree, SensorNode
from numpy.typing import ArrayLike, NDArray

from analytic import ChainModel, IntegrationError, PhysicalChain, Trajectory
from analytic import lumped_from_physical, physical_from_lumped
from analytic.dynamics import Effects

Array = NDArray[np.float64]

TWO_OVER_PI = 2.0 / math.pi

#: relative mismatch allowed between a given physical chain and the model's lumped set
PHYSICAL_MATCH_RTOL = 1e-8


# --------------------------------------------------------------------------------------
# coordinates
# --------------------------------------------------------------------------------------


def relative_from_absolute(psi: ArrayLike) -> Array:
    """q = T^{-1} psi: q_1 = psi_1, q_i = psi_i - psi_{i-1} (along the last axis) [rad or rad/s]."""
    psi = np.asarray(psi, dtype=float)
    return np.diff(psi, axis=-1, prepend=0.0)


def absolute_from_relative(q: ArrayLike) -> Array:
    """psi = T q: psi_i = q_1 + ... + q_i (along the last axis) [rad or rad/s]."""
    return np.cumsum(np.asarray(q, dtype=float), axis=-1)


# --------------------------------------------------------------------------------------
# dense output
# --------------------------------------------------------------------------------------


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


# --------------------------------------------------------------------------------------
# parameters
# --------------------------------------------------------------------------------------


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


@dataclass
class ForceParameters:
    """Parameters of the generalized force Q (module docstring), SI, as Python floats
    (the Python user function indexes them per call)."""

    dry_torque_nm: list[float]
    eps_s: list[float]
    viscous_nms: list[float]
    sine: tuple[float, float, float] = (0.0, 0.0, 0.0)  # (q_s [N m], omega_s [rad/s], phi_s [rad])

    @classmethod
    def from_model(cls, model: ChainModel) -> "ForceParameters":
        """With motor lag, ``sine`` is the lagged drive's steady sine (A, omega, phi - delta)."""
        r = model.resistance
        q, w, ph = model.forcing.sine_parameters()
        lag = float(model.effects.motor_lag_s) if model.effects is not None else 0.0
        if lag > 0.0:
            q, w, ph = lagged_sine(float(q), float(w), float(ph), lag)
        return cls(
            [float(v) for v in r.dry_torque_nm], [float(v) for v in r.eps_s],
            [float(v) for v in r.viscous_nms], (float(q), float(w), float(ph)),
        )

    def assign(self, other: "ForceParameters") -> None:
        """Copy other's values into this instance (user functions hold a reference to it)."""
        self.dry_torque_nm, self.eps_s, self.viscous_nms = other.dry_torque_nm, other.eps_s, other.viscous_nms
        self.sine = other.sine

    def values(self) -> dict[str, float]:
        """Named scalar values, the keys of the symbolic variables."""
        out: dict[str, float] = {}
        for j in range(len(self.dry_torque_nm)):
            out[f"T{j}"] = self.dry_torque_nm[j]
            out[f"eps{j}"] = self.eps_s[j]
            out[f"c{j}"] = self.viscous_nms[j]
        out["qs"], out["ws"], out["phis"] = self.sine
        return out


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


def lagged_sine(q: float, omega: float, phi: float, lag_s: float) -> tuple[float, float, float]:
    """Steady response (A [N m], omega, phi - delta) of tau' = (q sin(omega t + phi) - tau) / T_lag:
    A = q / sqrt(1 + (omega T)^2), delta = atan(omega T)."""
    wt = omega * lag_s
    return q / math.sqrt(1.0 + wt * wt), omega, phi - math.atan(wt)


@dataclass
class EffectParameters:
    """The terms of ``analytic.dynamics.Effects`` in the engine's form (module docstring), SI,
    as Python floats; the group switches fix the structure of the user function.

    a_i = M_i / g [kg m] (lumped M, g of Effects), tail = m_j^tail [kg], ell = l_i [m] (NaN -> 0)
    as in analytic's load-friction kernel; vs_j = 1 where Ts_j = 0 (zero term, no 0/0).
    ``lag_c`` [N m] and ``lag_a`` [s] are the motor-lag transient C exp(-(t - a)/T_lag) of the
    current segment.
    """

    stribeck: bool
    stiffness: bool
    drag: bool
    load: bool
    lag: bool
    ts: list[float]
    vs: list[float]
    k: list[float]
    phi0: list[float]
    kd: list[float]
    mu: list[float]
    tail: list[float]
    ell: list[float]
    a: list[float]
    g: float
    lag_s: float
    lag_c: float = 0.0
    lag_a: float = 0.0

    @classmethod
    def from_model(cls, model: ChainModel) -> "EffectParameters | None":
        """None if no effect is on; ValueError for an inconsistent Effects (as analytic)."""
        e: Effects | None = model.effects
        if e is None or not e.active:
            return None
        e.packed()  # analytic's validation (load friction needs tail masses and lengths)
        ts, vs = e.vector("stribeck_torque_nm"), e.vector("stribeck_velocity_rad_s", 0.1)
        vs = np.where(ts != 0.0, vs, 1.0)
        mu = e.vector("load_friction_m")
        k, kd = e.vector("joint_stiffness_nm_per_rad"), e.vector("air_drag_nms2")
        g = float(e.gravity_mps2)

        def fl(v: ArrayLike) -> list[float]:
            return [float(x) for x in np.asarray(v, float)]

        return cls(
            stribeck=bool(np.any(ts)), stiffness=bool(np.any(k)), drag=bool(np.any(kd)),
            load=bool(np.any(mu)), lag=float(e.motor_lag_s) > 0.0,
            ts=fl(ts), vs=fl(vs), k=fl(k), phi0=fl(e.vector("joint_rest_angle_rad")), kd=fl(kd), mu=fl(mu),
            tail=fl(e.vector("tail_mass_kg")), ell=fl(np.nan_to_num(e.vector("length_m"))),
            a=fl(np.asarray(model.lumped.M, float) / g), g=g, lag_s=float(e.motor_lag_s),
        )

    @property
    def signature(self) -> tuple[bool, bool, bool, bool, bool]:
        """Which effect groups are on: (stribeck, stiffness, drag, load, lag)."""
        return (self.stribeck, self.stiffness, self.drag, self.load, self.lag)

    def assign(self, other: "EffectParameters") -> None:
        """Copy other's values into this instance (user functions hold a reference to it)."""
        self.__dict__.update(other.__dict__)

    def values(self) -> dict[str, float]:
        """Named scalar values of the symbolic variables of the groups that are on."""
        out: dict[str, float] = {}
        for j in range(len(self.ts)):
            if self.stribeck:
                out[f"Ts{j}"], out[f"vs{j}"] = self.ts[j], self.vs[j]
            if self.stiffness:
                out[f"k{j}"], out[f"phi0{j}"] = self.k[j], self.phi0[j]
            if self.drag:
                out[f"kd{j}"] = self.kd[j]
        if self.lag:
            out["lagc"], out["laga"], out["laginv"] = self.lag_c, self.lag_a, 1.0 / self.lag_s
        return out


# --------------------------------------------------------------------------------------
# user functions
# --------------------------------------------------------------------------------------


def python_force_function(p: ForceParameters) -> Callable[..., list[float]]:
    """Python ``forceUserFunction(mbs, t, itemNumber, q, q_t)`` returning Q [N m]; it reads
    the parameters from p at every call (``ForceParameters.assign`` changes them)."""
    atan, sin = math.atan, math.sin

    def force(mbs: Any, t: float, itemNumber: int, q: list[float], q_t: list[float]) -> list[float]:
        T, eps, c = p.dry_torque_nm, p.eps_s, p.viscous_nms
        out = [-(T[j] * TWO_OVER_PI * atan(eps[j] * w) + c[j] * w) for j, w in enumerate(q_t)]
        qs, ws, phis = p.sine
        if qs != 0.0:
            out[0] += qs * sin(ws * t + phis)
        return out

    return force


def python_effect_force_function(p: ForceParameters, e: EffectParameters, tree: Any) -> Callable[..., list[float]]:
    """Python ``forceUserFunction`` with the model effects (module docstring); reads p and e
    at every call. With load friction it asks the engine (``mbs.ComputeItem`` on ``tree``)
    for M(q) and the LHS at the current stage state; the nested user-function call made by
    ODE2LHS returns Q0, the force without the load term."""
    atan, sin, cos, exp, sqrt = math.atan, math.sin, math.cos, math.exp, math.sqrt
    mass_matrix, lhs = exu.ComputeItemType.MassMatrix, exu.ComputeItemType.ODE2LHS
    solve = np.linalg.solve
    nested: list[list[float] | None] = [None]

    def force_without_load(t: float, q: list[float], q_t: list[float]) -> list[float]:
        T, eps, c = p.dry_torque_nm, p.eps_s, p.viscous_nms
        n = len(q_t)
        out = [-(T[j] * TWO_OVER_PI * atan(eps[j] * w) + c[j] * w) for j, w in enumerate(q_t)]
        if e.stribeck:
            ts, vs = e.ts, e.vs
            for j in range(n):
                if ts[j] != 0.0:
                    w = q_t[j]
                    v = w / vs[j]
                    out[j] -= ts[j] * exp(-v * v) * TWO_OVER_PI * atan(eps[j] * w)
        if e.stiffness:
            k, phi0 = e.k, e.phi0
            for j in range(n):
                out[j] -= k[j] * (q[j] - phi0[j])
        if e.drag:
            kd = e.kd
            tau = []
            pd = 0.0
            for i in range(n):
                pd += q_t[i]
                tau.append(-kd[i] * abs(pd) * pd)
            acc = 0.0
            for j in range(n - 1, -1, -1):
                acc += tau[j]
                out[j] += acc
        qs, ws, phis = p.sine
        if qs != 0.0:
            out[0] += qs * sin(ws * t + phis)
        if e.lag:
            out[0] += e.lag_c * exp(-(t - e.lag_a) / e.lag_s)
        return out

    def force(mbs: Any, t: float, itemNumber: int, q: list[float], q_t: list[float]) -> list[float]:
        if nested[0] is not None:  # the call made by ComputeItem(ODE2LHS) below
            return nested[0]
        out = force_without_load(t, q, q_t)
        if not e.load:
            return out
        nested[0] = out
        try:
            M = mbs.ComputeItem(tree, mass_matrix)
            L = mbs.ComputeItem(tree, lhs)
        finally:
            nested[0] = None
        acc = solve(M, -L).tolist()  # q_ddot0, without the load term
        n = len(q_t)
        exs, eys = [], []
        psi = pd = pdd = 0.0
        for i in range(n):
            psi += q[i]
            pd += q_t[i]
            pdd += acc[i]
            ci, si, w2 = cos(psi), sin(psi), pd * pd
            exs.append(pdd * ci - w2 * si)
            eys.append(pdd * si + w2 * ci)
        a, tail, ell, mu, eps, g = e.a, e.tail, e.ell, e.mu, p.eps_s, e.g
        sx, sy = [0.0] * n, [0.0] * n  # sum_{i>=j} a_i e''_i
        accx = accy = 0.0
        for i in range(n - 1, -1, -1):
            accx += a[i] * exs[i]
            accy += a[i] * eys[i]
            sx[i], sy[i] = accx, accy
        px = py = 0.0  # sum_{i<j} l_i e''_i
        for j in range(n):
            if mu[j] != 0.0:
                fx = sx[j] + tail[j] * px
                fy = sy[j] + tail[j] * (py + g)
                out[j] -= mu[j] * sqrt(fx * fx + fy * fy) * TWO_OVER_PI * atan(eps[j] * q_t[j])
            px += ell[j] * exs[j]
            py += ell[j] * eys[j]
        return out

    return force


@dataclass
class SymbolicForce:
    """The symbolic ``forceUserFunction``: the expression tree and its named parameters.

    Exudyn's ``CreateSymbolicUserFunction`` gives the tree's vector arguments length 0
    (evaluation then fails with an index error), so the arguments are built here with
    length n and the function is set from the dictionary. The objects must outlive the
    user function: they are kept in this instance.
    """

    n: int
    variables: dict[str, Any] = field(default_factory=dict)
    function: Any = None
    _keep: list[Any] = field(default_factory=list, repr=False)

    #: effect groups in the expression (EffectParameters.signature), None: no effect terms
    signature: tuple[bool, ...] | None = None

    @classmethod
    def build(cls, mbs: Any, p: ForceParameters, e: EffectParameters | None = None) -> "SymbolicForce":
        """The expression of Q; with e, the terms of its groups that are on (not load friction)."""
        esym = exu.symbolic
        n = len(p.dry_torque_nm)
        self = cls(n)
        stored = esym.GetRecording()
        esym.SetRecording(True)
        try:
            t = esym.Real("t", 0.0)
            item = esym.Real("itemNumber", 0)
            q = esym.Vector("q", [0.0] * n)
            q_t = esym.Vector("q_t", [0.0] * n)
            v = {k: esym.Real(k, val) for k, val in p.values().items()}
            k2p = esym.Real(TWO_OVER_PI)
            terms = [
                -(v[f"T{j}"] * k2p * esym.atan(v[f"eps{j}"] * q_t[j]) + v[f"c{j}"] * q_t[j]) for j in range(n)
            ]
            terms[0] = terms[0] + v["qs"] * esym.sin(v["ws"] * t + v["phis"])
            if e is not None:
                if e.load:
                    raise ValueError("load-dependent friction needs the Python user function")
                self.signature = e.signature
                v.update({k: esym.Real(k, val) for k, val in e.values().items()})
                terms = _symbolic_effect_terms(esym, terms, v, e, t, q, q_t, k2p)
            ret = esym.Vector(terms)
            fn_dict = {
                "functionName": "chainJointForce",
                "argList": [mbs, t, item, q, q_t],
                "argTypeList": ["MainSystem", "Real", "Index", "StdVector", "StdVector"],
                "returnValue": ret,
                "returnType": "StdVector",
            }
            uf = esym.UserFunction()
            uf.SetUserFunctionFromDict(mbs, fn_dict, "forceUserFunction", None, "ObjectKinematicTree")
        finally:
            esym.SetRecording(stored)
        self.variables = v
        self.function = uf
        self._keep = [t, item, q, q_t, k2p, terms, ret, fn_dict]
        return self

    def update(self, p: ForceParameters, e: EffectParameters | None = None) -> None:
        """Change the parameters in place (named variables of the expression tree)."""
        for k, val in p.values().items():
            self.variables[k].SetValue(float(val))
        if e is not None:
            for k, val in e.values().items():
                self.variables[k].SetValue(float(val))


def _symbolic_effect_terms(
    esym: Any, terms: list[Any], v: dict[str, Any], e: EffectParameters, t: Any, q: Any, q_t: Any, k2p: Any
) -> list[Any]:
    """Add the Stribeck, stiffness, air-drag and motor-lag terms (module docstring) to Q."""
    n = len(terms)
    terms = list(terms)
    for j in range(n):
        if e.stribeck:
            r = q_t[j] / v[f"vs{j}"]
            terms[j] = terms[j] - v[f"Ts{j}"] * esym.exp(-(r * r)) * k2p * esym.atan(v[f"eps{j}"] * q_t[j])
        if e.stiffness:
            terms[j] = terms[j] - v[f"k{j}"] * (q[j] - v[f"phi0{j}"])
    if e.drag:
        pd = q_t[0]
        tau = []
        for i in range(n):
            if i > 0:
                pd = pd + q_t[i]
            tau.append(-v[f"kd{i}"] * esym.abs(pd) * pd)
        acc = tau[n - 1]
        for j in range(n - 1, -1, -1):
            if j < n - 1:
                acc = acc + tau[j]
            terms[j] = terms[j] + acc
    if e.lag:
        terms[0] = terms[0] + v["lagc"] * esym.exp(-(t - v["laga"]) * v["laginv"])
    return terms


# --------------------------------------------------------------------------------------
# the chain
# --------------------------------------------------------------------------------------


@dataclass
class SegmentRecord:
    """The solver's accepted steps on one segment: t (m,), q, q_t, q_tt (m, n), relative."""

    t: Array
    q: Array
    q_t: Array
    q_tt: Array
    rejected: int


class ExudynChain:
    """The chain assembled in Exudyn as an ObjectKinematicTree (RevoluteZ joints, relative
    angles), gravity along -y, joint resistance (eq. 3) + forcing torque on link 1 as a user
    force on the tree's coordinates (symbolic user function where possible, Python
    fallback), sensors read into numpy. See the module docstring for the equations.

    ``rtol`` [-] is the tolerance relative to unit angle / angular velocity; ``atol``
    [rad, rad/s] overrides it (default: atol = rtol * 1). Exudyn's DOPRI5 runs with
    absoluteTolerance = atol and relativeTolerance = 0 (its relative scaling is sign-dependent).
    Measured for 20 s of C1 at 0.6 Hz: max angle error ~4 atol.

    ``simulate(x0, t_eval)`` integrates; ``set_model`` changes parameters in place;
    ``rhs(t, x)`` evaluates the engine's equations at one state (for checks).

    Every term of ``analytic.dynamics.Effects`` is modelled (module docstring); with motor
    lag the state is (psi, psi_dot, tau_m), 2n + 1 entries, as in ``analytic.integrate``.
    """

    #: the model's number of links fixes the tree; set_model with another n rebuilds
    n_links: int
    #: number of DOPRI5 runs (one per forcing segment) since construction
    n_solves: int
    #: number of solver steps (accepted + rejected) since construction
    n_steps: int
    #: True if the symbolic user function is in use (False with load-dependent friction)
    symbolic: bool

    def __init__(
        self,
        model: ChainModel,
        physical: PhysicalChain | None = None,
        *,
        symbolic: bool = True,
        rtol: float = 1e-10,
        atol: float | None = None,
    ) -> None:
        if not rtol > 0 or (atol is not None and not atol > 0):
            raise ValueError("rtol and atol must be > 0")
        self.rtol = float(rtol)
        self.atol = float(rtol if atol is None else atol)
        self.min_step_s = 1e-12
        self.n_solves = 0
        self.n_steps = 0
        self._want_symbolic = symbolic
        self._build(model, physical)

    # ---------------------------------------------------------------- construction

    def _build(self, model: ChainModel, physical: PhysicalChain | None) -> None:
        """Create system, node, tree, user function and sensors for model.n_links links."""
        effects = EffectParameters.from_model(model)
        physical = physical_from_lumped(model.lumped) if physical is None else physical
        check_physical(model, physical)
        n = model.n_links
        self.n_links = n
        self.model, self.physical = model, physical
        self._force = ForceParameters.from_model(model)
        self._sc = exu.SystemContainer()
        mbs = self._sc.AddSystem()
        self.mbs = mbs
        self._node = mbs.AddNode(NodeGenericODE2(
            referenceCoordinates=[0.0] * n, initialCoordinates=[0.0] * n,
            initialCoordinates_t=[0.0] * n, numberOfODE2Coordinates=n,
        ))
        self._tree = mbs.AddObject(ObjectKinematicTree(
            nodeNumber=self._node,
            jointTypes=[exu.JointType.RevoluteZ] * n,
            linkParents=list(range(-1, n - 1)),
            jointTransformations=exu.Matrix3DList([np.eye(3)] * n),
            jointForceVector=[0.0] * n,
            **TreeParameters.from_physical(physical).item_kwargs(),
        ))
        self._symbolic_force: SymbolicForce | None = None
        self._effects: EffectParameters | None = None  # the instance the effect user functions read
        self._effect_forces: dict[Any, Any] = {}  # signature (or "python") -> user function, kept alive
        self._active_symbolic: SymbolicForce | None = None  # the effect SymbolicForce in use
        self._installed: tuple[bool, ...] | None = None
        self.symbolic = False
        if effects is not None:
            self._install_effect_force(effects)
        else:
            self._install_plain_force()
        self._installed = effects.signature if effects is not None else None
        ot = exu.OutputVariableType
        self._sensors = [
            mbs.AddSensor(SensorNode(
                nodeNumber=self._node, storeInternal=True, writeToFile=False, outputVariableType=v,
            ))
            for v in (ot.Coordinates, ot.Coordinates_t, ot.Coordinates_tt)
        ]
        mbs.Assemble()
        self._settings = self._make_settings()
        self._solver = exu.MainSolverExplicit()

    def _make_settings(self) -> Any:
        s = exu.SimulationSettings()
        s.timeIntegration.solverType = exu.DynamicSolverType.DOPRI5
        s.timeIntegration.numberOfSteps = 1  # h_max = segment length
        s.timeIntegration.absoluteTolerance = self.atol
        s.timeIntegration.relativeTolerance = 0.0
        s.timeIntegration.minimumStepSize = self.min_step_s
        s.timeIntegration.verboseMode = 0
        s.timeIntegration.explicit.computeEndOfStepAccelerations = False
        s.solution.file.write = False
        s.solution.sensors.writePeriod = 0.0  # every accepted step
        s.show.globalTimers = False
        return s

    # ---------------------------------------------------------------- parameters

    def set_model(self, model: ChainModel, physical: PhysicalChain | None = None) -> None:
        """Change masses, COMs, inertias, joint offsets, gravity, eq. 3 parameters (T, eps, c)
        and the forcing in place (``SetObjectParameter`` and the symbolic variables; no
        rebuild). A model with another number of links rebuilds the system.

        The tree's data are set only when ``physical`` is not the chain in use (identity);
        with physical=None and the same ``model.lumped`` object, the chain in use is kept
        (``physical_from_lumped`` runs a small optimisation, ~3 ms; pass ``physical`` to skip it).

        Effects: parameters change in place; when the set of effect groups that are on changes,
        another user function is set on the same tree (built once per set and kept; no
        rebuild of the system).
        """
        effects = EffectParameters.from_model(model)
        if model.n_links != self.n_links:
            self._build(model, physical)
            return
        same_lumped = model.lumped is self.model.lumped
        if physical is None:
            physical = self.physical if same_lumped else physical_from_lumped(model.lumped)
        if physical is not self.physical or not same_lumped:
            check_physical(model, physical)
        if physical is not self.physical:
            for name, value in TreeParameters.from_physical(physical).item_kwargs().items():
                self.mbs.SetObjectParameter(self._tree, name, value)
        self._force.assign(ForceParameters.from_model(model))
        signature = effects.signature if effects is not None else None
        if signature is None:
            if self._installed is not None:  # back to the plain user function
                self._install_plain_force()
            elif self._symbolic_force is not None:
                self._symbolic_force.update(self._force)
        else:
            self._install_effect_force(effects)
        self._installed = signature
        self.model, self.physical = model, physical

    def _install_plain_force(self) -> None:
        """The user function without effect terms (symbolic if wanted and available)."""
        self.symbolic = False
        if self._want_symbolic and self._symbolic_force is None:
            try:
                self._symbolic_force = SymbolicForce.build(self.mbs, self._force)
            except Exception as exc:  # pragma: no cover - builds without exudyn.symbolic
                warnings.warn(f"symbolic user function unavailable ({exc}); using the Python one", RuntimeWarning)
        if self._symbolic_force is not None:
            self._symbolic_force.update(self._force)
            self.mbs.SetObjectParameter(self._tree, "forceUserFunction", self._symbolic_force.function)
            self.symbolic = True
        else:
            self.mbs.SetObjectParameter(self._tree, "forceUserFunction", python_force_function(self._force))

    def _install_effect_force(self, effects: EffectParameters) -> None:
        """Set (or update in place) the user function with the effect terms of ``effects``.

        Symbolic for Stribeck, stiffness, air drag and motor lag; Python with load friction
        or when symbolic=False. One function per set of groups, built on first use and kept.
        """
        if self._effects is None:
            self._effects = effects
        else:
            self._effects.assign(effects)
        e = self._effects
        key: Any = e.signature if (self._want_symbolic and not e.load) else "python"
        fn = self._effect_forces.get(key)
        if fn is None and key != "python":
            try:
                fn = SymbolicForce.build(self.mbs, self._force, e)
            except Exception as exc:  # pragma: no cover - builds without exudyn.symbolic
                warnings.warn(f"symbolic user function unavailable ({exc}); using the Python one", RuntimeWarning)
                key = "python"
                fn = self._effect_forces.get(key)
        if fn is None:
            fn = python_effect_force_function(self._force, e, self._tree)
        self._effect_forces[key] = fn
        if isinstance(fn, SymbolicForce):
            fn.update(self._force, e)
            self.mbs.SetObjectParameter(self._tree, "forceUserFunction", fn.function)
            self._active_symbolic = fn
            self.symbolic = True
        else:
            self.mbs.SetObjectParameter(self._tree, "forceUserFunction", fn)
            self._active_symbolic = None
            self.symbolic = False

    def _set_lag_transient(self, a: float, c: float) -> None:
        """Motor lag on the coming segment: tau_m(t) = steady(t) + c exp(-(t - a) / T_lag)."""
        e = self._effects
        assert e is not None
        e.lag_a, e.lag_c = float(a), float(c)
        if self._active_symbolic is not None:
            v = self._active_symbolic.variables
            v["laga"].SetValue(e.lag_a)
            v["lagc"].SetValue(e.lag_c)

    def _drive_steady(self, t: ArrayLike, tau_seg: float) -> Array:
        """tau_seg + A sin(omega t + phi - delta) [N m]: the lagged drive without its transient."""
        qs, ws, phis = self._force.sine
        return tau_seg + qs * np.sin(ws * np.asarray(t, float) + phis)

    @property
    def n_state(self) -> int:
        """2n (+1 with motor lag: the drive torque tau_m [N m] is the last state)."""
        return 2 * self.n_links + (1 if self._lag_on else 0)

    @property
    def _lag_on(self) -> bool:
        return self._installed is not None and self._installed[4]

    # ---------------------------------------------------------------- running

    def _set_initial_state(self, q: Array, q_t: Array) -> None:
        init = exu.ConfigurationType.Initial
        self.mbs.systemData.SetODE2Coordinates(list(map(float, q)), configuration=init)
        self.mbs.systemData.SetODE2Coordinates_t(list(map(float, q_t)), configuration=init)

    def _initial_acceleration(self) -> Array:
        """q_ddot = M(q)^{-1} f(q, q_dot, t) [rad/s^2] at the solver's initial state (call after
        InitializeSolver): the engine's mass matrix and right-hand side."""
        solver = self._solver
        solver.ComputeMassMatrix(self.mbs)
        solver.ComputeODE2RHS(self.mbs)
        return np.linalg.solve(np.asarray(solver.GetSystemMassMatrix()), np.asarray(solver.GetSystemResidual()))

    def _set_segment(self, a: float, b: float, tau: float, h0: float) -> None:
        """Solver span [a, b] [s], jointForceVector (tau, 0, ...) [N m], first step h0 [s]."""
        self.mbs.SetObjectParameter(self._tree, "jointForceVector", [float(tau)] + [0.0] * (self.n_links - 1))
        ti = self._settings.timeIntegration
        ti.startTime = a
        ti.endTime = b
        ti.initialStepSize = min(h0, b - a)

    def rhs(self, t: float, x: ArrayLike) -> Array:
        """dx/dt = (psi_dot, psi_ddot) [rad/s, rad/s^2] of the ENGINE's model at time t [s] and
        absolute state x = (psi, psi_dot), the forcing evaluated like ``ChainModel.rhs``:
        psi_ddot = T M_tree(q)^{-1} f_tree(q, q_dot, t). With motor lag x = (psi, psi_dot, tau_m)
        and dx/dt ends with tau_m' = (M_e(t) - tau_m) / T_lag."""
        n = self.n_links
        x = np.asarray(x, dtype=float)
        if x.shape != (self.n_state,):
            raise ValueError(f"x has shape {x.shape}, expected ({self.n_state},)")
        tau_seg = self.model.forcing.segment_value(t, t)
        if self._lag_on:
            self._set_lag_transient(float(t), float(x[2 * n] - self._drive_steady(t, tau_seg)))
        self._set_initial_state(relative_from_absolute(x[:n]), relative_from_absolute(x[n:2 * n]))
        self._set_segment(float(t), float(t) + 1.0, tau_seg, 1e-4)
        if not self._solver.InitializeSolver(self.mbs, self._settings):
            raise RuntimeError("Exudyn: InitializeSolver failed")
        try:
            acc = self._initial_acceleration()
        finally:
            self._solver.FinalizeSolver(self.mbs, self._settings)
        out = np.concatenate([x[n:2 * n], absolute_from_relative(acc)])
        if self._lag_on:
            q, w, ph = self.model.forcing.sine_parameters()
            me = tau_seg + q * math.sin(w * t + ph)
            out = np.append(out, (me - x[2 * n]) / self._effects.lag_s)  # type: ignore[union-attr]
        return out

    def _run_segment(self, a: float, b: float, tau: float, h0: float) -> SegmentRecord:
        """One DOPRI5 run on [a, b] with jointForceVector (tau, 0, ...); start from the initial state."""
        mbs, s, solver = self.mbs, self._settings, self._solver
        self._set_segment(a, b, tau, h0)
        if not solver.InitializeSolver(mbs, s):
            raise IntegrationError(f"Exudyn: InitializeSolver failed at t = {a:.6g} s")
        a0 = self._initial_acceleration()
        try:
            ok = solver.SolveSteps(mbs, s)
        finally:
            solver.FinalizeSolver(mbs, s)
        self.n_solves += 1
        rejected = int(solver.it.rejectedAutomaticStepSizeSteps)
        d = [np.asarray(mbs.GetSensorStoredData(k)) for k in self._sensors]
        t, q, q_t, q_tt = d[0][:, 0], d[0][:, 1:], d[1][:, 1:], d[2][:, 1:].copy()
        q_tt[0] = a0  # the solver stores zeros before the first step
        self.n_steps += t.size - 1 + rejected
        if not ok:
            raise IntegrationError(f"Exudyn: DOPRI5 failed in {a:.6g}..{b:.6g} s")
        keep = np.concatenate([[True], np.diff(t) > 0.0])  # drop repeated rows, if any
        if keep.sum() < 2:
            raise IntegrationError(f"Exudyn: no step taken in {a:.6g}..{b:.6g} s")
        return SegmentRecord(t[keep], q[keep], q_t[keep], q_tt[keep], rejected)

    def simulate(self, x0: ArrayLike, t_eval: ArrayLike) -> Trajectory:
        """Integrate from x0 = (psi [n] [rad], psi_dot [n] [rad/s]) (absolute angles from the
        downward vertical) at t_eval[0] and sample at t_eval [s]; returns
        ``Trajectory(t_eval, x)`` with x (len(t_eval), 2n) absolute angles and velocities.
        With motor lag x0 may end with tau_m(t0) [N m] (default M_e(t0), as analytic) and x
        has 2n + 1 columns, the last the drive torque tau_m.

        The solver restarts at the forcing's switching instants. Raises
        ``analytic.IntegrationError`` (``.partial`` = the samples so far) if it fails.
        """
        t_eval, x0 = self._check_inputs(x0, t_eval)
        n = self.n_links
        self._settings.timeIntegration.absoluteTolerance = self.atol
        t0, tf = float(t_eval[0]), float(t_eval[-1])
        forcing = self.model.forcing
        lag = self._lag_on
        if lag and x0.size == 2 * n:
            x0 = np.append(x0, forcing.value(t0))  # the lagged drive starts at tau_m(t0) = M_e(t0)
        out = np.full((t_eval.size, x0.size), np.nan)
        out[t_eval == t0] = x0
        cuts = np.concatenate([[t0], forcing.switch_times(t0, tf), [tf]])
        self._set_initial_state(relative_from_absolute(x0[:n]), relative_from_absolute(x0[n:2 * n]))
        tau_m = float(x0[2 * n]) if lag else 0.0
        h0, n_fev = 1e-4, 0
        for a, b in zip(cuts[:-1], cuts[1:]):
            if not b > a:
                continue
            tau_seg = forcing.segment_value(a, b)
            if lag:
                c = tau_m - float(self._drive_steady(a, tau_seg))
                self._set_lag_transient(float(a), c)
            try:
                rec = self._run_segment(float(a), float(b), tau_seg, h0)
                self._continue_from_end(b)
            except (IntegrationError, RuntimeError, exu.ExudynError) as exc:
                raise _with_partial(IntegrationError(str(exc)), t_eval, out, n_fev) from exc
            n_fev += 7 * (rec.t.size - 1 + rec.rejected) + 1
            _sample_segment(rec, t_eval, out, float(a), float(b))
            if lag:
                tau_m = self._sample_drive(t_eval, out, float(a), float(b), tau_seg, c)
            h0 = float(np.diff(rec.t[-3:]).max()) if rec.t.size > 2 else h0  # last full steps
        out[t_eval == t0] = x0  # exactly (the interpolant went through relative coordinates)
        return Trajectory(t_eval, out, n_fev)

    def _check_inputs(self, x0: ArrayLike, t_eval: ArrayLike) -> tuple[Array, Array]:
        t_eval = np.ascontiguousarray(t_eval, dtype=float)
        if t_eval.ndim != 1 or t_eval.size < 1 or np.any(np.diff(t_eval) < 0):
            raise ValueError("t_eval must be a non-empty, non-decreasing 1-D array")
        x0 = np.ascontiguousarray(x0, dtype=float)
        if x0.shape != (2 * self.n_links,) and x0.shape != (self.n_state,):
            raise ValueError(f"x0 has shape {x0.shape}, expected ({self.n_state},)")
        return t_eval, x0

    def _sample_drive(self, t_eval: Array, out: Array, a: float, b: float, tau_seg: float, c: float) -> float:
        """Write tau_m at the samples in [a, b] into out[:, 2n]; return tau_m(b) [N m]."""
        lag_s = self._effects.lag_s  # type: ignore[union-attr]
        lo = int(np.searchsorted(t_eval, a, side="left"))
        hi = int(np.searchsorted(t_eval, b, side="right"))
        if hi > lo:
            ts = t_eval[lo:hi]
            out[lo:hi, 2 * self.n_links] = self._drive_steady(ts, tau_seg) + c * np.exp(-(ts - a) / lag_s)
        return float(self._drive_steady(b, tau_seg) + c * math.exp(-(b - a) / lag_s))

    def _continue_from_end(self, b: float) -> None:
        """Make the solver's end state (at b [s]) the next run's initial state."""
        q_end = np.asarray(self.mbs.systemData.GetODE2Coordinates())
        q_t_end = np.asarray(self.mbs.systemData.GetODE2Coordinates_t())
        if not (np.all(np.isfinite(q_end)) and np.all(np.isfinite(q_t_end))):
            raise IntegrationError(f"Exudyn: non-finite state at t = {b:.6g} s")
        self._set_initial_state(q_end, q_t_end)


def _sample_segment(rec: SegmentRecord, t_eval: Array, out: Array, a: float, b: float) -> None:
    """Write the samples of t_eval in [a, b] into out (absolute angles, velocities)."""
    lo = int(np.searchsorted(t_eval, a, side="left"))
    hi = int(np.searchsorted(t_eval, b, side="right"))
    if hi <= lo:
        return
    n = rec.q.shape[1]
    psi, omega = quintic_hermite(
        t_eval[lo:hi], rec.t, absolute_from_relative(rec.q), absolute_from_relative(rec.q_t),
        absolute_from_relative(rec.q_tt),
    )
    out[lo:hi, :n] = psi
    out[lo:hi, n:2 * n] = omega


def _with_partial(err: IntegrationError, t_eval: Array, out: Array, n_fev: int) -> IntegrationError:
    """Attach the samples computed so far (``err.partial``), as ``analytic.integrate`` does."""
    done = np.all(np.isfinite(out), axis=1)
    m = t_eval.size if done.all() else int(np.argmin(done))
    err.partial = Trajectory(t_eval[:m].copy(), out[:m].copy(), n_fev)  # type: ignore[attr-defined]
    return err
