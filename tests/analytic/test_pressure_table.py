"""A recorded cylinder pressure (``analytic.pressure_table``) in the gas load: the kernels'
periodic interpolation, the generalised forces and the indicated work of a table."""

from __future__ import annotations

import math

import numpy as np
import pytest

from analytic.gas_load import FOUR_PI, GasLoad, cycle_phase, generalised_forces
from analytic.pressure_table import PressureTable, table_pressure

R, L = 0.0225, 0.085


def law(**kw) -> GasLoad:
    base = dict(bore_m=0.068, compression_ratio=8.5, crank_m=R, rod_m=L, heat_release_j=350.0)
    base.update(kw)
    return GasLoad(**base)


def sampled(step_deg: float, g: GasLoad | None = None, start_deg: float = 0.0) -> PressureTable:
    g = law() if g is None else g
    th = np.radians(np.arange(start_deg, 720.0 - 1e-9, step_deg))
    return PressureTable(th, g.pressure(th))


def test_kernel_interpolates_periodically_as_numpy() -> None:
    """table_pressure (the kernels') equals numpy's linear interpolation of the nodes closed
    over the cycle, across its end too (nodes from 30 to 700 deg, unevenly spaced), at the
    nodes it is the node's value, and it is 4 pi periodic."""
    rng = np.random.default_rng(3)
    th = np.sort(rng.uniform(math.radians(30.0), math.radians(700.0), 40))
    pr = rng.uniform(0.5e5, 40e5, 40)
    tab = PressureTable(th, pr)
    blk = np.concatenate([[7.0], tab.packed()])
    x = np.concatenate([rng.uniform(-FOUR_PI, 3 * FOUR_PI, 400), th, [0.0, math.radians(15.0), FOUR_PI - 1e-12]])
    k = tab.size
    got = np.array([table_pressure(v, blk, 1, k) for v in x])
    nodes = np.concatenate([th - FOUR_PI, th, th + FOUR_PI])
    expect = np.interp(np.mod(x, FOUR_PI), nodes, np.tile(pr, 3))
    assert np.abs(got - expect).max() <= 1e-9 * pr.max()
    assert np.abs(tab(x) - expect).max() <= 1e-9 * pr.max()
    assert np.array_equal(np.array([table_pressure(v, blk, 1, k) for v in th]), pr)
    # the wrap segment: halfway between the last node and the first one a cycle later
    mid = 0.5 * (th[-1] + th[0] + FOUR_PI)
    assert table_pressure(mid, blk, 1, k) == pytest.approx(0.5 * (pr[-1] + pr[0]), rel=1e-12)


def test_bad_tables_are_refused() -> None:
    with pytest.raises(ValueError, match="increase"):
        PressureTable([0.0, 1.0, 1.0], [1e5, 1e5, 1e5])
    with pytest.raises(ValueError, match="increase"):
        PressureTable([0.0, 1.0, FOUR_PI], [1e5, 1e5, 1e5])
    with pytest.raises(ValueError, match="positive"):
        PressureTable([0.0, 1.0, 2.0], [1e5, 0.0, 1e5])
    with pytest.raises(ValueError, match="at least 3"):
        PressureTable([0.0, 1.0], [1e5, 1e5])
    with pytest.raises(ValueError, match="compression_ratio"):
        law(compression_ratio=None)
    with pytest.raises(ValueError, match="no imep"):
        law(table=sampled(1.0)).for_imep(5e5)


def test_generalised_forces_of_a_table_are_its_pressure_times_dV_dpsi() -> None:
    """With a table (no compression ratio: no volume needed) the kernels' Q equal
    (p_table(theta) - p_cc) dV/dpsi, dV/dpsi by central differences of A (s_TDC - s) with the
    pin offset's psi_3 term; the firing offset shifts the table's phase (measured 1e-9)."""
    g0 = law(pin_offset_m=1e-3)
    tab = sampled(2.0, g0)
    g = GasLoad(bore_m=0.068, compression_ratio=None, crank_m=R, rod_m=L, heat_release_j=0.0,
                pin_offset_m=1e-3, firing_offset_rad=0.4, load_torque_nm=2.0, table=tab)
    blk = g.packed(3)
    assert blk.size == 1 + 3 + 20 + 2 * tab.size
    rng = np.random.default_rng(8)
    q = np.empty(3)

    def s(psi):
        return R * math.cos(psi[0]) + L * math.cos(psi[1]) + 1e-3 * math.sin(psi[2])

    for _ in range(20):
        psi = np.array([rng.uniform(0, FOUR_PI), rng.uniform(-0.3, 0.3), rng.uniform(-0.01, 0.01)])
        generalised_forces(np.concatenate([psi, np.zeros(3)]), blk, 0, 3, q, 0)
        dp = tab(cycle_phase(psi[0], 0.4))[0] - g.crankcase_pa
        h = 1e-6
        dV = np.array([-g.area_m2 * (s(psi + h * e) - s(psi - h * e)) / (2 * h) for e in np.eye(3)])
        expect = dp * dV - np.array([2.0, 0.0, 0.0])
        assert np.abs(q - expect).max() <= 1e-7 * np.abs(expect).max()
    with pytest.raises(ValueError, match="no volume"):
        g.volume(0.0)


def test_indicated_work_of_a_sampled_table_converges_to_the_law_s() -> None:
    """The table sampled from the law every 1, 0.5, 0.25 deg: its indicated work (Gauss on each
    node interval) tends to the law's as h^2 of the linear interpolation (errors 3.3e-5,
    8.2e-6, 2.0e-6 relative at the piston preset's imep; ratio 4 per halving), and the balanced
    load torque is the table's W_i / (4 pi)."""
    g = law().for_imep(9.4e5)
    w = g.indicated_work()
    err = []
    for step in (1.0, 0.5, 0.25):
        t = GasLoad(bore_m=0.068, compression_ratio=None, crank_m=R, rod_m=L, heat_release_j=0.0,
                    table=sampled(step, g))
        err.append(abs(t.indicated_work() - w) / w)
    assert err[2] < 3e-6
    assert 3.5 < err[0] / err[1] < 4.5 and 3.5 < err[1] / err[2] < 4.5
    assert t.balanced().load_torque_nm == pytest.approx(t.indicated_work() / FOUR_PI, rel=1e-14)
    p_max, th = t.peak_pressure()
    assert p_max == pytest.approx(g.peak_pressure()[0], rel=1e-3)
