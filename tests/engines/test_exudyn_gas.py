"""The cylinder gas load (``analytic.gas_load``) in the Exudyn kinematic tree, cross-checked
against the reference backend like the other loads: the engine's right-hand side at random
states (symbolic and Python user functions), the free chain over a cycle, the law, a table and
no gas load swapped in place, and the piston slap of the ``piston`` preset with the penalty
contact."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from analytic import integrate
from analytic.gas_load import FOUR_PI, cycle_phase
from analytic.limiters import point_position
from analytic.pressure_table import PressureTable
from mbs_pendulum.analysis.piston_slap import (
    run_slap,
    side_changes,
    slot_clearance,
    with_pin_offset,
    without_gas,
)
from mbs_pendulum.config import load_config
from mbs_pendulum.engines.exudyn import ExudynChain
from mbs_pendulum.engines.exudyn.contact import ExudynContactChain


@pytest.fixture(scope="module")
def piston():
    return load_config("piston")


@pytest.mark.parametrize("symbolic", [True, False], ids=["symbolic", "python"])
@pytest.mark.parametrize("delta", [0.0, -1e-3], ids=["centred", "pin_offset"])
def test_engine_rhs_equals_analytic_with_the_gas_load(piston, symbolic: bool, delta: float) -> None:
    """Tree mass matrix + user force with the gas law (the symbolic expression of
    ``gas_symbolic`` or the Python function calling the compiled law) vs ChainModel.rhs at
    random states over three cycles, centred and with a 1 mm pin offset (Q_3 = -F delta cos
    psi_3): measured <= 4e-14 relative (symbolic), 1e-15 (Python); the gas load changes the
    accelerations by far more."""
    cfg = piston if delta == 0.0 else with_pin_offset("piston", delta)
    model, bare = cfg.model, without_gas(cfg).model
    ex = ExudynChain(model, cfg.physical, symbolic=symbolic)
    assert ex.symbolic is symbolic
    rng = np.random.default_rng(11)
    for _ in range(40):
        x = np.concatenate([[rng.uniform(-FOUR_PI, 2 * FOUR_PI)], rng.uniform(-0.3, 0.3, 2),
                            rng.uniform(-300, 300, 3)])
        ref = model.rhs(0.0, x)
        assert np.abs(ex.rhs(0.0, x) - ref).max() <= 1e-12 * np.abs(ref).max()
    x = np.array([2 * np.pi + 0.2, -0.05, 0.0, 262.0, -69.0, 0.0])  # just after the firing TDC
    assert np.abs(model.rhs(0.0, x) - bare.rhs(0.0, x)).max() > 1e3


@pytest.mark.parametrize("symbolic", [True, False], ids=["symbolic", "python"])
def test_free_chain_with_the_gas_load_follows_the_reference(piston, symbolic: bool) -> None:
    """The free chain (no slots: the piston swings about its pin) over one engine cycle from
    the preset's state, Exudyn at rtol 1e-10 vs ``analytic.integrate`` at 1e-12: measured
    4.7e-11 rad (both user functions), the gas load moves the chain by 5.2 rad."""
    period = FOUR_PI / piston.x0[piston.n_links]
    t = np.linspace(0.0, period, 1441)
    ref = integrate(piston.model, piston.x0, t, rtol=1e-12, atol=1e-14)
    bare = integrate(without_gas(piston).model, piston.x0, t, rtol=1e-12, atol=1e-14)
    ex = ExudynChain(piston.model, piston.physical, symbolic=symbolic, rtol=1e-10)
    assert ex.symbolic is symbolic
    traj = ex.simulate(piston.x0, t)
    assert np.abs(traj.psi - ref.psi).max() <= 1e-9
    assert np.abs(ref.psi - bare.psi).max() > 1.0


def test_set_model_switches_between_law_table_and_none(piston) -> None:
    """In place on one tree: the law (symbolic), a recorded table sampled from it (the Python
    user function: its node search is not symbolic), no gas load (symbolic again), the law,
    another law (its variables changed in place); each time the engine's rhs equals
    analytic's to 1e-12 relative."""
    law = piston.model.loads
    th = np.radians(np.arange(0.0, 720.0, 0.5))
    table = replace(law, compression_ratio=None, table=PressureTable(th, law.pressure(th)))
    lighter = replace(law, firing_offset_rad=0.3, crankcase_pa=0.9e5).for_imep(5e5).balanced()
    models = [piston.model, replace(piston.model, loads=table), without_gas(piston).model, piston.model,
              replace(piston.model, loads=lighter)]
    ex = ExudynChain(models[0], piston.physical, symbolic=True)
    tree = ex._tree
    rng = np.random.default_rng(4)
    for model, symbolic in zip(models, (True, False, True, True, True)):
        ex.set_model(model, piston.physical)
        assert ex.symbolic is symbolic and ex._tree == tree
        for _ in range(10):
            x = np.concatenate([[rng.uniform(0.0, FOUR_PI)], rng.uniform(-0.3, 0.3, 2), rng.uniform(-300, 300, 3)])
            ref = model.rhs(0.0, x)
            assert np.abs(ex.rhs(0.0, x) - ref).max() <= 1e-12 * np.abs(ref).max()


@pytest.mark.parametrize("soften, bound_deg", [(1.0, 0.05), (0.1, 0.5)], ids=["stiffness", "stiffness/10"])
def test_penalty_contact_gives_the_same_side_changes(piston, soften: float, bound_deg: float) -> None:
    """Exudyn's penalty contact (restitution damping) over two cycles, at the stiffness of
    ``contact_model`` (1e8 N/m) and ten times softer: the second cycle has the event-driven
    reference's six side changes, at crank angles within 0.05 deg (measured 0.005 deg) and,
    softer, 0.5 deg (measured 0.40 deg): the count does not depend on the contact solver."""
    ref = run_slap(piston, cycles=2, skip_cycles=1)
    period = FOUR_PI / piston.x0[piston.n_links]
    t = np.arange(0.0, 2 * period, period / 3600)
    ch = ExudynContactChain(piston.model, piston.physical, piston.limiters,
                            stiffness=soften * piston.contact_model.stiffness, rtol=1e-8, max_step_s=1e-4)
    traj = ch.simulate(piston.x0, t)
    x = point_position(piston.physical.length_m, 3, 0.0, traj.psi)[:, 0]
    turned = traj.psi[:, 0] - traj.psi[0, 0]
    idx = [i for i in side_changes(t, x, slot_clearance(piston)) if FOUR_PI <= turned[i] < 2 * FOUR_PI]
    ang = np.degrees(cycle_phase(traj.psi[idx, 0]))
    assert len(idx) == ref.side_changes == 6
    assert np.abs(ang - np.array(ref.side_change_crank_angles_deg)).max() <= bound_deg
