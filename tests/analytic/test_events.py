"""Event-driven reference: impact law, bounce sequences, permanent contact, detachment."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from analytic import (
    ChainModel,
    JointResistance,
    LumpedChain,
    NoForcing,
    SineForcing,
    energy,
    physical_from_lumped,
)
from analytic.events import contact_reactions, impact_map, integrate_events, solve_lcp
from analytic.forcing import Forcing
from analytic.limiters import angle_stop, point_line, point_position
from tests.conftest import c1_lumped, c1_model

C1 = c1_lumped()
ELL = physical_from_lumped(C1, last_length_m=0.2).length_m


@dataclass(frozen=True)
class ConstantTorque(Forcing):
    """M_e = q [N m] (a 'uniform gravity' for a link without weight)."""

    q: float

    def value(self, t: float) -> float:
        return self.q

    def segment_value(self, t0: float, t1: float) -> float:
        return self.q


def _M(psi: np.ndarray) -> np.ndarray:
    return C1.K * np.cos(psi[:, None] - psi[None, :])


finite = st.floats(-3.0, 3.0, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(st.lists(finite, min_size=6, max_size=6), st.floats(0.0, 1.0), st.integers(0, 2),
       st.floats(0.0, 1.0))
def test_energy_never_increases_at_an_impact(x: list[float], e: float, which: int, e2: float) -> None:
    psi, v = np.array(x[:3]), np.array(x[3:])
    contacts = [point_line(ELL, 3, 0.2, [0.3, 1.0], -0.5, e), angle_stop(3, "max", 0.5, e, joint=2),
                angle_stop(3, "min", -0.2, e, link=1)]
    J = contacts[which].jacobian(psi)[None, :]
    M = _M(psi)
    T0 = 0.5 * v @ M @ v
    vp, L = impact_map(M, J, v, np.array([e]))
    T1 = 0.5 * vp @ M @ vp
    assert T1 <= T0 * (1 + 1e-12) + 1e-15
    assert L[0] >= 0.0
    vn = float(J[0] @ v)
    if vn < 0:  # Newton: v_n+ = -e v_n-
        assert float(J[0] @ vp) == pytest.approx(-e * vn, rel=1e-9, abs=1e-12)
    else:  # separating: no impulse
        assert np.allclose(vp, v)
    # two simultaneous contacts, per-contact restitution: never an energy gain either
    J2 = np.array([contacts[0].jacobian(psi), contacts[2].jacobian(psi)])
    vp2, L2 = impact_map(M, J2, v, np.array([e, e2]))
    assert 0.5 * vp2 @ M @ vp2 <= T0 * (1 + 1e-12) + 1e-15
    assert np.all(L2 >= 0) and np.all(J2 @ vp2 >= -1e-9 * (1 + np.abs(J2 @ v).max()))


def test_lcp_solution_is_complementary() -> None:
    rng = np.random.default_rng(3)
    for _ in range(50):
        R = rng.normal(size=(3, 3))
        A = R @ R.T + 0.1 * np.eye(3)
        b = rng.normal(size=3)
        x = solve_lcp(A, b)
        w = A @ x + b
        assert np.all(x >= 0) and np.all(w >= -1e-10) and abs(x @ w) < 1e-10


def _weightless_link(B: float = 0.2, tau: float = -0.5) -> ChainModel:
    return ChainModel(LumpedChain(K=np.array([[B]]), M=np.array([0.0])), JointResistance.none(1), ConstantTorque(tau))


@pytest.mark.parametrize("e", [0.3, 0.5, 0.8])
def test_bounce_sequence_matches_closed_form(e: float) -> None:
    """psi_ddot = tau / B = -alpha on a stop at 0 from psi0 at rest: impacts at
    t_1 = sqrt(2 psi0 / alpha), t_{k+1} = t_k + 2 e^k v0 / alpha, speeds e^k v0 (v0 = alpha t_1),
    accumulation at t_inf = t_1 + 2 v0 e / (alpha (1 - e)), then permanent contact with lambda = -tau."""
    B, tau, psi0 = 0.2, -0.5, 0.1
    alpha = -tau / B
    model = _weightless_link(B, tau)
    stop = angle_stop(1, "min", 0.0, e, link=1)
    t = np.linspace(0.0, 4.0, 801)
    traj, log = integrate_events(model, [stop], np.array([psi0, 0.0]), t)
    t1 = math.sqrt(2 * psi0 / alpha)
    v0 = alpha * t1
    imp = log.impacts
    k = np.arange(len(imp))
    tk = t1 + np.concatenate([[0.0], np.cumsum(2 * v0 * e ** k[1:] / alpha)])
    assert len(imp) >= 6
    assert np.abs(np.array([i.t for i in imp]) - tk).max() < 1e-11
    assert np.abs(np.array([-i.vn_before for i in imp]) - v0 * e**k).max() < 1e-11
    assert np.abs(np.array([i.vn_after for i in imp]) - v0 * e ** (k + 1)).max() < 1e-11
    stick = log.of_kind("stick")
    assert len(stick) == 1
    t_inf = t1 + 2 * v0 * e / (alpha * (1 - e))
    assert stick[0].t_accumulation == pytest.approx(t_inf, abs=1e-10)
    assert stick[0].t <= t_inf and t_inf - stick[0].t < 1e-4
    assert stick[0].reaction == pytest.approx(-tau, rel=1e-9)
    after = t > stick[0].t
    assert np.abs(traj.psi[after, 0]).max() < 1e-10 and np.abs(traj.omega[after, 0]).max() < 1e-9
    lam = contact_reactions(model, [stop], traj, log)
    assert np.allclose(lam[after, 0], -tau, rtol=1e-8)


def test_gravity_pendulum_bounces_match_quadrature() -> None:
    """A frictionless physical pendulum falling onto a stop at psi_s < 0: speeds at the stop
    are e^k v0 (energy conserved between impacts), flight times 2 int dpsi / psi_dot."""
    B, Mg, psi_s, psi0, e = 0.16, 2.0, -0.2, 0.5, 0.6
    model = ChainModel(LumpedChain(K=np.array([[B]]), M=np.array([Mg])), JointResistance.none(1), NoForcing())
    stop = angle_stop(1, "min", psi_s, e, link=1)
    t = np.linspace(0, 8.0, 801)
    traj, log = integrate_events(model, [stop], np.array([psi0, 0.0]), t)
    V = lambda p: Mg * (1 - np.cos(p))  # noqa: E731

    def flight(v: float) -> float:  # up from psi_s with speed v and back
        E = 0.5 * B * v * v + V(psi_s)
        top = math.acos(1 - E / Mg)  # the turning point on the far side
        # substitution psi = top + (psi_s - top) (1 - u^2) removes the turning-point singularity
        f = lambda u: 2 * u * (psi_s - top) / math.sqrt(max(2 * (E - V(top + (psi_s - top) * (1 - u * u))) / B, 1e-300))  # noqa: E731
        return 2 * abs(quad(f, 0, 1, epsabs=1e-13, epsrel=1e-11, limit=400)[0])

    E0 = V(psi0)
    v0 = math.sqrt(2 * (E0 - V(psi_s)) / B)
    imp = log.impacts[:5]
    assert len(imp) == 5
    speeds = np.array([-i.vn_before for i in imp])
    assert np.allclose(speeds, v0 * e ** np.arange(len(imp)), rtol=1e-9)
    dt = np.diff([i.t for i in imp])
    assert np.allclose(dt, [flight(v0 * e ** (k + 1)) for k in range(len(dt))], rtol=1e-8)


def test_elastic_impacts_conserve_energy() -> None:
    """e = 1, no friction, no forcing: the triple pendulum keeps its energy through impacts."""
    model = ChainModel(C1, JointResistance.none(3), NoForcing())
    contacts = [angle_stop(3, "max", 0.35, 1.0, link=1), angle_stop(3, "min", -0.5, 1.0, joint=3),
                point_line(ELL, 3, 0.2, [0.0, 1.0], -0.58, 1.0)]
    x0 = np.array([0.3, -0.4, 0.6, 0.0, 1.0, -1.0])
    t = np.linspace(0, 5, 501)
    traj, log = integrate_events(model, contacts, x0, t, rtol=1e-12, atol=1e-14)
    assert len(log.impacts) >= 10
    assert not log.of_kind("stick")
    E = np.array([energy(C1.K, C1.M, p, w) for p, w in zip(traj.psi, traj.omega)])
    assert np.abs(E - E[0]).max() < 1e-9 * abs(E[0])
    for i in log.impacts:
        assert i.vn_after == pytest.approx(-i.vn_before, abs=1e-9)


def test_inelastic_barrier_ends_in_permanent_contact() -> None:
    """e = 0: the damped C1 chain falls onto a barrier above its rest position and ends
    lying on it: permanent contact with a non-negative reaction, no penetration."""
    model = c1_model()
    model = ChainModel(model.lumped, model.resistance, NoForcing())
    bar = point_line(ELL, 3, 0.2, [0.0, 1.0], -0.57, 0.0, name="barrier")
    x0 = np.array([0.5, 0.5, 0.5, 0, 0, 0])
    t = np.linspace(0, 20, 2001)
    traj, log = integrate_events(model, [bar], x0, t)
    assert log.impacts and log.of_kind("stick")
    last = log.events[-1]
    assert last.kind == "stick"
    assert all(i.vn_after == pytest.approx(0.0, abs=1e-12) for i in log.impacts)
    lam = contact_reactions(model, [bar], traj, log)
    mask = log.active_mask(t)[:, 0]
    assert mask[-1] and np.all(lam[mask] >= 0.0) and lam[-1, 0] > 0.1
    y = point_position(ELL, 3, 0.2, traj.psi)[:, 1]
    assert y.min() > -0.57 - 1e-9
    assert abs(y[-1] + 0.57) < 1e-9


def test_detachment_when_the_reaction_reaches_zero() -> None:
    """A weightless link pressed on its stop by -q sin(w t): lambda = q sin(w t) / 1 until
    w t = pi, where it detaches; then the torque lifts it off."""
    q, w = 0.4, 2.0
    model = ChainModel(LumpedChain(K=np.array([[0.2]]), M=np.array([0.0])), JointResistance.none(1),
                       SineForcing(-q, w))
    stop = angle_stop(1, "min", 0.0, 0.5, link=1)
    t = np.linspace(0.1, 2.5, 241)
    traj, log = integrate_events(model, [stop], np.array([0.0, 0.0]), t)
    kinds = [e.kind for e in log.events]
    assert kinds[:2] == ["stick", "detach"]
    assert log.events[1].t == pytest.approx(math.pi / w, abs=1e-10)
    lam = contact_reactions(model, [stop], traj, log)
    on = t < math.pi / w
    assert np.allclose(lam[on, 0], q * np.sin(w * t[on]), rtol=1e-7, atol=1e-12)
    after = t > math.pi / w + 0.1
    assert np.all(traj.psi[after, 0] > 0)


def test_start_inside_an_obstacle_is_an_error() -> None:
    from analytic.limiters import LimiterError

    with pytest.raises(LimiterError, match="inside"):
        integrate_events(_weightless_link(), [angle_stop(1, "min", 0.0, 0.5, link=1)], np.array([-0.01, 0.0]),
                         np.linspace(0, 1, 11))


def test_no_contacts_matches_the_reference_integrator() -> None:
    from analytic import integrate

    model = c1_model(0.6)
    t = np.linspace(0, 5, 501)
    a = integrate(model, np.zeros(6), t)
    b, log = integrate_events(model, [], np.zeros(6), t)
    assert not log.events
    assert np.abs(a.x - b.x).max() < 1e-12
