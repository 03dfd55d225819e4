"""Tangent dynamics along an event-driven trajectory of the chain with limiters.

Two passes over a span of whole forcing periods:

1. ``analytic.events.integrate_events`` (adaptive DOP853, events located to ~1e-13 s)
   gives the trajectory, sampled at the period ends, and an ``EventRecord`` per event
   (states just before and after, active sets, impulse support).
2. The perturbation basis Phi is carried along it: between events by the variational
   equations of the free or sliding chain (``variational``: RK4 with steps <= h_max,
   restarted from the logged post-event state at every event, so the re-integrated
   state never drifts from the event-driven one by more than one segment's RK4 error),
   at each event by its saltation matrix (``saltation.event_saltation``), at each
   square-wave switch by the switch saltation.

A singular saltation matrix (plastic impact or contact onset) hands its rank loss to the
``benettin.QRAccumulator``, which re-orthonormalises at once and marks the collapsed
directions (-inf exponents). A span that starts on a sliding contact starts with the
projection onto the contact manifold's tangent space (``saltation.constraint_projector``):
perturbations off the manifold are not admissible there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from analytic.dop853 import state_token
from analytic.dynamics import ChainModel, kernel_work
from analytic.events import EventLog, EventRecord, EventSettings, integrate_events
from analytic.limiters import Contact, pack

from .benettin import QRAccumulator, rank_loss
from .saltation import constraint_projector, event_saltation
from .variational import check_model, flow_variational, forcing_cuts, torque_index


@dataclass
class TangentSpan:
    """Result of ``propagate``: the final state, the integral of tr J [-], the sum of
    log |det S| over the regular saltation matrices [-], the event counts and the pass-1
    trajectory samples (one per period end) and log."""

    x: np.ndarray
    t: float
    divergence_integral: float
    log_det_sum: float
    impacts: int
    sticks: int
    detachments: int
    singular_events: int
    regular_events: int
    samples: np.ndarray
    log: EventLog
    records: list[EventRecord] = field(default_factory=list)
    #: the link-1 torque of the last forcing segment (continues the switch saltation)
    tau_end: float = math.nan


def propagate(model: ChainModel, contacts: list[Contact], x0: np.ndarray, t0: float, periods: int,
              Phi: np.ndarray, h_max: float = 0.003, accumulator: QRAccumulator | None = None,
              on_period: Callable[[int, np.ndarray], None] | None = None, rtol: float = 1e-10,
              atol: float = 1e-12, settings: EventSettings | None = None, tau_prev: float = math.nan,
              project_start: bool = True) -> TangentSpan:
    """Carry Phi (d x d, d = 2n or 2n + 1 with the phase) in place along the trajectory from
    x0 at t0 over ``periods`` forcing periods; ``on_period(k, Phi)`` is called at each period
    end (re-orthonormalise there). Without an accumulator singular saltations just multiply
    (a monodromy matrix keeps its rank loss). A continuation of an earlier span passes its
    ``tau_end`` as ``tau_prev`` (a switch exactly at t0 then gets its saltation) and
    ``project_start=False`` (its basis is already on the contact manifold)."""
    check_model(model)
    s = settings or EventSettings()
    n = model.n_links
    n2 = 2 * n
    d = Phi.shape[0]
    T = float(model.forcing.period_s)
    grid = t0 + T * np.arange(periods + 1)
    records: list[EventRecord] = []
    traj, log = integrate_events(model, contacts, np.asarray(x0, float), grid, rtol, atol, s, record=records)
    p = model.packed(0.0)
    work = kernel_work(p)
    i_tau = torque_index(n)
    G = pack(contacts, n)
    e = np.array([c.restitution for c in contacts], float)
    beta = s.baumgarte_per_s
    start = records[0]
    x = np.array(start.y_plus[:n2], float)
    active = np.array(sorted(start.active_plus), dtype=np.int64)
    events = records[1:]
    state = {"t": float(t0), "tau": float(tau_prev), "div": 0.0}
    singular = 0
    if active.size and project_start:  # a start on a sliding contact: off-manifold directions are lost
        P = constraint_projector(p, G, active, x, phase=(d > n2))
        Phi[:] = P @ Phi
        singular += 1
        if accumulator is not None:
            accumulator.collapse(Phi, rank_loss(P))

    def flow(b: float) -> None:
        if b <= state["t"]:
            return
        cuts, taus = forcing_cuts(model, state["t"], b)
        state["div"] += flow_variational(cuts, taus, h_max, x, Phi, p, work, i_tau, state["tau"], G, active, beta,
                                         state_token(x.size))
        state["tau"] = float(taus[-1])
        state["t"] = b

    log_det = 0.0
    regular = 0
    ie = 0
    for k in range(periods):
        b = float(grid[k + 1])
        last_event_t = -math.inf
        while ie < len(events) and events[ie].t <= b:
            rec = events[ie]
            ie += 1
            flow(rec.t)
            S = event_saltation(p, G, e, rec, beta, phase=(d > n2))
            Phi[:] = S @ Phi
            r = rank_loss(S)
            if r:
                singular += 1
                if accumulator is not None:
                    accumulator.collapse(Phi, r)
            elif rec.kind in ("impact", "unresolved"):
                log_det += math.log(abs(np.linalg.det(S)))
                regular += 1
            x[:] = rec.y_plus[:n2]
            active = np.array(sorted(rec.active_plus), dtype=np.int64)
            last_event_t = rec.t
        flow(b)
        if b - last_event_t > 1e-9 and np.all(np.isfinite(traj.x[k + 1])):
            x[:] = traj.x[k + 1][:n2]  # re-synchronise with the accurate trajectory
        if not np.all(np.isfinite(x)) or not np.all(np.isfinite(Phi)):
            raise FloatingPointError(f"non-finite tangent state in period {k}")
        if on_period is not None:
            on_period(k, Phi)
    onsets = len(log.of_kind("stick")) - (1 if start.active_plus else 0)  # not the initial settle
    return TangentSpan(x.copy(), float(grid[-1]), state["div"], log_det, len(log.impacts), onsets,
                       len(log.of_kind("detach")), singular, regular, traj.x, log, records, state["tau"])


def hybrid_monodromy(model: ChainModel, contacts: list[Contact], x: np.ndarray, t0: float = 0.0, k: int = 1,
                     h_max: float = 0.002, rtol: float = 1e-11, atol: float = 1e-13,
                     settings: EventSettings | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(x(t0 + k T), d x(t0 + k T) / d x(t0)) through impacts and sliding (state only, 2n x 2n)."""
    n2 = 2 * model.n_links
    Phi = np.eye(n2)
    span = propagate(model, contacts, np.asarray(x, float)[:n2], t0, k, Phi, h_max, rtol=rtol, atol=atol,
                     settings=settings)
    return span.samples[-1][:n2].copy(), Phi
