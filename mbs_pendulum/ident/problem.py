"""The identification problem: runs, free parameters, residuals and their sensitivities.

Unknowns z (scaled): the free model parameters (value / scale) and, per run, the initial
state (psi_0 / 0.01 rad, psi_dot_0 / 0.1 rad/s; with motor lag also the drive torque
tau_m,0 / 0.1 N m, since a record may start during the drive's transient) as in the paper. For forced
data each run also has two drive timing shifts / 1 ms: the square wave's switch instants move
by dt_k, its switches on or off (to or from u = 0) by dt'_k, each bounded to half a sample (the record shows a switch only in the interval before the first
sample that shows it; at a whole number of samples per period the transitions cannot place it
better, the angles can). Block layout per run: (psi_0, psi_dot_0, [dt_k, dt'_k], [tau_m,0]). Residual of run k at its
samples t_kl: e_kl = psi_model(t_kl) + delta - psi_meas(t_kl) [rad] (delta: sensor offsets).

    F_cr = sum_{k,l,i} e_kli^2 / (number of samples x channels)   [rad^2]

(the paper's criterion divided by the number of samples: the mean square deviation of one
signal). Its Jacobian (``ident.jacobian``) is by the forward sensitivity equations
(``sensitivity_jacobian``: one augmented integration per run) or by forward differences on
the compiled integrator (``fd_jacobian``; a run's initial state touches only its own block,
so it costs p_model + 2n + 1 runs of the whole data set, not p_model + 2n x runs + 1).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from analytic import IntegrationError, RealisabilityError, check_realisable, integrate

from ..data import ExperimentSet, Run
from ..residuals import noise_floor as _noise_floor
from ..threads import thread_map
from .parameters import ModelStructure

ANGLE_SCALE_RAD = 0.01
RATE_SCALE_RAD_S = 0.1
TORQUE_SCALE_NM = 0.1
SHIFT_SCALE_S = 1e-3
SHIFT_FD_S = 1e-5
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
    #: the drive as switch instants [s] and control levels (len(switch_s) + 1), see ``drive_timing``;
    #: None: the zero-order hold of (u_t, u_full)
    switch_s: np.ndarray | None = None
    levels: np.ndarray | None = None
    #: per switch: 0 the square wave's own, 1 a switch to or from u = 0 (each group is shifted as one)
    switch_group: np.ndarray | None = None
    #: the run this one is a segment of (multiple shooting), else its own name
    parent: str = ""
    #: measured joint torques [N m] (samples, n) at the full-rate times tau_t [s] of the whole
    #: run (``analytic.joint_torque``; a segment keeps its run's record); None: no torque drive
    tau_t: np.ndarray | None = None
    tau: np.ndarray | None = None
    #: the record the run was cut from (``data.Run.record``): its sensors' zero (``effects.record_zero``)
    record: str = ""

    def __post_init__(self) -> None:
        self.parent = self.parent or self.name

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
                 names: list[str] | None = None, drive_timing: str = "estimated",
                 horizon_s: float | dict[str, float | None] | None = None,
                 shifts: dict[str, np.ndarray] | None = None) -> list[RunData]:
    """Decimate each run to at most sample_rate_hz (keeping the first sample).

    ``drive_timing``: "estimated" places the drive's switches inside the sample intervals
    that show them (``drive_timing.drive_forcing``: eq. 4 fitted to all transitions for a
    periodic run, interval midpoints otherwise); "zoh" holds the recorded u from each sample.
    ``horizon_s``: multiple shooting — each run is cut into segments of about horizon_s
    (``segment_runs``), each a RunData with its own initial state; None keeps whole runs; a
    dict gives each run (by name) its own horizon (missing or None: the whole run).
    ``shifts``: per run name, drive timing shifts [s] of its two switch groups found by an
    earlier fit (``drive_shifts``), applied to the switch instants.
    """
    from .drive_timing import drive_schedule

    out = []
    torque = data.torque_driven  # measured joint torques drive the model (``u`` beside them is not used)
    for run in data.runs:
        if names is not None and run.name not in names:
            continue
        switch_s = levels = group = None
        if run.u is not None and data.amplitude_nm is not None and not torque:
            switch_s, levels, group, _ = drive_schedule(run.t, run.u, run.frequency_hz if run.kind != "free" else None,
                                                        drive_timing, data.alpha or 0.5)
            if shifts and run.name in shifts and switch_s.size:
                switch_s = np.sort(switch_s + np.asarray(shifts[run.name])[group])
        h = horizon_s.get(run.name) if isinstance(horizon_s, dict) else horizon_s
        pieces = [run] if h is None else segment_run(run, h)
        for piece in pieces:
            dt = float(np.median(np.diff(piece.t)))
            stride = max(1, int(round(1.0 / (sample_rate_hz * dt)))) if sample_rate_hz else 1
            sel = slice(None, None, stride)
            u_rec = None if torque else run.u
            out.append(RunData(piece.name, piece.t[sel].copy(), piece.psi[sel].copy(),
                               None if piece.u is None or torque else piece.u[sel].copy(),
                               initial_state_from_data(piece), run.kind, run.frequency_hz,
                               None if u_rec is None else run.t.copy(), None if u_rec is None else u_rec.copy(),
                               switch_s, levels, group, run.name,
                               None if run.tau is None else run.t.copy(), None if run.tau is None else run.tau.copy(),
                               run.record))
    return out


def segment_run(run: Run, horizon_s: float, min_samples: int = 8) -> list[Run]:
    """Cut a run into consecutive segments of horizon_s [s] (multiple shooting windows).

    Segments share their boundary sample; a remainder shorter than half a horizon joins the
    last segment. Times stay those of the run (the drive's switch instants apply as they are).
    Segment k is named ``<run>@<t_start>s``.
    """
    t = run.t
    span = float(t[-1] - t[0])
    if not horizon_s > 0 or horizon_s >= span:
        return [run]
    n_seg = max(1, int(span // horizon_s + (span % horizon_s >= 0.5 * horizon_s)))
    edges = np.searchsorted(t, t[0] + horizon_s * np.arange(n_seg + 1))
    edges[-1] = t.size
    out = []
    for a, b in zip(edges[:-1], edges[1:]):
        b = min(int(b) + 1, t.size)  # include the boundary sample
        if b - a < min_samples:
            continue
        out.append(Run(f"{run.name}@{t[a] - t[0]:.2f}s", t[a:b], run.psi[a:b],
                       None if run.omega is None else run.omega[a:b], None if run.u is None else run.u[a:b],
                       run.kind, run.frequency_hz, run.file, None if run.tau is None else run.tau[a:b],
                       run.tau_joints, None if run.tau_cmd is None else run.tau_cmd[a:b], run.record))
    return out or [run]


@dataclass
class IdentificationProblem:
    structure: ModelStructure
    runs: list[RunData]
    estimate_initial_conditions: bool = True
    rtol: float = 1e-9
    atol: float = 1e-11
    evaluations: float = 0.0  # in whole-data-set simulations
    max_steps_per_s: float = 20_000.0
    #: fit a drive timing shift per run (forced data with switch instants)
    fit_drive_shift: bool = True
    #: "auto": sensitivities where they cover the model, else forward differences;
    #: "sensitivity": the same (kept for the config's spelling); "fd": forward differences
    jacobian_kind: str = "auto"
    _cache: dict = field(default_factory=dict, repr=False)
    _parts_key: tuple | None = field(default=None, repr=False)
    _parts: tuple | None = field(default=None, repr=False)
    _total_s: float | None = field(default=None, repr=False)
    _n_shift: int | None = field(default=None, repr=False)
    _ic_scale: np.ndarray | None = field(default=None, repr=False)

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
    def n_shift(self) -> int:
        """2 when the runs' drive timing is fitted (forced data with switch instants), else 0."""
        if self._n_shift is None:
            self._n_shift = 2 * int(self.fit_drive_shift and self.structure.amplitude_nm is not None
                                    and any(r.switch_s is not None and r.switch_s.size for r in self.runs))
        return self._n_shift

    @property
    def n_ic(self) -> int:
        """Per-run unknowns: 2n initial states (+1 drive shift, +1 with motor lag)."""
        return 2 * self.n + self.n_shift + self.structure.n_extra_states

    def _split(self, x0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A run's block -> (state for the integrator, drive shifts [s] of the switch groups)."""
        m, k = 2 * self.n, self.n_shift
        if not k:
            return x0, np.zeros(2)
        return np.concatenate([x0[:m], x0[m + k:]]), x0[m:m + k]

    @property
    def n_unknowns(self) -> int:
        return self.n_model + (self.n_ic * len(self.runs) if self.estimate_initial_conditions else 0)

    @property
    def n_residuals(self) -> int:
        return sum(r.n_samples for r in self.runs) * self.n

    def ic_scale(self) -> np.ndarray:
        """Scales of a run's block: angles [rad], rates [rad/s], drive shifts [s], extra states."""
        if self._ic_scale is None:
            self._ic_scale = np.concatenate([np.full(self.n, ANGLE_SCALE_RAD), np.full(self.n, RATE_SCALE_RAD_S),
                                             np.full(self.n_shift, SHIFT_SCALE_S),
                                             np.full(self.structure.n_extra_states, TORQUE_SCALE_NM)])
        return self._ic_scale

    def _full_ic(self, k: int, x0: np.ndarray) -> np.ndarray:
        """Run k's initial state with the extra states appended (steady drive: tau_m = M_e(t0))."""
        x0 = np.asarray(x0, float)
        if x0.size >= self.n_ic:
            return x0[: self.n_ic]
        run = self.runs[k]
        m = 2 * self.n
        shift = list(x0[m:m + self.n_shift]) if x0.size >= m + self.n_shift else [0.0] * self.n_shift
        extra = []
        if self.structure.n_extra_states:
            u0 = 0.0 if run.u is None else float(run.u[0])
            extra = [(self.structure.amplitude_nm or 0.0) * u0]
        return np.concatenate([x0[:m], shift[: self.n_shift], extra])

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
            blocks = z[self.n_model:].reshape(len(self.runs), self.n_ic) * self.ic_scale()
            x0s = list(blocks)
        else:
            x0s = [self._full_ic(k, r.x0) for k, r in enumerate(self.runs)]
        return v, x0s

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lo = [p.lower / p.scale for p in self.structure.free]
        hi = [p.upper / p.scale for p in self.structure.free]
        if self.estimate_initial_conditions:
            for run in self.runs:
                half = np.inf
                if self.n_shift:
                    t_rec = run.u_t if run.u_t is not None else run.t
                    half = 0.5 * float(np.median(np.diff(t_rec))) / SHIFT_SCALE_S
                block_lo = [-np.inf] * self.n_ic
                block_hi = [np.inf] * self.n_ic
                for j in range(self.n_shift):
                    block_lo[2 * self.n + j], block_hi[2 * self.n + j] = -half, half
                lo += block_lo
                hi += block_hi
        return np.array(lo), np.array(hi)

    # ---- model evaluation
    def run_switches(self, k: int, x0: np.ndarray):
        """Run k's switch instants [s] moved by the drive shifts of its block x0, sorted, and
        their switch groups (None, None without a switch schedule)."""
        run = self.runs[k]
        _, shift = self._split(np.asarray(x0, float))
        switch_s, group = run.switch_s, None
        if switch_s is not None:
            group = run.switch_group if run.switch_group is not None else np.zeros(switch_s.size, dtype=int)
            if np.any(shift):
                moved = switch_s + shift[group]
                order = np.argsort(moved, kind="stable")
                switch_s, group = moved[order], group[order]
        return switch_s, group

    def run_model(self, k: int, values: dict[str, float], x0: np.ndarray):
        """Run k's model at values and its block x0: (model, the state without the drive
        shifts, switch instants and groups as ``run_switches`` gives them)."""
        run = self.runs[k]
        switch_s, group = self.run_switches(k, x0)
        key = tuple(values.values())
        if self._parts_key != key:  # one parameter set, many runs: build its chain once
            self._parts_key, self._parts = key, self.structure.chain_parts(values)
        model = self.structure.model_for(values, run, self._parts, switch_s)
        return model, self._split(np.asarray(x0, float))[0], switch_s, group

    def simulate_run(self, k: int, values: dict[str, float], x0: np.ndarray) -> np.ndarray:
        """Model angles (with sensor offsets) at run k's samples; NaN where the run failed."""
        model, x0, _, _ = self.run_model(k, values, x0)
        self.evaluations += self.runs[k].duration_s / self.total_duration_s
        return self._integrate_run(k, model, x0) + self.structure.sensor_offset(values, self.runs[k].record)

    def _integrate_run(self, k: int, model, x0: np.ndarray) -> np.ndarray:
        """Angles [rad] of ``model`` from x0 at run k's samples (no offsets); NaN after a failure.
        Touches nothing shared: ``residuals`` runs it in threads."""
        run = self.runs[k]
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
        return out

    @property
    def total_duration_s(self) -> float:
        if self._total_s is None:
            self._total_s = sum(r.duration_s for r in self.runs)
        return self._total_s

    def _valid(self, values: dict[str, float]) -> bool:
        """A realisable lumped set (``analytic.check_realisable``) whose mass matrix stays
        positive definite with the rotor couplings (``couplings_keep_mass_positive``)."""
        try:
            L = self.structure.lumped(values)
            check_realisable(L)
            coupling = self.structure.coupling(values)
        except (RealisabilityError, ValueError, ZeroDivisionError, FloatingPointError):
            return False
        return coupling is None or couplings_keep_mass_positive(L, coupling)

    def run_residual(self, k: int, values: dict[str, float], x0: np.ndarray) -> np.ndarray:
        return self._run_error(k, self.simulate_run(k, values, x0))

    def _run_error(self, k: int, angles: np.ndarray) -> np.ndarray:
        """Run k's residual rows from its model angles (with offsets): FAILED_RESIDUAL_RAD
        where the model failed."""
        e = angles - self.runs[k].psi
        return np.where(np.isfinite(e), e, FAILED_RESIDUAL_RAD).ravel()

    def residuals(self, z: np.ndarray) -> np.ndarray:
        key = z.tobytes()
        if key in self._cache:
            return self._cache[key]
        values, x0s = self.unpack(z)
        if not self._valid(values):
            r = np.full(self.n_residuals, FAILED_RESIDUAL_RAD)
        else:
            # the models in this thread (run_model keeps a cache), the integrations in threads
            models = [self.run_model(k, values, x0s[k])[:2] for k in range(len(self.runs))]
            sims = thread_map(lambda k: self._integrate_run(k, *models[k]), range(len(self.runs)))
            for run in self.runs:  # counted per run, as simulate_run counts
                self.evaluations += run.duration_s / self.total_duration_s
            r = np.concatenate([self._run_error(k, sim + self.structure.sensor_offset(values, self.runs[k].record))
                                for k, sim in enumerate(sims)])
        self._cache.clear()
        self._cache[key] = r
        return r

    def fcr(self, z: np.ndarray) -> float:
        r = self.residuals(z)
        return float(r @ r / r.size)

    #: above this many unknowns the Jacobian is returned sparse (multiple shooting: each
    #: segment's state touches only its own rows) and the solver works on it by LSMR
    SPARSE_ABOVE = 150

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


def couplings_keep_mass_positive(L, coupling: np.ndarray, margin: float = 1e-3) -> bool:
    """Whether M(psi) = K o cos(psi_i - psi_j) + the rotor couplings (``analytic.layout``) stays
    positive definite: its smallest eigenvalue above ``margin`` x that of K over the relative
    angles 0, pi/2, pi, 3 pi/2 of every joint (4^(n-1) configurations; for n = 2 the extreme
    cos = +-1 are among them, so the test is exact there)."""
    n = L.n_links
    R = np.zeros((n, n))
    R[np.arange(1, n), np.arange(n - 1)] = R[np.arange(n - 1), np.arange(1, n)] = coupling[1:]
    grid = np.array(np.meshgrid(*[np.arange(4) * (np.pi / 2)] * (n - 1), indexing="ij")).reshape(n - 1, -1).T
    psi = np.concatenate([np.zeros((grid.shape[0], 1)), np.cumsum(grid, axis=1)], axis=1)
    M = L.K[None] * np.cos(psi[:, :, None] - psi[:, None, :]) + R[None]
    return bool(np.min(np.linalg.eigvalsh(M)) > margin * float(np.min(np.linalg.eigvalsh(L.K))))


def drive_shifts(problem: IdentificationProblem, x0s: list[np.ndarray]) -> dict[str, np.ndarray]:
    """Per run (parent of its segments): for each switch group, the median of the fitted drive
    shifts [s] of the segments that hold a switch of that group (a segment without one
    leaves its shift at the start, 0)."""
    if not problem.n_shift:
        return {}
    m = 2 * problem.n
    by_run: dict[str, list[list[float]]] = {}
    for run, x0 in zip(problem.runs, x0s):
        groups = by_run.setdefault(run.parent, [[] for _ in range(problem.n_shift)])
        if run.switch_s is None:
            continue
        inside = (run.switch_s > run.t[0]) & (run.switch_s < run.t[-1])
        group = run.switch_group if run.switch_group is not None else np.zeros(run.switch_s.size, dtype=int)
        for g in range(problem.n_shift):
            if np.any(inside & (group == g)):
                groups[g].append(float(x0[m + g]))
    return {k: np.array([float(np.median(g)) if g else 0.0 for g in v]) for k, v in by_run.items()}


def estimate_noise_floor(runs: list[RunData]) -> float:
    """Sample-weighted mean of the per-run noise floors [rad^2] (``residuals.noise_floor``)."""
    w = np.array([r.n_samples for r in runs], float)
    f = np.array([_noise_floor(r.psi, float(np.median(np.diff(r.t))), r.t) for r in runs])
    return float(w @ f / w.sum())
