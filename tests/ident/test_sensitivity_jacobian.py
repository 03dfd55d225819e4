"""The identification Jacobian by sensitivities against differences of the residuals."""

from __future__ import annotations

import numpy as np
import pytest

from analytic import integrate
from mbs_pendulum.config import load_config
from mbs_pendulum.data import read_experiments
from mbs_pendulum.ident.fitting import build_structure
from mbs_pendulum.ident.ic_window import fit_initial_state
from mbs_pendulum.ident.jacobian import jacobian, jacobian_method
from mbs_pendulum.ident.parameters import EffectTerm
from mbs_pendulum.ident.problem import IdentificationProblem, prepare_runs
from mbs_pendulum.virtual_rig import RigDesign, write_virtual_rig


@pytest.fixture(scope="module")
def problem_parts(tmp_path_factory: pytest.TempPathFactory):
    """Virtual-rig data (continuous-time drive with a random phase: switch instants estimated
    from the record, so every run has drive shifts), the C1 structure 10 % off the truth."""
    d = RigDesign(periodic_hz=(0.35, 0.6), record_s=6.0, transient_s=100.0, decaying_record_s=8.0,
                  sample_rate_hz=100.0)
    folder = write_virtual_rig(load_config("c1"), tmp_path_factory.mktemp("rig"), d)
    data = read_experiments(folder)
    structure, _ = build_structure(load_config("c1"), data)
    rng = np.random.default_rng(1)
    structure = structure.with_values({p.name: p.value * (1 + rng.uniform(-0.1, 0.1)) for p in structure.parameters})
    return structure, prepare_runs(data, 100.0)


def test_sensitivity_jacobian_matches_differences(problem_parts) -> None:
    """Every column (13 parameters, per run 6 initial states and 2 drive shifts) against
    central differences of the residuals computed at 1e-13, to ~1e-6 of the Jacobian; the
    forward differences the optimiser used before are far coarser (their step meets the
    integrator's error at rtol 1e-9)."""
    structure, runs = problem_parts
    problem = IdentificationProblem(structure, runs)
    assert jacobian_method(problem) == ("sensitivity", "") and problem.n_shift == 2
    z = problem.pack()
    J = jacobian(problem, z, sparse=False)
    # the differenced residuals at 1e-13: a perturbation that moves the step sequence (a
    # rejected step more or less) jumps them by ~rtol, and at 1e-12 that jump over h put one
    # initial-state column 1.6e-4 off (at 1e-13 the worst column is 7.6e-7 off)
    tight = IdentificationProblem(structure, runs, rtol=1e-13, atol=1e-15)
    ref = np.zeros_like(J)
    shift0 = 2 * problem.n
    for i in range(z.size):
        block = (i - problem.n_model) % problem.n_ic if i >= problem.n_model else -1
        h = 1e-2 if block >= shift0 else 1e-5  # a drive shift is in ms: 10 us
        zp, zm = z.copy(), z.copy()
        zp[i] += h
        zm[i] -= h
        ref[:, i] = (tight.residuals(zp) - tight.residuals(zm)) / (2 * h)
    col_err = np.abs(J - ref).max(axis=0) / np.maximum(np.abs(ref).max(axis=0), 1e-300)
    moving = np.abs(ref).max(axis=0) > 0  # a switch group without a switch in its run moves nothing
    assert np.all(J[:, ~moving] == 0.0)
    # J is integrated at the problem's rtol 1e-9: its own error is a few 1e-6 of its norm
    assert np.linalg.norm(J - ref) / np.linalg.norm(ref) < 5e-6
    assert col_err[moving].max() < 5e-5
    fd = jacobian(problem, z, sparse=False, method="fd")
    assert np.linalg.norm(fd - ref) / np.linalg.norm(ref) > 10 * np.linalg.norm(J - ref) / np.linalg.norm(ref)
    # sparse assembly holds the same entries
    Js = jacobian(problem, z, sparse=True)
    np.testing.assert_array_equal(Js.toarray(), J)


def test_models_the_equations_do_not_cover_fall_back(problem_parts) -> None:
    structure, runs = problem_parts
    assert jacobian_method(IdentificationProblem(structure, runs, jacobian_kind="fd")) == ("fd", "asked for")
    lagged = structure.with_term(EffectTerm("motor_lag", 0))
    method, why = jacobian_method(IdentificationProblem(lagged, runs))
    assert method == "fd" and "lag" in why


def test_window_state_fit_same_with_either_jacobian(problem_parts) -> None:
    """The state-only window fit reaches the state of the forward-difference fit (within the
    latter's differencing error) at no higher a cost. The reference differences runs at rtol
    1e-11: at the fit's own 1e-9, scipy's step of 1.5e-8 meets the integrator's noise (the
    step sequence changes with the perturbation) and the difference fit stops where that noise
    leaves it, 2e-3 from the optimum for one bit of atol."""
    structure, runs = problem_parts
    run = runs[1]
    values = structure.values()
    model = structure.model_for(values, run)
    guess = run.x0[:6] + np.array([0.01, -0.01, 0.02, 0.05, -0.05, 0.1])
    xs = fit_initial_state(model, run.t, run.psi, guess, structure.sensor_offset(values), 1.0)
    xf = fit_initial_state(model, run.t, run.psi, guess, structure.sensor_offset(values), 1.0, jacobian="fd",
                           rtol=1e-11, atol=1e-13)
    assert np.abs(xs - guess).max() > 1e-3  # the fit moved
    np.testing.assert_allclose(xs, xf, atol=1e-5)
    k = int(np.searchsorted(run.t, run.t[0] + 1.0, side="right"))

    def cost(x: np.ndarray) -> float:
        sim = integrate(model, x, run.t[:k], rtol=1e-12, atol=1e-14).psi
        return float(np.sum((sim + structure.sensor_offset(values) - run.psi[:k]) ** 2))

    assert cost(xs) <= cost(xf) * (1 + 1e-9) < cost(guess)


@pytest.mark.parametrize("term", [EffectTerm("asymmetric_friction", 1), EffectTerm("stribeck", 2),
                                  EffectTerm("air_drag", 3)], ids=lambda t: t.name)
def test_a_term_at_zero_has_its_column(problem_parts, term: EffectTerm) -> None:
    """A library term just added (its coefficient 0: the kernels' switch for it is off) still
    has its column: the field is evaluated with the switch on, where the term adds exactly 0.
    (Without that the column is zero: 100 % off.) The reference differences a term with a kink
    at psi_dot = 0 (|w| in the drag and the asymmetry), which leaves ~1e-4 of noise in it."""
    structure, runs = problem_parts
    s = structure.with_term(term)
    problem = IdentificationProblem(s, runs[:1])
    z = problem.pack()
    names = problem.free_names
    cols = [i for i, name in enumerate(names) if name not in structure.names]
    assert cols and all(s.values()[names[i]] == 0.0 for i in cols if names[i][:2] != "vs")
    J = jacobian(problem, z, sparse=False)
    tight = IdentificationProblem(s, runs[:1], rtol=1e-12, atol=1e-14)
    for i in cols:
        h = 1e-4
        zp, zm = z.copy(), z.copy()
        zp[i] += h
        zm[i] -= h
        ref = (tight.residuals(zp) - tight.residuals(zm)) / (2 * h)
        if names[i][:2] == "vs":  # the Stribeck velocity does nothing while its torque is 0
            assert np.abs(ref).max() == 0.0 and np.abs(J[:, i]).max() == 0.0
            continue
        assert np.abs(ref).max() > 1e-6, names[i]  # the term moves the angles
        assert np.abs(J[:, i] - ref).max() <= 1e-3 * np.abs(ref).max(), names[i]
