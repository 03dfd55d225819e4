"""Fast reference integrator: compiled DOP853 (Dormand-Prince 8(5,3)) with dense output.

The Runge-Kutta tableau, error estimators and the 7th-order dense-output coefficients
are Hairer's (taken at import from scipy's DOP853 implementation, so both integrators
share exactly one set of constants). The stepping loop, step-size control and dense
output are compiled with numba.

The forcing's switching instants (square wave, recorded control) split the time span
into segments on which the right-hand side is smooth; the integrator restarts at each
one, so the jump costs no accuracy. Angles are returned at the requested sample times
by the dense output (no step is shortened to hit a sample).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np
from scipy.integrate._ivp import dop853_coefficients as _dop

from .chain import Array
from .dynamics import ChainModel, chain_rhs

_NS = _dop.N_STAGES  # 12
_A = np.ascontiguousarray(_dop.A, dtype=float)
_B = np.ascontiguousarray(_dop.B, dtype=float)
_C = np.ascontiguousarray(_dop.C, dtype=float)
_E3 = np.ascontiguousarray(_dop.E3, dtype=float)
_E5 = np.ascontiguousarray(_dop.E5, dtype=float)
_D = np.ascontiguousarray(_dop.D, dtype=float)

SAFETY = 0.9
MIN_FACTOR = 0.2
MAX_FACTOR = 10.0


class IntegrationError(RuntimeError):
    """The integration failed (step size underflow, non-finite state, too many steps)."""


@nb.njit(cache=True)
def _rk_stages(t, y, f, h, Kst, A, B, C, K_, Mg, T, eps, c, force):
    n2 = y.size
    Kst[0] = f
    for s in range(1, _NS):
        dy = np.zeros(n2)
        for j in range(s):
            a = A[s, j]
            if a != 0.0:
                dy += a * Kst[j]
        Kst[s] = chain_rhs(t + C[s] * h, y + h * dy, K_, Mg, T, eps, c, force)
    ynew = y.copy()
    acc = np.zeros(n2)
    for j in range(_NS):
        acc += B[j] * Kst[j]
    ynew += h * acc
    fnew = chain_rhs(t + h, ynew, K_, Mg, T, eps, c, force)
    Kst[_NS] = fnew
    return ynew, fnew


@nb.njit(cache=True)
def _dense(t_old, h, y_old, y, f_old, f, Kst, A, C, D, K_, Mg, T, eps, c, force):
    """Fill the extra stages and return the 7 x n interpolation coefficients F."""
    n2 = y.size
    for s in range(_NS + 1, 16):
        dy = np.zeros(n2)
        for j in range(s):
            a = A[s, j]
            if a != 0.0:
                dy += a * Kst[j]
        Kst[s] = chain_rhs(t_old + C[s] * h, y_old + h * dy, K_, Mg, T, eps, c, force)
    F = np.empty((7, n2))
    dy = y - y_old
    F[0] = dy
    F[1] = h * f_old - dy
    F[2] = 2.0 * dy - h * (f + f_old)
    for r in range(4):
        acc = np.zeros(n2)
        for j in range(16):
            acc += D[r, j] * Kst[j]
        F[3 + r] = h * acc
    return F


@nb.njit(cache=True)
def _eval_dense(F, y_old, x):
    y = np.zeros(y_old.size)
    for i in range(7):
        y += F[6 - i]
        if i % 2 == 0:
            y *= x
        else:
            y *= 1.0 - x
    return y + y_old


@nb.njit(cache=True)
def _segment(t0, t1, y0, h0, rtol, atol, t_eval, out, i_out, max_steps, A, B, C, E3, E5, D,
             K_, Mg, T, eps, c, force):
    """Integrate from t0 to t1; write dense output at t_eval[i_out:] <= t1 into out.

    Returns (y1, h_next, i_out, n_fev, status); status 0 ok, 1 step underflow,
    2 non-finite state, 3 too many steps.
    """
    n2 = y0.size
    Kst = np.zeros((16, n2))
    t = t0
    y = y0.copy()
    f = chain_rhs(t, y, K_, Mg, T, eps, c, force)
    nfev = 1
    h = h0
    if h <= 0.0:
        # Hairer's starting step
        sc = atol + np.abs(y) * rtol
        d0 = np.sqrt(np.mean((y / sc) ** 2))
        d1 = np.sqrt(np.mean((f / sc) ** 2))
        h_ = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
        y1 = y + h_ * f
        f1 = chain_rhs(t + h_, y1, K_, Mg, T, eps, c, force)
        nfev += 1
        d2 = np.sqrt(np.mean(((f1 - f) / sc) ** 2)) / h_
        if d1 <= 1e-15 and d2 <= 1e-15:
            h1 = max(1e-6, h_ * 1e-3)
        else:
            h1 = (0.01 / max(d1, d2)) ** (1.0 / 8.0)
        h = min(100.0 * h_, h1)
    n_eval = t_eval.size
    # samples at exactly t0
    while i_out < n_eval and t_eval[i_out] <= t0:
        if t_eval[i_out] == t0:
            out[i_out] = y
        i_out += 1
    steps = 0
    while t < t1:
        if steps >= max_steps:
            return y, h, i_out, nfev, 3
        steps += 1
        min_step = 10.0 * np.abs(np.nextafter(t, np.inf) - t)
        if h < min_step:
            return y, h, i_out, nfev, 1
        last = False
        if t + h >= t1:
            h = t1 - t
            last = True
        accepted = False
        while not accepted:
            ynew, fnew = _rk_stages(t, y, f, h, Kst, A, B, C, K_, Mg, T, eps, c, force)
            nfev += _NS
            e5 = np.zeros(n2)
            e3 = np.zeros(n2)
            for j in range(_NS + 1):
                e5 += E5[j] * Kst[j]
                e3 += E3[j] * Kst[j]
            sc = atol + np.maximum(np.abs(y), np.abs(ynew)) * rtol
            e5n = np.sum((e5 / sc) ** 2)
            e3n = np.sum((e3 / sc) ** 2)
            if e5n == 0.0 and e3n == 0.0:
                err = 0.0
            else:
                err = h * e5n / np.sqrt((e5n + 0.01 * e3n) * n2)
            if not np.all(np.isfinite(ynew)):
                err = np.inf
            if err < 1.0:
                accepted = True
                fac = MAX_FACTOR if err == 0.0 else min(MAX_FACTOR, SAFETY * err ** (-1.0 / 8.0))
            else:
                if not np.isfinite(err):
                    fac = MIN_FACTOR
                else:
                    fac = max(MIN_FACTOR, SAFETY * err ** (-1.0 / 8.0))
                h *= fac
                last = False
                if h < min_step:
                    if not np.all(np.isfinite(ynew)):
                        return y, h, i_out, nfev, 2
                    return y, h, i_out, nfev, 1
                continue
        t_new = t1 if last else t + h
        if i_out < n_eval and t_eval[i_out] <= t_new:
            F = _dense(t, h, y, ynew, f, fnew, Kst, A, C, D, K_, Mg, T, eps, c, force)
            nfev += 3
            while i_out < n_eval and t_eval[i_out] <= t_new:
                out[i_out] = _eval_dense(F, y, (t_eval[i_out] - t) / h)
                i_out += 1
        h_used = h
        t = t_new
        y = ynew
        f = fnew
        h = h_used * fac
    return y, h, i_out, nfev, 0


@dataclass
class Trajectory:
    """Samples of a run: t [s] (n_samples,), x = (psi [rad], psi_dot [rad/s]) (n_samples, 2n)."""

    t: Array
    x: Array
    n_fev: int = 0

    @property
    def n_links(self) -> int:
        return self.x.shape[1] // 2

    @property
    def psi(self) -> Array:
        return self.x[:, : self.n_links]

    @property
    def omega(self) -> Array:
        return self.x[:, self.n_links :]


def integrate(
    model: ChainModel,
    x0: Array,
    t_eval: Array,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    max_steps: int = 10_000_000,
) -> Trajectory:
    """Integrate the chain from x0 at t_eval[0] and sample the state at t_eval [s].

    Restarts exactly at the forcing's switching instants. Raises IntegrationError (with
    the samples computed so far attached as ``.partial``) when the solution diverges.
    """
    t_eval = np.ascontiguousarray(t_eval, dtype=float)
    if t_eval.ndim != 1 or t_eval.size < 1 or np.any(np.diff(t_eval) < 0):
        raise ValueError("t_eval must be a non-empty, non-decreasing 1-D array")
    x0 = np.ascontiguousarray(x0, dtype=float)
    if x0.size != 2 * model.n_links:
        raise ValueError(f"x0 has {x0.size} entries, expected {2 * model.n_links}")
    t0, tf = float(t_eval[0]), float(t_eval[-1])
    cuts = np.concatenate([[t0], model.forcing.switch_times(t0, tf), [tf]])
    out = np.full((t_eval.size, x0.size), np.nan)
    y = x0
    h = -1.0
    i_out = 0
    nfev = 0
    for a, b in zip(cuts[:-1], cuts[1:]):
        if b <= a:
            continue
        args = model.arrays(model.forcing.segment_value(a, b))
        y, h_next, i_out, nf, status = _segment(
            a, b, y, h, rtol, atol, t_eval, out, i_out, max_steps,
            _A, _B, _C, _E3, _E5, _D, *args,
        )
        nfev += nf
        if status != 0:
            why = {1: "step size underflow", 2: "non-finite state", 3: "too many steps"}[status]
            err = IntegrationError(f"integration failed at t = {a:.6g}..{b:.6g} s: {why}")
            err.partial = Trajectory(t_eval[:i_out].copy(), out[:i_out].copy(), nfev)  # type: ignore[attr-defined]
            raise err
        # keep the step size across a switch, but not larger than the coming segment
        h = h_next
    if t0 == tf:
        out[0] = x0
    return Trajectory(t_eval, out, nfev)
