"""Lyapunov spectrum of the forced chain (Benettin / QR) with the analytic Jacobian.

The forced chain x' = f(t, x), x = (psi, psi_dot) in R^{2n}, is made autonomous with the
forcing phase (time) as an extra coordinate; its perturbation (delta x, delta t) obeys

    delta x' = J(t, x) delta x + f_t(t, x) delta t,     delta t' = 0,

J = d f / d x and f_t = d f / d t from ``analytic.dynamics.chain_jacobian``. A
perturbation delta t advances the forcing (the perturbed system feels F(t + delta t)).

A piecewise-constant forcing (square wave) jumps at the instants t_s. There the flow is
continuous but f jumps from f- to f+; a phase-advanced trajectory crosses the switch
delta t earlier and so runs delta t longer on f+, which gives the saltation matrix of a
time-dependent discontinuity (Aizerman-Gantmakher)

    delta x+ = delta x- + (f+ - f-) delta t,     delta t+ = delta t-,

unipotent (det = 1, so it adds nothing to the sum of the exponents).

The augmented system (x, Phi, integral of tr J) is integrated by a compiled classical
RK4 with a fixed step on each smooth segment (restarting at every switch), the
perturbation matrix Phi is re-orthonormalised by QR at the end of each forcing period
and log |R_kk| accumulated. The phase block is triangular, so the spectrum is that of the
state part plus one exactly-zero exponent (up to round-off: the phase row of Phi is
never changed by the flow).

Limitations (see ``lyapunov_spectrum``): no limiters (impacts / permanent contact), no
optional effects (``chain_jacobian`` does not include them), no motor lag.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba as nb
import numpy as np

from analytic._unrolled import rhs_into
from analytic.dynamics import ChainModel, base_size, chain_jacobian


@nb.njit(cache=True, error_model="numpy")
def _aug_deriv(t, x, Phi, p, work, dx, dPhi, n2, d):
    """dx = f(t, x); dPhi = A Phi with A = [[J, f_t], [0, 0]]; returns tr J."""
    rhs_into(t, x, dx, p, work)
    J, ft = chain_jacobian(t, x, p)
    for i in range(n2):
        for k in range(d):
            s = 0.0
            for j in range(n2):
                s += J[i, j] * Phi[j, k]
            if d > n2:
                s += ft[i] * Phi[n2, k]
            dPhi[i, k] = s
    for k in range(d):
        for i in range(n2, d):
            dPhi[i, k] = 0.0
    tr = 0.0
    for i in range(n2):
        tr += J[i, i]
    return tr


@nb.njit(cache=True, error_model="numpy")
def _rk4_segment(a, b, nsteps, x, Phi, p, work):
    """Advance (x, Phi) from a to b in nsteps RK4 steps in place; return integral of tr J."""
    n2 = x.size
    d = Phi.shape[0]
    h = (b - a) / nsteps
    k1 = np.empty(n2); k2 = np.empty(n2); k3 = np.empty(n2); k4 = np.empty(n2)
    P1 = np.empty((d, d)); P2 = np.empty((d, d)); P3 = np.empty((d, d)); P4 = np.empty((d, d))
    xt = np.empty(n2)
    Pt = np.empty((d, d))
    integral = 0.0
    for s in range(nsteps):
        t = a + s * h
        tr1 = _aug_deriv(t, x, Phi, p, work, k1, P1, n2, d)
        for i in range(n2):
            xt[i] = x[i] + 0.5 * h * k1[i]
        for i in range(d):
            for k in range(d):
                Pt[i, k] = Phi[i, k] + 0.5 * h * P1[i, k]
        tr2 = _aug_deriv(t + 0.5 * h, xt, Pt, p, work, k2, P2, n2, d)
        for i in range(n2):
            xt[i] = x[i] + 0.5 * h * k2[i]
        for i in range(d):
            for k in range(d):
                Pt[i, k] = Phi[i, k] + 0.5 * h * P2[i, k]
        tr3 = _aug_deriv(t + 0.5 * h, xt, Pt, p, work, k3, P3, n2, d)
        for i in range(n2):
            xt[i] = x[i] + h * k3[i]
        for i in range(d):
            for k in range(d):
                Pt[i, k] = Phi[i, k] + h * P3[i, k]
        tr4 = _aug_deriv(t + h, xt, Pt, p, work, k4, P4, n2, d)
        for i in range(n2):
            x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        for i in range(d):
            for k in range(d):
                Phi[i, k] += h / 6.0 * (P1[i, k] + 2.0 * P2[i, k] + 2.0 * P3[i, k] + P4[i, k])
        integral += h / 6.0 * (tr1 + 2.0 * tr2 + 2.0 * tr3 + tr4)
    return integral


@nb.njit(cache=True, error_model="numpy")
def _saltation(t, x, Phi, p, work, i_tau, tau_old, tau_new):
    """Phi[:2n] += (f+ - f-) Phi[2n] at a forcing switch (f- with tau_old, f+ with tau_new)."""
    n2 = x.size
    d = Phi.shape[0]
    fm = np.empty(n2)
    fp = np.empty(n2)
    p[i_tau] = tau_old
    rhs_into(t, x, fm, p, work)
    p[i_tau] = tau_new
    rhs_into(t, x, fp, p, work)
    if d > n2:
        for i in range(n2):
            for k in range(d):
                Phi[i, k] += (fp[i] - fm[i]) * Phi[n2, k]


@nb.njit(cache=True, error_model="numpy")
def flow_variational(cuts, taus, h_max, x, Phi, p, i_tau, tau_prev):
    """Integrate (x, Phi) over the smooth segments [cuts_k, cuts_k+1] with link-1 torque
    taus_k, applying the switch saltation between segments (and at cuts_0 if tau_prev is a
    number different from taus_0). In place; returns the integral of tr J over the span."""
    n = x.size // 2
    work = np.empty(3 * n * n + 4 * n)
    integral = 0.0
    prev = tau_prev
    for k in range(cuts.size - 1):
        a = cuts[k]
        b = cuts[k + 1]
        if b <= a:
            continue
        if not np.isnan(prev) and prev != taus[k]:
            _saltation(a, x, Phi, p, work, i_tau, prev, taus[k])
        p[i_tau] = taus[k]
        m = int(math.ceil((b - a) / h_max - 1e-9))
        if m < 1:
            m = 1
        integral += _rk4_segment(a, b, m, x, Phi, p, work)
        prev = taus[k]
    return integral


def _check_model(model: ChainModel) -> None:
    if model.effects.active or model.n_state != 2 * model.n_links:
        raise ValueError("Lyapunov spectra need the base model: optional effects (Stribeck, load friction, "
                         "stiffness, air drag, motor lag) are not in the analytic Jacobian")
    if not hasattr(model.forcing, "period_s"):
        raise ValueError("Lyapunov spectra need a periodic forcing (square or sine)")


def _period_cuts(model: ChainModel, a: float, b: float) -> tuple[np.ndarray, np.ndarray]:
    cuts = np.concatenate([[a], model.forcing.switch_times(a, b), [b]])
    taus = np.array([model.forcing.segment_value(u, v) for u, v in zip(cuts[:-1], cuts[1:])])
    return cuts, taus


class Propagator:
    """Steps (x, Phi) through forcing periods with the switch saltation carried across
    period boundaries. ``phase``: include the forcing-phase direction (d = 2n + 1)."""

    def __init__(self, model: ChainModel, t0: float = 0.0, h_max: float = 0.003, phase: bool = True):
        _check_model(model)
        self.model = model
        self.period = float(model.forcing.period_s)
        self.h_max = float(h_max)
        self.p = model.packed(0.0)
        self.i_tau = base_size(model.n_links) - 4
        self.t = float(t0)
        self.tau_prev = math.nan
        self.d = 2 * model.n_links + (1 if phase else 0)

    def advance(self, x: np.ndarray, Phi: np.ndarray, span: float | None = None) -> float:
        """Advance x, Phi in place by ``span`` (default one period); return integral of tr J."""
        b = self.t + (self.period if span is None else span)
        cuts, taus = _period_cuts(self.model, self.t, b)
        integral = flow_variational(cuts, taus, self.h_max, x, Phi, self.p, self.i_tau, self.tau_prev)
        self.tau_prev = float(taus[-1])
        self.t = b
        return float(integral)


@dataclass
class LyapunovResult:
    """exponents [1/s] (descending), the running estimates (periods, d) after each period,
    the time average of the divergence tr J [1/s], and the setup."""

    exponents: np.ndarray
    running: np.ndarray
    times: np.ndarray
    mean_divergence: float
    periods: int
    transient_periods: int
    period_s: float
    h_max_s: float
    phase: bool
    x_final: np.ndarray = field(default_factory=lambda: np.empty(0))
    #: exponents in the order of the initial basis columns (unsorted); column 0 is the
    #: growth rate of the first initial vector, comparable with ``two_trajectory_largest``
    column_exponents: np.ndarray = field(default_factory=lambda: np.empty(0))

    def to_json(self) -> dict:
        def num(v: float):
            if v == -math.inf:
                return "-inf"
            if v == math.inf:
                return "inf"
            return float(v)

        return {
            "exponents": [num(v) for v in self.exponents],
            "periods": self.periods,
            "transient_periods": self.transient_periods,
            "period_s": self.period_s,
            "sum": num(float(np.sum(self.exponents))),
            "mean_divergence": self.mean_divergence,
            "h_max_s": self.h_max_s,
            "phase_direction": self.phase,
            "kaplan_yorke_dimension": kaplan_yorke(self.exponents),
        }


def kaplan_yorke(exponents: np.ndarray) -> float:
    """Kaplan-Yorke dimension j + sum_{i<=j} l_i / |l_{j+1}| of a descending spectrum."""
    lam = np.sort(np.asarray(exponents, float))[::-1]
    c = np.cumsum(lam)
    if c[0] < 0:
        return 0.0
    j = int(np.max(np.nonzero(c >= 0)[0]))
    if j + 1 >= lam.size or not np.isfinite(lam[j + 1]):
        return float(j + 1)
    return float(j + 1 + c[j] / abs(lam[j + 1]))


def lyapunov_spectrum(model: ChainModel, x0: np.ndarray, periods: int = 100, transient_periods: int = 0,
                      t0: float = 0.0, h_max: float = 0.003, phase: bool = True,
                      contacts: list | None = None, basis: np.ndarray | None = None) -> LyapunovResult:
    """The Lyapunov spectrum of the smooth forced chain from x0 at t0.

    RK4 with steps of at most ``h_max`` [s] (the chain's fastest mode needs ~3 ms for
    ~1e-6 rad per period). ``transient_periods`` periods are integrated first (perturbations reset after). With
    ``phase`` the forcing phase is a coordinate (2n + 1 exponents, one of them 0). Raises
    NotImplementedError for models with limiters (``contacts``). ``basis``: the initial
    orthonormal perturbation basis (d x d, default identity).
    """
    if contacts:
        raise NotImplementedError("Lyapunov spectra through impacts / permanent contact are not implemented yet")
    prop = Propagator(model, t0, h_max, phase)
    n2 = 2 * model.n_links
    x = np.array(x0, dtype=float)[:n2].copy()
    d = prop.d
    Phi = np.eye(d)
    for _ in range(transient_periods):
        prop.advance(x, Phi)
        Phi[:] = np.eye(d)
    if basis is not None:
        Phi[:] = np.asarray(basis, float)
    sums = np.zeros(d)
    running = np.empty((periods, d))
    times = np.empty(periods)
    div = 0.0
    t_start = prop.t
    for k in range(periods):
        div += prop.advance(x, Phi)
        if not np.all(np.isfinite(x)) or not np.all(np.isfinite(Phi)):
            raise FloatingPointError(f"non-finite state in period {k}")
        Q, R = np.linalg.qr(Phi)
        diag = np.diag(R)
        sgn = np.where(diag < 0, -1.0, 1.0)
        Phi[:] = Q * sgn
        with np.errstate(divide="ignore"):
            sums += np.log(np.abs(diag))
        times[k] = prop.t - t_start
        running[k] = sums / times[k]
    span = prop.t - t_start
    lam = sums / span
    order = np.argsort(-lam)
    return LyapunovResult(lam[order], running[:, order], times, div / span, periods, transient_periods,
                          prop.period, h_max, phase, x, lam.copy())


def two_trajectory_largest(model: ChainModel, x0: np.ndarray, periods: int, transient_periods: int = 0,
                           d0: float = 1e-8, t0: float = 0.0, seed: int = 0, rtol: float = 1e-12,
                           atol: float = 1e-14, v0: np.ndarray | None = None) -> float:
    """Largest state-space exponent by two nearby trajectories (adaptive DOP853 of
    ``analytic.integrate``), renormalised to d0 after every period (finite differences)."""
    from analytic.integrate import integrate

    T = float(model.forcing.period_s)
    x = np.array(x0, float)
    t = t0
    if transient_periods:
        x = integrate(model, x, np.array([t, t + transient_periods * T]), rtol, atol).x[-1]
        t += transient_periods * T
    rng = np.random.default_rng(seed)
    v = rng.standard_normal(x.size) if v0 is None else np.asarray(v0, float)
    y = x + d0 * v / np.linalg.norm(v)
    acc = 0.0
    for _ in range(periods):
        grid = np.array([t, t + T])
        x = integrate(model, x, grid, rtol, atol).x[-1]
        y = integrate(model, y, grid, rtol, atol).x[-1]
        dist = np.linalg.norm(y - x)
        acc += math.log(dist / d0)
        y = x + (y - x) * (d0 / dist)
        t += T
    return acc / (periods * T)


def plot_running(result: LyapunovResult, path) -> None:
    """Running estimates of the exponents against time (to judge convergence)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for i in range(result.running.shape[1]):
        ax.plot(result.times, result.running[:, i], lw=1, label=f"λ{i + 1} = {result.exponents[i]:.4g}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("running estimate [1/s]")
    ax.axhline(0.0, color="k", lw=0.5)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
