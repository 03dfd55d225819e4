"""The generalized forces of the Exudyn chain: joint resistance, drive, model effects.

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
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable

import exudyn as exu
import numpy as np
from numpy.typing import ArrayLike

from analytic import ChainModel
from analytic.dynamics import Effects

TWO_OVER_PI = 2.0 / math.pi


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
