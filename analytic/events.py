"""Event-driven reference integrator for the chain with rigid limiters (impacts, permanent contact).

Modes
-----
The contacts of ``analytic.limiters`` (gaps g_k(psi) >= 0, Jacobians J_k, velocity terms
Jdot_k psi_dot) are either FREE (watched for g_k crossing zero downwards) or ACTIVE
(permanent contact: the trajectory slides on g_k = 0). With the active set S,

    M psi_ddot = f(t, psi, psi_dot) + J_S^T lambda_S                          (1)
    J_S psi_ddot + Jdot_S psi_dot = -2 beta g_S_dot - beta^2 g_S                (2)

    lambda_S = -(J_S M^-1 J_S^T)^-1 (J_S a0 + Jdot_S psi_dot + 2 beta g_S_dot + beta^2 g_S),
    a0 = M^-1 f  (the unconstrained acceleration of ``analytic.dynamics``).

lambda_k >= 0 is the obstacle's reaction [N for a point contact, N m for an angle stop],
pushing along +J_k^T (the side where g grows); beta [1/s] is a small Baumgarte term that
only acts on drift (g_S and g_S_dot are zero on the exact solution). A contact DETACHES
when its lambda crosses zero downwards.

Smooth segments are integrated by a compiled DOP853 (the tableau, step control and 7th
order dense output of ``analytic.integrate``, with the constrained right-hand side (1)-(2)).
After every accepted step the free gaps and the active reactions are checked at the step's
end (and, where g might dip below zero and come back inside the step, at 8 points of the
dense output); a sign change is located on the dense output by the Illinois method to
|dt| <= ``EVENT_XTOL_S`` (~1e-13 s).

Impact law (generalised Newton, Moreau's form)
----------------------------------------------
At an impact the closed set C holds the contacts with |g| <= ``close_tol`` (the crossing one,
the active ones, any other touching simultaneously). With A = J_C M^-1 J_C^T and the normal
velocities before, v_n- = J_C psi_dot-, the inelastic impulse Lambda_0 solves the LCP

    w = A Lambda_0 + v_n- >= 0,  Lambda_0 >= 0,  w . Lambda_0 = 0

(small active-set enumeration), and the impulse and jump are

    Lambda = (1 + e_k) Lambda_0,k,   Delta psi_dot = M^-1 J_C^T Lambda.

For one contact this is Newton's law Delta psi_dot = -(1+e) M^-1 J^T (J M^-1 J^T)^-1 J psi_dot-
(v_n+ = -e v_n-). With a common e the kinetic energy never increases (v+ = P(v-) - e (v- - P(v-)),
P the M-orthogonal projection on the cone {J_C v >= 0}); with different e_k the rule is used
if it does not increase the energy, otherwise the common e = min_k e_k is taken; if the
rebound of one contact then drives another closed one in (v_n < 0), inelastic corrections
(the same LCP at the new velocities, again energy decreasing) follow until none does.

Accumulation of impacts -> permanent contact
-------------------------------------------
After an impact on contact k with normal velocity v+ and free normal acceleration
a_n = J_k a0 + Jdot_k psi_dot < 0, the next flight lasts tau = 2 v+ / (-a_n) (exact to O(tau^2)),
and with restitution e the remaining flights form the geometric series tau (1 + e + e^2 + ...):
impacts accumulate at t_acc = t + tau / (1 - e). When tau < ``stick_flight_s`` the remaining
series is replaced by permanent contact from now on (v_n set to 0) and t_acc is logged; so is
it when the predicted bounce height v+^2 / (2 |a_n|) is below ``stick_height`` (1e-10 rad or m
by default: lower bounces are below what the integration tolerance resolves). The start of
the permanent contact is then early by at most tau / (1 - e) with tau = sqrt(8 stick_height / |a_n|)
(~2e-5 s for |a_n| = 2.5), the normal velocity dropped is sqrt(2 |a_n| stick_height). A contact with e = 0 sticks
at its first impact when a_n < 0. The set that sticks is chosen by the acceleration LCP
w = A lambda + (J a0 + Jdot psi_dot) >= 0, lambda >= 0, w . lambda = 0 over the closed contacts
with zero normal velocity.

Event log
---------
``Event(t, contact, name, kind, vn_before, vn_after, impulse, grazing, t_accumulation, reaction)``:
kind 'impact' (impulse [N s or N m s] = Lambda_k), 'stick' (start of permanent contact,
reaction lambda_k at that instant, t_accumulation the estimated accumulation point),
'detach' (lambda_k reached 0); grazing = |vn_before| <= ``graze_v``. A crossing that the
step's samples cannot resolve (a flight shorter than the sample spacing, found as an unarmed
gap below -pen_tol) is treated as an impact at the step start; after it the integrator
restarts with a ``restart_step_s`` step. ``EventLog.write_csv`` writes the log.
"""

from __future__ import annotations

import csv
import itertools
from dataclasses import dataclass, field
from pathlib import Path

import numba as nb
import numpy as np

from ._unrolled import rhs_into
from .chain import Array
from .dynamics import ChainModel, base_size
from .integrate import (
    _A, _B, _C, _D, _E3, _E5, _NS, IntegrationError, Trajectory, _eval_dense, _stage_sum, dense_coefficients, error_norm, start_step, start_step_trial, step_factor,
)
from .limiters import Contact, LimiterError, pack

EVENT_XTOL_S = 1e-13
NSUB = 8


# --------------------------------------------------------------------------------------
# compiled kernels
# --------------------------------------------------------------------------------------


@nb.njit(cache=True, error_model="numpy")
def _gap(G, k, n, y, J):
    """(g, g_dot, Jdot psi_dot) of contact k at state y; J (n,) filled with dg/dpsi."""
    nx = G[k, 2 * n]
    ny = G[k, 2 * n + 1]
    g = G[k, 2 * n + 2]
    gd = 0.0
    jd = 0.0
    for i in range(n):
        s = np.sin(y[i])
        c = np.cos(y[i])
        r = G[k, n + i]
        a = G[k, i]
        g += a * y[i] + r * (nx * s - ny * c)
        ji = a + r * (nx * c + ny * s)
        J[i] = ji
        w = y[n + i]
        gd += ji * w
        jd += r * (-nx * s + ny * c) * w * w
    return g, gd, jd


@nb.njit(cache=True, error_model="numpy")
def _chol(A, n):
    """In-place Cholesky factor L (lower triangle) of the SPD matrix A (n x n)."""
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= A[j, k] * A[j, k]
        d = np.sqrt(s)
        A[j, j] = d
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= A[i, k] * A[j, k]
            A[i, j] = s / d


@nb.njit(cache=True, error_model="numpy")
def _chol_solve(L, n, b):
    """Solve L L^T x = b in place."""
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * b[k]
        b[i] = s / L[i, i]
    for i in range(n - 1, -1, -1):
        s = b[i]
        for k in range(i + 1, n):
            s -= L[k, i] * b[k]
        b[i] = s / L[i, i]


@nb.njit(cache=True, error_model="numpy")
def _rhs_c(t, y, out, p, work, G, act, beta, lam):
    """Constrained right-hand side (1)-(2); lam[:len(act)] receives lambda_S."""
    rhs_into(t, y, out, p, work)
    m = act.size
    if m == 0:
        return
    n = int(p[0])
    M = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            M[i, j] = p[1 + i * n + j] * np.cos(y[i] - y[j])
    Jt = np.empty((n, m))
    rv = np.empty(m)
    J = np.empty(n)
    for q in range(m):
        g, gd, jd = _gap(G, act[q], n, y, J)
        acc = 0.0
        for i in range(n):
            Jt[i, q] = J[i]
            acc += J[i] * out[n + i]
        rv[q] = -(acc + jd + 2.0 * beta * gd + beta * beta * g)
    _chol(M, n)
    Y = Jt.copy()
    for q in range(m):
        _chol_solve(M, n, Y[:, q])
    A = np.empty((m, m))
    for a in range(m):
        for b in range(m):
            s = 0.0
            for i in range(n):
                s += Jt[i, a] * Y[i, b]
            A[a, b] = s
    _chol(A, m)
    lv = rv.copy()
    _chol_solve(A, m, lv)
    for q in range(m):
        lam[q] = lv[q]
    for i in range(n):
        s = 0.0
        for q in range(m):
            s += Y[i, q] * lv[q]
        out[n + i] += s


@nb.njit(cache=True, error_model="numpy")
def _rk_step_c(t, y, h, Kst, ynew, ytmp, A, B, C, p, work, G, act, beta, lam):
    for s in range(1, _NS):
        _stage_sum(Kst, A[s], s, y, h, ytmp)
        _rhs_c(t + C[s] * h, ytmp, Kst[s], p, work, G, act, beta, lam)
    _stage_sum(Kst, B, _NS, y, h, ynew)
    _rhs_c(t + h, ynew, Kst[_NS], p, work, G, act, beta, lam)


@nb.njit(cache=True, error_model="numpy")
def _dense_c(t_old, h, y_old, y, Kst, F, ytmp, A, C, D, p, work, G, act, beta, lam):
    for s in range(_NS + 1, 16):
        _stage_sum(Kst, A[s], s, y_old, h, ytmp)
        _rhs_c(t_old + C[s] * h, ytmp, Kst[s], p, work, G, act, beta, lam)
    dense_coefficients(h, y_old, y, Kst, F, D)


@nb.njit(cache=True, error_model="numpy")
def _event_value(is_gap, idx, t, h, th, F, y_old, ys, out, p, work, G, act, beta, lam, J):
    """g of contact idx (is_gap) or lambda of active slot idx at theta th of the step."""
    n = int(p[0])
    _eval_dense(F, y_old, th, ys)
    if is_gap:
        g, gd, jd = _gap(G, idx, n, ys, J)
        return g
    _rhs_c(t + th * h, ys, out, p, work, G, act, beta, lam)
    return lam[idx]


@nb.njit(cache=True, error_model="numpy")
def _illinois(is_gap, idx, t, h, th_a, f_a, th_b, f_b, F, y_old, ys, out, p, work, G, act, beta, lam, J, xtol):
    """Root of the event function in [th_a, th_b] (f_a > 0 >= f_b): the Illinois method."""
    side = 0
    for _ in range(200):
        if (th_b - th_a) * h <= xtol:
            break
        th = (th_a * f_b - th_b * f_a) / (f_b - f_a)
        if not (th_a < th < th_b):
            th = 0.5 * (th_a + th_b)
        f = _event_value(is_gap, idx, t, h, th, F, y_old, ys, out, p, work, G, act, beta, lam, J)
        if f > 0.0:
            th_a, f_a = th, f
            if side == 1:
                f_b *= 0.5
            side = 1
        else:
            th_b, f_b = th, f
            if side == -1:
                f_a *= 0.5
            side = -1
    return th_b  # the first point on the far side: the event has happened


@nb.njit(cache=True, error_model="numpy")
def _event_segment(t0, t1, y0, h0, rtol, atol, t_eval, out, i_out, max_steps, A, B, C, E3, E5, D, p,
                   G, watch, armed, act, beta, arm_tol, pen_tol, xtol):
    """DOP853 from t0 to t1 or to the first event.

    watch: indices of free contacts (gap crossings), armed: per watched contact, True once
    g > arm_tol was seen; act: active contacts (reaction crossings).
    Returns (y, t, h_next, i_out, n_fev, status, event_index, event_kind):
    status 0 ok, 1 step underflow, 2 non-finite, 3 too many steps; event_kind 0 none (t = t1),
    1 gap crossing of contact G[event_index], 2 reaction of act slot event_index reached 0,
    3 watched contact found inside the obstacle without a resolvable crossing (at the step start).
    """
    n2 = y0.size
    n = int(p[0])
    work = np.empty(3 * n * n + 4 * n)
    Kst = np.zeros((16, n2))
    F = np.zeros((7, n2))
    ytmp = np.empty(n2)
    ynew = np.empty(n2)
    ys = np.empty(n2)
    tmp = np.empty(n2)
    J = np.empty(n)
    m_act = act.size
    lam = np.zeros(max(m_act, 1))
    lam_end = np.zeros(max(m_act, 1))
    nw = watch.size
    g0 = np.empty(nw)
    gd0 = np.empty(nw)
    g1 = np.empty(nw)
    gd1 = np.empty(nw)
    t = t0
    y = y0.copy()
    _rhs_c(t, y, Kst[0], p, work, G, act, beta, lam)
    nfev = 1
    for w in range(nw):
        g0[w], gd0[w], _ = _gap(G, watch[w], n, y, J)
    h = h0
    if h <= 0.0:
        h_, d1 = start_step_trial(y, Kst[0], rtol, atol)
        for i in range(n2):
            ytmp[i] = y[i] + h_ * Kst[0, i]
        _rhs_c(t + h_, ytmp, Kst[1], p, work, G, act, beta, lam)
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
            return y, t, h, i_out, nfev, 3, -1, 0
        steps += 1
        min_step = 10.0 * abs(np.nextafter(t, np.inf) - t)
        if h < min_step:
            return y, t, h, i_out, nfev, 1, -1, 0
        last = False
        if t + h >= t1:
            h = t1 - t
            last = True
        while True:
            _rk_step_c(t, y, h, Kst, ynew, ytmp, A, B, C, p, work, G, act, beta, lam)
            nfev += _NS
            err, finite = error_norm(Kst, y, ynew, h, rtol, atol, E3, E5)
            fac = step_factor(err)
            if err < 1.0:
                break
            h *= fac
            last = False
            if h < min_step:
                return y, t, h, i_out, nfev, (1 if finite else 2), -1, 0
        t_new = t1 if last else t + h
        for q in range(m_act):
            lam_end[q] = lam[q]
        # ---- event checks at the step's end
        need = False
        for w in range(nw):
            g1[w], gd1[w], _ = _gap(G, watch[w], n, ynew, J)
            if g1[w] < 0.0:
                need = True
            elif gd0[w] < 0.0 and gd1[w] > 0.0 and min(g0[w], g1[w]) < h * max(-gd0[w], gd1[w]):
                need = True
        for q in range(m_act):
            if lam_end[q] < 0.0:
                need = True
        dense_done = False
        if need:
            _dense_c(t, h, y, ynew, Kst, F, ytmp, A, C, D, p, work, G, act, beta, lam)
            nfev += 3
            dense_done = True
            best_th = 2.0
            best_idx = -1
            best_kind = 0
            # gap crossings: first sample interval with a sign change, per contact
            for w in range(nw):
                k = watch[w]
                th_prev = 0.0
                f_prev = g0[w]
                arm = armed[w] or g0[w] > arm_tol
                for s in range(1, NSUB + 1):
                    th = s / NSUB
                    if s == NSUB:
                        f = g1[w]
                    else:
                        f = _event_value(True, k, t, h, th, F, y, ys, tmp, p, work, G, act, beta, lam, J)
                    if f > arm_tol:
                        arm = True
                    if arm and f_prev > 0.0 and f <= 0.0:
                        if th_prev < best_th:
                            r = _illinois(True, k, t, h, th_prev, f_prev, th, f, F, y, ys, tmp, p, work, G,
                                          act, beta, lam, J, xtol)
                            if r < best_th:
                                best_th, best_idx, best_kind = r, k, 1
                        break
                    th_prev = th
                    f_prev = f
                else:
                    if not arm and g1[w] < -pen_tol and best_kind == 0:
                        best_th, best_idx, best_kind = 0.0, k, 3
                if arm:
                    armed[w] = True
            for q in range(m_act):
                if lam_end[q] >= 0.0:
                    continue
                th_prev = 0.0
                f_prev = 1.0  # lambda > 0 at the step start (an active contact)
                for s in range(1, NSUB + 1):
                    th = s / NSUB
                    f = _event_value(False, q, t, h, th, F, y, ys, tmp, p, work, G, act, beta, lam, J)
                    nfev += 1
                    if f <= 0.0:
                        if th_prev < best_th:
                            if s == 1:
                                f_prev = _event_value(False, q, t, h, 0.0, F, y, ys, tmp, p, work, G, act,
                                                      beta, lam, J)
                                if f_prev <= 0.0:
                                    f_prev = 1e-300
                            r = _illinois(False, q, t, h, th_prev, f_prev, th, f, F, y, ys, tmp, p, work, G,
                                          act, beta, lam, J, xtol)
                            if r < best_th:
                                best_th, best_idx, best_kind = r, q, 2
                        break
                    th_prev = th
                    f_prev = f
            if best_kind != 0:
                t_ev = t + best_th * h
                if best_kind == 3:
                    t_ev = t
                    ys[:] = y
                else:
                    _eval_dense(F, y, best_th, ys)
                while i_out < n_eval and t_eval[i_out] <= t_ev:
                    _eval_dense(F, y, (t_eval[i_out] - t) / h, out[i_out])
                    i_out += 1
                return ys.copy(), t_ev, h, i_out, nfev, 0, best_idx, best_kind
        for w in range(nw):
            if g1[w] > arm_tol:
                armed[w] = True
            g0[w] = g1[w]
            gd0[w] = gd1[w]
        if i_out < n_eval and t_eval[i_out] <= t_new:
            if not dense_done:
                _dense_c(t, h, y, ynew, Kst, F, ytmp, A, C, D, p, work, G, act, beta, lam)
                nfev += 3
            while i_out < n_eval and t_eval[i_out] <= t_new:
                _eval_dense(F, y, (t_eval[i_out] - t) / h, out[i_out])
                i_out += 1
        h_used = h
        t = t_new
        y[:] = ynew
        Kst[0, :] = Kst[_NS, :]
        h = h_used * fac
    return y, t, h, i_out, nfev, 0, -1, 0


# --------------------------------------------------------------------------------------
# impact law and active sets (Python, small)
# --------------------------------------------------------------------------------------


def mass_matrix_p(p: Array, psi: Array) -> Array:
    n = int(p[0])
    K = p[1:1 + n * n].reshape(n, n)
    return K * np.cos(psi[:n, None] - psi[None, :n])


def solve_lcp(A: Array, b: Array) -> Array:
    """x >= 0 with w = A x + b >= 0, x . w = 0 (A symmetric positive semi-definite, small):
    enumeration of the support, smallest supports first; projected Gauss-Seidel fallback."""
    m = b.size
    if m == 0:
        return np.zeros(0)
    scale = max(float(np.abs(A).max()), 1e-300)
    tol_w = 1e-12 * max(float(np.abs(b).max()), 1e-300)
    if np.all(b >= -tol_w):
        return np.zeros(m)
    for size in range(1, m + 1):
        for S in itertools.combinations(range(m), size):
            S = list(S)
            As = A[np.ix_(S, S)]
            if np.linalg.cond(As) > 1e12:
                continue
            xs = np.linalg.solve(As, -b[S])
            if np.any(xs < -1e-14 * max(1.0, np.abs(xs).max())):
                continue
            x = np.zeros(m)
            x[S] = np.maximum(xs, 0.0)
            w = A @ x + b
            if np.all(w >= -1e-10 * max(scale * np.abs(x).max(), np.abs(b).max())):
                return x
    x = np.zeros(m)  # projected Gauss-Seidel
    for _ in range(10000):
        for i in range(m):
            if A[i, i] > 0:
                x[i] = max(0.0, x[i] - (A[i] @ x + b[i]) / A[i, i])
    return x


class EventIntegrationError(IntegrationError):
    """An event-driven integration that failed: ``partial`` (the samples so far) and
    ``events`` (the ``EventLog`` up to the failure)."""

    def __init__(self, message: str, partial: Trajectory | None = None, events: "EventLog | None" = None) -> None:
        super().__init__(message, partial)
        self.events = events


@dataclass
class Event:
    """One entry of the event log (see the module docstring); velocities along +J [unit/s]."""

    t: float
    contact: int
    name: str
    kind: str
    vn_before: float
    vn_after: float
    impulse: float = 0.0
    grazing: bool = False
    t_accumulation: float = float("nan")
    reaction: float = float("nan")


@dataclass
class EventLog:
    events: list[Event] = field(default_factory=list)
    contact_names: list[str] = field(default_factory=list)

    def of_kind(self, kind: str) -> list[Event]:
        return [e for e in self.events if e.kind == kind]

    @property
    def impacts(self) -> list[Event]:
        return self.of_kind("impact")

    def sliding_intervals(self, t_end: float) -> list[tuple[int, float, float]]:
        """(contact, t_stick, t_detach or t_end) for every stretch of permanent contact."""
        open_: dict[int, float] = {}
        out = []
        for e in self.events:
            if e.kind == "stick":
                open_.setdefault(e.contact, e.t)
            elif e.kind == "detach" and e.contact in open_:
                out.append((e.contact, open_.pop(e.contact), e.t))
        out += [(k, t0, t_end) for k, t0 in open_.items()]
        return sorted(out, key=lambda r: r[1])

    def active_mask(self, t: Array, t_end: float | None = None) -> Array:
        """(len(t), n_contacts) bool: contact in permanent contact at the sample times."""
        t = np.asarray(t, float)
        mask = np.zeros((t.size, len(self.contact_names)), bool)
        for k, a, b in self.sliding_intervals(float(t[-1]) if t_end is None else t_end):
            mask[(t >= a) & (t <= b), k] = True
        return mask

    FIELDS = ("t_s", "contact", "name", "kind", "vn_before", "vn_after", "impulse", "grazing",
              "t_accumulation_s", "reaction")

    def write_csv(self, path: str | Path) -> Path:
        path = Path(path)
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(self.FIELDS)
            for e in self.events:
                w.writerow([repr(e.t), e.contact, e.name, e.kind, repr(e.vn_before), repr(e.vn_after),
                            repr(e.impulse), int(e.grazing), repr(e.t_accumulation), repr(e.reaction)])
        return path


@dataclass
class EventRecord:
    """The states around one event (``integrate_events(..., record=[...])``): what a
    tangent-space (saltation) computation needs. kind 'start' (the initial settle),
    'impact', 'unresolved' (an impact at a step start after an unresolvable short flight)
    or 'detach'; trigger: the contact whose gap (or reaction) crossed zero; support: the
    contacts that took a positive impulse; torque_nm: the piecewise-constant link-1 torque
    of the forcing segment (0 for a sine forcing, which the packed vector carries)."""

    t: float
    kind: str
    trigger: int
    y_minus: Array
    y_plus: Array
    active_minus: tuple[int, ...]
    active_plus: tuple[int, ...]
    support: tuple[int, ...]
    torque_nm: float


@dataclass
class EventSettings:
    """Tolerances of the event-driven integrator (units of the gaps: rad or m)."""

    stick_flight_s: float = 1e-7  # predicted next flight shorter than this -> permanent contact
    stick_height: float = 1e-10  # or predicted bounce height v+^2 / (2 |a_n|) below this [rad or m]
    close_tol: float = 1e-9  # |g| below this at an event: the contact takes part (simultaneous)
    arm_tol: float = 1e-13  # a watched contact is armed once g > arm_tol
    pen_tol: float = 1e-11  # an unarmed contact below -pen_tol: unresolved short flight
    graze_v: float = 1e-6  # |v_n-| below this: grazing [unit/s]
    baumgarte_per_s: float = 10.0
    max_events: int = 1_000_000
    xtol_s: float = EVENT_XTOL_S
    restart_step_s: float = 1e-7  # first step after an unresolved crossing
    #: an initial state up to this far inside an obstacle is accepted (projected onto it when
    #: in contact): the drift of a sample taken while sliding; deeper starts are an error
    start_tol: float = 1e-6


class _Chain:
    """Closed-form helpers at one parameter vector p."""

    def __init__(self, p: Array, G: Array):
        self.p, self.G = p, G
        self.n = int(p[0])
        self.work = np.empty(3 * self.n * self.n + 4 * self.n)

    def acc0(self, t: float, y: Array) -> Array:
        out = np.empty(y.size)
        rhs_into(float(t), y, out, self.p, self.work)
        return out[self.n:2 * self.n]

    def gjd(self, k: int, y: Array) -> tuple[float, float, float, Array]:
        J = np.empty(self.n)
        g, gd, jd = _gap(self.G, k, self.n, y, J)
        return g, gd, jd, J


def _kinetic(M: Array, v: Array) -> float:
    return 0.5 * float(v @ M @ v)


def impact_map(M: Array, Jc: Array, v: Array, e: Array) -> tuple[Array, Array]:
    """Generalised Newton impact (module docstring): (v+, Lambda) for closed contacts Jc (m, n)."""
    Minv_Jt = np.linalg.solve(M, Jc.T)
    A = Jc @ Minv_Jt
    L0 = solve_lcp(A, Jc @ v)
    L = (1.0 + e) * L0
    vp = v + Minv_Jt @ L
    if _kinetic(M, vp) > _kinetic(M, v) * (1 + 1e-13) + 1e-300:
        L = (1.0 + float(np.min(e))) * L0
        vp = v + Minv_Jt @ L
    # different e_k: the rebound of one contact may drive another one in; an inelastic
    # correction (a further projection, energy decreasing) removes that
    scale = 1e-12 * max(float(np.abs(Jc @ v).max()), 1e-300)
    for _ in range(10):
        vn = Jc @ vp
        if vn.min() >= -scale:
            break
        dL = solve_lcp(A, vn)
        L = L + dL
        vp = vp + Minv_Jt @ dL
    return vp, L


def integrate_events(
    model: ChainModel,
    contacts: list[Contact],
    x0: Array,
    t_eval: Array,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    settings: EventSettings | None = None,
    max_steps: int = 10_000_000,
    record: list[EventRecord] | None = None,
) -> tuple[Trajectory, EventLog]:
    """Integrate the chain with rigid limiters from x0 at t_eval[0]; sample at t_eval [s].

    Returns (Trajectory, EventLog). Raises LimiterError if x0 is inside an obstacle and
    IntegrationError (``.partial`` attached) if the integration fails. ``record``: a list
    that receives one ``EventRecord`` per event (states before and after, active sets).
    """
    s = settings or EventSettings()
    t_eval = np.ascontiguousarray(t_eval, dtype=float)
    if t_eval.ndim != 1 or t_eval.size < 1 or np.any(np.diff(t_eval) < 0):
        raise ValueError("t_eval must be a non-empty, non-decreasing 1-D array")
    n = model.n_links
    x0 = np.ascontiguousarray(x0, dtype=float)
    t0, tf = float(t_eval[0]), float(t_eval[-1])
    if x0.size == 2 * n and model.n_state > x0.size:
        x0 = np.append(x0, model.forcing.value(t0))
    if x0.size != model.n_state:
        raise ValueError(f"x0 has {x0.size} entries, expected {model.n_state}")
    G = pack(contacts, n) if contacts else np.zeros((0, 2 * n + 3))
    e = np.array([c.restitution for c in contacts], float)
    m = len(contacts)
    log = EventLog([], [c.name for c in contacts])
    for k, c in enumerate(contacts):
        g = c.gap(x0[:n])
        if g < -max(s.close_tol, s.start_tol):
            raise LimiterError(f"{c.name}: the initial state is inside the obstacle (gap {g:.4g})")
    out = np.full((t_eval.size, x0.size), np.nan)
    cuts = np.concatenate([[t0], model.forcing.switch_times(t0, tf), [tf]])
    y = x0.copy()
    active: list[int] = []
    h = -1.0
    i_out = 0
    nfev = 0
    n_events = 0
    same_t = 0
    first = True
    i_tau = base_size(n) - 4  # the link-1 torque tau_const in the packed vector
    for a, b in zip(cuts[:-1], cuts[1:]):
        if b <= a:
            continue
        p = model.packed(model.forcing.segment_value(a, b))
        ch = _Chain(p, G)
        if first:
            S0 = [k for k in range(m) if ch.gjd(k, y)[0] <= s.close_tol and abs(ch.gjd(k, y)[1]) <= s.graze_v]
            y_minus = y.copy()
            y, active = _settle(ch, a, y, [], S0, s, log)
            first = False
            if record is not None:
                record.append(EventRecord(float(a), "start", -1, y_minus, y.copy(), (), tuple(active), (),
                                          float(p[i_tau])))
        t = float(a)
        while True:
            watch = np.array([k for k in range(m) if k not in active], dtype=np.int64)
            armed = np.array([ch.gjd(k, y)[0] > s.arm_tol for k in watch], dtype=np.bool_)
            act = np.array(active, dtype=np.int64)
            y_new, t_ev, h_next, i_out, nf, status, idx, kind = _event_segment(
                t, float(b), y, h, rtol, atol, t_eval, out, i_out, max_steps, _A, _B, _C, _E3, _E5, _D, p,
                G, watch, armed, act, s.baumgarte_per_s, s.arm_tol, s.pen_tol, s.xtol_s,
            )
            nfev += nf
            if status != 0:
                why = {1: "step size underflow", 2: "non-finite state", 3: "too many steps"}[status]
                raise EventIntegrationError(f"integration failed at t = {t:.9g}..{b:.6g} s: {why}",
                                            Trajectory(t_eval[:i_out].copy(), out[:i_out].copy(), nfev), log)
            y = np.array(y_new)
            h = h_next
            if kind == 0:
                break
            n_events += 1
            if n_events > s.max_events:
                raise IntegrationError(f"more than {s.max_events} events by t = {t_ev:.9g} s")
            same_t = same_t + 1 if t_ev == t else 0
            if same_t > 100:
                raise IntegrationError(f"events do not advance at t = {t_ev:.12g} s (contact {idx}, kind {kind})")
            t = float(t_ev)
            y_minus, act_minus, n_logged = y.copy(), tuple(active), len(log.events)
            trigger = int(act[idx]) if kind == 2 else int(idx)
            if kind == 2:
                y, active, h0 = _detach(ch, t, y, active, trigger, e, s, log)
            else:
                y, active, h0 = _impact(ch, t, y, active, trigger, e, s, log, unresolved=(kind == 3))
            h = min(h, h0) if h > 0 else h0
            if record is not None:
                support = tuple(sorted({ev.contact for ev in log.events[n_logged:]
                                        if ev.kind == "impact" and ev.impulse > 0.0}))
                record.append(EventRecord(t, {1: "impact", 2: "detach", 3: "unresolved"}[kind], trigger, y_minus,
                                          y.copy(), act_minus, tuple(active), support, float(p[i_tau])))
    if t0 == tf:
        out[0] = x0
    return Trajectory(t_eval, out, nfev), log


def _project(ch: _Chain, y: Array, S: list[int]) -> Array:
    """Move psi onto g_S = 0 (Newton steps along M^-1 J^T) and psi_dot onto J_S psi_dot = 0."""
    n = ch.n
    y = y.copy()
    if not S:
        return y
    for _ in range(3):
        rows = [ch.gjd(k, y) for k in S]
        g = np.array([r[0] for r in rows])
        Jc = np.array([r[3] for r in rows])
        M = mass_matrix_p(ch.p, y)
        Y = np.linalg.solve(M, Jc.T)
        y[:n] -= Y @ np.linalg.lstsq(Jc @ Y, g, rcond=None)[0]
        if np.abs(g).max() < 1e-15:
            break
    rows = [ch.gjd(k, y) for k in S]
    Jc = np.array([r[3] for r in rows])
    M = mass_matrix_p(ch.p, y)
    Y = np.linalg.solve(M, Jc.T)
    y[n:2 * n] -= Y @ np.linalg.lstsq(Jc @ Y, Jc @ y[n:2 * n], rcond=None)[0]
    return y


def _accel_lcp(ch: _Chain, t: float, y: Array, S: list[int]) -> Array:
    """Reactions lambda_S >= 0 of the acceleration LCP at state y (normal velocities ~0)."""
    if not S:
        return np.zeros(0)
    a0 = ch.acc0(t, y)
    rows = [ch.gjd(k, y) for k in S]
    Jc = np.array([r[3] for r in rows])
    bvec = Jc @ a0 + np.array([r[2] for r in rows])
    M = mass_matrix_p(ch.p, y)
    A = Jc @ np.linalg.solve(M, Jc.T)
    return solve_lcp(A, bvec)


def _settle(ch: _Chain, t: float, y: Array, active: list[int], S: list[int], s: EventSettings,
            log: EventLog, t_acc: dict | None = None) -> tuple[Array, list[int]]:
    """Sticking set among the closed contacts S (normal velocities ~0): project onto g_S = 0,
    J_S psi_dot = 0 and keep the contacts with lambda > 0 of the acceleration LCP."""
    if not S:
        return y, []
    y = _project(ch, y, S)
    lam = _accel_lcp(ch, t, y, S)
    new_active = sorted(k for k, l in zip(S, lam) if l > 0.0)
    for k, l in zip(S, lam):
        if l > 0.0 and k not in active:
            log.events.append(Event(t, k, log.contact_names[k], "stick", 0.0, 0.0, 0.0, False,
                                    (t_acc or {}).get(k, float("nan")), float(l)))
    return y, new_active


def _impact(ch: _Chain, t: float, y: Array, active: list[int], k_ev: int, e: Array, s: EventSettings,
            log: EventLog, unresolved: bool = False):
    """Impact (or unresolved short flight) at contact k_ev at time t; returns (y, active, h0)."""
    n = ch.n
    m = ch.G.shape[0]
    closed = sorted(set(active) | {k_ev} | {k for k in range(m) if abs(ch.gjd(k, y)[0]) <= s.close_tol})
    y = y.copy()
    # positions onto the crossing contact (and the active ones), velocities untouched
    ypos = _project(ch, y, sorted(set(active) | {k_ev}))
    y[:n] = ypos[:n]
    rows = [ch.gjd(k, y) for k in closed]
    Jc = np.array([r[3] for r in rows])
    vn_before = Jc @ y[n:2 * n]
    M = mass_matrix_p(ch.p, y)
    vp, L = impact_map(M, Jc, y[n:2 * n], e[closed])
    y[n:2 * n] = vp
    vn_after = Jc @ vp
    for q, k in enumerate(closed):
        if L[q] > 0.0 or k == k_ev:
            if k in active and L[q] <= 0.0:
                continue
            log.events.append(Event(t, k, log.contact_names[k], "impact", float(vn_before[q]), float(vn_after[q]),
                                    float(L[q]), bool(abs(vn_before[q]) <= s.graze_v)))
    # accumulation -> permanent contact
    a0 = ch.acc0(t, y)
    cand = []
    t_acc: dict[int, float] = {}
    tau_min = np.inf
    for q, k in enumerate(closed):
        g, gd, jd, J = ch.gjd(k, y)
        an = float(J @ a0 + jd)
        v = float(vn_after[q])
        if k in active or (unresolved and k == k_ev and vn_before[q] >= 0.0):
            cand.append(k)  # active, or a bounce whose flight was too short to resolve
            continue
        if an < 0.0:
            tau = 2.0 * max(v, 0.0) / (-an)
            if tau < s.stick_flight_s or 0.125 * (-an) * tau * tau < s.stick_height:
                cand.append(k)
                ek = float(e[k])
                t_acc[k] = t + (tau / (1.0 - ek) if ek < 1.0 else tau)
            else:
                tau_min = min(tau_min, tau)
    h0 = 0.25 * tau_min if np.isfinite(tau_min) else np.inf
    if unresolved:
        h0 = min(h0, s.restart_step_s)  # resolve the next excursion from the obstacle
    if not cand:
        return y, list(active), h0
    y, new_active = _settle(ch, t, y, active, cand, s, log, t_acc=t_acc)
    for k in active:
        if k not in new_active:
            g, gd, jd, J = ch.gjd(k, y)
            log.events.append(Event(t, k, log.contact_names[k], "detach", float(gd), float(gd)))
    return y, new_active, h0


def _detach(ch: _Chain, t: float, y: Array, active: list[int], k: int, e: Array, s: EventSettings, log: EventLog):
    rest = [j for j in active if j != k]
    g, gd, jd, J = ch.gjd(k, y)
    log.events.append(Event(t, k, log.contact_names[k], "detach", float(gd), float(gd), 0.0, False,
                            float("nan"), 0.0))
    if not rest:
        return y, [], np.inf
    y = _project(ch, y, rest)
    lam = _accel_lcp(ch, t, y, rest)
    new_active = [j for j, l in zip(rest, lam) if l > 0.0]
    for j in rest:
        if j not in new_active:
            log.events.append(Event(t, j, log.contact_names[j], "detach", 0.0, 0.0, 0.0, False, float("nan"), 0.0))
    return y, sorted(new_active), np.inf


def contact_reactions(model: ChainModel, contacts: list[Contact], traj: Trajectory, log: EventLog,
                      settings: EventSettings | None = None) -> Array:
    """lambda_k(t) at the samples (0 where the contact is free): (len(t), m) [N or N m]."""
    s = settings or EventSettings()
    n = model.n_links
    G = pack(contacts, n)
    mask = log.active_mask(traj.t)
    out = np.zeros(mask.shape)
    for i, t in enumerate(traj.t):
        act = np.flatnonzero(mask[i]).astype(np.int64)
        if act.size == 0 or not np.all(np.isfinite(traj.x[i])):
            continue
        p = model.packed(model.forcing.segment_value(t, t))
        lam = np.zeros(act.size)
        _rhs_c(float(t), np.ascontiguousarray(traj.x[i]), np.empty(traj.x.shape[1]), p,
               np.empty(3 * n * n + 4 * n), G, act, s.baumgarte_per_s, lam)
        out[i, act] = lam
    return out


def kinetic_energy_jump(model: ChainModel, psi: Array, v_minus: Array, v_plus: Array) -> float:
    """T+ - T- [J] at configuration psi."""
    M = model.lumped.K * np.cos(psi[:, None] - psi[None, :])
    return _kinetic(M, v_plus) - _kinetic(M, v_minus)


__all__ = ["Event", "EventIntegrationError", "EventLog", "EventRecord", "EventSettings", "contact_reactions", "impact_map", "integrate_events",
           "kinetic_energy_jump", "solve_lcp"]
