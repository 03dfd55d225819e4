"""What an effect of the library is: its YAML block, its coefficients and where they go.

An ``Effect`` declares, once,

- its ``name`` (the YAML key under ``effects:`` and the identification term's name) and
  where it acts (``key``: per ``joint`` j, per ``link`` i, or on a ``channel``; a
  ``global_term`` acts once, on the drive of link 1),
- its YAML ``spec`` (a pydantic model, SI units in the field names),
- its ``coefficients``: for each one the identification parameter (name prefix, unit,
  value when the term is off, bounds, typical size), the field of the YAML block and the
  field of ``analytic.dynamics.Effects`` that the kernels read.

- its term in the equations of motion, written once as ``torque(s, c, ops)`` (see
  ``terms``) and of one ``kernel_term`` kind: ``"joint"`` (added to the joint resistance
  M_Rj), ``"link"`` (a torque tau_i on the absolute angle i), ``"bearing"`` (added to M_Rj,
  reads the reaction force |F_j| of the joint), ``"drive_lag"`` (the drive torque becomes a
  first-order-lag state), or None (a measurement or forcing term).

From that declaration the generic methods below build the kernels' ``Effects`` fields from
a config block (``build``), list the terms a config declares with their values
(``declared``), map identified values back to the kernels (``kernel_fields``) and to a YAML
block (``yaml_block``), give the identification parameters (``parameters``) and the
equation-error regressor (``lhs_torques``). ``analytic.codegen`` traces ``torque`` into the
compiled kernels and ``engines.exudyn.forces`` evaluates it as the Exudyn term, so an
effect of a ``joint``, ``link`` or ``bearing`` kind is this one module. An effect whose
coefficients do not live in ``Effects`` (a sensor offset, the drive's asymmetry) overrides
the methods that read or write them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable, ClassVar

import numpy as np

from ..errors import ConfigError
from .terms import NUMPY_OPS, Coefficients, State

if TYPE_CHECKING:
    from analytic import LumpedChain, PhysicalChain
    from analytic.dynamics import Effects

    from ..ident.parameter import Parameter

#: the kinds of term that are a torque written by ``Effect.torque`` (module docstring)
TORQUE_KINDS = ("joint", "link", "bearing")

#: a number, or a function of the model's torque scale t [N m] (its largest dry torque)
Scaled = float | Callable[[float], float]


def _at(v: Scaled, torque_scale: float) -> float:
    return float(v(torque_scale)) if callable(v) else float(v)


@dataclass(frozen=True)
class Coefficient:
    """One coefficient of an effect (SI).

    ``prefix``: the identification name (``Ts`` -> ``Ts1``, ``Ts2`` ... per joint; the whole
    name for a global term); ``kernel_field``: the ``Effects`` attribute the kernels read
    (None: none); ``yaml_field``: the field of the YAML block; ``off``: its value when the
    term is off (the start of identification); ``amplitude``: a non-zero value switches the
    term on (False for shape coefficients such as a Stribeck velocity).
    """

    prefix: str
    unit: str
    yaml_field: str
    kernel_field: str | None = None
    off: float = 0.0
    lower: Scaled = 0.0
    upper: Scaled = math.inf
    scale: Scaled = 1.0
    group: str = "effect"
    fd_step: float | None = None
    amplitude: bool = True
    #: the name ``torque`` reads it by (``c.<symbol>``); default: the prefix without a trailing _
    symbol: str | None = None

    @property
    def sym(self) -> str:
        return self.symbol or self.prefix.rstrip("_")

    @property
    def kernel_default(self) -> float:
        """The kernels' value where the config does not set it: 0 for an amplitude, ``off``
        for a shape coefficient."""
        return 0.0 if self.amplitude else float(self.off)


@dataclass
class BuildContext:
    """What ``Effect.build`` reads and writes while a config is built into the SI model."""

    n: int
    lumped: "LumpedChain"
    physical: "PhysicalChain | None"
    source: str | None
    #: keyword arguments of ``analytic.dynamics.Effects``
    kernel: dict[str, Any] = field(default_factory=dict)
    #: angle-sensor offsets [rad] (a measurement model, not a force)
    sensor_offset: np.ndarray | None = None
    #: rotor couplings R_j [kg m^2] of the mass matrix (``effects.rotor_inertia``; None: none)
    coupling: np.ndarray | None = None
    #: constants added to the mass matrix's diagonal B_i [kg m^2] (a rotor given physically)
    inertia_diag: np.ndarray | None = None
    #: the recorded-torque drive's motor model: "gain" (n,), "offset_nm" (n,) (``analytic.joint_torque``)
    drive: dict[str, Any] = field(default_factory=dict)
    #: angle offsets [rad] (n,) by record (``effects.record_zero``)
    record_offsets: dict[str, np.ndarray] = field(default_factory=dict)


@dataclass
class Motion:
    """A measured (smoothed) motion and what the equation-error regressors need; every
    array is (N samples, n): absolute angles psi [rad], their rates psi_dot [rad/s] and
    accelerations psi_ddot [rad/s^2], relative velocities w and angles phi, c = cos psi,
    s = sin psi, v2 = psi_dot^2, dry_shape = (2/pi) arctan(eps_j w_j); K [kg m^2] and
    Mg [N m] the lumped set, eps [s/rad] (n,) the joints' regularisation."""

    psi: np.ndarray
    psi_dot: np.ndarray
    psi_ddot: np.ndarray
    w: np.ndarray
    phi: np.ndarray
    c: np.ndarray
    s: np.ndarray
    v2: np.ndarray
    dry_shape: np.ndarray
    K: np.ndarray
    Mg: np.ndarray
    eps: np.ndarray
    #: sample times [s], (N, 1) (None: 0)
    t: np.ndarray | None = None

    @property
    def n(self) -> int:
        return int(self.K.shape[0])

    def bearing_force(self, eff: "Effects") -> np.ndarray:
        """|F_j| [N], (N, n): the reaction force in joint j (``analytic.dynamics``) with the
        measured psi_ddot exactly (the simulation kernel takes one fixed-point step, O(mu^2) off),

            F_j = sum_{i>=j} a_i e''_i + m_j^tail sum_{i<j} l_i e''_i + m_j^tail (0, g),

        a_i = M_i / g, e''_i = psi_ddot_i (cos psi_i, sin psi_i) - psi_dot_i^2 (sin psi_i, -cos psi_i)."""
        if eff.tail_mass_kg is None or eff.length_m is None:
            raise ValueError("load-dependent friction needs tail_mass_kg and length_m (a physical chain)")
        n, g = self.n, float(eff.gravity_mps2)
        tail = eff.vector("tail_mass_kg")
        ell = np.nan_to_num(eff.vector("length_m"))
        ex = self.psi_ddot * self.c - self.v2 * self.s  # e''_i, world x and y (y up)
        ey = self.psi_ddot * self.s + self.v2 * self.c
        coef = np.where(np.arange(n)[None, :] >= np.arange(n)[:, None], (self.Mg / g)[None, :],
                        tail[:, None] * ell[None, :])
        fx = ex @ coef.T
        fy = ey @ coef.T + tail * g
        return np.hypot(fx, fy)


def per_index(values: float | list[float], n: int, where: str, source: str | None) -> np.ndarray:
    """A scalar (the same for every joint/link) or one value per joint/link -> (n,) array."""
    if isinstance(values, list):
        if len(values) != n:
            raise ConfigError(where, f"expected {n} entries (one per joint/link), got {len(values)}", source)
        return np.array(values, dtype=float)
    return np.full(n, float(values))


class Effect:
    """One switchable model term (see the module docstring); subclasses declare the class
    attributes and override a method only where the generic mapping does not fit."""

    name: ClassVar[str]
    key: ClassVar[str] = "joint"  # "joint" | "link" | "channel"
    global_term: ClassVar[bool] = False
    #: the equation the term adds (documentation; SI)
    equation: ClassVar[str] = ""
    spec: ClassVar[type | None] = None
    coefficients: ClassVar[tuple[Coefficient, ...]] = ()
    #: the kind of term in the equations of motion (module docstring); None: none
    kernel_term: ClassVar[str | None] = None
    #: the registry's order (candidates are offered in it; joint, link, then channel terms)
    offer_order: ClassVar[int] = 100
    #: offered by close-loop's forward step (False: only proposed by discovery)
    offered: ClassVar[bool] = True
    #: kernel fields the term reads besides its coefficients: (name, default), per index
    context_fields: ClassVar[tuple[tuple[str, float], ...]] = ()
    #: the data's inputs for which close-loop offers the term: "none" (free swing), "square"
    #: (the square-wave control u), "torque" (measured joint torques)
    drives: ClassVar[tuple[str, ...]] = ("none", "square", "torque")
    #: torque rigs: offered only at joints with a measured torque (a motor's own term)
    driven_joints_only: ClassVar[bool] = False
    #: terms not offered beside this one (and this one not beside them): the pair is not determined
    excludes: ClassVar[tuple[str, ...]] = ()
    #: the term's parameters are one per record of the data (``record_parameters``, ``effects.record_zero``)
    per_record: ClassVar[bool] = False

    def torque(self, s: State, c: Any, ops: Any) -> Any:
        """The term at one joint/link: M_Rj added to the joint resistance ("joint",
        "bearing", which also reads ``s.load`` = |F_j| [N]) or tau_i on the absolute angle
        ("link") [N m], from the local state ``s`` and the coefficients ``c.<symbol>``, with
        the elementary functions of ``ops`` (``terms``). Written once, it is traced into
        the kernels, evaluated by Exudyn and used as the equation-error regressor."""
        raise NotImplementedError(f"{self.name} has no torque term")

    def kernel_coefficients(self) -> tuple[Coefficient, ...]:
        return tuple(c for c in self.coefficients if c.kernel_field is not None)

    # --- identification
    def parameter_name(self, c: Coefficient, index: int) -> str:
        return c.prefix if self.global_term else f"{c.prefix}{index}"

    def parameters(self, index: int, torque_scale: float) -> list["Parameter"]:
        """The parameters the term adds at joint/link/channel ``index``, 'off' (zero amplitude),
        with bounds generous for a bench rig; ``torque_scale`` ~ the model's largest dry torque [N m]."""
        from ..ident.parameter import Parameter

        t = max(torque_scale, 1e-4)
        return [Parameter(self.parameter_name(c, index), c.off, _at(c.lower, t), _at(c.upper, t),
                          scale=_at(c.scale, t), group=c.group, fd_step=c.fd_step, unit_name=c.unit)
                for c in self.coefficients]

    def indices(self, n: int) -> list[int]:
        """The places a term can sit: 1..n, or 1 (the drive) for a global term."""
        return [1] if self.global_term else list(range(1, n + 1))

    def offered_for(self, drive: str) -> bool:
        """Whether close-loop offers the term on data driven by ``drive`` ("none", "square",
        "torque"; ``drives``)."""
        return self.offered and drive in self.drives

    # --- config -> kernels
    def build(self, block: Any, ctx: BuildContext) -> None:
        """Write the kernel fields of a config's YAML block into ``ctx.kernel``."""
        for c in self.coefficients:
            if c.kernel_field is None:
                continue
            v = getattr(block, c.yaml_field)
            where = f"effects.{self.name}.{c.yaml_field}"
            ctx.kernel[c.kernel_field] = float(v) if self.global_term else per_index(v, ctx.n, where, ctx.source)

    def declared(self, cfg: Any) -> list[tuple[int, dict[str, float]]]:
        """(index, {parameter: value}) of every place where a config switches the term on."""
        if getattr(cfg.spec.effects, self.name, None) is None:
            return []
        eff = cfg.model.effects
        out = []
        for j in self.indices(cfg.n_links):
            vals = {}
            on = False
            for c in self.coefficients:
                v = getattr(eff, c.kernel_field) if self.global_term else eff.vector(c.kernel_field, c.off)[j - 1]
                vals[self.parameter_name(c, j)] = float(v)
                on = on or (c.amplitude and abs(float(v)) > 0)
            if on:
                out.append((j, vals))
        return out

    # --- equation error
    def lhs_torques(self, eff: "Effects", m: Motion) -> tuple[np.ndarray | None, np.ndarray | None]:
        """The term in the left-hand side of the equations of motion on a measured motion:
        (a joint torque added to M_Rj, a torque on the absolute angle i), each (N, n) [N m]
        or None: ``torque`` on the samples (a link torque tau_i enters the left-hand side
        as -tau_i). None for a measurement or drive term, or where the term is off."""
        if self.kernel_term not in TORQUE_KINDS:
            return None, None
        coef = {c.sym: eff.vector(c.kernel_field, c.kernel_default) for c in self.kernel_coefficients()}
        amps = [coef[c.sym] for c in self.kernel_coefficients() if c.amplitude]
        if not any(np.any(a) for a in amps):
            return None, None
        load = m.bearing_force(eff) if self.kernel_term == "bearing" else None
        s = State(phi=m.phi, w=m.w, psi=m.psi, psi_dot=m.psi_dot, eps=m.eps, load=load,
                  t=0.0 if m.t is None else m.t)
        tau = self.torque(s, Coefficients(coef), NUMPY_OPS)
        tau = np.broadcast_to(tau, m.psi.shape)
        return (None, -tau) if self.kernel_term == "link" else (tau, None)

    # --- identified values -> kernels, YAML
    def kernel_fields(self, values: dict[str, float], indices: list[int], n: int) -> dict[str, Any]:
        """``Effects`` keyword arguments of the term at ``indices`` with identified ``values``."""
        return {c.kernel_field: self.coefficient_values(c, values, indices, n)
                for c in self.coefficients if c.kernel_field is not None}

    def coefficient_values(self, c: Coefficient, values: dict[str, float], indices: list[int],
                           n: int) -> float | np.ndarray:
        """A coefficient at identified ``values``: a scalar for a global term, else (n,) with
        the term's value at ``indices`` and ``c.off`` elsewhere."""
        if self.global_term:
            return float(values[self.parameter_name(c, 1)])
        arr = np.full(n, c.off)
        for j in indices:
            arr[j - 1] = values[self.parameter_name(c, j)]
        return arr

    def yaml_block(self, values: dict[str, float], indices: list[int], n: int) -> dict[str, Any] | None:
        """The term's block under ``effects:`` of an identified model's YAML (None: not there)."""
        block: dict[str, Any] = {}
        for c in self.coefficients:
            v = self.coefficient_values(c, values, indices, n)
            block[c.yaml_field] = v if self.global_term else [float(x) for x in v]
        return block
