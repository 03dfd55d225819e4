"""Fast reference integrator: compiled DOP853 (Dormand-Prince 8(5,3)) with dense output.

The Runge-Kutta tableau, error estimators and the 7th-order dense-output coefficients
are Hairer's (``analytic.dop853``, taken at import from scipy's DOP853 implementation, so
both integrators share exactly one set of constants). The stepping loop, step-size control
and dense output are the one compiled loop of ``event_location.event_segment``, here with no
contact watched or active (its field is then ``rhs_into`` called directly).

The forcing's switching instants (square wave, recorded control) split the time span
into segments on which the right-hand side is smooth; the integrator restarts at each
one, so the jump costs no accuracy. Angles are returned at the requested sample times
by the dense output (no step is shortened to hit a sample)."""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np
from .chain import Array
from .dop853 import ZERO, C, state_token
from .event_location import event_segment
from .dynamics import ChainModel, kernel_work
from .layout import drive_offset

class IntegrationError(RuntimeError):
    """The integration failed (step size underflow, non-finite state, too many steps).

    ``partial`` is the ``Trajectory`` of the samples computed before the failure (None when
    nothing was), so that no finished work is lost.
    """

    def __init__(self, message: str, partial: "Trajectory | None" = None) -> None:
        super().__init__(message)
        self.partial = partial


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True, inline="always")
def set_piece(p, k, a, inputs, i_in):
    """Write piece k's joint-torque input (row k of ``inputs``: A, B; ``layout``) with t_ref = a
    [s] into p at the input block i_in; nothing where ``inputs`` has no columns (no input)."""
    if inputs.shape[1] > 0:
        p[i_in] = 1.0
        p[i_in + 1] = a
        for i in range(inputs.shape[1]):
            p[i_in + 2 + i] = inputs[k, i]


@nb.njit(cache=True, nogil=True, no_cfunc_wrapper=True)
def _segments(cuts, taus, inputs, y0, rtol, atol, t_eval, out, max_steps, C, p, work, i_tau, n2):
    """All smooth segments [cuts_k, cuts_k+1] with link-1 torque taus_k and joint-torque input
    row inputs_k (``set_piece``), in one compiled call.

    Each segment is ``event_segment`` with no contacts (G None: its event checks are not
    compiled): the free field. Returns (y_end, i_out, n_fev, status, failed segment or -1);
    the step size is carried across a switch; n2: the state's ``dop853.state_token``."""
    watch = np.zeros(0, dtype=np.int64)
    armed = np.zeros(0, dtype=np.bool_)
    act = np.zeros(0, dtype=np.int64)
    y = y0.copy()
    h = -1.0
    i_out = ZERO
    nfev = 0
    i_in = i_tau + 4 + int(p[0])  # the input block (``layout.input_offset``)
    for k in range(cuts.size - 1):
        a = cuts[k]
        b = cuts[k + 1]
        if b <= a:
            continue
        p[i_tau] = taus[k]
        set_piece(p, k, a, inputs, i_in)
        left = max_steps - nfev // 12  # the budget bounds the whole call (a recorded input has a piece per sample)
        if left <= 0:
            return y, i_out, nfev, 3, k
        y, _, h, i_out, nf, status, _, _ = event_segment(a, b, y, h, rtol, atol, t_eval, out, i_out, left,
                                                         C, p, work, None, watch, armed, act, 0.0, 0.0, 0.0, 0.0, n2)
        nfev += nf
        if status != 0:
            return y, i_out, nfev, status, k
    return y, i_out, nfev, 0, -1


@dataclass
class Trajectory:
    """Samples of a run: t [s] (n_samples,), x = (psi [rad], psi_dot [rad/s][, extra]) (n_samples, 2n[+k]);
    ``links`` n (None: x.shape[1] // 2, right for k <= 1 extra states)."""

    t: Array
    x: Array
    n_fev: int = 0
    links: int | None = None

    @property
    def n_links(self) -> int:
        return self.links if self.links is not None else self.x.shape[1] // 2

    @property
    def psi(self) -> Array:
        return self.x[:, : self.n_links]

    @property
    def omega(self) -> Array:
        return self.x[:, self.n_links : 2 * self.n_links]

    @property
    def extra(self) -> Array:
        """Extra states beyond (psi, psi_dot): the lagged drive torque [N m], the presliding
        deflections z_j [rad] (``dynamics.ChainModel.n_state``)."""
        return self.x[:, 2 * self.n_links :]


def full_state(model: ChainModel, x0: Array, t0: float) -> Array:
    """The model's initial state from x0 at t0 [s]: (psi [rad], psi_dot [rad/s]) of 2n entries
    extended by a lagged drive's torque in its steady state, tau_m(t0) = M_e(t0) [N m], and the
    joint-state term's z_j = 0 (relaxed) where x0 stops before them; a full x0 as it is (a
    float array)."""
    x0 = np.ascontiguousarray(x0, dtype=float)
    n = model.n_links
    states = n if model.effects.joint_states else 0
    if x0.size == 2 * n and model.n_state - states > x0.size:
        x0 = np.append(x0, model.forcing.value(t0))
    if states and x0.size == model.n_state - states:
        x0 = np.append(x0, np.zeros(states))
    return x0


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
    call). ``max_steps`` bounds the steps of the whole call (counted as 12 field calls each).
    Raises IntegrationError (with the samples
    computed so far attached as ``.partial``) when the solution diverges.
    """
    t_eval = np.ascontiguousarray(t_eval, dtype=float)
    if t_eval.ndim != 1 or t_eval.size < 1 or (t_eval[1:] < t_eval[:-1]).any():
        raise ValueError("t_eval must be a non-empty, non-decreasing 1-D array")
    t0, tf = float(t_eval[0]), float(t_eval[-1])
    x0 = full_state(model, x0, t0)
    if x0.size != model.n_state:
        raise ValueError(f"x0 has {x0.size} entries, expected {model.n_state}")
    cuts, taus = model.forcing.segments(t0, tf)
    inputs = model.forcing.input_pieces(cuts, model.n_links)
    out = np.full((t_eval.size, x0.size), np.nan)
    p = model.packed(0.0)
    i_tau = drive_offset(model.n_links)  # the tau_const slot of p
    _, i_out, nfev, status, k = _segments(cuts, taus, inputs, x0, rtol, atol, t_eval, out, max_steps,
                                          C, p, kernel_work(p), i_tau, state_token(x0.size))
    if status != 0:
        why = {1: "step size underflow", 2: "non-finite state", 3: "too many steps"}[status]
        raise IntegrationError(f"integration failed at t = {cuts[k]:.6g}..{cuts[k + 1]:.6g} s: {why}",
                               Trajectory(t_eval[:i_out].copy(), out[:i_out].copy(), nfev, model.n_links))
    if t0 == tf:
        out[0] = x0
    return Trajectory(t_eval, out, nfev, model.n_links)
