"""The textbook impacting check: a ball bouncing on a sinusoidally vibrating table.

Exact model (no high-bounce approximation): table s(t) = A sin(w t) [m], ball height y [m]
in free flight y'' = -g, impact when y = s(t) with Newton's law relative to the table,

    v+ - s'(t) = -e (v- - s'(t)),    i.e.  v+ = (1 + e) s'(t) - e v-.

State (y, v, t) with the time (forcing phase) as the third coordinate. The flight is
exact (Phi_flight = [[1, tau, 0], [0, 1, 0], [0, 0, 1]]); at an impact the saltation
matrix of ``saltation.saltation_matrix`` with the moving surface h = y - s(t)
(grad h = (1, 0, -s'(t))), the impact map's Jacobian D = [[1, 0, 0], [0, -e, (1 + e) s''],
[0, 0, 1]] and f = (v, -g, 1) before and after. So the check exercises the same saltation
formula, QR accumulator and -inf bookkeeping as the chain, on a system with known answers:

* period-1 orbit (one impact per table period T = 2 pi / w, flight time T): v+ = g T / 2,
  s'(t*) = g T (1 - e) / (2 (1 + e)); the impact map (t_k, v_k) -> (t_k+1, v_k+1) has the
  Jacobian

      [[1, T / W], [(1 + e) s'', (1 + e) s'' T / W + e g T / W - e]],   W = g T / 2 + s'(t*),

  with det = e^2; the flow's exponents are log |mu_i| / T and 0 (the phase), their sum
  2 log(e) / T.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from .benettin import QRAccumulator
from .saltation import saltation_matrix


@dataclass(frozen=True)
class BouncingBall:
    """g [m/s^2], restitution e [-], table amplitude A [m] and angular frequency w [rad/s]."""

    amplitude_m: float
    omega_rad_s: float
    restitution: float
    gravity_mps2: float = 9.81

    @property
    def period_s(self) -> float:
        return 2.0 * math.pi / self.omega_rad_s

    def table(self, t: float) -> tuple[float, float, float]:
        """(s, s', s'') of the table at t [m, m/s, m/s^2]."""
        A, w = self.amplitude_m, self.omega_rad_s
        return A * math.sin(w * t), A * w * math.cos(w * t), -A * w * w * math.sin(w * t)

    def next_impact(self, t: float, v: float) -> float:
        """Time of the next impact after leaving the table at t with velocity v (> s'(t))."""
        g = self.gravity_mps2
        y0 = self.table(t)[0]

        def gap(u: float) -> float:
            tau = u - t
            return y0 + v * tau - 0.5 * g * tau * tau - self.table(u)[0]

        dt = self.period_s / 400.0
        a = t + 1e-12
        for _ in range(400000):
            b = a + dt
            if gap(b) < 0.0:
                return brentq(gap, a, b, xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=200)
            a = b
        raise RuntimeError("no impact found (the ball left for good)")

    def saltation(self, t: float, v_minus: float, v_plus: float) -> np.ndarray:
        """3 x 3 saltation matrix of the impact at t (module docstring)."""
        e, g = self.restitution, self.gravity_mps2
        _, sd, sdd = self.table(t)
        D = np.array([[1.0, 0.0, 0.0], [0.0, -e, (1.0 + e) * sdd], [0.0, 0.0, 1.0]])
        return saltation_matrix(D, np.array([v_minus, -g, 1.0]), np.array([v_plus, -g, 1.0]),
                                np.array([1.0, 0.0, -sd]))

    def lyapunov_spectrum(self, t0: float, v0: float, impacts: int, transient: int = 0) -> np.ndarray:
        """Exponents [1/s] (descending) from a take-off at t0 with velocity v0, averaged over
        ``impacts`` impacts after ``transient`` ones; QR after every impact."""
        e, g = self.restitution, self.gravity_mps2
        t, v = float(t0), float(v0)
        acc = QRAccumulator(3, keep_last=1)
        Phi = np.eye(3)
        t_start = t
        for k in range(transient + impacts):
            t1 = self.next_impact(t, v)
            tau = t1 - t
            v_minus = v - g * tau
            v_plus = (1.0 + e) * self.table(t1)[1] - e * v_minus
            if k == transient:
                Phi[:] = np.eye(3)
                acc = QRAccumulator(3, keep_last=1)
                t_start = t
            flight = np.array([[1.0, tau, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
            S = self.saltation(t1, v_minus, v_plus)
            Phi[:] = S @ flight @ Phi
            if k >= transient:
                acc.reorthonormalise(Phi)
            t, v = t1, v_plus
        return np.sort(acc.exponents(t - t_start))[::-1]

    def period_one_orbits(self) -> list[dict]:
        """The period-1 orbits (impact phase t* in [0, T), take-off velocity v+, multipliers,
        exponents [1/s]) that exist at these parameters (module docstring)."""
        e, g, T, A, w = self.restitution, self.gravity_mps2, self.period_s, self.amplitude_m, self.omega_rad_s
        sd = g * T * (1.0 - e) / (2.0 * (1.0 + e))
        c = sd / (A * w)
        if abs(c) > 1.0:
            return []
        out = []
        for sgn in (1.0, -1.0):
            phase = math.atan2(sgn * math.sqrt(1.0 - c * c), c) % (2.0 * math.pi)
            t_star = phase / w
            sdd = self.table(t_star)[2]
            W = g * T / 2.0 + sd
            Jm = np.array([[1.0, T / W], [(1.0 + e) * sdd, ((1.0 + e) * sdd + e * g) * T / W - e]])
            mu = np.linalg.eigvals(Jm)
            lam = np.sort(np.log(np.abs(mu)) / T)[::-1]
            out.append({"t_star": t_star, "v_plus": g * T / 2.0, "multipliers": mu,
                        "stable": bool(np.max(np.abs(mu)) < 1.0), "exponents": np.append(lam, 0.0)})
        return out
