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
        r = model.resistance
        q, w, ph = model.forcing.sine_parameters()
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


def _check_supported(model: ChainModel) -> None:
    effects = getattr(model, "effects", None)
    if effects is not None and getattr(effects, "active", False):
        raise NotImplementedError("ExudynChain models eq. 3 and the forcing only; model.effects must be off")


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

    @classmethod
    def build(cls, mbs: Any, p: ForceParameters) -> "SymbolicForce":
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

    def update(self, p: ForceParameters) -> None:
        """Change the parameters in place (named variables of the expression tree)."""
        for k, val in p.values().items():
            self.variables[k].SetValue(float(val))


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
    """

    #: the model's number of links fixes the tree; set_model with another n rebuilds
    n_links: int
    #: number of DOPRI5 runs (one per forcing segment) since construction
    n_solves: int
    #: number of solver steps (accepted + rejected) since construction
    n_steps: int
    #: True if the symbolic user function is in use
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
        _check_supported(model)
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
        self.symbolic = False
        if self._want_symbolic:
            try:
                self._symbolic_force = SymbolicForce.build(mbs, self._force)
                mbs.SetObjectParameter(self._tree, "forceUserFunction", self._symbolic_force.function)
                self.symbolic = True
            except Exception as exc:  # pragma: no cover - builds without exudyn.symbolic
                warnings.warn(f"symbolic user function unavailable ({exc}); using the Python one", RuntimeWarning)
        if not self.symbolic:
            mbs.SetObjectParameter(self._tree, "forceUserFunction", python_force_function(self._force))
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
        """
        _check_supported(model)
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
        if self._symbolic_force is not None:
            self._symbolic_force.update(self._force)
        self.model, self.physical = model, physical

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
        psi_ddot = T M_tree(q)^{-1} f_tree(q, q_dot, t)."""
        n = self.n_links
        x = np.asarray(x, dtype=float)
        self._set_initial_state(relative_from_absolute(x[:n]), relative_from_absolute(x[n:]))
        self._set_segment(float(t), float(t) + 1.0, self.model.forcing.segment_value(t, t), 1e-4)
        if not self._solver.InitializeSolver(self.mbs, self._settings):
            raise RuntimeError("Exudyn: InitializeSolver failed")
        try:
            acc = self._initial_acceleration()
        finally:
            self._solver.FinalizeSolver(self.mbs, self._settings)
        return np.concatenate([x[n:], absolute_from_relative(acc)])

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

        The solver restarts at the forcing's switching instants. Raises
        ``analytic.IntegrationError`` (``.partial`` = the samples so far) if it fails.
        """
        t_eval, x0 = self._check_inputs(x0, t_eval)
        n = self.n_links
        self._settings.timeIntegration.absoluteTolerance = self.atol
        out = np.full((t_eval.size, 2 * n), np.nan)
        t0, tf = float(t_eval[0]), float(t_eval[-1])
        out[t_eval == t0] = x0
        forcing = self.model.forcing
        cuts = np.concatenate([[t0], forcing.switch_times(t0, tf), [tf]])
        self._set_initial_state(relative_from_absolute(x0[:n]), relative_from_absolute(x0[n:]))
        h0, n_fev = 1e-4, 0
        for a, b in zip(cuts[:-1], cuts[1:]):
            if not b > a:
                continue
            try:
                rec = self._run_segment(float(a), float(b), forcing.segment_value(a, b), h0)
                self._continue_from_end(b)
            except (IntegrationError, RuntimeError, exu.ExudynError) as exc:
                raise _with_partial(IntegrationError(str(exc)), t_eval, out, n_fev) from exc
            n_fev += 7 * (rec.t.size - 1 + rec.rejected) + 1
            _sample_segment(rec, t_eval, out, float(a), float(b))
            h0 = float(np.diff(rec.t[-3:]).max()) if rec.t.size > 2 else h0  # last full steps
        out[t_eval == t0] = x0  # exactly (the interpolant went through relative coordinates)
        return Trajectory(t_eval, out, n_fev)

    def _check_inputs(self, x0: ArrayLike, t_eval: ArrayLike) -> tuple[Array, Array]:
        t_eval = np.ascontiguousarray(t_eval, dtype=float)
        if t_eval.ndim != 1 or t_eval.size < 1 or np.any(np.diff(t_eval) < 0):
            raise ValueError("t_eval must be a non-empty, non-decreasing 1-D array")
        x0 = np.ascontiguousarray(x0, dtype=float)
        if x0.shape != (2 * self.n_links,):
            raise ValueError(f"x0 has shape {x0.shape}, expected ({2 * self.n_links},)")
        return t_eval, x0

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
    out[lo:hi, n:] = omega


def _with_partial(err: IntegrationError, t_eval: Array, out: Array, n_fev: int) -> IntegrationError:
    """Attach the samples computed so far (``err.partial``), as ``analytic.integrate`` does."""
    done = np.all(np.isfinite(out), axis=1)
    m = t_eval.size if done.all() else int(np.argmin(done))
    err.partial = Trajectory(t_eval[:m].copy(), out[:m].copy(), n_fev)  # type: ignore[attr-defined]
    return err
