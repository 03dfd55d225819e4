"""The pendulum chain in Exudyn: an ObjectKinematicTree run by the adaptive DOPRI5 solver.

The tree and its coordinates: ``kinematics``; the generalized forces (joint resistance,
drive, effects): ``forces``; unilateral limiters as penalty contacts: ``contact``.

Integration and output
----------------------
Each segment between switches is one DOPRI5 run (``solver_type``: the contact chain of
``contact`` runs ODE23 at its default tolerance, whose last stage is also at the step's
end: its stored q_ddot matches ``rhs`` to 2e-15). Sensors store (q, q_dot, q_ddot) after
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
from typing import Any, Callable

import exudyn as exu
import numpy as np
from exudyn.itemInterface import NodeGenericODE2, ObjectGenericODE2, ObjectKinematicTree, SensorNode
from numpy.typing import ArrayLike

from analytic import (
    ChainModel,
    IntegrationError,
    PhysicalChain,
    Trajectory,
    physical_from_lumped,
)

from .forces import EffectParameters, ForceParameters
from .kinematics import (
    Array,
    TreeParameters,
    absolute_from_relative,
    check_physical,
    relative_from_absolute,
)
from .output import SegmentRecord, sample_segment, with_partial
from .presliding import add_state_items, state_reader
from .python_forces import python_effect_force_function, python_force_function
from .step_hook import StepHook
from .symbolic_forces import SymbolicForce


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
    #: number of solver runs (one per forcing segment) since construction
    n_solves: int
    #: number of solver steps (accepted + rejected) since construction
    n_steps: int
    #: True if the symbolic user function is in use (False with load-dependent friction or a
    #: recorded pressure table)
    symbolic: bool
    #: the adaptive explicit solver, and its right-hand-side evaluations per step (Exudyn
    #: evaluates every stage, FSAL included)
    solver_type: Any = exu.DynamicSolverType.DOPRI5
    stages_per_step: int = 7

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
        self._hook: StepHook | None = None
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
        self._installed: tuple[str, ...] | None = None
        self.symbolic = False
        self._z_node = None  # the presliding friction's states z (ODE1 coordinates, ``presliding``)
        self._z_reader = None
        if model.effects is not None and model.effects.joint_states:
            self._z_node, _ = add_state_items(mbs, self._node, n, lambda: self._effects)
            self._z_reader = state_reader(mbs, self._z_node)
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
        self._rotor = None  # the rotor couplings' constant mass matrix (``forces``), if any
        if model.coupling_kgm2 is not None:
            self._rotor = mbs.AddObject(ObjectGenericODE2(
                nodeNumbers=[self._node], massMatrix=exu.MatrixContainer(_rotor_mass(model)),
                stiffnessMatrix=exu.MatrixContainer(np.zeros((n, n))),
                dampingMatrix=exu.MatrixContainer(np.zeros((n, n))),
            ))
        self._add_items()
        mbs.Assemble()
        self._settings = self._make_settings()
        self._solver = exu.MainSolverExplicit()

    def _add_items(self) -> None:
        """Add further Exudyn items to ``self.mbs`` before it is assembled (none here)."""

    def _make_settings(self) -> Any:
        s = exu.SimulationSettings()
        s.timeIntegration.solverType = self.solver_type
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
        states = model.effects is not None and model.effects.joint_states
        if (model.n_links != self.n_links or (model.coupling_kgm2 is None) != (self._rotor is None)
                or states != (self._z_node is not None)):
            self._build(model, physical)
            return
        if self._rotor is not None:
            self.mbs.SetObjectParameter(self._rotor, "massMatrix", exu.MatrixContainer(_rotor_mass(model)))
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

        Symbolic for the joint and link terms, the motor lag and the gas law; Python with a
        bearing term (load friction), a recorded pressure table or when symbolic=False. One function per set of effects that are on,
        built on first use and kept.
        """
        if self._effects is None:
            self._effects = effects
        else:
            self._effects.assign(effects)
        e = self._effects
        key: Any = e.signature if (self._want_symbolic and not e.load and not e.gas_table and not e.states) else "python"
        fn = self._effect_forces.get(key)
        if fn is None and key != "python":
            try:
                fn = SymbolicForce.build(self.mbs, self._force, e)
            except Exception as exc:  # pragma: no cover - builds without exudyn.symbolic
                warnings.warn(f"symbolic user function unavailable ({exc}); using the Python one", RuntimeWarning)
                key = "python"
                fn = self._effect_forces.get(key)
        if fn is None:
            fn = python_effect_force_function(self._force, e, self._tree, self._z_reader)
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
        return self._installed is not None and "lag" in self._installed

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
        M = np.asarray(solver.GetSystemMassMatrix())
        return np.linalg.solve(M, np.asarray(solver.GetSystemResidual())[:M.shape[0]])  # ODE2 first, then ODE1

    def _set_segment(self, a: float, b: float, tau: float, h0: float, piece: Array | None = None) -> None:
        """Solver span [a, b] [s], jointForceVector (tau, 0, ...) [N m], first step h0 [s]; with
        ``piece`` = (A, B) of a joint-torque input (``forcing.input_pieces``), its joint
        torques T^T A joined to the force vector and the slope T^T B (t - a) in the user function."""
        n = self.n_links
        force = np.zeros(n)
        force[0] = tau
        slope = np.zeros(n)
        if piece is not None and piece.size:
            force += np.cumsum(piece[n - 1::-1])[::-1]  # tau = T^T Q: sum_{i >= j} Q_i
            slope = np.cumsum(piece[:n - 1:-1])[::-1]
        self.mbs.SetObjectParameter(self._tree, "jointForceVector", [float(v) for v in force])
        if np.any(slope) or np.any(self._force.slope):
            self._set_slope(slope, a)
        ti = self._settings.timeIntegration
        ti.startTime = a
        ti.endTime = b
        ti.initialStepSize = min(h0, b - a)

    def _set_slope(self, slope: Array, t_ref: float) -> None:
        """The input's slope on the tree's coordinates [N m/s] from t_ref [s] (``forces``)."""
        self._force.slope, self._force.t_ref = [float(v) for v in slope], float(t_ref)
        for fn in (self._symbolic_force, self._active_symbolic):
            if fn is not None:
                for j, b in enumerate(self._force.slope):
                    fn.variables[f"inB{j}"].SetValue(b)
                fn.variables["inT"].SetValue(self._force.t_ref)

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
        piece = self.model.forcing.input_pieces(np.array([float(t), float(t)]), n)[0]
        self._set_segment(float(t), float(t) + 1.0, tau_seg, 1e-4, piece)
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

    def _run_segment(self, a: float, b: float, tau: float, h0: float, piece: Array | None = None) -> SegmentRecord:
        """One solver run on [a, b] with jointForceVector (tau, 0, ...) and the input's ``piece``
        (``_set_segment``); start from the initial state."""
        mbs, s, solver = self.mbs, self._settings, self._solver
        self._set_segment(a, b, tau, h0, piece)
        if not solver.InitializeSolver(mbs, s):
            raise IntegrationError(f"Exudyn: InitializeSolver failed at t = {a:.6g} s")
        a0 = self._initial_acceleration()
        try:
            ok = solver.SolveSteps(mbs, s)
        finally:
            solver.FinalizeSolver(mbs, s)
        if self._hook is not None:
            self._hook.reraise()  # Ctrl-C inside the run (the hook stopped the solver)
        self.n_solves += 1
        rejected = int(solver.it.rejectedAutomaticStepSizeSteps)
        d = [np.asarray(mbs.GetSensorStoredData(k)) for k in self._sensors]
        t, q, q_t, q_tt = d[0][:, 0], d[0][:, 1:], d[1][:, 1:], d[2][:, 1:].copy()
        q_tt[0] = a0  # the solver stores zeros before the first step
        self.n_steps += t.size - 1 + rejected
        if not ok:
            raise IntegrationError(f"Exudyn: {self.solver_type.name} failed in {a:.6g}..{b:.6g} s")
        keep = np.concatenate([[True], np.diff(t) > 0.0])  # drop repeated rows, if any
        if keep.sum() < 2:
            raise IntegrationError(f"Exudyn: no step taken in {a:.6g}..{b:.6g} s")
        return SegmentRecord(t[keep], q[keep], q_t[keep], q_tt[keep], rejected)

    def simulate(self, x0: ArrayLike, t_eval: ArrayLike,
                 progress: Callable[[float], None] | None = None) -> Trajectory:
        """Integrate from x0 = (psi [n] [rad], psi_dot [n] [rad/s]) (absolute angles from the
        downward vertical) at t_eval[0] and sample at t_eval [s]; returns
        ``Trajectory(t_eval, x)`` with x (len(t_eval), 2n) absolute angles and velocities.
        With motor lag x0 may end with tau_m(t0) [N m] (default M_e(t0), as analytic) and x
        has 2n + 1 columns, the last the drive torque tau_m.

        The solver restarts at the forcing's switching instants. ``progress(t)`` is called
        before every solver step tried, with the time it aims at [s] (``step_hook``; the
        samples are the same with or without it). Raises ``analytic.IntegrationError``
        (``.partial`` = the samples so far) if it fails.
        """
        self._hook = StepHook(progress) if progress is not None else None
        if self._hook is not None:
            self.mbs.SetPreStepUserFunction(self._hook)
        try:
            return self._simulate(x0, t_eval)
        finally:
            if self._hook is not None:
                self.mbs.SetPreStepUserFunction(0)
                self._hook = None

    def _simulate(self, x0: ArrayLike, t_eval: ArrayLike) -> Trajectory:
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
        inputs = forcing.input_pieces(cuts, n)
        self._set_initial_state(relative_from_absolute(x0[:n]), relative_from_absolute(x0[n:2 * n]))
        if self._z_node is not None:  # the presliding states: relaxed, as analytic starts them
            self.mbs.systemData.SetODE1Coordinates([0.0] * n, configuration=exu.ConfigurationType.Initial)
        tau_m = float(x0[2 * n]) if lag else 0.0
        h0, n_fev = 1e-4, 0
        for k, (a, b) in enumerate(zip(cuts[:-1], cuts[1:])):
            if not b > a:
                continue
            tau_seg = forcing.segment_value(a, b)
            if lag:
                c = tau_m - float(self._drive_steady(a, tau_seg))
                self._set_lag_transient(float(a), c)
            try:
                rec = self._run_segment(float(a), float(b), tau_seg, h0, inputs[k])
                self._continue_from_end(b)
            except (IntegrationError, RuntimeError, exu.ExudynError) as exc:
                raise with_partial(IntegrationError(str(exc)), t_eval, out, n_fev) from exc
            n_fev += self.stages_per_step * (rec.t.size - 1 + rec.rejected) + 1
            sample_segment(rec, t_eval, out, float(a), float(b))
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
        if self._z_node is not None:
            z_end = list(self.mbs.systemData.GetODE1Coordinates())
            self.mbs.systemData.SetODE1Coordinates(z_end, configuration=exu.ConfigurationType.Initial)


def _rotor_mass(model: ChainModel) -> Array:
    """T^T R T [kg m^2]: the rotor couplings R of the mass matrix on the absolute angles
    (``effects.rotor_inertia``) on the tree's relative coordinates (psi = T q)."""
    n = model.n_links
    R = np.zeros((n, n))
    c = model.coupling_kgm2
    for j in range(1, n):
        R[j - 1, j] = R[j, j - 1] = c[j]
    T = np.tril(np.ones((n, n)))
    return T.T @ R @ T
