"""The generalized forces of the Exudyn chain: joint resistance, drive, model effects, gas load.

This module: their parameters in the engine's form (``ForceParameters``, ``EffectParameters``);
the user functions that evaluate them are ``python_forces`` (Python) and ``symbolic_forces``
(``exudyn.symbolic``, C++-evaluated).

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
Each effect of the registry (``mbs_pendulum.effects``) writes its term once
(``Effect.torque``); here it is evaluated on Exudyn symbolic expressions (C++-evaluated) or,
in the Python user function, on floats. With w_j = q_dot_j, phi_j = q_j and psi_dot_i =
q_dot_1 + ... + q_dot_i, the terms enter Q with the signs of ``analytic.dynamics``: a joint
term M_Rj acts on q_j directly, Q_j -= M_Rj; a torque tau_i on the ABSOLUTE angle i (a link
term) maps to Q = T^T tau, Q_j += sum_{i>=j} tau_i. For the library:

    Stribeck    Q_j -= Ts_j exp(-(w_j / vs_j)^2) (2/pi) arctan(eps_j w_j)     [symbolic]
    stiffness   Q_j -= k_j (q_j - phi0_j)                                     [symbolic]
    air drag    Q_j += sum_{i>=j} -kd_i |psi_dot_i| psi_dot_i                 [symbolic]
    motor lag   the drive torque on q_1 is tau_m(t) instead of M_e(t)       [symbolic, closed form]
    load fric.  Q_j -= mu_j |F_j| (2/pi) arctan(eps_j w_j)                    [Python: a bearing term]

An effect that is on enters the expression for every joint/link (a zero amplitude gives a
zero term; its shape coefficients are 1 there, so there is no 0/0); with no effect on, the
user function is exactly the one above.

Motor lag (``effects.motor_lag``), tau_m' = (M_e(t) - tau_m) / T_lag: the ODE is linear and
its solution on a segment between switches closed (the effect's ``steady_sine`` and
``transient``). It is a time function of the user force (the sine variables hold the lagged
sine, plus the transient C exp(-(t - a) / T_lag) with C and a set per segment), not an extra
ODE1 coordinate; tau_m is carried exactly across switches and returned as the last column of
x (2n + 1 columns), like analytic's extra state.

A bearing term (load-dependent friction) takes analytic's one fixed-point step: Q0 = Q without the load term,
the accelerations without it q_ddot0 = -M(q)^{-1} LHS(q, q_dot, t) from the ENGINE
(``mbs.ComputeItem(tree, MassMatrix)`` and ``(tree, ODE2LHS)`` at the solver's stage state;
ODE2LHS calls the user function again, and that nested call returns Q0), psi_ddot0 = T q_ddot0,

    F_j = sum_{i>=j} a_i e''_i + m_j^tail sum_{i<j} l_i e''_i + m_j^tail (0, g),
    e''_i = psi_ddot0_i (cos psi_i, sin psi_i) - psi_dot_i^2 (sin psi_i, -cos psi_i),

with a_i = M_i / g (M_i of the lumped set), m_j^tail, l_i and g from ``Effects``, and then
Q_j = Q0_j - M_Rj(|F_j|), e.g. mu_j |F_j| (2/pi) arctan(eps_j w_j). It needs the mass matrix,
so with a bearing term on the whole user function is the Python one (``symbolic`` is then False).

Forcing asymmetry (``asymmetry_nm`` of the square wave / recorded control) is part of the
piecewise-constant level tau_seg = ``segment_value`` and needs nothing else.

Recorded joint torques (``analytic.joint_torque``): the solver restarts at every sample; on a
piece from t_ref the input is affine, Q_in = A + B (t - t_ref) on the absolute angles, which
on the tree's coordinates is tau = T^T Q_in (the joint torques themselves): its value at t_ref
joins the jointForceVector and its slope T^T B is the user function's term
Q_j += slope_j (t - t_ref) (named variables, set per piece).

Rotor inertia (``effects.rotor_inertia``): the constant couplings R of the mass matrix on the
absolute angles are an ``ObjectGenericODE2`` on the tree's node with the mass matrix T^T R T
(relative coordinates, psi = T q), which the engine adds to the tree's own.

Gas load (``ChainModel.loads``, ``analytic.gas_load``): its generalised forces on the absolute
angles Q_i = F(p(theta, V)) l_i sin psi_i (Q_3 = -F delta cos psi_3 with a pin offset, and the
crank's load torque), evaluated at psi = cumsum(q), map to the tree's coordinates like a link
term, Q_j += sum_{i>=j} Q_i. In the symbolic user function the law is written in
``exudyn.symbolic`` (``gas_symbolic``, its scalars named variables); in the Python one it is
the compiled law of analytic itself (``gas_load.generalised_forces``). A recorded pressure
table (``analytic.pressure_table``) is a term of the Python user function only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from analytic import ChainModel
from analytic._effect_terms import DRIVE_LAG_FIELD
from analytic.dynamics import Effects

from ...effects import REGISTRY
from ...effects.base import TORQUE_KINDS, Effect
from ...effects.kernel_source import JOINT_STATE
from ...effects.terms import Coefficients
from .gas_symbolic import gas_values, is_table

#: the registry's drive-lag effect (its closed-form response; None: there is none)
DRIVE_LAG = next((e for e in REGISTRY.values() if e.kernel_term == "drive_lag"), None)

TWO_OVER_PI = 2.0 / math.pi


@dataclass
class ForceParameters:
    """Parameters of the generalized force Q (module docstring), SI, as Python floats
    (the Python user function indexes them per call)."""

    dry_torque_nm: list[float]
    eps_s: list[float]
    viscous_nms: list[float]
    sine: tuple[float, float, float] = (0.0, 0.0, 0.0)  # (q_s [N m], omega_s [rad/s], phi_s [rad])
    #: the joint-torque input's slope on the current piece, on the tree's coordinates q [N m/s],
    #: and the piece's start t_ref [s]: Q_j += slope_j (t - t_ref) (its value at t_ref is the
    #: tree's jointForceVector; ``analytic.joint_torque``)
    slope: list[float] = field(default_factory=list)
    t_ref: float = 0.0

    @classmethod
    def from_model(cls, model: ChainModel) -> "ForceParameters":
        """With motor lag, ``sine`` is the lagged drive's steady sine (A, omega, phi - delta)."""
        r = model.resistance
        q, w, ph = model.forcing.sine_parameters()
        lag = float(model.effects.motor_lag_s) if model.effects is not None else 0.0
        if lag > 0.0:
            q, w, ph = DRIVE_LAG.steady_sine(float(q), float(w), float(ph), lag)
        return cls(
            [float(v) for v in r.dry_torque_nm], [float(v) for v in r.eps_s],
            [float(v) for v in r.viscous_nms], (float(q), float(w), float(ph)), [0.0] * model.n_links,
        )

    def assign(self, other: "ForceParameters") -> None:
        """Copy other's values into this instance (user functions hold a reference to it)."""
        self.dry_torque_nm, self.eps_s, self.viscous_nms = other.dry_torque_nm, other.eps_s, other.viscous_nms
        self.sine = other.sine
        self.slope, self.t_ref = list(other.slope), other.t_ref

    def values(self) -> dict[str, float]:
        """Named scalar values, the keys of the symbolic variables."""
        out: dict[str, float] = {}
        for j in range(len(self.dry_torque_nm)):
            out[f"T{j}"] = self.dry_torque_nm[j]
            out[f"eps{j}"] = self.eps_s[j]
            out[f"c{j}"] = self.viscous_nms[j]
        out["qs"], out["ws"], out["phis"] = self.sine
        for j, b in enumerate(self.slope):
            out[f"inB{j}"] = b
        out["inT"] = self.t_ref
        return out


@dataclass
class EffectTerm:
    """One effect of the registry that is on, in the engine's form: its coefficients by
    symbol, one float per joint/link (a shape coefficient is 1 where the term is off, so a
    zero term never divides by zero)."""

    effect: Effect
    coefficients: dict[str, list[float]]
    #: per joint/link: the coefficients as ``torque`` reads them, and whether the term is on
    #: there (built once: the Python user function reads them at every call)
    at: list[Coefficients] = field(init=False, repr=False)
    on_at: list[bool] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        n = len(next(iter(self.coefficients.values())))
        self.at = [Coefficients({k: v[j] for k, v in self.coefficients.items()}) for j in range(n)]
        amps = [c.sym for c in self.effect.kernel_coefficients() if c.amplitude]
        self.on_at = [any(self.coefficients[k][j] != 0.0 for k in amps) for j in range(n)]

    @property
    def kind(self) -> str:
        return str(self.effect.kernel_term)

    def variable_names(self, j: int) -> dict[str, str]:
        """symbol -> name of the Exudyn symbolic variable at joint/link j."""
        return {k: f"{self.effect.name}.{k}{j}" for k in self.coefficients}


@dataclass
class EffectParameters:
    """The effects of ``analytic.dynamics.Effects`` in the engine's form (module docstring),
    SI, as Python floats; ``signature`` (the effects that are on) fixes the structure of the
    user function.

    ``terms``: the joint, link and bearing terms that are on, in registry order. a_i = M_i / g
    [kg m] (lumped M, g of Effects), tail = m_j^tail [kg], ell = l_i [m] (NaN -> 0) as in
    analytic's bearing kernel. ``lag_s`` [s] the motor lag (0: none); ``lag_c`` [N m] and
    ``lag_a`` [s] its transient C exp(-(t - a)/T_lag) on the current segment. ``gas``: the gas
    load's block of analytic's parameter vector (``GasLoad.packed``; None: no gas load).
    """

    terms: list[EffectTerm]
    tail: list[float]
    ell: list[float]
    a: list[float]
    g: float
    lag_s: float
    lag_c: float = 0.0
    lag_a: float = 0.0
    gas: np.ndarray | None = None

    @classmethod
    def from_model(cls, model: ChainModel) -> "EffectParameters | None":
        """None if no effect is on and there is no load; ValueError for an inconsistent Effects
        (as analytic)."""
        e: Effects | None = model.effects
        gas = None if model.loads is None else model.loads.packed(model.n_links)
        if (e is None or not e.active) and gas is None:
            return None
        e = e if e is not None else Effects(model.n_links)
        if e.active:
            e.packed()  # analytic's validation (load friction needs tail masses and lengths)
        terms = []
        for effect in REGISTRY.values():
            if effect.kernel_term not in TORQUE_KINDS + (JOINT_STATE,):
                continue
            if effect.kernel_term == JOINT_STATE and not e.joint_states:
                continue
            coef = effect.kernel_coefficients()
            vals = {c.sym: e.vector(c.kernel_field) for c in coef}
            on = np.zeros(e.n, dtype=bool)
            for c in coef:
                if c.amplitude:
                    on |= vals[c.sym] != 0.0
            if not on.any() and effect.kernel_term != JOINT_STATE:  # a joint-state term runs while given
                continue
            for c in coef:
                if not c.amplitude:
                    vals[c.sym] = np.where(on, vals[c.sym], 1.0)
            terms.append(EffectTerm(effect, {k: _floats(v) for k, v in vals.items()}))
        g = float(e.gravity_mps2)
        lag = float(getattr(e, DRIVE_LAG_FIELD)) if DRIVE_LAG_FIELD is not None else 0.0
        return cls(terms, tail=_floats(e.vector("tail_mass_kg")), ell=_floats(np.nan_to_num(e.vector("length_m"))),
                   a=_floats(np.asarray(model.lumped.M, float) / g), g=g, lag_s=max(lag, 0.0), gas=gas)

    @property
    def load(self) -> bool:
        """A bearing term is on (it needs the engine's accelerations: the Python function)."""
        return any(t.kind == "bearing" for t in self.terms)

    @property
    def lag(self) -> bool:
        return self.lag_s > 0.0

    @property
    def states(self) -> bool:
        """The joint-state term (presliding friction) is in: its states are ODE1 coordinates and
        its torque a term of the Python user function (``presliding``)."""
        return any(t.kind == JOINT_STATE for t in self.terms)

    @property
    def signature(self) -> tuple[str, ...]:
        """Which effects are on (their names, plus "lag" with a motor lag)."""
        return (tuple(t.effect.name for t in self.terms) + (("lag",) if self.lag else ())
                + ((() if self.gas is None else ("gas_table",) if self.gas_table else ("gas",))))

    @property
    def gas_table(self) -> bool:
        """The gas load reads a recorded pressure table (a Python user-function term)."""
        return self.gas is not None and is_table(self.gas, len(self.a))

    def assign(self, other: "EffectParameters") -> None:
        """Copy other's values into this instance (user functions hold a reference to it)."""
        self.__dict__.update(other.__dict__)

    def values(self) -> dict[str, float]:
        """Named scalar values of the symbolic variables of the effects that are on."""
        out: dict[str, float] = {}
        for term in self.terms:
            for j in range(len(self.a)):
                for k, name in term.variable_names(j).items():
                    out[name] = term.coefficients[k][j]
        if self.lag:
            out["lagc"], out["laga"], out["laginv"] = self.lag_c, self.lag_a, 1.0 / self.lag_s
        if self.gas is not None and not self.gas_table:
            out.update(gas_values(self.gas, len(self.a)))
        return out


def _floats(v: ArrayLike) -> list[float]:
    return [float(x) for x in np.asarray(v, float)]

