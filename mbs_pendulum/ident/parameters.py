"""Named model parameters and their mapping to a ``ChainModel``.

The inertial set follows the paper for N = 3 (B1..B3, N12, N13, N23, M1, M2; M3 = M2 N13/N12)
and generalises as B_1..B_n, N_{i,i+1} (i < n), N_{1n} (n >= 3), M_1..M_{n-1} for n >= 3
(M_n follows from a_n = N_{1n}/l_1), and B_1..B_n, N_12, M_1..M_n for n <= 2: 3n - 1
parameters that fix the chain's lumped set exactly. Friction: T_j per joint, c and eps
(one each in the paper's convention, joint 1 damped by 2c; per joint otherwise).
Effects of the library add their own parameters (see ``EFFECTS``). All values are SI.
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

UNITS = {"B": "kg m^2", "N": "kg m^2", "M": "N m", "T": "N m", "c": "N m s", "eps": "s", "Ts": "N m",
         "vs": "rad/s", "mu": "m", "kd": "N m s^2", "T_lag": "s", "dq": "N m", "delta": "rad",
         "k": "N m/rad", "phi0_": "rad"}


@dataclass
class Parameter:
    """One named parameter [SI]; ``scale`` is its typical size (finite-difference step, optimiser scaling)."""

    name: str
    value: float
    lower: float = 0.0
    upper: float = math.inf
    free: bool = True
    scale: float = 1.0
    group: str = "model"
    fd_step: float | None = None  # absolute finite-difference step [SI]; None: relative rule

    @property
    def unit(self) -> str:
        for prefix in sorted(UNITS, key=len, reverse=True):
            if self.name.startswith(prefix):
                return UNITS[prefix]
        return ""


@dataclass(frozen=True)
class EffectTerm:
    """One switchable term of the library at one place: name and 1-based joint/link/channel (0: global)."""

    name: str
    index: int = 0

    @property
    def key(self) -> str:
        return "joint" if self.name in JOINT_EFFECTS else "link" if self.name in LINK_EFFECTS else "channel"

    def label(self) -> str:
        return f"{self.name}[{self.key} {self.index}]" if self.index else self.name

    def to_json(self) -> dict:
        return {"name": self.name, self.key: self.index} if self.index else {"name": self.name}


JOINT_EFFECTS = ("stribeck", "load_dependent_friction", "joint_stiffness")
LINK_EFFECTS = ("air_drag",)
CHANNEL_EFFECTS = ("sensor_offset", "motor_lag", "forcing_asymmetry")
EFFECTS = JOINT_EFFECTS + LINK_EFFECTS + CHANNEL_EFFECTS
GLOBAL_EFFECTS = ("motor_lag", "forcing_asymmetry")  # act on the drive (channel: link 1)


def effect_parameters(term: EffectTerm, model_scale: float) -> list[Parameter]:
    """The parameters a term adds, starting at 'off' (zero amplitude), with bounds that are
    generous for a bench rig (e.g. mu <= 1 cm: a friction coefficient of 0.1 at a 10 cm
    radius; kd <= 0.05 N m s^2). model_scale ~ max dry torque [N m]."""
    j = term.index
    t = max(model_scale, 1e-4)
    if term.name == "stribeck":
        return [Parameter(f"Ts{j}", 0.0, 0.0, 5 * t + 0.05, scale=t, group="effect"),
                Parameter(f"vs{j}", 0.1, 0.005, 2.0, scale=0.1, group="effect")]
    if term.name == "load_dependent_friction":
        return [Parameter(f"mu{j}", 0.0, 0.0, 0.01, scale=1e-3, group="effect")]
    if term.name == "joint_stiffness":
        return [Parameter(f"k{j}", 0.0, -1.0, 1.0, scale=1e-2, group="effect"),
                Parameter(f"phi0_{j}", 0.0, -math.pi, math.pi, scale=0.05, group="effect")]
    if term.name == "air_drag":
        return [Parameter(f"kd{j}", 0.0, 0.0, 0.05, scale=1e-4, group="effect")]
    if term.name == "sensor_offset":
        return [Parameter(f"delta{j}", 0.0, -0.5, 0.5, scale=1e-3, group="sensor")]
    if term.name == "motor_lag":
        # 'off' is 0.1 ms (not 0: a vanishing time constant is a stiff state, and the
        # finite-difference step must be a lag the integrator resolves)
        return [Parameter("T_lag", 1e-4, 1e-4, 0.5, scale=5e-3, group="effect", fd_step=2e-4)]
    if term.name == "forcing_asymmetry":
        return [Parameter("dq", 0.0, -1.0, 1.0, scale=1e-2, group="forcing")]
    raise ValueError(f"unknown effect '{term.name}' (known: {', '.join(EFFECTS)})")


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
        """1 with motor lag (the drive torque is a state whose initial value is estimated)."""
        return 1 if any(t.name == "motor_lag" for t in self.terms) else 0

    @property
    def free(self) -> list[Parameter]:
        return [p for p in self.parameters if p.free]

    def values(self) -> dict[str, float]:
        return {p.name: p.value for p in self.parameters}

    def with_values(self, values: dict[str, float]) -> "ModelStructure":
        params = [replace(p, value=float(values.get(p.name, p.value))) for p in self.parameters]
        return replace(self, parameters=params)

    def with_term(self, term: EffectTerm) -> "ModelStructure":
        if term in self.terms:
            return self
        scale = max((p.value for p in self.parameters if p.name.startswith("T") and p.name[1:].isdigit()),
                    default=1e-3)
        return replace(self, parameters=self.parameters + effect_parameters(term, scale), terms=self.terms + [term])

    def without_term(self, term: EffectTerm) -> "ModelStructure":
        """The structure with term and its parameters removed (the inverse of ``with_term``)."""
        if term not in self.terms:
            return self
        names = {p.name for p in effect_parameters(term, 1.0)}
        return replace(self, parameters=[p for p in self.parameters if p.name not in names],
                       terms=[t for t in self.terms if t != term])

    def candidate_terms(self, forced: bool) -> list[EffectTerm]:
        """Every library term not yet in the model (drive terms only for forced data)."""
        out = []
        for name in EFFECTS:
            if name in GLOBAL_EFFECTS:
                if forced:
                    out.append(EffectTerm(name, 1))
                continue
            for k in range(1, self.n + 1):
                out.append(EffectTerm(name, k))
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
        n = self.n
        z = np.zeros(n)
        ts, vs, mu, kd, ks, p0 = z.copy(), np.full(n, 0.1), z.copy(), z.copy(), z.copy(), z.copy()
        lag = 0.0
        for t in self.terms:
            j = t.index - 1
            if t.name == "stribeck":
                ts[j], vs[j] = v[f"Ts{t.index}"], v[f"vs{t.index}"]
            elif t.name == "load_dependent_friction":
                mu[j] = v[f"mu{t.index}"]
            elif t.name == "air_drag":
                kd[j] = v[f"kd{t.index}"]
            elif t.name == "joint_stiffness":
                ks[j], p0[j] = v[f"k{t.index}"], v[f"phi0_{t.index}"]
            elif t.name == "motor_lag":
                lag = v["T_lag"]
        return Effects(n, ts, vs, mu, self.tail_mass_kg, np.append(lumped.length_m[:-1], 0.0), ks, p0, kd, lag,
                       self.gravity_mps2)

    def forcing(self, v: dict[str, float], t: np.ndarray, u: np.ndarray | None,
                switch_s: np.ndarray | None = None, levels: np.ndarray | None = None) -> Forcing:
        """The drive M_e = q u + dq |u| [N m]: switching at ``switch_s`` [s] between ``levels``
        when given (sub-sample switch instants), else the zero-order hold of the record (t, u)."""
        from analytic import NoForcing

        if u is None or self.amplitude_nm is None:
            return NoForcing()
        if switch_s is not None and levels is not None:
            return SwitchedForcing(switch_s, levels, self.amplitude_nm, v.get("dq", 0.0))
        return RecordedForcing(t, u, self.amplitude_nm, v.get("dq", 0.0))

    def sensor_offset(self, v: dict[str, float]) -> np.ndarray:
        return np.array([v.get(f"delta{k}", 0.0) for k in range(1, self.n + 1)])

    def chain_parts(self, v: dict[str, float]) -> tuple[LumpedChain, JointResistance, Effects]:
        """The run-independent parts of the model at v: lumped chain, joint resistance, effects."""
        L = self.lumped(v)
        return L, self.resistance(v), self.effects(v, L)

    def chain_model(self, v: dict[str, float], t: np.ndarray, u: np.ndarray | None,
                    switch_s: np.ndarray | None = None, levels: np.ndarray | None = None,
                    parts: tuple[LumpedChain, JointResistance, Effects] | None = None) -> ChainModel:
        """The model of one run at v (its drive from t, u or the switch schedule); ``parts``:
        ``chain_parts(v)`` already built (many runs, one parameter set)."""
        L, R, E = parts if parts is not None else self.chain_parts(v)
        return ChainModel(L, R, self.forcing(v, t, u, switch_s, levels), E)
