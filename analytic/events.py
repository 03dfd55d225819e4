"""Event-driven reference integrator for the chain with rigid limiters (impacts, permanent contact).

The constrained field: ``constrained``; event location on the stepper's dense output:
``event_location``; the impact law and LCP: ``impact_law``; the event log: ``event_log``.
This module holds the event-driven loop, the active-set logic and permanent contact.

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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import dop853
from .chain import Array
from .constrained import constrained_rhs, gap, mass_matrix_p
from .dop853 import ZERO
from .dynamics import ChainModel, field_kernel, kernel_work
from .layout import drive_offset
from .event_location import EVENT_XTOL_S, event_segment
from .event_log import Event, EventLog, EventRecord
from .impact_law import _kinetic, impact_map, solve_lcp
from .integrate import IntegrationError, Trajectory, full_state
from .limiters import Contact, LimiterError, pack


class EventIntegrationError(IntegrationError):
    """An event-driven integration that failed: ``partial`` (the samples so far) and
    ``events`` (the ``EventLog`` up to the failure)."""

    def __init__(self, message: str, partial: Trajectory | None = None, events: "EventLog | None" = None) -> None:
        super().__init__(message, partial)
        self.events = events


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
        self.work = kernel_work(p)
        self.field = field_kernel(p, self.work)

    def acc0(self, t: float, y: Array) -> Array:
        out = np.empty(y.size)
        self.field(float(t), y, out, self.p, self.work)
        return out[self.n:2 * self.n]

    def gjd(self, k: int, y: Array) -> tuple[float, float, float, Array]:
        J = np.empty(self.n)
        g, gd, jd = gap(self.G, k, self.n, y, J)
        return g, gd, jd, J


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
    t0, tf = float(t_eval[0]), float(t_eval[-1])
    x0 = full_state(model, x0, t0)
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
    i_out = ZERO
    nfev = 0
    n_events = 0
    same_t = 0
    first = True
    i_tau = drive_offset(n)  # the link-1 torque tau_const in the packed vector
    for a, b in zip(cuts[:-1], cuts[1:]):
        if b <= a:
            continue
        p = model.packed_at(a, b)
        ch = _Chain(p, G)
        work = ch.work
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
            left = max(max_steps - nfev // dop853.N_STAGES, 1)  # the budget bounds the whole call
            y_new, t_ev, h_next, i_out, nf, status, idx, kind = event_segment(
                t, float(b), y, h, rtol, atol, t_eval, out, i_out, left, dop853.C, p, work, G, watch, armed,
                act, s.baumgarte_per_s, s.arm_tol, s.pen_tol, s.xtol_s, dop853.state_token(y.size),
            )
            nfev += nf
            if status != 0:
                why = {1: "step size underflow", 2: "non-finite state", 3: "too many steps"}[status]
                raise EventIntegrationError(f"integration failed at t = {t:.9g}..{b:.6g} s: {why}",
                                            Trajectory(t_eval[:i_out].copy(), out[:i_out].copy(), nfev, n), log)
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
    return Trajectory(t_eval, out, nfev, n), log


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
        p = model.packed_at(t)
        lam = np.zeros(act.size)
        constrained_rhs(float(t), np.ascontiguousarray(traj.x[i]), np.empty(traj.x.shape[1]), p,
                        kernel_work(p), G, act, s.baumgarte_per_s, lam, dop853.state_token(2 * n))
        out[i, act] = lam
    return out


def kinetic_energy_jump(model: ChainModel, psi: Array, v_minus: Array, v_plus: Array) -> float:
    """T+ - T- [J] at configuration psi."""
    M = model.lumped.K * np.cos(psi[:, None] - psi[None, :])
    return _kinetic(M, v_plus) - _kinetic(M, v_minus)


__all__ = ["Event", "EventIntegrationError", "EventLog", "EventRecord", "EventSettings", "contact_reactions", "impact_map",
           "integrate_events", "kinetic_energy_jump", "mass_matrix_p", "solve_lcp"]
