"""Saltation matrices (Aizerman-Gantmakher) of impacts and contact transitions of the chain.

A trajectory x(t) of x' = f-(x) reaches the event surface h(x) = 0 at t*, jumps by the
event map x+ = g(x-) and continues on x' = f+(x). A perturbation delta x- just before t*
is mapped to the perturbation just after it by

    S = D + (f+ - D f-) grad_h^T / (grad_h . f-),        D = dg/dx (x-),              (1)

(the perturbed trajectory hits delta t = -grad_h . delta x / (grad_h . f-) later). In the
forced system x includes the forcing phase (time) as its last coordinate, f its
derivative 1 and grad_h the explicit time dependence of h (a moving obstacle); (1) then
holds as written in the augmented coordinates.

The chain's events (``analytic.events``):

* impact on contact k (h = g_k(psi), grad_h = (J_k, 0)): g leaves psi unchanged and maps
  the velocities by the generalised Newton law on the contacts C that take an impulse,
  followed, if contacts S stick (permanent contact from now on), by the M-orthogonal
  projection onto J_S psi_dot = 0:

      v1 = v - M^-1 J_C^T (1 + E) (J_C M^-1 J_C^T)^-1 J_C v,
      v+ = v1 - M^-1 J_S^T (J_S M^-1 J_S^T)^-1 J_S v1,

  D = [[I, 0], [d v+/d psi, d v+/d v]]; d v+/d v is the linear map itself, d v+/d psi
  comes from central differences of this closed form (step 1e-7 rad). For one contact
  det S = e^2 (the velocity map has det -e, the rank-one term multiplies it by
  v_n+ / v_n- = -e), so a plastic impact (e = 0) or a contact onset makes S singular:
  the normal perturbations collapse and exponents go to -inf (``benettin``).
* detachment (lambda_k = 0): the field is continuous there (the reaction vanishes), S = I.

An impact that the integrator could only place at a step start ('unresolved', the flight
before it too short to resolve) or with a normal velocity |v_n-| <= 1e-12 has no usable
time shift; there S = D, with the normal position component removed when the contact
sticks (the perturbation lands on the constraint).
"""

from __future__ import annotations

import numpy as np

from analytic.constrained import constrained_rhs, gap, mass_matrix_p
from analytic.dop853 import state_token
from analytic.dynamics import kernel_work
from analytic.event_log import EventRecord

from .variational import torque_index

PSI_STEP = 1e-7


def saltation_matrix(D: np.ndarray, f_minus: np.ndarray, f_plus: np.ndarray, grad_h: np.ndarray) -> np.ndarray:
    """S = D + (f+ - D f-) grad_h^T / (grad_h . f-), eq. (1); all in one coordinate system."""
    D = np.asarray(D, float)
    f_minus = np.asarray(f_minus, float)
    den = float(np.dot(grad_h, f_minus))
    if den == 0.0:
        raise ZeroDivisionError("the trajectory is tangent to the event surface (grazing): no saltation matrix")
    return D + np.outer(np.asarray(f_plus, float) - D @ f_minus, np.asarray(grad_h, float)) / den


def _jacobians(p: np.ndarray, G: np.ndarray, idx, psi: np.ndarray) -> np.ndarray:
    n = int(p[0])
    y = np.concatenate([psi, np.zeros(n)])
    J = np.empty(n)
    rows = []
    for k in idx:
        gap(G, int(k), n, y, J)
        rows.append(J.copy())
    return np.array(rows).reshape(len(rows), n)


def velocity_map(p: np.ndarray, G: np.ndarray, psi: np.ndarray, v: np.ndarray, support, e_support,
                 stick) -> np.ndarray:
    """v+ of the impact on the contacts ``support`` (restitutions ``e_support``) followed by the
    projection onto the sticking contacts ``stick`` (module docstring); v may be (n,) or (n, m)."""
    M = mass_matrix_p(p, psi)
    out = np.array(v, float)
    if len(support):
        Jc = _jacobians(p, G, support, psi)
        Y = np.linalg.solve(M, Jc.T)
        L0 = -np.linalg.solve(Jc @ Y, Jc @ out)
        out = out + Y @ ((1.0 + np.asarray(e_support, float)).reshape(-1, *([1] * (out.ndim - 1))) * L0)
    if len(stick):
        Js = _jacobians(p, G, stick, psi)
        Y = np.linalg.solve(M, Js.T)
        out = out - Y @ np.linalg.solve(Js @ Y, Js @ out)
    return out


def _field(p: np.ndarray, G: np.ndarray, t: float, y: np.ndarray, active, beta: float) -> np.ndarray:
    n = int(p[0])
    out = np.empty(2 * n)
    act = np.array(sorted(active), dtype=np.int64)
    constrained_rhs(float(t), np.ascontiguousarray(y[:2 * n]), out, p, kernel_work(p), G, act, beta,
                    np.zeros(max(act.size, 1)), state_token(2 * n))
    return out


def event_saltation(p: np.ndarray, G: np.ndarray, restitution: np.ndarray, rec: EventRecord,
                    beta: float = 10.0, phase: bool = True) -> np.ndarray:
    """Saltation matrix (2n + phase) x (2n + phase) of one logged event of ``integrate_events``.

    p: the packed parameters (the torque of the record's segment is set here), G the packed
    contacts, restitution e_k per contact, beta the Baumgarte rate used by the integrator."""
    n = int(p[0])
    n2 = 2 * n
    d = n2 + (1 if phase else 0)
    if rec.kind in ("detach", "start"):
        return np.eye(d)
    p = p.copy()
    p[torque_index(n)] = rec.torque_nm
    ym = np.asarray(rec.y_minus, float)[:n2]
    yp = np.asarray(rec.y_plus, float)[:n2]
    psi = ym[:n]
    support = list(rec.support)
    e_sup = np.asarray(restitution, float)[support] if support else np.zeros(0)
    stick = sorted(set(rec.active_plus))
    # D: positions unchanged, velocities by the (linear in v) velocity map
    D = np.eye(d)
    D[n:n2, n:n2] = velocity_map(p, G, psi, np.eye(n), support, e_sup, stick)
    for j in range(n):
        dpsi = np.zeros(n)
        dpsi[j] = PSI_STEP
        vp = velocity_map(p, G, psi + dpsi, ym[n:], support, e_sup, stick)
        vm = velocity_map(p, G, psi - dpsi, ym[n:], support, e_sup, stick)
        D[n:n2, j] = (vp - vm) / (2.0 * PSI_STEP)
    f_minus = _field(p, G, rec.t, ym, rec.active_minus, beta)
    f_plus = _field(p, G, rec.t, yp, rec.active_plus, beta)
    grad = np.zeros(d)
    grad[:n] = _jacobians(p, G, [rec.trigger], psi)[0]
    fm = np.concatenate([f_minus, [1.0]]) if phase else f_minus
    fp = np.concatenate([f_plus, [1.0]]) if phase else f_plus
    den = float(grad @ fm)
    if rec.kind == "impact" and den < -1e-12:
        return saltation_matrix(D, fm, fp, grad)
    S = D
    if stick:  # no usable time shift: put the perturbation onto the constraint g_S = 0
        Js = _jacobians(p, G, stick, psi)
        M = mass_matrix_p(p, psi)
        Y = np.linalg.solve(M, Js.T)
        P = np.eye(d)
        P[:n, :n] -= Y @ np.linalg.solve(Js @ Y, Js)
        S = P @ D
    return S


def constraint_projector(p: np.ndarray, G: np.ndarray, active, y: np.ndarray, phase: bool = True) -> np.ndarray:
    """Orthogonal projector onto the tangent space of the contact manifold
    {g_S(psi) = 0, J_S(psi) psi_dot = 0} at y (2n + phase square; identity for no contacts).

    For a start (or a window start) on a sliding contact: perturbations off the manifold are
    not admissible, so they are removed at once (2 per contact, the -inf exponents). With
    C = [[J, 0], [d(J psi_dot)/d psi, J]] (the psi-derivative by central differences),
    P = I - C^T (C C^T)^-1 C."""
    n = int(p[0])
    n2 = 2 * n
    d = n2 + (1 if phase else 0)
    S = sorted(active)
    if not S:
        return np.eye(d)
    psi, om = np.asarray(y, float)[:n], np.asarray(y, float)[n:n2]
    J = _jacobians(p, G, S, psi)
    dJv = np.empty((len(S), n))
    for j in range(n):
        e = np.zeros(n)
        e[j] = PSI_STEP
        dJv[:, j] = (_jacobians(p, G, S, psi + e) @ om - _jacobians(p, G, S, psi - e) @ om) / (2.0 * PSI_STEP)
    C = np.zeros((2 * len(S), d))
    C[:len(S), :n] = J
    C[len(S):, :n] = dJv
    C[len(S):, n:n2] = J
    return np.eye(d) - C.T @ np.linalg.solve(C @ C.T, C)

