"""Named model parameters and their mapping to a ``ChainModel``.

The inertial set follows the paper for N = 3 (B1..B3, N12, N13, N23, M1, M2; M3 = M2 N13/N12)
and generalises as B_1..B_n, N_{i,i+1} (i < n), N_{1n} (n >= 3), M_1..M_{n-1} for n >= 3
(M_n follows from a_n = N_{1n}/l_1), and B_1..B_n, N_12, M_1..M_n for n <= 2: 3n - 1
parameters that fix the chain's lumped set exactly. Friction: T_j per joint, c and eps
(one each in the paper's convention, joint 1 damped by 2c; per joint otherwise).
Effects of the library add their own parameters (``mbs_pendulum.effects``). All values are SI.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Iterable

import numpy as np

from analytic import (
    ChainModel,
    JointResistance,
    LumpedChain,
    RecordedForcing,
    physical_from_lumped,
)
from analytic.dynamics import Effects
from analytic.forcing import Forcing, SwitchedForcing
from analytic.joint_torque import JointTorqueInput, TorqueDrive

from ..effects import REGISTRY
from .parameter import Parameter

@dataclass(frozen=True)
class EffectTerm:
    """One switchable term of the library at one place: name and 1-based joint/link/channel (0: global)."""

    name: str
    index: int = 0

    @property
    def key(self) -> str:
        return REGISTRY[self.name].key if self.name in REGISTRY else "channel"

    def label(self) -> str:
        return f"{self.name}[{self.key} {self.index}]" if self.index else self.name

    def to_json(self) -> dict:
        """{"name": ..., "joint"/"link"/"channel": index}; a dictionary term found by discovery
        is {"name": "discovered", "joint"/"link": index, "term": its dictionary name}."""
        effect = REGISTRY.get(self.name)
        if effect is not None and not effect.offered:
            return {"name": "discovered", self.key: self.index, "term": self.name.removeprefix("discovered_")}
        return {"name": self.name, self.key: self.index} if self.index else {"name": self.name}


def effect_parameters(term: EffectTerm, model_scale: float) -> list[Parameter]:
    """The parameters a term adds, starting at 'off' (zero amplitude), as its effect
    declares them (``mbs_pendulum.effects``); model_scale ~ max dry torque [N m]."""
    if term.name not in REGISTRY:
        raise ValueError(f"unknown effect '{term.name}' (known: {', '.join(REGISTRY)})")
    return REGISTRY[term.name].parameters(term.index, model_scale)


def inertial_names(n: int) -> list[str]:
    names = [f"B{i}" for i in range(1, n + 1)] + [f"N{i}{i + 1}" for i in range(1, n)]
    if n >= 3:
        names.append(f"N1{n}")
        names += [f"M{i}" for i in range(1, n)]
    else:
        names += [f"M{i}" for i in range(1, n + 1)]
    return names


def lumped_from_values(v: dict[str, float], n: int, g: float) -> LumpedChain:
    """Rebuild the lumped set from the 3n - 1 inertial parameters (see the module docstring)."""
    B = np.array([v[f"B{i}"] for i in range(1, n + 1)])
    sup = np.array([v[f"N{i}{i + 1}"] for i in range(1, n)])
    if n >= 3:
        a = np.empty(n)
        a[:-1] = [v[f"M{i}"] / g for i in range(1, n)]
        l1 = sup[0] / a[1]
        a[-1] = v[f"N1{n}"] / l1
    else:
        a = np.array([v[f"M{i}"] / g for i in range(1, n + 1)])
    ell = np.array([sup[i] / a[i + 1] for i in range(n - 1)])
    K = np.diag(B)
    for i in range(n):
        for j in range(i + 1, n):
            K[i, j] = K[j, i] = ell[i] * a[j]
    return LumpedChain(K, g * a, g)


def values_from_lumped(L: LumpedChain) -> dict[str, float]:
    n = L.n_links
    v = {f"B{i}": float(L.K[i - 1, i - 1]) for i in range(1, n + 1)}
    v.update({f"N{i}{i + 1}": float(L.K[i - 1, i]) for i in range(1, n)})
    if n >= 3:
        v[f"N1{n}"] = float(L.K[0, n - 1])
        v.update({f"M{i}": float(L.M[i - 1]) for i in range(1, n)})
    else:
        v.update({f"M{i}": float(L.M[i - 1]) for i in range(1, n + 1)})
    return v


@dataclass
class ModelStructure:
    """The parametrised model: base chain + resistance convention + effect terms.

    ``parameters`` are the model-level parameters (shared by all runs); initial conditions
    are handled by ``problem.IdentificationProblem``.
    """

    n: int
    gravity_mps2: float
    paper_convention: bool
    parameters: list[Parameter]
    terms: list[EffectTerm] = field(default_factory=list)
    amplitude_nm: float | None = None
    tail_mass_kg: np.ndarray | None = None
    gauge: str | None = None
    #: what drives the data: "none" (free swing), "square" (the control u x amplitude_nm on
    #: link 1) or "torque" (measured joint torques, ``analytic.joint_torque``)
    drive: str = "square"
    #: torque rigs: the 1-based joints with a measured torque, and the record's interpolation
    torque_joints: tuple[int, ...] = ()
    interpolation: str = "linear"
    #: the data's records -> their labels (``data.ExperimentSet.records``; ``effects.record_zero``)
    records: dict[str, str] = field(default_factory=dict)

    @classmethod
    def from_model(cls, model: ChainModel, paper_convention: bool = True, amplitude_nm: float | None = None,
                   terms: Iterable[EffectTerm] = ()) -> "ModelStructure":
        n, L, r = model.n_links, model.lumped, model.resistance
        params = [Parameter(k, val, 0.0 if not k.startswith("N") else -math.inf, scale=abs(val) or 1e-3,
                            group="inertia") for k, val in values_from_lumped(L).items()]
        for k, name in enumerate(params):
            if name.name.startswith(("B", "M")):
                params[k].lower = 1e-9
        tmax = float(max(np.max(r.dry_torque_nm), 1e-4))
        params += [Parameter(f"T{j}", float(r.dry_torque_nm[j - 1]), 0.0, scale=tmax, group="friction")
                   for j in range(1, n + 1)]
        if paper_convention:
            c = float(r.viscous_nms[1] if n > 1 else r.viscous_nms[0] / 2)
            params += [Parameter("c", c, 0.0, scale=max(c, 1e-4), group="friction"),
                       Parameter("eps", float(r.eps_s[0]), 0.1, 1e4, scale=float(r.eps_s[0]), group="friction")]
        else:
            params += [Parameter(f"c{j}", float(r.viscous_nms[j - 1]), 0.0, scale=max(float(r.viscous_nms[j - 1]), 1e-4),
                                 group="friction") for j in range(1, n + 1)]
            params += [Parameter(f"eps{j}", float(r.eps_s[j - 1]), 0.1, 1e4, scale=float(r.eps_s[j - 1]),
                                 group="friction") for j in range(1, n + 1)]
        phys = physical_from_lumped(L)
        s = cls(n, L.gravity_mps2, paper_convention, params, [], amplitude_nm,
                np.cumsum(phys.mass_kg[::-1])[::-1])
        for term in terms:
            s = s.with_term(term)
        return s

    @property
    def names(self) -> list[str]:
        return [p.name for p in self.parameters]

    def parameter(self, name: str) -> Parameter:
        for p in self.parameters:
            if p.name == name:
                return p
        raise KeyError(name)

    @property
    def n_extra_states(self) -> int:
        """1 with motor lag on the square-wave drive (the drive torque is a state whose initial
        value is estimated); 0 on a torque rig, where the lag filters the record."""
        return 1 if self.drive != "torque" and any(t.name == "motor_lag" for t in self.terms) else 0

    @property
    def free(self) -> list[Parameter]:
        return [p for p in self.parameters if p.free]

    def values(self) -> dict[str, float]:
        return {p.name: p.value for p in self.parameters}

    def with_values(self, values: dict[str, float]) -> "ModelStructure":
        params = [replace(p, value=float(values.get(p.name, p.value))) for p in self.parameters]
        return replace(self, parameters=params)

    def term_parameters(self, term: EffectTerm, scale: float = 1.0) -> list[Parameter]:
        """The parameters ``term`` adds to this structure, at 'off' (``effect_parameters``; one
        per record and channel for a per-record term)."""
        effect = REGISTRY.get(term.name)
        if effect is not None and effect.per_record:
            return effect.record_parameters(self.n, self.records)
        return effect_parameters(term, scale)

    def with_term(self, term: EffectTerm) -> "ModelStructure":
        if term in self.terms:
            return self
        scale = max((p.value for p in self.parameters if p.name.startswith("T") and p.name[1:].isdigit()),
                    default=1e-3)
        return replace(self, parameters=self.parameters + self.term_parameters(term, scale), terms=self.terms + [term])

    def without_term(self, term: EffectTerm) -> "ModelStructure":
        """The structure with term and its parameters removed (the inverse of ``with_term``)."""
        if term not in self.terms:
            return self
        names = {p.name for p in self.term_parameters(term)}
        return replace(self, parameters=[p for p in self.parameters if p.name not in names],
                       terms=[t for t in self.terms if t != term])

    def candidate_terms(self, drive: str | None = None) -> list[EffectTerm]:
        """Every library term not yet in the model that close-loop offers for the data's drive
        (``Effect.offered_for``; default this structure's ``drive``; a motor's own term only at
        joints with a measured torque; the dictionary's terms only through discovery)."""
        drive = drive or self.drive
        present = {t.name for t in self.terms}
        out = []
        for name, effect in REGISTRY.items():
            if not effect.offered_for(drive) or present & set(effect.excludes):
                continue
            if any(name in REGISTRY[p].excludes for p in present if p in REGISTRY):
                continue
            out += [EffectTerm(name, k) for k in effect.indices(self.n)
                    if not (effect.driven_joints_only and k not in self.torque_joints)]
        return [t for t in out if t not in self.terms]

    # --- mapping to the kernels
    def lumped(self, v: dict[str, float]) -> LumpedChain:
        return lumped_from_values(v, self.n, self.gravity_mps2)

    def resistance(self, v: dict[str, float]) -> JointResistance:
        T = [v[f"T{j}"] for j in range(1, self.n + 1)]
        if self.paper_convention:
            return JointResistance.paper(T, v["eps"], v["c"])
        return JointResistance(T, [v[f"eps{j}"] for j in range(1, self.n + 1)],
                               [v[f"c{j}"] for j in range(1, self.n + 1)])

    def effects(self, v: dict[str, float], lumped: LumpedChain) -> Effects:
        """The kernels' ``Effects`` at v: every term of the structure maps its own values (on a
        torque rig the motor lag filters the record instead, ``torque_drive``)."""
        kw: dict = {}
        for name in dict.fromkeys(t.name for t in self.terms):
            if name in self.DRIVE_TERMS and self.drive == "torque":
                continue
            kw.update(REGISTRY[name].kernel_fields(v, self.indices_of(name), self.n))
        return Effects(self.n, tail_mass_kg=self.tail_mass_kg, length_m=np.append(lumped.length_m[:-1], 0.0),
                       gravity_mps2=self.gravity_mps2, **kw)

    def indices_of(self, name: str) -> list[int]:
        """The joints/links/channels where the structure holds the effect ``name``."""
        return [t.index for t in self.terms if t.name == name]

    #: the terms that act on the drive (on a torque rig: its motor model, ``torque_drive``)
    DRIVE_TERMS = ("motor_lag", "torque_gain", "torque_offset")

    def forcing_parameters(self) -> list[str]:
        """The parameters ``forcing`` reads: the square wave's asymmetry dq, or on a torque rig
        the motor model's gains, offsets and lag; the others leave the drive as it is."""
        if self.drive != "torque":
            return ["dq"]
        return [p.name for t in self.terms if t.name in self.DRIVE_TERMS for p in self.term_parameters(t)]

    def torque_drive(self, v: dict[str, float]) -> TorqueDrive:
        """The motor model at v: tau_j = (1 + dgain_j) y_j + tau_off_j, y the record through the
        lag T_lag (``analytic.joint_torque``)."""
        gain = offset = None
        if "torque_gain" in (t.name for t in self.terms):
            gain = REGISTRY["torque_gain"].gains(v, self.indices_of("torque_gain"), self.n)
        if "torque_offset" in (t.name for t in self.terms):
            offset = np.asarray(REGISTRY["torque_offset"].coefficient_values(
                REGISTRY["torque_offset"].coefficients[0], v, self.indices_of("torque_offset"), self.n), float)
        lag = float(v["T_lag"]) if "motor_lag" in (t.name for t in self.terms) else 0.0
        return TorqueDrive(gain, offset, lag, self.interpolation)

    def forcing(self, v: dict[str, float], t: np.ndarray, u: np.ndarray | None,
                switch_s: np.ndarray | None = None, levels: np.ndarray | None = None,
                torque: tuple[np.ndarray, np.ndarray] | None = None) -> Forcing:
        """The drive: on a torque rig the record ``torque`` = (t [s], tau (samples, n) [N m])
        through the motor model (``torque_drive``; a run without one swings free); else M_e =
        q u + dq |u| [N m], switching at ``switch_s`` [s] between ``levels`` when given
        (sub-sample switch instants), else the zero-order hold of the record (t, u)."""
        from analytic import NoForcing

        if self.drive == "torque":
            if torque is None:
                return NoForcing()
            return JointTorqueInput.from_record(torque[0], torque[1], self.torque_drive(v))
        if u is None or self.amplitude_nm is None:
            return NoForcing()
        if switch_s is not None and levels is not None:
            return SwitchedForcing(switch_s, levels, self.amplitude_nm, v.get("dq", 0.0))
        return RecordedForcing(t, u, self.amplitude_nm, v.get("dq", 0.0))

    def sensor_offset(self, v: dict[str, float], record: str | None = None) -> np.ndarray:
        """What the sensors add to the angles [rad] (n,) at v: the global offsets delta_k plus,
        for a run of ``record``, that record's zero (``effects.record_zero``)."""
        off = np.array([v.get(f"delta{k}", 0.0) for k in range(1, self.n + 1)])
        label = self.records.get(record) if record is not None else None
        if label is not None and "record_zero" in (t.name for t in self.terms):
            off = off + np.array([v.get(f"zero{k}@{label}", 0.0) for k in range(1, self.n + 1)])
        return off

    def coupling(self, v: dict[str, float]) -> np.ndarray | None:
        """The rotor couplings R_j [kg m^2] (n,) at v (``effects.rotor_inertia``); None: none."""
        if "rotor_inertia" not in (t.name for t in self.terms):
            return None
        return REGISTRY["rotor_inertia"].couplings(v, self.indices_of("rotor_inertia"), self.n)

    def chain_parts(self, v: dict[str, float]) -> tuple[LumpedChain, JointResistance, Effects, np.ndarray | None]:
        """The run-independent parts of the model at v: lumped chain, joint resistance, effects,
        rotor couplings."""
        L = self.lumped(v)
        return L, self.resistance(v), self.effects(v, L), self.coupling(v)

    def model_for(self, v: dict[str, float], run, parts: tuple | None = None, switch_s: np.ndarray | None = None,
                  levels: np.ndarray | None = None) -> ChainModel:
        """The model of one prepared run (``problem.RunData``) at v, driven by its record: the
        control (u_t, u_full) or switch schedule (``switch_s``, ``levels``: default the run's
        own), or its joint torques (tau_t, tau); ``parts``: ``chain_parts(v)`` already built
        (many runs, one parameter set)."""
        switch_s = run.switch_s if switch_s is None else switch_s
        levels = run.levels if levels is None else levels
        torque = (run.tau_t, run.tau) if getattr(run, "tau", None) is not None else None
        return self.chain_model(v, run.u_t, run.u_full, switch_s, levels, parts, torque)

    def chain_model(self, v: dict[str, float], t: np.ndarray, u: np.ndarray | None,
                    switch_s: np.ndarray | None = None, levels: np.ndarray | None = None,
                    parts: tuple | None = None, torque: tuple[np.ndarray, np.ndarray] | None = None) -> ChainModel:
        """The model of one run at v (its drive from t, u, the switch schedule or the torque
        record, ``forcing``); ``parts``: ``chain_parts(v)`` already built."""
        L, R, E, coupling = parts if parts is not None else self.chain_parts(v)
        return ChainModel(L, R, self.forcing(v, t, u, switch_s, levels, torque), E, coupling_kgm2=coupling)
