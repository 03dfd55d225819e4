"""Linear damping of the links' absolute rotations (``mbs_pendulum.effects.link_damping``),
the library effect added where the real triple's residual pointed: its compiled term, its
Exudyn term, its equation-error regressor and its identification on virtual-rig data."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from analytic import ChainModel, integrate, mass_matrix, physical_from_lumped
from analytic.dynamics import Effects
from mbs_pendulum.engines.exudyn import ExudynChain
from mbs_pendulum.residuals import equation_error
from tests.effects.conftest import close_loop_on_virtual_rig
from tests.conftest import REF_TOL, c1_model

CA = [0.0, 3e-3, 1e-3]  # N m s/rad on links 2 and 3


def with_damping(ca=CA) -> ChainModel:
    base = c1_model(0.35)
    return ChainModel(base.lumped, base.resistance, base.forcing, Effects(3, link_damping_nms=ca))


def test_kernel_adds_the_torque_on_each_absolute_angle() -> None:
    """In absolute angles a torque tau_i on link i (reacting on the frame) is the generalized
    force on psi_i: psi_ddot = psi_ddot_base + M(psi)^-1 tau, tau_i = -ca_i psi_dot_i (an
    independent statement of the term; measured <= 1e-15 relative)."""
    model, base = with_damping(), c1_model(0.35)
    rng = np.random.default_rng(5)
    for _ in range(30):
        x, t = rng.uniform(-3, 3, 6), float(rng.uniform(0, 10))
        ref = base.rhs(t, x)
        ref[3:] += np.linalg.solve(mass_matrix(base.lumped.K, x[:3]), -np.array(CA) * x[3:])
        np.testing.assert_allclose(model.rhs(t, x), ref, rtol=1e-13, atol=1e-13 * np.abs(ref).max())


@pytest.mark.parametrize("symbolic", [True, False], ids=["symbolic", "python"])
def test_exudyn_term_matches_analytic(symbolic: bool) -> None:
    """Exudyn vs analytic over 5 s from rest, <= 1e-6 rad, and the term moves the chain by
    >= 1e-4 rad."""
    model, te, x0 = with_damping(), np.arange(0.0, 5.0 + 1e-9, 0.01), np.zeros(6)
    ref = integrate(model, x0, te, **REF_TOL)
    plain = integrate(c1_model(0.35), x0, te, **REF_TOL)
    ex = ExudynChain(model, physical_from_lumped(model.lumped), symbolic=symbolic)
    assert ex.symbolic is symbolic
    assert np.abs(ex.simulate(x0, te).psi - ref.psi).max() <= 1e-6
    assert np.abs(ref.psi - plain.psi).max() >= 1e-4


def test_equation_error_regressor_recovers_the_coefficient() -> None:
    """On the model's own motion (ca_2 = 3e-3 N m s/rad, 500 Hz) the projection of the base
    model's equation error onto the term's regressor gives ca_2 back within 10 % (measured
    2.77e-3: the differentiated accelerations' own error projects to -2.3e-4 on psi_dot_2, the
    bias the output-error refit removes), and the term lowers link 2's residual."""
    model = with_damping([0.0, 3e-3, 0.0])
    t = np.arange(0.0, 20.0, 0.002)
    traj = integrate(model, np.zeros(6), t, **REF_TOL)
    drive = np.array([model.forcing.value(float(s)) for s in t])
    base = equation_error(c1_model(0.35), t, traj.psi, drive)
    unit = equation_error(with_damping([0.0, 1.0, 0.0]), t, traj.psi, drive)
    g = (unit["tau_residual"] - base["tau_residual"])[~base["near_jump"]]
    r = base["tau_residual"][~base["near_jump"]]
    assert abs(-(r * g).sum() / (g * g).sum() - 3e-3) <= 3e-4
    with_term = equation_error(model, t, traj.psi, drive)["rms_nm"][1]
    assert with_term < 0.95 * base["rms_nm"][1], (with_term, base["rms_nm"][1])


@pytest.mark.slow  # ~50 s; the default run keeps asymmetric friction's close-loop test
def test_close_loop_names_it_on_virtual_rig_data(tmp_path: Path) -> None:
    """Undeclared link damping on link 3 of a virtual rig (ca_3 = 3e-3 N m s/rad; the fit
    starts several per cent off): close-loop names it, reaches the noise floor and gives ca_3
    back within 10 % (measured: base 2.30 x the floor -> 0.76 x, ca_3 = 3.06e-3, 26 s). On
    link 2 the same damping is absorbed by eq. 3's common viscous c (1e-2 N m s/rad there
    leaves the base model at 1.05 x the floor, c 0.53e-3 -> 0.92e-3): not a test of it."""
    res = close_loop_on_virtual_rig({"link_damping": {"ca_nms": [0.0, 0.0, 3e-3]}}, tmp_path)
    assert res.verdict == "effect_found", (res.verdict, [t.label() for t in res.partial])
    assert {"name": "link_damping", "link": 3} in [t.to_json() for t in res.accepted]
    assert res.final.fcr <= 1.5 * res.noise_floor
    assert res.base.fcr > 1.5 * res.noise_floor  # the base model alone did not explain the data
    assert abs(res.final.values["ca3"] - 3e-3) <= 3e-4
