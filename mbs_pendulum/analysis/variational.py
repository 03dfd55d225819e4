"""Variational equations of the forced chain, free or sliding on limiters (compiled RK4).

The forced chain x' = f(t, x), x = (psi, psi_dot) in R^{2n}, is made autonomous with the
forcing phase (time) as an extra coordinate; its perturbation (delta x, delta t) obeys

    delta x' = J(t, x) delta x + f_t(t, x) delta t,     delta t' = 0,

J = d f / d x and f_t = d f / d t. For the free chain both come from the closed form
(``analytic.dynamics.chain_jacobian``). While contacts S are in permanent contact the
field is the constrained one of ``analytic.events`` (eq. (1)-(2) there),

    f_c(t, x) = f(t, x) + (0, M^-1 J_S^T lambda_S(t, x)),

whose Jacobian is taken by central differences of the compiled f_c (steps 1e-6 relative;
truncation ~1e-12, round-off ~1e-10: the reaction term has no closed-form derivative
here, and differencing f_c as a whole costs half of differencing the reaction alone).
Without an active contact the closed-form ``chain_jacobian`` is used, the effects' joint
and link terms included (their derivatives generated from each effect's ``torque``); the
differencing also serves a model with a bearing term (load-dependent friction, which
reads the accelerations); the motor lag's extra state is not covered.
On the constraint's tangent space the Baumgarte terms of lambda have zero derivative, so
they do not bias the tangent dynamics; the normal directions are removed at the onset of
the contact by the saltation matrix (``saltation``).

A piecewise-constant forcing (square wave) jumps at the instants t_s. There the flow is
continuous but f jumps from f- to f+; a phase-advanced trajectory crosses the switch
delta t earlier and so runs delta t longer on f+, which gives the saltation matrix of a
time-dependent discontinuity (Aizerman-Gantmakher)

    delta x+ = delta x- + (f+ - f-) delta t,     delta t+ = delta t-,

unipotent (det = 1, so it adds nothing to the sum of the exponents).

The augmented system (x, Phi, integral of tr J) is integrated by a compiled classical RK4
on each smooth segment, in chunks of ``CHUNK_STEPS`` equal steps of at most h_max and at
most ``ROT_STEP`` / max |psi_dot_i| (0.02 rad of rotation per step: RK4's error then stays
~1e-10 per step also for a whirling chain, where 3 ms steps would turn links by 0.4 rad).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from analytic.constrained import constrained_rhs
from analytic.dop853 import state_token
from analytic.dynamics import (
    ChainModel,
    jacobian_with,
    kernel_work,
    smooth_effects,
)
from analytic.layout import drive_offset

#: relative central-difference step of the constrained field's Jacobian
FD_STEP = 1e-6
#: largest rotation of any link per RK4 step [rad] (a whirling chain needs steps below h_max)
ROT_STEP = 0.02
#: RK4 steps per chunk, after which the step is chosen again from the angular velocities
CHUNK_STEPS = 64
NO_ACTIVE = np.zeros(0, dtype=np.int64)


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True)
def _differenced_jacobian(t, x, p, work, G, act, beta, J, ft, token):
    """J, ft <- d f_c / d x, d f_c / d t of the (constrained) field by central differences."""
    n2 = x.size
    lam = np.zeros(act.size)
    fp = np.empty(n2)
    fm = np.empty(n2)
    xp = x.copy()
    for j in range(n2 + 1):
        hj = FD_STEP * max(1.0, abs(x[j]) if j < n2 else abs(t))
        if j < n2:
            xp[j] = x[j] + hj
            constrained_rhs(t, xp, fp, p, work, G, act, beta, lam, token)
            xp[j] = x[j] - hj
            constrained_rhs(t, xp, fm, p, work, G, act, beta, lam, token)
            xp[j] = x[j]
            for i in range(n2):
                J[i, j] = (fp[i] - fm[i]) / (2.0 * hj)
        else:
            constrained_rhs(t + hj, xp, fp, p, work, G, act, beta, lam, token)
            constrained_rhs(t - hj, xp, fm, p, work, G, act, beta, lam, token)
            for i in range(n2):
                ft[i] = (fp[i] - fm[i]) / (2.0 * hj)


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True)
def _aug_deriv(t, x, Phi, p, work, dx, dPhi, n2, d, G, act, beta, token):
    """dx = f(t, x) (constrained by the active set act); dPhi = A Phi with
    A = [[J, f_t], [0, 0]]; returns tr J."""
    lam = np.zeros(max(act.size, 1))
    constrained_rhs(t, x, dx, p, work, G, act, beta, lam, token)
    if act.size > 0 or not smooth_effects(p):  # sliding, or a bearing term / drive lag on
        J = np.empty((n2, n2))
        ft = np.empty(n2)
        _differenced_jacobian(t, x, p, work, G, act, beta, J, ft, token)
    else:
        J, ft = jacobian_with(t, x, p, work)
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


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True)
def _rk4_stage(x, Phi, kx, kP, c, xt, Pt):
    """xt = x + c kx, Pt = Phi + c kP (an RK4 stage point)."""
    for i in range(x.size):
        xt[i] = x[i] + c * kx[i]
    d = Phi.shape[0]
    for i in range(d):
        for k in range(d):
            Pt[i, k] = Phi[i, k] + c * kP[i, k]


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True)
def _rk4_segment(a, b, nsteps, x, Phi, p, work, G, act, beta, token):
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
        tr1 = _aug_deriv(t, x, Phi, p, work, k1, P1, n2, d, G, act, beta, token)
        _rk4_stage(x, Phi, k1, P1, 0.5 * h, xt, Pt)
        tr2 = _aug_deriv(t + 0.5 * h, xt, Pt, p, work, k2, P2, n2, d, G, act, beta, token)
        _rk4_stage(x, Phi, k2, P2, 0.5 * h, xt, Pt)
        tr3 = _aug_deriv(t + 0.5 * h, xt, Pt, p, work, k3, P3, n2, d, G, act, beta, token)
        _rk4_stage(x, Phi, k3, P3, h, xt, Pt)
        tr4 = _aug_deriv(t + h, xt, Pt, p, work, k4, P4, n2, d, G, act, beta, token)
        for i in range(n2):
            x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        for i in range(d):
            for k in range(d):
                Phi[i, k] += h / 6.0 * (P1[i, k] + 2.0 * P2[i, k] + 2.0 * P3[i, k] + P4[i, k])
        integral += h / 6.0 * (tr1 + 2.0 * tr2 + 2.0 * tr3 + tr4)
    return integral


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True)
def _switch_saltation(t, x, Phi, p, work, i_tau, tau_old, tau_new, G, act, beta, token):
    """Phi[:2n] += (f+ - f-) Phi[2n] at a forcing switch (f- with tau_old, f+ with tau_new)."""
    n2 = x.size
    d = Phi.shape[0]
    fm = np.empty(n2)
    fp = np.empty(n2)
    lam = np.zeros(max(act.size, 1))
    p[i_tau] = tau_old
    constrained_rhs(t, x, fm, p, work, G, act, beta, lam, token)
    p[i_tau] = tau_new
    constrained_rhs(t, x, fp, p, work, G, act, beta, lam, token)
    if d > n2:
        for i in range(n2):
            for k in range(d):
                Phi[i, k] += (fp[i] - fm[i]) * Phi[n2, k]


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True)
def flow_variational(cuts, taus, h_max, x, Phi, p, work, i_tau, tau_prev, G, act, beta, token):
    """Integrate (x, Phi) over the smooth segments [cuts_k, cuts_k+1] with link-1 torque
    taus_k and the active contact set act, applying the switch saltation between segments
    (and at cuts_0 if tau_prev is a number different from taus_0). In place; returns the
    integral of tr J over the span. token: ``dop853.state_token(x.size)`` (the field then
    compiles its n's kernel only, ``analytic.kernel_select``) or None."""
    n = x.size // 2
    integral = 0.0
    prev = tau_prev
    for k in range(cuts.size - 1):
        a = cuts[k]
        b = cuts[k + 1]
        if b <= a:
            continue
        if not np.isnan(prev) and prev != taus[k]:
            _switch_saltation(a, x, Phi, p, work, i_tau, prev, taus[k], G, act, beta, token)
        p[i_tau] = taus[k]
        u = a
        while u < b:  # chunks of <= CHUNK_STEPS steps, each step <= h_max and <= ROT_STEP / |w|max
            wmax = 0.0
            for i in range(n):
                wmax = max(wmax, abs(x[n + i]))
            h = h_max
            if wmax * h > ROT_STEP:
                h = ROT_STEP / wmax
            v = min(b, u + CHUNK_STEPS * h)
            if b - v < 1e-3 * h:
                v = b
            m = int(math.ceil((v - u) / h - 1e-9))
            if m < 1:
                m = 1
            integral += _rk4_segment(u, v, m, x, Phi, p, work, G, act, beta, token)
            u = v
        prev = taus[k]
    return integral


def check_model(model: ChainModel) -> None:
    """A model the variational equations cover: a periodic forcing, no motor lag (its
    extra state is not carried)."""
    if model.n_state != 2 * model.n_links:
        raise ValueError("Lyapunov spectra do not cover the motor-lag effect (its drive-torque state is not "
                         "in the tangent equations): switch effects.motor_lag off")
    if not hasattr(model.forcing, "period_s"):
        raise ValueError("Lyapunov spectra need a periodic forcing (square or sine)")


def torque_index(n_links: int) -> int:
    """Index of the link-1 torque tau_const in the packed parameter vector."""
    return drive_offset(n_links)


def forcing_cuts(model: ChainModel, a: float, b: float) -> tuple[np.ndarray, np.ndarray]:
    """[a, switches in (a, b), b] and the piecewise-constant torque on each piece."""
    return model.forcing.segments(a, b)


class Propagator:
    """Steps (x, Phi) of the free chain through forcing periods with the switch saltation
    carried across period boundaries. ``phase``: include the forcing-phase direction
    (d = 2n + 1)."""

    def __init__(self, model: ChainModel, t0: float = 0.0, h_max: float = 0.003, phase: bool = True):
        check_model(model)
        self.model = model
        self.period = float(model.forcing.period_s)
        self.h_max = float(h_max)
        self.p = model.packed(0.0)
        self.work = kernel_work(self.p)
        self.i_tau = torque_index(model.n_links)
        self.t = float(t0)
        self.tau_prev = math.nan
        self.d = 2 * model.n_links + (1 if phase else 0)

    def advance(self, x: np.ndarray, Phi: np.ndarray, span: float | None = None) -> float:
        """Advance x, Phi in place by ``span`` (default one period); return integral of tr J."""
        b = self.t + (self.period if span is None else span)
        cuts, taus = forcing_cuts(self.model, self.t, b)
        integral = flow_variational(cuts, taus, self.h_max, x, Phi, self.p, self.work, self.i_tau, self.tau_prev,
                                    None, NO_ACTIVE, 0.0, state_token(x.size))
        self.tau_prev = float(taus[-1])
        self.t = b
        return float(integral)


def warm_leaves(model: ChainModel, phase: bool = True) -> list[str]:
    """Compile the kernels ``flow_variational`` reaches last, ahead of it, for ``model``:
    ``jacobian_with`` (and the closed-form Jacobian under it), then ``_rk4_stage``. A helper
    process calls this on a first run (``mbs_pendulum.precompile``, ``analytic.warm``);
    the arrays are placeholders of the flow's own types. Returns the kernels' names."""
    p = model.packed(0.0)
    work = kernel_work(p)
    n2 = 2 * model.n_links
    d = n2 + (1 if phase else 0)
    x = np.zeros(n2)
    jacobian_with(0.0, x, p, work)
    _rk4_stage(x, np.eye(d), np.zeros(n2), np.zeros((d, d)), 0.5, np.empty(n2), np.empty((d, d)))
    return ["jacobian_with", "_rk4_stage"]
