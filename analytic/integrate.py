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
from ._unrolled import rhs_into
from .chain import Array
from .dop853 import (A, B, C, D, E3, E5, N_STAGES, dense_coefficients, error_norm, eval_dense, stage_sum, start_step,
                     start_step_trial, step_factor)
from .dynamics import ChainModel, base_size

class IntegrationError(RuntimeError):
    """The integration failed (step size underflow, non-finite state, too many steps).

    ``partial`` is the ``Trajectory`` of the samples computed before the failure (None when
    nothing was), so that no finished work is lost.
    """

    def __init__(self, message: str, partial: "Trajectory | None" = None) -> None:
        super().__init__(message)
        self.partial = partial


@nb.njit(cache=True, error_model="numpy")
def _rk_step(t, y, h, Kst, ynew, ytmp, A, B, C, p, work):
    """One DOP853 step from (t, y) with Kst[0] = f(t, y); fills Kst[1..12] and ynew."""
    for s in range(1, N_STAGES):
        stage_sum(Kst, A[s], s, y, h, ytmp)
        rhs_into(t + C[s] * h, ytmp, Kst[s], p, work)
    stage_sum(Kst, B, N_STAGES, y, h, ynew)
    rhs_into(t + h, ynew, Kst[N_STAGES], p, work)


@nb.njit(cache=True, error_model="numpy")
def _dense(t_old, h, y_old, y, Kst, F, ytmp, A, C, D, p, work):
    """Fill the extra stages and the 7 x n interpolation coefficients F of the last step."""
    for s in range(N_STAGES + 1, 16):
        stage_sum(Kst, A[s], s, y_old, h, ytmp)
        rhs_into(t_old + C[s] * h, ytmp, Kst[s], p, work)
    dense_coefficients(h, y_old, y, Kst, F, D)


@nb.njit(cache=True, error_model="numpy")
def _segment(t0, t1, y0, h0, rtol, atol, t_eval, out, i_out, max_steps, A, B, C, E3, E5, D, p):
    """Integrate from t0 to t1; write dense output at t_eval[i_out:] <= t1 into out.

    Returns (y1, h_next, i_out, n_fev, status); status 0 ok, 1 step underflow,
    2 non-finite state, 3 too many steps.
    """
    n2 = y0.size
    n = n2 // 2
    work = np.empty(3 * n * n + 4 * n)  # scratch for loop-form kernels
    Kst = np.zeros((16, n2))
    F = np.zeros((7, n2))
    ytmp = np.empty(n2)
    ynew = np.empty(n2)
    t = t0
    y = y0.copy()
    rhs_into(t, y, Kst[0], p, work)
    nfev = 1
    h = h0
    if h <= 0.0:
        h_, d1 = start_step_trial(y, Kst[0], rtol, atol)
        for i in range(n2):
            ytmp[i] = y[i] + h_ * Kst[0, i]
        rhs_into(t + h_, ytmp, Kst[1], p, work)
        nfev += 1
        h = start_step(y, Kst[0], Kst[1], h_, d1, rtol, atol)
    n_eval = t_eval.size
    while i_out < n_eval and t_eval[i_out] <= t0:
        if t_eval[i_out] == t0:
            out[i_out] = y
        i_out += 1
    steps = 0
    fac = 1.0
    while t < t1:
        if steps >= max_steps:
            return y, h, i_out, nfev, 3
        steps += 1
        min_step = 10.0 * abs(np.nextafter(t, np.inf) - t)
        if h < min_step:
            return y, h, i_out, nfev, 1
        last = False
        if t + h >= t1:
            h = t1 - t
            last = True
        while True:
            _rk_step(t, y, h, Kst, ynew, ytmp, A, B, C, p, work)
            nfev += N_STAGES
            err, finite = error_norm(Kst, y, ynew, h, rtol, atol, E3, E5)
            fac = step_factor(err)
            if err < 1.0:
                break
            h *= fac
            last = False
            if h < min_step:
                return y, h, i_out, nfev, (1 if finite else 2)
        t_new = t1 if last else t + h
        if i_out < n_eval and t_eval[i_out] <= t_new:
            _dense(t, h, y, ynew, Kst, F, ytmp, A, C, D, p, work)
            nfev += 3
            while i_out < n_eval and t_eval[i_out] <= t_new:
                eval_dense(F, y, (t_eval[i_out] - t) / h, out[i_out])
                i_out += 1
        h_used = h
        t = t_new
        y[:] = ynew
        Kst[0, :] = Kst[N_STAGES, :]
        h = h_used * fac
    return y, h, i_out, nfev, 0


@nb.njit(cache=True)
def _segments(cuts, taus, y0, rtol, atol, t_eval, out, max_steps, A, B, C, E3, E5, D, p, i_tau):
    """All smooth segments [cuts_k, cuts_k+1] with link-1 torque taus_k, in one compiled call.

    Returns (y_end, i_out, n_fev, status, failed segment or -1); the step size is carried
    across a switch."""
    y = y0.copy()
    h = -1.0
    i_out = 0
    nfev = 0
    for k in range(cuts.size - 1):
        a = cuts[k]
        b = cuts[k + 1]
        if b <= a:
            continue
        p[i_tau] = taus[k]
        y, h, i_out, nf, status = _segment(a, b, y, h, rtol, atol, t_eval, out, i_out, max_steps,
                                           A, B, C, E3, E5, D, p)
        nfev += nf
        if status != 0:
            return y, i_out, nfev, status, k
    return y, i_out, nfev, 0, -1


@dataclass
class Trajectory:
    """Samples of a run: t [s] (n_samples,), x = (psi [rad], psi_dot [rad/s][, extra]) (n_samples, 2n[+k])."""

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
        return self.x[:, self.n_links : 2 * self.n_links]

    @property
    def extra(self) -> Array:
        """Extra states beyond (psi, psi_dot), e.g. the lagged drive torque [N m]."""
        return self.x[:, 2 * self.n_links :]


def integrate(
    model: ChainModel,
    x0: Array,
    t_eval: Array,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    max_steps: int = 10_000_000,
) -> Trajectory:
    """Integrate the chain from x0 at t_eval[0] and sample the state at t_eval [s].

    Restarts exactly at the forcing's switching instants (all segments in one compiled
    call). ``max_steps`` bounds each segment. Raises IntegrationError (with the samples
    computed so far attached as ``.partial``) when the solution diverges.
    """
    t_eval = np.ascontiguousarray(t_eval, dtype=float)
    if t_eval.ndim != 1 or t_eval.size < 1 or np.any(np.diff(t_eval) < 0):
        raise ValueError("t_eval must be a non-empty, non-decreasing 1-D array")
    x0 = np.ascontiguousarray(x0, dtype=float)
    t0, tf = float(t_eval[0]), float(t_eval[-1])
    if x0.size == 2 * model.n_links and model.n_state > x0.size:
        # the lagged drive starts in its steady state, tau_m(t0) = M_e(t0)
        x0 = np.append(x0, model.forcing.value(t0))
    if x0.size != model.n_state:
        raise ValueError(f"x0 has {x0.size} entries, expected {model.n_state}")
    cuts = np.concatenate([[t0], model.forcing.switch_times(t0, tf), [tf]])
    taus = np.array([model.forcing.segment_value(a, b) for a, b in zip(cuts[:-1], cuts[1:])])
    out = np.full((t_eval.size, x0.size), np.nan)
    p = model.packed(0.0)
    i_tau = base_size(model.n_links) - 4  # the tau_const slot of p
    _, i_out, nfev, status, k = _segments(cuts, taus, x0, rtol, atol, t_eval, out, max_steps,
                                          A, B, C, E3, E5, D, p, i_tau)
    if status != 0:
        why = {1: "step size underflow", 2: "non-finite state", 3: "too many steps"}[status]
        raise IntegrationError(f"integration failed at t = {cuts[k]:.6g}..{cuts[k + 1]:.6g} s: {why}",
                               Trajectory(t_eval[:i_out].copy(), out[:i_out].copy(), nfev))
    if t0 == tf:
        out[0] = x0
    return Trajectory(t_eval, out, nfev)
