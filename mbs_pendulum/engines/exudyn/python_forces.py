"""The Python ``forceUserFunction`` of the Exudyn chain (the equations: ``forces``), the
fallback of the symbolic one and the only one with a bearing term (load-dependent friction
asks the engine for M(q) and the LHS) or a pressure table."""

from __future__ import annotations

import math
from typing import Any, Callable

import exudyn as exu
import numpy as np

from analytic.gas_load import generalised_forces

from ...effects.terms import MATH_OPS, State
from .forces import DRIVE_LAG, TWO_OVER_PI, EffectParameters, ForceParameters


def python_force_function(p: ForceParameters) -> Callable[..., list[float]]:
    """Python ``forceUserFunction(mbs, t, itemNumber, q, q_t)`` returning Q [N m]; it reads
    the parameters from p at every call (``ForceParameters.assign`` changes them)."""
    atan, sin = math.atan, math.sin

    def force(mbs: Any, t: float, itemNumber: int, q: list[float], q_t: list[float]) -> list[float]:
        T, eps, c = p.dry_torque_nm, p.eps_s, p.viscous_nms
        out = [-(T[j] * TWO_OVER_PI * atan(eps[j] * w) + c[j] * w) for j, w in enumerate(q_t)]
        qs, ws, phis = p.sine
        if qs != 0.0:
            out[0] += qs * sin(ws * t + phis)
        _add_input_slope(p, t, out)
        return out

    return force


def _add_input_slope(p: ForceParameters, t: float, out: list[float]) -> None:
    """The joint-torque input's slope term slope_j (t - t_ref) on the current piece (``forces``)."""
    dt = t - p.t_ref
    for j, b in enumerate(p.slope):
        if b != 0.0:
            out[j] += b * dt


def python_effect_force_function(p: ForceParameters, e: EffectParameters, tree: Any,
                                 states: Callable[[], Any] | None = None) -> Callable[..., list[float]]:
    """Python ``forceUserFunction`` with the model effects (module docstring); reads p and e
    at every call. With load friction it asks the engine (``mbs.ComputeItem`` on ``tree``)
    for M(q) and the LHS at the current stage state; the nested user-function call made by
    ODE2LHS returns Q0, the force without the load term. ``states()``: the joint-state term's
    z (n,) at the current stage (``presliding``), for its torque."""
    atan, sin, cos, sqrt = math.atan, math.sin, math.cos, math.sqrt
    mass_matrix, lhs = exu.ComputeItemType.MassMatrix, exu.ComputeItemType.ODE2LHS
    solve = np.linalg.solve
    nested: list[list[float] | None] = [None]
    n_links = len(p.dry_torque_nm)
    gas_x, gas_q = np.empty(2 * n_links), np.empty(n_links)

    def force_without_load(t: float, q: list[float], q_t: list[float]) -> list[float]:
        T, eps, c = p.dry_torque_nm, p.eps_s, p.viscous_nms
        n = len(q_t)
        out = [-(T[j] * TWO_OVER_PI * atan(eps[j] * w) + c[j] * w) for j, w in enumerate(q_t)]
        tau = [0.0] * n
        psi = pd = 0.0
        z = states() if states is not None else None
        for j in range(n):
            psi += q[j]
            pd += q_t[j]
            s = State(phi=q[j], w=q_t[j], psi=psi, psi_dot=pd, eps=eps[j], t=t,
                      z=None if z is None else float(z[j]))
            for term in e.terms:
                if term.kind != "bearing" and term.on_at[j]:
                    v = term.effect.torque(s, term.at[j], MATH_OPS)
                    if term.kind in ("joint", "joint_state"):
                        out[j] -= v
                    else:
                        tau[j] += v
        if e.gas is not None:  # analytic's compiled law on psi = cumsum(q) (module docstring)
            gas_x[:n] = np.cumsum(q)
            gas_x[n:] = np.cumsum(q_t)
            generalised_forces(gas_x, e.gas, 0, n, gas_q, 0)
            for j in range(n):
                tau[j] += float(gas_q[j])
        acc = 0.0
        for j in range(n - 1, -1, -1):  # Q_j += sum_{i>=j} tau_i
            acc += tau[j]
            out[j] += acc
        qs, ws, phis = p.sine
        if qs != 0.0:
            out[0] += qs * sin(ws * t + phis)
        if e.lag:
            out[0] += DRIVE_LAG.transient(e.lag_c, e.lag_a, 1.0 / e.lag_s, t, MATH_OPS)
        _add_input_slope(p, t, out)
        return out

    def force(mbs: Any, t: float, itemNumber: int, q: list[float], q_t: list[float]) -> list[float]:
        if nested[0] is not None:  # the call made by ComputeItem(ODE2LHS) below
            return nested[0]
        out = force_without_load(t, q, q_t)
        if not e.load:
            return out
        nested[0] = out
        try:
            M = mbs.ComputeItem(tree, mass_matrix)
            L = mbs.ComputeItem(tree, lhs)
        finally:
            nested[0] = None
        acc = solve(M, -L).tolist()  # q_ddot0, without the load term
        n = len(q_t)
        exs, eys = [], []
        psi = pd = pdd = 0.0
        for i in range(n):
            psi += q[i]
            pd += q_t[i]
            pdd += acc[i]
            ci, si, w2 = cos(psi), sin(psi), pd * pd
            exs.append(pdd * ci - w2 * si)
            eys.append(pdd * si + w2 * ci)
        a, tail, ell, eps, g = e.a, e.tail, e.ell, p.eps_s, e.g
        sx, sy = [0.0] * n, [0.0] * n  # sum_{i>=j} a_i e''_i
        accx = accy = 0.0
        for i in range(n - 1, -1, -1):
            accx += a[i] * exs[i]
            accy += a[i] * eys[i]
            sx[i], sy[i] = accx, accy
        px = py = 0.0  # sum_{i<j} l_i e''_i
        psi = pd = 0.0
        bearing = [term for term in e.terms if term.kind == "bearing"]
        for j in range(n):
            psi += q[j]
            pd += q_t[j]
            fx = sx[j] + tail[j] * px
            fy = sy[j] + tail[j] * (py + g)
            s = State(phi=q[j], w=q_t[j], psi=psi, psi_dot=pd, eps=eps[j], t=t, load=sqrt(fx * fx + fy * fy))
            for term in bearing:
                if term.on_at[j]:
                    out[j] -= term.effect.torque(s, term.at[j], MATH_OPS)
            px += ell[j] * exs[j]
            py += ell[j] * eys[j]
        return out

    return force

