"""Reference integrator: accuracy against scipy, restarts at switches, energy."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from analytic import (
    ChainModel,
    IntegrationError,
    JointResistance,
    NoForcing,
    RecordedForcing,
    SquareWave,
    chain_rhs,
    dissipated_power,
    energy,
    integrate,
)
from tests.conftest import c1_lumped, c1_model


def scipy_reference(model: ChainModel, x0: np.ndarray, t_eval: np.ndarray) -> np.ndarray:
    """solve_ivp DOP853 at rtol 1e-13, restarted at each switching instant."""
    t0, t1 = t_eval[0], t_eval[-1]
    cuts = np.concatenate([[t0], model.forcing.switch_times(t0, t1), [t1]])
    out = np.empty((t_eval.size, x0.size))
    y = x0
    for a, b in zip(cuts[:-1], cuts[1:]):
        args = model.packed(model.forcing.segment_value(a, b))
        sol = solve_ivp(lambda t, x: chain_rhs(t, x, args), (a, b), y, method="DOP853",
                        rtol=1e-13, atol=1e-15, dense_output=True)
        sel = (t_eval >= a) & (t_eval <= b)
        out[sel] = sol.sol(t_eval[sel]).T
        y = sol.y[:, -1]
    return out


def test_matches_scipy_dop853_through_square_wave_jumps() -> None:
    model = c1_model(0.6)
    t = np.linspace(0, 10, 1001)
    ours = integrate(model, np.zeros(6), t, rtol=1e-12, atol=1e-14)
    ref = scipy_reference(model, np.zeros(6), t)
    assert np.abs(ours.x[:, :3] - ref[:, :3]).max() < 1e-9


@pytest.mark.parametrize("rtol", [1e-5, 1e-7])
def test_takes_scipy_dop853_steps_on_a_smooth_segment(rtol: float) -> None:
    """Same tableau, starting step, error measure and step control as scipy's DOP853 (no
    growth on the step after a rejection included): on one smooth segment (a free swing of
    C1 from large angles, with rejected steps) both make the same evaluations, ours plus the
    3 of the dense output that serves the last sample. (Over longer spans of this chaotic
    swing, round-off in the sums flips a borderline acceptance sooner or later: 0.5 s, 8 and
    10 rejected steps, are within the common stretch.)"""
    model = ChainModel(c1_lumped(), JointResistance.paper([97.53e-3, 13.77e-3, 6.61e-3], 6.77, 0.532e-3),
                       NoForcing())
    x0 = np.array([2.0, -1.5, 1.0, 0.0, 0.0, 0.0])
    p = model.packed(0.0)
    sol = solve_ivp(lambda t, x: chain_rhs(t, x, p), (0.0, 0.5), x0, method="DOP853", rtol=rtol, atol=1e-2 * rtol)
    ours = integrate(model, x0, np.array([0.0, 0.5]), rtol=rtol, atol=1e-2 * rtol)
    assert sol.nfev > 12 * (sol.t.size - 1) + 2 + 12 * 5  # more than 5 rejected steps
    assert ours.n_fev - 3 == sol.nfev
    assert np.abs(ours.x[-1] - sol.y[:, -1]).max() < 1e-9


def test_tolerance_controls_error() -> None:
    model = c1_model(0.2)
    t = np.linspace(0, 20, 2001)
    ref = integrate(model, np.zeros(6), t, rtol=1e-13, atol=1e-15)
    errs = [np.abs(integrate(model, np.zeros(6), t, rtol=tol, atol=tol * 1e-2).psi - ref.psi).max()
            for tol in (1e-6, 1e-8, 1e-10)]
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 1e-8


def test_dense_output_agrees_with_landing_on_samples() -> None:
    """Sampling by dense output gives the same states as integrating to each sample."""
    model = c1_model(0.35)
    t = np.linspace(0, 3, 31)
    dense = integrate(model, np.zeros(6), t, rtol=1e-12, atol=1e-14)
    for k in (7, 19, 30):
        direct = integrate(model, np.zeros(6), np.array([0.0, t[k]]), rtol=1e-12, atol=1e-14)
        assert np.abs(direct.x[-1] - dense.x[k]).max() < 1e-10


def test_recorded_forcing_equals_square_wave() -> None:
    sq = SquareWave(1.718, 2 * np.pi * 0.5)
    ts = np.arange(0, 6.0, 0.01)
    u = np.array([sq.control(t + 1e-9) for t in ts])  # value held on [t_k, t_k+1)
    rec = RecordedForcing(ts, u, 1.718)
    base = c1_model()
    t = np.linspace(0, 5.99, 600)
    a = integrate(ChainModel(base.lumped, base.resistance, sq), np.zeros(6), t)
    b = integrate(ChainModel(base.lumped, base.resistance, rec), np.zeros(6), t)
    # both switch at the same instants (k seconds, on the 10 ms sample grid)
    assert np.abs(a.psi - b.psi).max() < 1e-8


def test_unforced_frictionless_chain_conserves_energy() -> None:
    L = c1_lumped()
    model = ChainModel(L, JointResistance.none(3), NoForcing())
    x0 = np.array([1.2, -0.7, 2.5, 0.5, 0.0, -1.0])
    tr = integrate(model, x0, np.linspace(0, 10, 2001), rtol=1e-12, atol=1e-14)
    E = np.array([energy(L.K, L.M, x[:3], x[3:]) for x in tr.x])
    assert np.abs(E - E[0]).max() / abs(E[0]) < 1e-9


def _simpson(y: np.ndarray, t: np.ndarray) -> float:
    from scipy.integrate import simpson

    return float(simpson(y, x=t))


def test_energy_balance_with_friction_and_forcing() -> None:
    """E(T) - E(0) = work of the forcing - energy dissipated in the joints."""
    model = c1_model(0.6)
    L, res, f = model.lumped, model.resistance, model.forcing
    T_end = 10.0
    cuts = np.concatenate([[0.0], f.switch_times(0, T_end), [T_end]])
    x = np.zeros(6)
    work = dissipated = 0.0
    for a, b in zip(cuts[:-1], cuts[1:]):
        t = np.linspace(a, b, 801)
        seg = integrate(ChainModel(L, res, f), x, t, rtol=1e-12, atol=1e-14)
        q = f.segment_value(a, b)
        work += q * (seg.psi[-1, 0] - seg.psi[0, 0])  # constant torque: exact
        dissipated += _simpson(np.array([dissipated_power(res, w) for w in seg.omega]), t)
        x = seg.x[-1]
    dE = energy(L.K, L.M, x[:3], x[3:]) - 0.0
    assert dissipated > 0 and work > 0
    assert abs(dE - (work - dissipated)) / max(abs(work), dissipated) < 1e-6


def test_divergence_reports_partial_result() -> None:
    model = ChainModel(c1_lumped(), JointResistance.paper([0.1, 0.01, 0.01], 6.77, -5.0), NoForcing())  # negative damping
    with pytest.raises(IntegrationError) as info:
        integrate(model, np.array([0.1, 0, 0, 0, 0, 0]), np.linspace(0, 50, 501), max_steps=20000)
    partial = info.value.partial
    assert partial.t.size > 0 and np.all(np.isfinite(partial.x))


def test_square_wave_segments_are_the_jump_formula_for_each_k() -> None:
    """The square wave's cuts and piece values (the values for all pieces at once) are those of
    the jump formula t_k = (2 pi (k + alpha) - phi0) / omega taken k by k, to the bit, over
    random laws and spans (negative times, phases beyond 2 pi, spans shorter than a period)."""
    import math

    rng = np.random.default_rng(1)
    for _ in range(500):
        f = SquareWave(float(rng.uniform(0.5, 3)), float(rng.uniform(0.1, 30)), float(rng.uniform(-7, 7)),
                       float(rng.uniform(0.05, 0.95)), float(rng.uniform(-0.2, 0.2)))
        t0 = float(rng.uniform(-5, 50))
        t1 = t0 + float(rng.choice([rng.uniform(0, 0.05), rng.uniform(0, 40)]))
        jumps = []
        for offset in (f.duty, 0.0):
            k = math.floor((f.omega_rad_s * t0 + f.phase_rad) / (2 * math.pi) - offset)
            while (ts := (2 * math.pi * (k + offset) - f.phase_rad) / f.omega_rad_s) < t1:
                if ts > t0:
                    jumps.append(ts)
                k += 1
        cuts = np.concatenate([[t0], sorted(jumps), [t1]])
        values = np.array([f.value(0.5 * (a + b)) for a, b in zip(cuts[:-1], cuts[1:])])
        got_cuts, got_values = f.segments(t0, t1)
        assert got_cuts.tobytes() == cuts.tobytes() and got_values.tobytes() == values.tobytes()
