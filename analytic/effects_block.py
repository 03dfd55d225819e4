"""The effects' block of the kernels' parameter vector: ``Effects``, the optional model terms.

Its fields are those of the effect registry (``mbs_pendulum.effects``), written into
``analytic._effect_terms`` by ``analytic.codegen`` (``INDEX_FIELDS`` per joint or link,
``SCALAR_FIELDS``, the flags of ``FLAG_EFFECTS``, the chain's ``CONTEXT_FIELDS``); the
kernels of ``analytic.dynamics`` read the packed block behind the base section of p.
"""

from __future__ import annotations

import numpy as np

from ._effect_terms import (CONTEXT_FIELDS, DRIVE_LAG_FIELD, FLAG_EFFECTS, INDEX_FIELDS, JOINT_STATE_EFFECT,
                            JOINT_STATE_FIELDS, SCALAR_FIELDS)
from .chain import Array

#: every field of ``Effects``, in packing order: per-index (n values), then scalar
EFFECT_FIELDS = tuple(f[0] for f in INDEX_FIELDS + SCALAR_FIELDS)
_DEFAULT = {f[0]: f[1] for f in INDEX_FIELDS + SCALAR_FIELDS}
_AMPLITUDES = tuple(f[0] for f in INDEX_FIELDS + SCALAR_FIELDS if f[2])
_SCALAR_NAMES = frozenset(f[0] for f in SCALAR_FIELDS)


class Effects:
    """Optional model terms (see the module docstring), per joint j / link i, SI.

    The fields are those of the effect registry (``mbs_pendulum.effects``, written into
    ``analytic._effect_terms`` by ``analytic.codegen``), given by name or in packing order:
    e.g. stribeck_torque_nm Ts_j [N m], stribeck_velocity_rad_s vs_j [rad/s]; load_friction_m
    mu_j [m] with tail_mass_kg m_j^tail [kg] and length_m l_i [m] (from the physical chain);
    joint_stiffness_nm_per_rad k_j, joint_rest_angle_rad phi0_j; air_drag_nms2 kd_i [N m s^2];
    motor_lag_s T_lag [s]. A field not given is None (its default in the kernels); gravity_mps2
    g for the reaction force. Immutable: the kernels' block is packed once.
    """

    __slots__ = ("n", "gravity_mps2", "_values", "_packed_cache")

    def __init__(self, n: int, *args: Array | float | None, gravity_mps2: float = 9.81,
                 **fields: Array | float | None) -> None:
        if len(args) > len(EFFECT_FIELDS):
            raise TypeError(f"Effects takes at most {len(EFFECT_FIELDS)} positional fields")
        unknown = set(fields) - set(EFFECT_FIELDS)
        if unknown:
            raise TypeError(f"Effects has no field(s) {sorted(unknown)}; fields: {', '.join(EFFECT_FIELDS)}")
        values = dict(zip(EFFECT_FIELDS, args))
        for k, v in fields.items():
            if k in values:
                raise TypeError(f"Effects got field {k!r} twice")
            values[k] = v
        object.__setattr__(self, "n", int(n))
        object.__setattr__(self, "gravity_mps2", float(gravity_mps2))
        object.__setattr__(self, "_values", values)
        object.__setattr__(self, "_packed_cache", None)

    def __getattr__(self, name: str) -> Array | float | None:
        if name in EFFECT_FIELDS:
            v = self._values.get(name)
            if v is None and name in _SCALAR_NAMES:
                return _DEFAULT[name]
            return v
        raise AttributeError(f"Effects has no field {name!r}")

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError("Effects is immutable")

    def __repr__(self) -> str:
        on = {k: v for k, v in self._values.items() if v is not None}
        return f"Effects(n={self.n}, {on})"

    def replaced(self, **fields: Array | float | None) -> "Effects":
        """A copy with the given fields changed (None: back to the kernels' default)."""
        values = {**self._values, **fields}
        return Effects(self.n, gravity_mps2=self.gravity_mps2, **values)

    def vector(self, name: str, default: float | None = None) -> Array:
        """A per-index field as (n,) (its kernel default, or ``default``, where not given)."""
        v = getattr(self, name)
        d = _DEFAULT[name] if default is None else default
        return np.full(self.n, d) if v is None else np.broadcast_to(np.asarray(v, float), (self.n,)).copy()

    @property
    def active(self) -> bool:
        """Whether any effect is on (a non-zero amplitude, or the joint-state term given)."""
        return self.joint_states or any(np.any(np.asarray(getattr(self, k), float) != 0.0) for k in _AMPLITUDES
                                        if getattr(self, k) is not None)

    @property
    def joint_states(self) -> bool:
        """Whether the joint-state term (presliding friction, ``JOINT_STATE_EFFECT``) is given:
        its states z_1..z_n then run, even where its amplitude is zero (a term being fitted
        from 'off' keeps the state count of the model)."""
        return any(self._values.get(f) is not None for f in JOINT_STATE_FIELDS)

    @property
    def n_extra_states(self) -> int:
        """1 with a drive lag (the drive torque tau_m [N m]), plus n with the joint-state term
        (z_j [rad]); the order: tau_m, then z_1..z_n."""
        lag = 1 if DRIVE_LAG_FIELD is not None and float(getattr(self, DRIVE_LAG_FIELD) or 0.0) > 0 else 0
        return lag + (self.n if self.joint_states else 0)

    def packed(self) -> Array:
        """The effects' block of the kernels' parameter vector (computed once)."""
        if self._packed_cache is None:
            object.__setattr__(self, "_packed_cache", self._pack())
        return self._packed_cache

    def _pack(self) -> Array:
        per = [np.nan_to_num(self.vector(f[0])) for f in INDEX_FIELDS]
        # the effects with a non-zero amplitude field (each field's test once: a fit builds
        # the block for every parameter set)
        on = {f[3] for f, v in zip(INDEX_FIELDS, per) if f[2] and np.any(v != 0.0)}
        if self.joint_states:  # its states run from the moment it is given
            on.add(JOINT_STATE_EFFECT)
        for effect, names in CONTEXT_FIELDS.items():
            if effect in on and any(getattr(self, name) is None for name in names):
                raise ValueError(f"{effect.replace('_', ' ')} needs {' and '.join(names)} (a physical chain)")
        scalar = [float(getattr(self, f[0])) for f in SCALAR_FIELDS]
        flags = [1.0 if e in on else 0.0 for e in FLAG_EFFECTS]
        return np.concatenate([[1.0 if self.active else 0.0], flags, *per, scalar, [self.gravity_mps2]])
