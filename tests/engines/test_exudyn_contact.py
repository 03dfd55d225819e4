"""Exudyn penalty contact: the damping law gives e, and the motion converges to the
event-driven reference as the stiffness grows (rate ~ k^-1/2)."""

from __future__ import annotations

import numpy as np
import pytest

from analytic import (
    ChainModel,
    JointResistance,
    LumpedChain,
    NoForcing,
    physical_from_lumped,
)
from analytic.events import integrate_events
from analytic.limiters import angle_stop, point_line
from mbs_pendulum.engines.exudyn import (
    ExudynContactChain,
    damping_ratio,
    post_impact_ratio,
    restitution_of_damping,
)

B, MG, STOP, E = 0.16, 2.0, -0.2, 0.5


@pytest.mark.parametrize("e", [0.05, 0.3, 0.5, 0.8, 0.99])
def test_damping_ratio_gives_the_restitution(e: float) -> None:
    z = damping_ratio(e)
    assert restitution_of_damping(z) == pytest.approx(e, abs=1e-9)
    # the clamped law needs less damping than the unclamped textbook formula
    assert z > -np.log(e) / np.sqrt(np.pi**2 + np.log(e) ** 2)


def _single():
    L = LumpedChain(K=np.array([[B]]), M=np.array([MG]))
    return ChainModel(L, JointResistance.none(1), NoForcing()), physical_from_lumped(L)


def test_single_pendulum_converges_to_newton_restitution() -> None:
    model, ph = _single()
    stop = angle_stop(1, "min", STOP, E, link=1)
    x0 = np.array([0.5, 0.0])
    t = np.linspace(0.0, 1.2, 6001)
    ref, log = integrate_events(model, [stop], x0, t)
    assert len(log.impacts) == 1
    errs, dev = [], []
    for k in (1e3, 1e4, 1e5):
        ch = ExudynContactChain(model, ph, [stop], stiffness=k, rtol=1e-10)
        tr = ch.simulate(x0, t)
        assert ch.contact_stats["in_contact"] > 0
        errs.append(np.abs(tr.psi - ref.psi).max())
        dev.append(abs(post_impact_ratio(tr, B, MG, STOP)[0] - E))
    assert errs[0] > errs[1] > errs[2] and dev[0] > dev[1] > dev[2]
    slope = np.polyfit(np.log([1e3, 1e4, 1e5]), np.log(errs), 1)[0]
    assert -0.6 < slope < -0.4
    assert dev[2] < 0.005 and errs[2] < 0.01


def test_no_contact_no_change() -> None:
    """Far from the obstacle the contact chain is the plain chain."""
    from mbs_pendulum.engines.exudyn import ExudynChain

    model, ph = _single()
    stop = angle_stop(1, "min", -1.0, E, link=1)
    x0 = np.array([0.5, 0.0])
    t = np.linspace(0.0, 1.0, 101)
    a = ExudynContactChain(model, ph, [stop], stiffness=1e5).simulate(x0, t)
    b = ExudynChain(model, ph).simulate(x0, t)
    assert np.abs(a.psi - b.psi).max() < 1e-8


@pytest.mark.slow
def test_triple_pendulum_barrier_converges() -> None:
    from tests.conftest import c1_model

    m = c1_model()
    model = ChainModel(m.lumped, m.resistance, NoForcing())
    ph = physical_from_lumped(m.lumped, last_length_m=0.2)
    bar = point_line(ph.length_m, 3, 0.2, [0.0, 1.0], -0.57, 0.5)
    x0 = np.array([0.5, 0.5, 0.5, 0, 0, 0])
    t = np.linspace(0, 0.8, 801)
    ref, log = integrate_events(model, [bar], x0, t)
    ks = [1e5, 1e6, 1e7]
    errs = [np.abs(ExudynContactChain(model, ph, [bar], stiffness=k).simulate(x0, t).psi - ref.psi).max() for k in ks]
    assert errs[0] > errs[1] > errs[2] and errs[2] < 5e-3
