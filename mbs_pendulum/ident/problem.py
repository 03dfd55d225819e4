"""The identification problem: runs, free parameters, residuals and their sensitivities.

Unknowns z (scaled): the free model parameters (value / scale) and, per run, the initial
state (psi_0 / 0.01 rad, psi_dot_0 / 0.1 rad/s; with motor lag also the drive torque
tau_m,0 / 0.1 N m, since a record may start during the drive's transient) as in the paper. Residual of run k at its
samples t_kl: e_kl = psi_model(t_kl) + delta - psi_meas(t_kl) [rad] (delta: sensor offsets).

    F_cr = sum_{k,l,i} e_kli^2 / (number of samples x channels)   [rad^2]

(the paper's criterion divided by the number of samples: the mean square deviation of one
signal). The Jacobian is by forward differences on the compiled integrator; a run's
initial state touches only its own block, so a Jacobian costs (p_model + 2n + 1) runs of
the whole data set, not (p_model + 2n x runs + 1).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from analytic import IntegrationError, RealisabilityError, check_realisable, integrate

from ..data import ExperimentSet, Run
from .parameters import ModelStructure

ANGLE_SCALE_RAD = 0.01
RATE_SCALE_RAD_S = 0.1
TORQUE_SCALE_NM = 0.1
FAILED_RESIDUAL_RAD = 1.0


@dataclass
class RunData:
    """One run prepared for fitting: decimated samples and an initial-state guess."""

    name: str
    t: np.ndarray
    psi: np.ndarray
    u: np.ndarray | None
    x0: np.ndarray
    kind: str = "free"
    frequency_hz: float | None = None
    u_t: np.ndarray | None = None  # times of the full-rate control record (switches kept exact)
    u_full: np.ndarray | None = None

    @property
    def n_samples(self) -> int:
        return int(self.t.size)

    @property
    def duration_s(self) -> float:
        return float(self.t[-1] - self.t[0])


def initial_state_from_data(run: Run, n_fit: int = 20, max_window_s: float = 0.15) -> np.ndarray:
    """x0 = (psi(t0), psi_dot(t0)): the omega columns when present, else a cubic fit through
    the first n_fit samples (fewer if they span more than max_window_s, at least 6: a fit over
    a large part of a swing would bend the velocity), evaluated at t0."""
    if run.omega is not None:
        return np.concatenate([run.psi[0], run.omega[0]])
    dt = float(np.median(np.diff(run.t)))
    k = int(min(n_fit, max(6, round(max_window_s / dt) + 1), run.t.size))
    tt = run.t[:k] - run.t[0]
    coef = np.polyfit(tt, run.psi[:k], min(3, k - 2))  # rows: highest power first
    return np.concatenate([coef[-1], coef[-2]])


def prepare_runs(data: ExperimentSet, sample_rate_hz: float | None = 100.0,
                 names: list[str] | None = None) -> list[RunData]:
    """Decimate each run to at most sample_rate_hz (keeping the first sample)."""
    out = []
    for run in data.runs:
        if names is not None and run.name not in names:
            continue
        dt = float(np.median(np.diff(run.t)))
        stride = max(1, int(round(1.0 / (sample_rate_hz * dt)))) if sample_rate_hz else 1
        sel = slice(None, None, stride)
        out.append(RunData(run.name, run.t[sel].copy(), run.psi[sel].copy(),
                           None if run.u is None else run.u[sel].copy(), initial_state_from_data(run),
                           run.kind, run.frequency_hz,
                           None if run.u is None else run.t.copy(), None if run.u is None else run.u.copy()))
    return out


@dataclass
class IdentificationProblem:
    structure: ModelStructure
    runs: list[RunData]
    estimate_initial_conditions: bool = True
    rtol: float = 1e-9
    atol: float = 1e-11
    evaluations: float = 0.0  # in whole-data-set simulations
    max_steps_per_s: float = 20_000.0
    _cache: dict = field(default_factory=dict, repr=False)

    # ---- unknowns
    @property
    def n(self) -> int:
        return self.structure.n

    @property
    def free_names(self) -> list[str]:
        return [p.name for p in self.structure.free]

    @property
    def n_model(self) -> int:
        return len(self.structure.free)

    @property
    def n_ic(self) -> int:
        """Initial-state entries per run: 2n (+1 with motor lag)."""
        return 2 * self.n + self.structure.n_extra_states

    @property
    def n_unknowns(self) -> int:
        return self.n_model + (self.n_ic * len(self.runs) if self.estimate_initial_conditions else 0)

    @property
    def n_residuals(self) -> int:
        return sum(r.n_samples for r in self.runs) * self.n

    def ic_scale(self) -> np.ndarray:
        return np.concatenate([np.full(self.n, ANGLE_SCALE_RAD), np.full(self.n, RATE_SCALE_RAD_S),
                               np.full(self.structure.n_extra_states, TORQUE_SCALE_NM)])

    def _full_ic(self, k: int, x0: np.ndarray) -> np.ndarray:
        """Run k's initial state with the extra states appended (steady drive: tau_m = M_e(t0))."""
        x0 = np.asarray(x0, float)
        if x0.size >= self.n_ic:
            return x0[: self.n_ic]
        run = self.runs[k]
        extra = []
        if self.structure.n_extra_states:
            u0 = 0.0 if run.u is None else float(run.u[0])
            extra = [(self.structure.amplitude_nm or 0.0) * u0]
        return np.concatenate([x0, extra])

    def z_scale(self) -> np.ndarray:
        s = [p.scale for p in self.structure.free]
        if self.estimate_initial_conditions:
            s += list(np.tile(self.ic_scale(), len(self.runs)))
        return np.array(s)

    def pack(self, values: dict[str, float] | None = None, x0s: list[np.ndarray] | None = None) -> np.ndarray:
        values = values or self.structure.values()
        z = [values[p.name] / p.scale for p in self.structure.free]
        if self.estimate_initial_conditions:
            x0s = x0s or [r.x0 for r in self.runs]
            for k, x0 in enumerate(x0s):
                z += list(self._full_ic(k, x0) / self.ic_scale())
        return np.array(z, dtype=float)

    def unpack(self, z: np.ndarray) -> tuple[dict[str, float], list[np.ndarray]]:
        v = self.structure.values()
        for p, zi in zip(self.structure.free, z[: self.n_model]):
            v[p.name] = float(zi * p.scale)
        if self.estimate_initial_conditions:
            blocks = z[self.n_model:].reshape(len(self.runs), self.n_ic)
            x0s = [b * self.ic_scale() for b in blocks]
        else:
            x0s = [self._full_ic(k, r.x0) for k, r in enumerate(self.runs)]
        return v, x0s

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lo = [p.lower / p.scale for p in self.structure.free]
        hi = [p.upper / p.scale for p in self.structure.free]
        if self.estimate_initial_conditions:
            k = self.n_ic * len(self.runs)
            lo += [-np.inf] * k
            hi += [np.inf] * k
        return np.array(lo), np.array(hi)

    # ---- model evaluation
    def simulate_run(self, k: int, values: dict[str, float], x0: np.ndarray) -> np.ndarray:
        """Model angles (with sensor offsets) at run k's samples; NaN where the run failed."""
        run = self.runs[k]
        model = self.structure.chain_model(values, run.u_t, run.u_full)
        self.evaluations += run.duration_s / self.total_duration_s
        out = np.full((run.n_samples, self.n), np.nan)
        try:
            # a parameter set that makes the chain very stiff is not worth minutes of stepping:
            # cap the steps at ~50x what the nominal model needs and score it as failed
            steps = int(self.max_steps_per_s * max(run.duration_s, 1.0))
            tr = integrate(model, x0, run.t, rtol=self.rtol, atol=self.atol, max_steps=steps)
            out[:] = tr.psi
        except IntegrationError as exc:
            part = getattr(exc, "partial", None)
            if part is not None and part.t.size:
                out[: part.t.size] = part.psi
        return out + self.structure.sensor_offset(values)

    @property
    def total_duration_s(self) -> float:
        return sum(r.duration_s for r in self.runs)

    def _valid(self, values: dict[str, float]) -> bool:
        try:
            L = self.structure.lumped(values)
            check_realisable(L)
        except (RealisabilityError, ValueError, ZeroDivisionError, FloatingPointError):
            return False
        return True

    def run_residual(self, k: int, values: dict[str, float], x0: np.ndarray) -> np.ndarray:
        e = self.simulate_run(k, values, x0) - self.runs[k].psi
        return np.where(np.isfinite(e), e, FAILED_RESIDUAL_RAD).ravel()

    def residuals(self, z: np.ndarray) -> np.ndarray:
        key = z.tobytes()
        if key in self._cache:
            return self._cache[key]
        values, x0s = self.unpack(z)
        if not self._valid(values):
            r = np.full(self.n_residuals, FAILED_RESIDUAL_RAD)
        else:
            r = np.concatenate([self.run_residual(k, values, x0s[k]) for k in range(len(self.runs))])
        self._cache.clear()
        self._cache[key] = r
        return r

    def fcr(self, z: np.ndarray) -> float:
        r = self.residuals(z)
        return float(r @ r / r.size)

    def jacobian(self, z: np.ndarray, rel_step: float = 1e-6, columns: list[int] | None = None) -> np.ndarray:
        """Forward differences, h_i = rel_step max(|z_i|, 1) in scaled units (only ``columns``
        if given; the others stay zero)."""
        r0 = self.residuals(z)
        values, x0s = self.unpack(z)
        J = np.zeros((r0.size, z.size))
        lo, hi = self.bounds()
        offsets = np.cumsum([0] + [r.n_samples * self.n for r in self.runs])
        steps = self.fd_steps(rel_step)
        for i in range(z.size) if columns is None else columns:
            h = steps[i] * max(abs(z[i]), 1.0) if i >= self.n_model or self.structure.free[i].fd_step is None \
                else steps[i]
            if z[i] + h > hi[i]:
                h = -h
            zp = z.copy()
            zp[i] += h
            if i < self.n_model:
                vp, _ = self.unpack(zp)
                if not self._valid(vp):
                    continue
                rp = np.concatenate([self.run_residual(k, vp, x0s[k]) for k in range(len(self.runs))])
                J[:, i] = (rp - r0) / h
            else:
                k = (i - self.n_model) // self.n_ic
                _, x0p = self.unpack(zp)
                rk = self.run_residual(k, values, x0p[k])
                J[offsets[k]:offsets[k + 1], i] = (rk - r0[offsets[k]:offsets[k + 1]]) / h
        return J

    def fd_steps(self, rel_step: float) -> np.ndarray:
        """Per-unknown step: relative (x max(|z|, 1)) or a parameter's absolute fd_step (scaled)."""
        h = np.full(self.n_unknowns, rel_step)
        for i, p in enumerate(self.structure.free):
            if p.fd_step is not None:
                h[i] = p.fd_step / p.scale
        return h

    def per_run(self, z: np.ndarray) -> list[dict]:
        """Per-run model angles, residuals and F_cr at z."""
        values, x0s = self.unpack(z)
        out = []
        for k, run in enumerate(self.runs):
            sim = self.simulate_run(k, values, x0s[k])
            e = sim - run.psi
            out.append({"name": run.name, "t": run.t, "psi_meas": run.psi, "psi_model": sim, "residual": e,
                        "fcr": float(np.nanmean(e**2)), "x0": x0s[k]})
        return out
