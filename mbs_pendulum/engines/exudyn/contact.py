"""Rigid limiters in Exudyn: a penalty contact force added to the kinematic tree's user force.

Law
---
For every contact of ``analytic.limiters`` (gap g(psi), Jacobian J, see there) with
penetration delta = -g > 0 and penetration rate delta_dot = -J psi_dot,

    F = max(0, k delta + c delta_dot)            [N, or N m for an angle stop]
    c = 2 zeta(e) sqrt(k m_eff),  m_eff = 1 / (J M(psi)^-1 J^T)   [kg or kg m^2]

acting along +J^T on the absolute angles (Q_psi = J^T F), i.e. on the tree's relative
coordinates Q_q = T^T Q_psi, (Q_q)_j = sum_{i>=j} (Q_psi)_i. The damping ratio zeta(e) is
chosen so that the clamped linear spring-damper alone (m_eff, k, c; no other force during
the contact) returns exactly the restitution coefficient e: the body leaves when the clamped
force reaches zero, at delta > 0, with -delta_dot = e v0 (``damping_ratio``). This clamped
law gives zeta(0.5) = 0.255 (the unclamped formula zeta = -ln e / sqrt(pi^2 + ln^2 e) gives
0.215, i.e. e_eff = 0.54 with the clamp); e = 0 is not reachable with a finite damper: zeta is capped at ZETA_MAX = 5 (e_eff 0.009;
the damper force at first touch, 2 zeta sqrt(k m_eff) v0, is then 10x the spring scale; the
jump can still drive the explicit solver to its minimum step at a first touch, which Exudyn
reports as a warning and continues; larger caps make that the rule).

As k -> infinity the contact lasts ~ pi sqrt(m_eff / k) and the other forces do nothing
during it, so the motion converges to Newton's restitution law of ``analytic.events`` (the
trajectory error of a bounce scales with the contact duration, ~ k^-1/2; a resting contact
sits at the static deflection ~ lambda / k).

Implementation: ``ExudynContactChain`` subclasses ``ExudynChain`` (joint resistance, forcing
and effects as there, symbolic where it can) and adds the contact forces as a second user
force on the tree's coordinates: an ``ObjectGenericODE2`` on the tree's node whose Python
``forceUserFunction`` calls the compiled ``penalty_force`` (the gap, Jacobian and Cholesky
kernels of ``analytic.constrained``). Measured per call with C1 and one barrier: 2.2 us in
contact (2.0 us off), against 19.7 us for the same law in Python with numpy added to the
Python joint force function. Load-dependent friction is not supported (its bearing loads
would miss the contact reactions).

Solver: explicit and adaptive, ODE23 at tolerance ``CONTACT_ATOL`` = 1e-6 with steps of at
most ``CONTACT_MAX_STEP_S`` (DOPRI5 at tighter tolerances). An implicit solver
(generalized-alpha, fixed step) was tried: it needs h <= 1e-4 s to follow the impacts
(fig3_periodic, 2 s: h = 1e-3 s gives 0.24 rad error, 3e-4 s 7e-3 rad), i.e. more steps
than the explicit solver's stability limit in contact.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Any, Callable

import exudyn as exu
import numba as nb
import numpy as np
from exudyn.itemInterface import ObjectGenericODE2

from analytic import ChainModel, PhysicalChain, Trajectory
from analytic.constrained import chol, chol_solve, gap
from analytic.limiters import Contact, pack

from .chain import ExudynChain
from .kinematics import Array

ZETA_MAX = 5.0

#: Solver tolerance of limiter runs [rad, rad/s] (ODE23's absoluteTolerance, ``ExudynChain``).
#: The penalty model's own error is far larger (~ k^-1/2). Measured against a DOPRI5 run at
#: 1e-10 (max angle difference; in brackets the model's error vs the event-driven reference):
#: fig3_periodic first 10 s 8.8e-6 rad [4.5e-3], fig3_chaotic first 5 s 5.5e-5 [2.7e-3],
#: c1_stop first 5 s 3.3e-5 [3.7e-2], piston 6e-7 [2.0e-4] (k = 1e8 N/m).
CONTACT_ATOL = 1e-6
#: Largest solver step of limiter runs [s] (off contact the tolerance sets smaller steps anyway).
CONTACT_MAX_STEP_S = 1e-2
#: Right-hand-side evaluations per step of the explicit solvers used here (Exudyn evaluates
#: every stage). At tolerances >= CONTACT_ATOL the contact runs use ODE23: in contact the
#: step is set by the damper's stability limit (|lambda| ~ c / m_eff), which ODE23 covers
#: with fewer evaluations (200 s of fig3_periodic at 1e-6: 14.3 s CPU vs 16.3 s for DOPRI5);
#: below it DOPRI5 (fifth order: ODE23 then needs many more steps).
STAGES = {exu.DynamicSolverType.DOPRI5: 7, exu.DynamicSolverType.ODE23: 4}


@lru_cache(maxsize=256)
def restitution_of_damping(zeta: float) -> float:
    """e of the clamped linear spring-damper (unit mass and stiffness) with damping ratio zeta."""
    from scipy.integrate import solve_ivp

    if zeta <= 0.0:
        return 1.0

    def ev(t: float, y: np.ndarray) -> float:
        return y[0] + 2.0 * zeta * y[1]

    ev.terminal = True  # type: ignore[attr-defined]
    ev.direction = -1  # type: ignore[attr-defined]
    t_end = 20.0 + 40.0 * zeta
    sol = solve_ivp(lambda t, y: [y[1], -y[0] - 2.0 * zeta * y[1]], (0.0, t_end), [0.0, 1.0], events=ev,
                    rtol=1e-12, atol=1e-14, max_step=0.05)
    return float(-sol.y_events[0][0][1]) if sol.t_events[0].size else 0.0


@lru_cache(maxsize=256)
def damping_ratio(e: float) -> float:
    """zeta with restitution_of_damping(zeta) = e (zeta = ZETA_MAX for e below its e_eff)."""
    from scipy.optimize import brentq

    if e >= 1.0:
        return 0.0
    if e <= restitution_of_damping(ZETA_MAX):
        return ZETA_MAX
    return float(brentq(lambda z: restitution_of_damping(z) - e, 0.0, ZETA_MAX, xtol=1e-13))


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True)
def penalty_force(y: Array, G: Array, K: Array, zeta: Array, k: Array, J: Array, M: Array, x: Array,
                  Q: Array) -> int:
    """The penalty contact forces (module docstring) on the tree's relative coordinates.

    y (2n,) holds the tree's (q, q_dot) [rad, rad/s] and is turned in place into the absolute
    (psi, psi_dot), psi_i = q_1 + ... + q_i; G the packed contacts (``pack``), K the
    lumped inertia matrix [kg m^2] (M(psi) = K cos(psi_i - psi_j)), zeta [-] and k [N/m or
    N m/rad] per contact; J, x (n,) and M (n, n) are scratch. Writes Q_q = T^T J^T F [N m]
    into Q (n,) and returns the number of contacts with a positive force (Q is zero if none)."""
    n = J.size
    for i in range(1, n):
        y[i] += y[i - 1]
        y[n + i] += y[n + i - 1]
    for i in range(n):
        Q[i] = 0.0
    hits = 0
    for j in range(G.shape[0]):
        g, gd, _ = gap(G, j, n, y, J)
        if g >= 0.0:
            continue
        for a in range(n):
            for b in range(n):
                M[a, b] = K[a, b] * np.cos(y[a] - y[b])
            x[a] = J[a]
        chol(M, n)
        chol_solve(M, n, x)
        jmj = 0.0
        for a in range(n):
            jmj += J[a] * x[a]
        force = k[j] * (-g) + 2.0 * zeta[j] * np.sqrt(k[j] / jmj) * (-gd)  # m_eff = 1 / (J M^-1 J^T)
        if force <= 0.0:
            continue
        hits += 1
        acc = 0.0
        for a in range(n - 1, -1, -1):  # (T^T Q_psi)_a = sum_{i >= a} (Q_psi)_i
            acc += J[a] * force
            Q[a] += acc
    return hits


def contact_force_function(contacts: list[Contact], K: np.ndarray,
                           stiffness: np.ndarray) -> tuple[Callable[..., Array], dict[str, Any]]:
    """The penalty contact forces (module docstring) as the ``forceUserFunction`` of an
    ``ObjectGenericODE2`` on the tree's node, evaluated by the compiled ``penalty_force``.

    Returns the function, (mbs, t, itemNumber, q, q_t) -> Q_q [N m] (n,), and a dict of
    counters (calls; in_contact: contact forces applied).
    """
    n = K.shape[0]
    G = np.ascontiguousarray(pack(contacts, n))
    zeta = np.array([damping_ratio(float(c.restitution)) for c in contacts])
    k = np.asarray(stiffness, float).copy()
    K = np.ascontiguousarray(K, dtype=float)
    y, J, x, Q, M = np.zeros(2 * n), np.zeros(n), np.zeros(n), np.zeros(n), np.zeros((n, n))
    zero = np.zeros(n)
    stats = {"calls": 0, "in_contact": 0}

    def force(mbs: Any, t: float, itemNumber: int, q: list[float], q_t: list[float]) -> Array:
        stats["calls"] += 1
        y[:n] = q
        y[n:] = q_t
        hits = penalty_force(y, G, K, zeta, k, J, M, x, Q)
        if hits:
            stats["in_contact"] += hits
            return Q
        return zero

    return force, stats


class ExudynContactChain(ExudynChain):
    """``ExudynChain`` with penalty contacts for the limiters (module docstring).

    ``stiffness`` [N/m] for point contacts (line, slot), ``angle_stiffness`` [N m/rad] for
    angle stops (default: ``stiffness``). The contact forces are a second user force on the
    tree's coordinates (an ``ObjectGenericODE2`` on its node, the compiled kernel behind a
    Python function); joint resistance, forcing and effects are the base chain's (symbolic
    where it can). The solver runs at tolerance ``rtol`` [rad, rad/s] (default
    ``CONTACT_ATOL``; ``atol`` as the base), its largest step ``max_step_s`` [s] (default
    ``CONTACT_MAX_STEP_S``; None: the segment); ``solver`` "ODE23" or "DOPRI5" (default: ODE23
    at tolerances >= CONTACT_ATOL, DOPRI5 below, see ``STAGES``).
    """

    def __init__(self, model: ChainModel, physical: PhysicalChain | None = None,
                 contacts: list[Contact] | tuple = (), *, stiffness: float = 1e6,
                 angle_stiffness: float | None = None, rtol: float = CONTACT_ATOL, atol: float | None = None,
                 max_step_s: float | None = CONTACT_MAX_STEP_S, symbolic: bool = True,
                 solver: str | None = None) -> None:
        tol = rtol if atol is None else atol
        if solver is None:
            solver = "ODE23" if tol >= CONTACT_ATOL else "DOPRI5"
        self.solver_type = getattr(exu.DynamicSolverType, solver)
        if self.solver_type not in STAGES:
            raise ValueError(f"solver must be one of {[t.name for t in STAGES]}, not {solver!r}")
        self.stages_per_step = STAGES[self.solver_type]
        self.contacts = list(contacts)
        ks = float(stiffness)
        ka = float(angle_stiffness if angle_stiffness is not None else stiffness)
        if not (ks > 0 and ka > 0):
            raise ValueError("contact stiffness must be > 0")
        self.stiffness = np.array([ka if c.kind == "angle" else ks for c in self.contacts])
        self.contact_stats: dict[str, Any] = {}
        self._contact_fn: Any = None
        self._max_step_s = max_step_s
        super().__init__(model, physical, symbolic=symbolic, rtol=rtol, atol=atol)

    def _set_segment(self, a: float, b: float, tau: float, h0: float, piece: np.ndarray | None = None) -> None:
        """As the base, with the largest step limited to max_step_s (numberOfSteps = span / h_max)."""
        super()._set_segment(a, b, tau, h0, piece)
        if self._max_step_s is not None:
            self._settings.timeIntegration.numberOfSteps = max(1, int(math.ceil((b - a) / self._max_step_s)))

    def _contact_function(self) -> Any:
        """A new contact user function for the model in use (kept alive, counters reset)."""
        fn, stats = contact_force_function(self.contacts, self.model.lumped.K, self.stiffness)
        self.contact_stats = stats
        self._contact_fn = fn
        return fn

    def _add_items(self) -> None:
        self._contact_item = self.mbs.AddObject(ObjectGenericODE2(
            nodeNumbers=[self._node], forceUserFunction=self._contact_function()))

    def _install_effect_force(self, effects: Any) -> None:
        if effects.load:  # its bearing loads would miss the contact reactions (not in the tree's LHS)
            raise NotImplementedError("limiter contact with load-dependent friction is not supported")
        super()._install_effect_force(effects)

    def set_model(self, model: ChainModel, physical: PhysicalChain | None = None) -> None:
        n = self.n_links
        super().set_model(model, physical)
        if model.n_links == n:  # else _build made the contact function of the new model
            self.mbs.SetObjectParameter(self._contact_item, "forceUserFunction", self._contact_function())


def simulate_contact(model: ChainModel, physical: PhysicalChain | None, contacts: list[Contact], x0: np.ndarray,
                     t_eval: np.ndarray, stiffness: float = 1e6, angle_stiffness: float | None = None,
                     atol: float = 1e-10) -> Trajectory:
    """One run of the penalty model (convenience)."""
    ch = ExudynContactChain(model, physical, contacts, stiffness=stiffness, angle_stiffness=angle_stiffness,
                            rtol=atol)
    return ch.simulate(x0, t_eval)


def post_impact_ratio(traj: Trajectory, B: float, Mg: float, stop_angle: float, side: str = "min") -> list[float]:
    """Effective restitution of each bounce of a frictionless single pendulum on an angle stop:
    e_k = sqrt(T_after / T_before) with T = E - V(stop) the kinetic energy the free motion would
    have at the stop (E = B psi_dot^2 / 2 + Mg (1 - cos psi) conserved off contact)."""
    psi, om = traj.psi[:, 0], traj.omega[:, 0]
    g = psi - stop_angle if side == "min" else stop_angle - psi
    E = 0.5 * B * om**2 + Mg * (1 - np.cos(psi))
    Tstop = E - Mg * (1 - math.cos(stop_angle))
    free = g > 0
    out = []
    i = 0
    N = psi.size
    while i < N - 1:
        if free[i] and not free[i + 1]:
            j = i + 1
            while j < N and not free[j]:
                j += 1
            if j >= N:
                break
            if Tstop[i] > 0:
                out.append(float(math.sqrt(max(Tstop[j], 0.0) / Tstop[i])))
            i = j
        else:
            i += 1
    return out


def penetration_mask(contacts: list[Contact], traj: Trajectory) -> np.ndarray:
    """(samples, contacts) bool: the penalty model's contact is compressed (g < 0) at the sample."""
    psi = traj.psi
    if not contacts:
        return np.zeros((len(psi), 0), bool)
    return np.array([[c.gap(p) < 0.0 for c in contacts] for p in psi], dtype=bool)
