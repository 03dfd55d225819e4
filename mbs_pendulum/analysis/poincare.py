"""Stroboscopic (Poincare) map of the forced chain, periodic orbits by shooting, Floquet
multipliers; free chain or with limiters (``contacts``).

The map P(x) = phi(t0 + k T; t0, x) samples the flow at the forcing period T (k = the
orbit's period in forcing periods). Its Jacobian, the monodromy matrix, comes from the
variational equations (``variational.Propagator``: RK4 on (x, Phi) with the saltation of
the square wave's switches; with limiters ``hybrid.hybrid_monodromy``, which adds the
saltation matrix of every impact, contact onset and detachment), the residual from the
adaptive DOP853 of ``analytic.integrate`` or the event-driven ``analytic.events`` (so the
fixed point is that of the accurate flow; the RK4 Jacobian, accurate to ~1e-6, only sets
the Newton rate). Through a plastic impact or a stretch of permanent contact the
monodromy matrix is singular: its zero multipliers are the -inf exponents.

Floquet multipliers mu_i are the eigenvalues of the monodromy matrix; an orbit is stable
if all |mu_i| < 1. Along a sweep a multiplier crossing -1 is a period doubling, +1 a fold
(or pitchfork), a complex pair crossing |mu| = 1 a Neimark-Sacker bifurcation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from analytic.dynamics import ChainModel
from analytic.integrate import integrate

from .lyapunov import Propagator


def stroboscopic_map(model: ChainModel, x: np.ndarray, t0: float = 0.0, k: int = 1,
                     rtol: float = 1e-11, atol: float = 1e-13, contacts: list | None = None) -> np.ndarray:
    """x(t0 + k T) from x(t0) = x (adaptive DOP853; event-driven with ``contacts``)."""
    T = float(model.forcing.period_s)
    grid = np.array([t0, t0 + k * T])
    if contacts:
        from analytic.events import integrate_events

        return integrate_events(model, contacts, np.asarray(x, float), grid, rtol, atol)[0].x[-1]
    return integrate(model, np.asarray(x, float), grid, rtol, atol).x[-1]


def stroboscopic_samples(model: ChainModel, x: np.ndarray, n_samples: int, transient_periods: int = 0,
                         t0: float = 0.0, rtol: float = 1e-9, atol: float = 1e-11) -> np.ndarray:
    """(n_samples, 2n) states at t0 + (transient + j) T, j = 1..n_samples."""
    T = float(model.forcing.period_s)
    grid = t0 + T * np.arange(0, transient_periods + n_samples + 1)
    tr = integrate(model, np.asarray(x, float), grid, rtol, atol)
    return tr.x[transient_periods + 1:]


def monodromy(model: ChainModel, x: np.ndarray, t0: float = 0.0, k: int = 1,
              h_max: float = 0.002, contacts: list | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(x(t0 + k T), d x(t0 + k T) / d x(t0)) by the variational equations (RK4), through
    impacts and sliding when ``contacts`` are given.

    A switch of the forcing exactly at t0 enters only through the state (the phase is
    not perturbed), so no saltation is needed at the ends."""
    if contacts:
        from .hybrid import hybrid_monodromy

        return hybrid_monodromy(model, contacts, x, t0, k, h_max)
    prop = Propagator(model, t0, h_max, phase=False)
    y = np.array(x, float)
    Phi = np.eye(y.size)
    for _ in range(k):
        prop.advance(y, Phi)
    return y, Phi


@dataclass
class PeriodicOrbit:
    """A fixed point of P^k: state x [rad, rad/s] at t0, multipliers (by |mu| descending)."""

    x: np.ndarray
    k: int
    t0: float
    multipliers: np.ndarray
    residual: float
    iterations: int
    converged: bool

    @property
    def stable(self) -> bool:
        return bool(np.max(np.abs(self.multipliers)) < 1.0)

    @property
    def spectral_radius(self) -> float:
        return float(np.max(np.abs(self.multipliers)))

    def exponents(self, period_s: float) -> np.ndarray:
        """Lyapunov exponents of the orbit, log|mu_i| / (k T) [1/s]; -inf for the zero
        multipliers (|mu| <= 1e-10 max |mu|) of a plastic impact or a stretch of sliding."""
        a = np.abs(self.multipliers)
        with np.errstate(divide="ignore"):
            lam = np.log(a) / (self.k * period_s)
        lam[a <= 1e-10 * max(float(a.max()), 1e-300)] = -np.inf
        return lam

    def classify(self, tol: float = 0.05) -> str:
        """'stable' / 'unstable', plus the nearest bifurcation if a multiplier is within tol of
        the unit circle: 'near period doubling' (-1), 'near fold' (+1), 'near Neimark-Sacker'."""
        base = "stable" if self.stable else "unstable"
        for mu in self.multipliers:
            if abs(abs(mu) - 1.0) < tol:
                if abs(mu.imag) > tol:
                    return base + ", near Neimark-Sacker"
                return base + (", near period doubling" if mu.real < 0 else ", near fold")
        return base


def floquet_multipliers(M: np.ndarray) -> np.ndarray:
    mu = np.linalg.eigvals(M)
    return mu[np.argsort(-np.abs(mu))]


def find_periodic_orbit(model: ChainModel, x_guess: np.ndarray, k: int = 1, t0: float = 0.0,
                        tol: float = 1e-10, max_iter: int = 30, h_max: float = 0.002,
                        contacts: list | None = None) -> PeriodicOrbit:
    """Newton shooting on F(x) = P^k(x) - x with the monodromy from the variational
    equations (through impacts with ``contacts``); converged when |F|_inf < tol. A Newton
    step that would start inside an obstacle is halved until it does not (choose t0 where
    the orbit is off the obstacles: a start on a sliding contact is fine, but its normal
    perturbations are not free)."""
    from analytic.limiters import LimiterError

    x = np.array(x_guess, float)
    n2 = x.size
    res = np.inf
    it = 0
    M = np.eye(n2)
    F = stroboscopic_map(model, x, t0, k, contacts=contacts) - x
    for it in range(1, max_iter + 1):
        res = float(np.max(np.abs(F)))
        _, M = monodromy(model, x, t0, k, h_max, contacts=contacts)
        if res < tol:
            return PeriodicOrbit(x, k, t0, floquet_multipliers(M), res, it, True)
        dx = np.linalg.solve(M - np.eye(n2), -F)
        step = 1.0
        nrm = np.max(np.abs(dx))
        if nrm > 0.5:  # damp large steps
            step = 0.5 / nrm
        for _ in range(30):
            try:
                F = stroboscopic_map(model, x + step * dx, t0, k, contacts=contacts) - (x + step * dx)
                break
            except LimiterError:
                step *= 0.5
        x = x + step * dx
    return PeriodicOrbit(x, k, t0, floquet_multipliers(M), res, it, False)


def refine_periodic_orbit(model: ChainModel, x: np.ndarray, k: int, t0: float = 0.0,
                          contacts: list | None = None, tol: float = 1e-9) -> PeriodicOrbit | None:
    """The periodic orbit behind a stroboscopic sample x that repeats every k periods:
    Newton shooting on P^k, then the smallest divisor q of k with P^q(x*) = x* (a slowly
    converging period-q orbit with a multiplier near -1 samples like period 2q); the
    returned orbit has period q and the multipliers of P^q. None if shooting fails."""
    orbit = find_periodic_orbit(model, x, k, t0, tol=tol, contacts=contacts)
    if not orbit.converged:
        return None
    for q in range(1, k):
        if k % q == 0:
            y = stroboscopic_map(model, orbit.x, t0, q, contacts=contacts)
            if float(np.max(np.abs(y - orbit.x))) <= 100.0 * tol:
                _, M = monodromy(model, orbit.x, t0, q, contacts=contacts)
                return PeriodicOrbit(orbit.x, q, t0, floquet_multipliers(M), orbit.residual, orbit.iterations, True)
    return orbit


def off_contact_start(model: ChainModel, contacts: list, x0: np.ndarray, transient_periods: int,
                      per_period: int = 100, rtol: float = 1e-10, atol: float = 1e-12) -> tuple[float, np.ndarray]:
    """(t0, x(t0)) in the period after ``transient_periods`` where the smallest gap of the
    contacts is largest (a start for shooting or a monodromy with limiters: off every
    obstacle, so all perturbations are admissible); (0-phase, state) without contacts."""
    T = float(model.forcing.period_s)
    k = int(transient_periods)
    if not contacts:
        return k * T, integrate(model, np.asarray(x0, float), np.array([0.0, k * T]), rtol, atol).x[-1]
    from analytic.events import integrate_events

    t = np.linspace(0.0, (k + 1) * T, (k + 1) * per_period + 1)
    tr, _ = integrate_events(model, contacts, np.asarray(x0, float), t, rtol, atol)
    gaps = np.array([min(c.gap(y[:model.n_links]) for c in contacts) for y in tr.x[k * per_period:]])
    i = k * per_period + int(np.argmax(gaps))
    return float(t[i]), tr.x[i].copy()


def detect_bifurcations(values: np.ndarray, multipliers: list[np.ndarray], tol: float = 0.0) -> list[dict]:
    """Crossings of the unit circle between consecutive points of a sweep of periodic
    orbits: {'value', 'kind': 'period doubling' | 'fold' | 'Neimark-Sacker'}."""
    out = []
    for i in range(1, len(values)):
        a, b = multipliers[i - 1], multipliers[i]
        ra, rb = np.max(np.abs(a)), np.max(np.abs(b))
        if (ra - 1.0 - tol) * (rb - 1.0 - tol) < 0:
            mu = b[0] if rb > ra else a[0]
            kind = "Neimark-Sacker" if abs(mu.imag) > 1e-6 else ("period doubling" if mu.real < 0 else "fold")
            out.append({"value": float(0.5 * (values[i - 1] + values[i])), "kind": kind})
    return out
