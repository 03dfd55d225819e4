"""What an effect of the library is: its YAML block, its coefficients and where they go.

An ``Effect`` declares, once,

- its ``name`` (the YAML key under ``effects:`` and the identification term's name) and
  where it acts (``key``: per ``joint`` j, per ``link`` i, or on a ``channel``; a
  ``global_term`` acts once, on the drive of link 1),
- its YAML ``spec`` (a pydantic model, SI units in the field names),
- its ``coefficients``: for each one the identification parameter (name prefix, unit,
  value when the term is off, bounds, typical size), the field of the YAML block and the
  field of ``analytic.dynamics.Effects`` that the kernels read.

From that declaration the generic methods below build the kernels' ``Effects`` fields from
a config block (``build``), list the terms a config declares with their values
(``declared``), map identified values back to the kernels (``kernel_fields``) and to a YAML
block (``yaml_block``), and give the identification parameters (``parameters``). An effect
whose coefficients do not live in ``Effects`` (a sensor offset, the drive's asymmetry)
overrides the methods that read or write them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable, ClassVar

import numpy as np

from ..errors import ConfigError

if TYPE_CHECKING:
    from analytic import LumpedChain, PhysicalChain
    from analytic.dynamics import Effects

    from ..ident.parameter import Parameter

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


@dataclass
class Motion:
    """A measured (smoothed) motion and what the equation-error regressors need; every
    array is (N samples, n): absolute angles psi [rad], their rates psi_dot [rad/s] and
    accelerations psi_ddot [rad/s^2], relative velocities w and angles phi, c = cos psi,
    s = sin psi, v2 = psi_dot^2, dry_shape = (2/pi) arctan(eps_j w_j); K [kg m^2] and
    Mg [N m] the lumped set."""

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

    @property
    def n(self) -> int:
        return int(self.K.shape[0])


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
        or None. Default: none (a measurement or drive term)."""
        return None, None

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
