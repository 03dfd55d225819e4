"""Output of the Exudyn chain: the solver's accepted steps sampled at the requested times.

Each step's (psi, psi_dot, psi_ddot) at both ends gives the quintic Hermite interpolant of
``kinematics.quintic_hermite``; a failed run keeps the samples computed so far.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from analytic import IntegrationError, Trajectory

from .kinematics import Array, absolute_from_relative, quintic_hermite


@dataclass
class SegmentRecord:
    """The solver's accepted steps on one segment: t (m,), q, q_t, q_tt (m, n), relative."""

    t: Array
    q: Array
    q_t: Array
    q_tt: Array
    rejected: int


def sample_segment(rec: SegmentRecord, t_eval: Array, out: Array, a: float, b: float) -> None:
    """Write the samples of t_eval in [a, b] into out (absolute angles, velocities)."""
    lo = int(np.searchsorted(t_eval, a, side="left"))
    hi = int(np.searchsorted(t_eval, b, side="right"))
    if hi <= lo:
        return
    n = rec.q.shape[1]
    psi, omega = quintic_hermite(
        t_eval[lo:hi], rec.t, absolute_from_relative(rec.q), absolute_from_relative(rec.q_t),
        absolute_from_relative(rec.q_tt),
    )
    out[lo:hi, :n] = psi
    out[lo:hi, n:2 * n] = omega


def with_partial(err: IntegrationError, t_eval: Array, out: Array, n_fev: int) -> IntegrationError:
    """Attach the samples computed so far (``err.partial``), as ``analytic.integrate`` does."""
    done = np.all(np.isfinite(out), axis=1)
    m = t_eval.size if done.all() else int(np.argmin(done))
    err.partial = Trajectory(t_eval[:m].copy(), out[:m].copy(), n_fev)
    return err
