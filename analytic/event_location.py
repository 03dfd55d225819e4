"""Event location layered over the DOP853 stepper's dense output.

``event_segment`` is the package's one DOP853 stepping loop (the tableau, step control and
7th order dense output of ``analytic.dop853``) over the constrained right-hand side (1)-(2)
of ``analytic.constrained``; with no contact watched or active it is the free integrator of
``analytic.integrate``, and the checks below cost nothing.
After every accepted step the free gaps and the active reactions are checked at the step's
end (and, where g might dip below zero and come back inside the step, at 8 points of the
dense output); a sign change is located on the dense output by the Illinois method to
|dt| <= ``EVENT_XTOL_S`` (~1e-13 s).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ._dop853_steps import dense_coefficients, dense_sample, error_norm
from .constrained import constrained_rhs, free_stages, gap, stages
from .dop853 import (
    N_STAGES,
    ONE,
    ZERO,
    copy_into,
    copy_row,
    eval_dense,
    eval_dense_row,
    start_step,
    start_step_trial,
    state_size,
    step_factor,
)

EVENT_XTOL_S = 1e-13
NSUB = 8
#: the event kinds of ``_first_crossing`` and ``_event_value`` as np.bool_ constants, not
#: literals: each helper then compiles once for both kinds (a literal True and False compiled
#: ``_first_crossing``, ``_illinois`` and ``_event_value`` twice each, ~1.3 s of a first run)
GAP, REACTION = np.bool_(True), np.bool_(False)


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True, inline="always")
def _dense(t_old, h, y_old, y, Kst, F, ytmp, C, p, work, G, act, beta, lam, n2):
    """The extra stages 13..15 and the 7 x n interpolation coefficients F of the last step."""
    stages(N_STAGES + ONE, ONE * 16, t_old, y_old, h, Kst, ytmp, ytmp, C, p, work, G, act, beta, lam, n2)
    dense_coefficients(h, y_old, y, Kst, F, n2)


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True)
def _event_value(is_gap, idx, t, h, th, F, y_old, ys, out, p, work, G, act, beta, lam, J, n2):
    """g of contact idx (is_gap) or lambda of active slot idx at theta th of the step."""
    n = int(p[0])
    eval_dense(F, y_old, th, ys, n2)
    if is_gap:
        g, gd, jd = gap(G, idx, n, ys, J)
        return g
    constrained_rhs(t + th * h, ys, out, p, work, G, act, beta, lam, n2)
    return lam[idx]


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True)
def _illinois(is_gap, idx, t, h, th_a, f_a, th_b, f_b, F, y_old, ys, out, p, work, G, act, beta, lam, J, xtol, n2):
    """Root of the event function in [th_a, th_b] (f_a > 0 >= f_b): the Illinois method."""
    side = 0
    for _ in range(200):
        if (th_b - th_a) * h <= xtol:
            break
        th = (th_a * f_b - th_b * f_a) / (f_b - f_a)
        if not (th_a < th < th_b):
            th = 0.5 * (th_a + th_b)
        f = _event_value(is_gap, idx, t, h, th, F, y_old, ys, out, p, work, G, act, beta, lam, J, n2)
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


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True)
def _first_crossing(is_gap, idx, f_start, f_end, armed, arm_tol, best_th, t, h, F, y_old, ys, out, p, work, G, act,
                    beta, lam, J, xtol, n2):
    """The first crossing (> 0 to <= 0) of an event function over the step's NSUB sub-intervals,
    located by ``_illinois`` when it starts before ``best_th`` (else theta = 2, none).

    A gap (``is_gap``, contact idx): f_start and f_end are g at the step's ends, and a crossing
    counts once the contact is armed (g > arm_tol seen). A reaction (active slot idx): lambda > 0
    at the start (f_start a positive stand-in, evaluated only for a crossing in the first
    sub-interval), every sub-interval end evaluated. Returns (theta, armed, crossed, evaluations
    of the reaction's field)."""
    th_prev = 0.0
    f_prev = f_start
    arm = armed
    n_ev = 0
    for s in range(1, NSUB + 1):
        th = s / NSUB
        if is_gap and s == NSUB:
            f = f_end
        else:
            f = _event_value(is_gap, idx, t, h, th, F, y_old, ys, out, p, work, G, act, beta, lam, J, n2)
            if not is_gap:
                n_ev += 1
        if f > arm_tol:
            arm = True
        if arm and f_prev > 0.0 and f <= 0.0:
            r = 2.0
            if th_prev < best_th:
                if not is_gap and s == 1:
                    f_prev = _event_value(REACTION, idx, t, h, 0.0, F, y_old, ys, out, p, work, G, act, beta, lam,
                                          J, n2)
                    if f_prev <= 0.0:
                        f_prev = 1e-300
                r = _illinois(is_gap, idx, t, h, th_prev, f_prev, th, f, F, y_old, ys, out, p, work, G, act, beta,
                              lam, J, xtol, n2)
            return r, arm, True, n_ev
        th_prev = th
        f_prev = f
    return 2.0, arm, False, n_ev


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True)
def event_segment(t0, t1, y0, h0, rtol, atol, t_eval, out, i_out, max_steps, C, p, work,
                  G, watch, armed, act, beta, arm_tol, pen_tol, xtol, n2):
    """DOP853 from t0 to t1 or to the first event.

    C: the tableau's nodes (its coefficients are written into ``analytic._dop853_steps``);
    n2: the state's size as a ``dop853.state_token`` (or an int): with the token the loops
    over the state compile with a known trip count (15 % of a free run). work: the kernels' scratch (None without
    effects, ``dynamics.kernel_work``); G None: no contacts, the free field (the event
    checks below are then pruned at compile time).

    watch: indices of free contacts (gap crossings), armed: per watched contact, True once
    g > arm_tol was seen; act: active contacts (reaction crossings).
    Returns (y, t, h_next, i_out, n_fev, status, event_index, event_kind):
    status 0 ok, 1 step underflow, 2 non-finite, 3 too many steps; event_kind 0 none (t = t1),
    1 gap crossing of contact G[event_index], 2 reaction of act slot event_index reached 0,
    3 watched contact found inside the obstacle without a resolvable crossing (at the step start).
    """
    ns = state_size(n2)
    n = int(p[0])
    Kst = np.zeros((16, ns))
    F = np.zeros((7, ns))
    ytmp = np.empty(ns)
    ynew = np.empty(ns)
    ys = np.empty(ns)
    tmp = np.empty(ns)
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
    # the field through ``stages`` only (stage 0 is f(t, y)), so the kernels are compiled once
    stages(ZERO, ONE, t, y, 0.0, Kst, ytmp, ytmp, C, p, work, G, act, beta, lam, n2)
    nfev = 1
    if G is not None:
        for w in range(nw):
            g0[w], gd0[w], _ = gap(G, watch[w], n, y, J)
    h = h0
    if h <= 0.0:
        h_, d1 = start_step_trial(y, Kst[0], rtol, atol)
        for i in range(ns):
            ytmp[i] = y[i] + h_ * Kst[0, i]
        stages(ZERO, ONE, t + h_, ytmp, 0.0, F, ys, ys, C, p, work, G, act, beta, lam, n2)  # F[0]: scratch
        nfev += 1
        h = start_step(y, Kst[0], F[0], h_, d1, rtol, atol)
    n_eval = t_eval.size
    while i_out < n_eval and t_eval[i_out] <= t0:
        if t_eval[i_out] == t0:
            for i in range(ns):
                out[i_out, i] = y[i]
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
        rejected = False
        while True:
            # the step; the free field calls its stages directly: the inlined ``stages`` would
            # take a reference to each of its array arguments per call (two atomic operations each)
            if G is None and work is None:
                free_stages(ONE, N_STAGES + ONE, t, y, h, Kst, ynew, ytmp, C, p, n2)
            else:
                stages(ONE, N_STAGES + ONE, t, y, h, Kst, ynew, ytmp, C, p, work, G, act, beta, lam, n2)
            nfev += N_STAGES
            err, finite = error_norm(Kst, y, ynew, h, rtol, atol, ZERO, n2)
            fac = step_factor(err, rejected)
            if err < 1.0:
                break
            rejected = True
            h *= fac
            last = False
            if h < min_step:
                return y, t, h, i_out, nfev, (1 if finite else 2), -1, 0
        t_new = t1 if last else t + h
        dense_done = False
        if G is not None:  # the event checks (pruned for the free field)
            for q in range(m_act):
                lam_end[q] = lam[q]
            # ---- event checks at the step's end
            need = False
            for w in range(nw):
                g1[w], gd1[w], _ = gap(G, watch[w], n, ynew, J)
                if g1[w] < 0.0:
                    need = True
                elif gd0[w] < 0.0 and gd1[w] > 0.0 and min(g0[w], g1[w]) < h * max(-gd0[w], gd1[w]):
                    need = True
            for q in range(m_act):
                if lam_end[q] < 0.0:
                    need = True
            if need:
                _dense(t, h, y, ynew, Kst, F, ytmp, C, p, work, G, act, beta, lam, n2)
                nfev += 3
                dense_done = True
                best_th = 2.0
                best_idx = -1
                best_kind = 0
                # gap crossings, then reactions reaching zero: the first sub-interval with a sign change
                for w in range(nw):
                    k = watch[w]
                    r, arm, crossed, _ = _first_crossing(GAP, k, g0[w], g1[w], armed[w] or g0[w] > arm_tol, arm_tol,
                                                         best_th, t, h, F, y, ys, tmp, p, work, G, act, beta, lam, J,
                                                         xtol, n2)
                    if r < best_th:
                        best_th, best_idx, best_kind = r, k, 1
                    if not crossed and not arm and g1[w] < -pen_tol and best_kind == 0:
                        best_th, best_idx, best_kind = 0.0, k, 3
                    if arm:
                        armed[w] = True
                for q in range(m_act):
                    if lam_end[q] >= 0.0:
                        continue
                    r, _, _, n_ev = _first_crossing(REACTION, q, 1.0, 0.0, np.bool_(True), arm_tol, best_th, t, h, F,
                                                    y, ys, tmp, p, work, G, act, beta, lam, J, xtol, n2)
                    nfev += n_ev
                    if r < best_th:
                        best_th, best_idx, best_kind = r, q, 2
                if best_kind != 0:
                    t_ev = t + best_th * h
                    if best_kind == 3:
                        t_ev = t
                        copy_into(ys, y)
                    else:
                        eval_dense(F, y, best_th, ys, n2)
                    while i_out < n_eval and t_eval[i_out] <= t_ev:
                        eval_dense_row(F, y, (t_eval[i_out] - t) / h, out, i_out, n2)
                        i_out += 1
                    return ys.copy(), t_ev, h, i_out, nfev, 0, best_idx, best_kind
            for w in range(nw):
                if g1[w] > arm_tol:
                    armed[w] = True
                g0[w] = g1[w]
                gd0[w] = gd1[w]
        if i_out < n_eval and t_eval[i_out] <= t_new:
            direct = False  # where the event checks formed the coefficients F, the samples use them
            if not dense_done:
                if G is None and work is None:  # the free field: no inlined ``stages`` (see the step)
                    free_stages(N_STAGES + ONE, ONE * 16, t, y, h, Kst, ytmp, ytmp, C, p, n2)
                else:
                    stages(N_STAGES + ONE, ONE * 16, t, y, h, Kst, ytmp, ytmp, C, p, work, G, act, beta, lam, n2)
                nfev += 3
                # one or two samples: each straight from the stages (``dense_sample``, C1 at 100 Hz
                # -1 % of the run); three or more: F once, then Horner per sample (at 1 kHz, ~10 a
                # step, the direct form cost +7 %)
                direct = not (i_out + 2 < n_eval and t_eval[i_out + 2] <= t_new)
                if not direct:
                    dense_coefficients(h, y, ynew, Kst, F, n2)
            while i_out < n_eval and t_eval[i_out] <= t_new:
                if direct:
                    dense_sample(Kst, y, ynew, h, (t_eval[i_out] - t) / h, out, i_out, n2)
                else:
                    eval_dense_row(F, y, (t_eval[i_out] - t) / h, out, i_out, n2)
                i_out += 1
        h_used = h
        t = t_new
        copy_into(y, ynew)
        copy_row(Kst, 0, N_STAGES, n2)
        h = h_used * fac
    return y, t, h, i_out, nfev, 0, -1, 0
