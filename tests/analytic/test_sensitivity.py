"""Forward sensitivities of the free chain against central differences of the integrator."""

from __future__ import annotations

import numpy as np
import pytest

from analytic import ChainModel, SquareWave, SwitchedForcing, integrate
from analytic.dynamics import Effects, base_size, kernel_work
from analytic.layout import drive_offset
from analytic.dop853 import C, state_token
from analytic.integrate import _segments
from analytic.sensitivity import integrate_sensitivity
from tests.conftest import c1_lumped, c1_model

T = np.linspace(0.0, 2.0, 201)  # longer spans grow the sensitivities (x 1e3 by 4 s) and
# with them the differencing error of the reference
X0 = np.array([0.3, -0.2, 0.5, 0.0, 1.0, -2.0])
TIGHT = {"rtol": 1e-12, "atol": 1e-14}
#: the differenced runs a decade tighter: a perturbation that moves the step sequence (one
#: rejected step more or less) jumps the state by ~rtol, and at 1e-12 that jump over h swamped
#: the small eps_3 column (2e-5 and 1.1e-4 off, base and stiffness; at 1e-13: 5e-8, 1.2e-7)
REFERENCE = {"rtol": 1e-13, "atol": 1e-15}


def _run(model: ChainModel, p: np.ndarray, x0: np.ndarray) -> np.ndarray:
    """The compiled integrator's states at T for the packed vector p (drive pieces of model),
    at the ``REFERENCE`` tolerance."""
    cuts, taus = model.forcing.segments(float(T[0]), float(T[-1]))
    out = np.full((T.size, x0.size), np.nan)
    pv = p.copy()
    inputs = model.forcing.input_pieces(cuts, model.n_links)
    _segments(cuts, taus, inputs, x0, REFERENCE["rtol"], REFERENCE["atol"], T, out, 10**7, C, pv, kernel_work(pv),
              drive_offset(model.n_links), state_token(x0.size))
    return out


def _directions(model: ChainModel) -> np.ndarray:
    """d p / d z for a few base entries (K upper and diagonal, M_g, T, eps, c), each scaled
    by its value: columns of d p / d log(p_e)."""
    p = model.packed(0.0)
    n = model.n_links
    oK, oMg = 1, 1 + n * n
    oT, oE, oC = oMg + n, oMg + 2 * n, oMg + 3 * n
    cols = []
    from analytic._effect_terms import FLAG_EFFECTS, INDEX_FIELDS

    o = base_size(n) + 1 + len(FLAG_EFFECTS)  # the nonzero per-index fields of the effects that are on
    on = {name for k, name in enumerate(FLAG_EFFECTS) if p[base_size(n) + 1 + k] != 0.0}
    effect_entries = [o + k * n + j for k, f in enumerate(INDEX_FIELDS) if f[3] in on for j in range(n)
                      if p[o + k * n + j] != 0.0]
    for e in (oK, oK + 1, oK + 2, oK + n + 2, oMg + 1, oT, oE + 2, oC + 1, *effect_entries):
        v = np.zeros(p.size)
        v[e] = p[e]
        cols.append(v)
    return np.array(cols).T


def _max_rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a - b).max() / np.abs(b).max())


def _richardson(run, h: float = 1e-3) -> np.ndarray:
    """d run(s) / d s at 0 by central differences at h and h/2, Richardson-extrapolated
    (error O(h^4)). Smaller single steps are not a sharper reference: the adaptive
    integrator's step sequence moves with the perturbation, and its round-off divided by h
    (~1e-12 / h) swamps the small columns (eps, c) below h ~ 1e-4."""
    d = [(run(k) - run(-k)) / (2 * k) for k in (h, h / 2)]
    return (4 * d[1] - d[0]) / 3


@pytest.mark.parametrize("effects", [None, {"stribeck_torque_nm": [0.02, 0.005, 0.001],
                                            "stribeck_velocity_rad_s": [0.5, 0.5, 0.5]},
                                     {"joint_stiffness_nm_per_rad": [0.0, 0.05, 0.01]}],
                         ids=["base", "stribeck", "stiffness"])
def test_sensitivities_match_central_differences(effects: dict | None) -> None:
    """Parameter and initial-state columns against extrapolated central differences of the
    integrator at 1e-13 (``_richardson``), for the base model and with effects on (their own
    coefficients' columns too: d f / d p of an effect is generated from its ``torque``)."""
    base = c1_model(0.6)
    model = ChainModel(base.lumped, base.resistance, base.forcing, Effects(3, **effects) if effects else None)
    V = _directions(model)
    m_p = V.shape[1]
    S0 = np.zeros((6, m_p + 6))
    S0[:, m_p:] = np.eye(6)
    x, S = integrate_sensitivity(model, X0, S0, T, V, **TIGHT)
    # the state is the plain integrator's within its tolerance (the steps also watch S)
    np.testing.assert_allclose(x, integrate(model, X0, T, **TIGHT).x, rtol=0, atol=1e-9)
    p = model.packed(0.0)
    for c in range(m_p):
        fd = _richardson(lambda s: _run(model, p + s * V[:, c], X0))
        assert _max_rel(S[:, :, c], fd) < 1e-5, c
    for j in range(6):
        fd = _richardson(lambda s: _run(model, p, X0 + s * np.eye(6)[j]))
        assert _max_rel(S[:, :, m_p + j], fd) < 1e-5, j


def test_switch_instant_column_is_the_jump() -> None:
    """A column whose unknown moves the drive's switch instants (d t_s / d z = 1 s): the jump
    (f- - f+) at each switch, against central differences of the switch instants."""
    base = c1_model()
    switch = np.array([0.705, 1.305, 1.905])  # off the sample grid: at a sample the derivative is one-sided
    levels = np.array([1.0, -1.0, 1.0, -1.0])

    def model_at(shift: float) -> ChainModel:
        return ChainModel(base.lumped, base.resistance, SwitchedForcing(switch + shift, levels, 1.718))

    model = model_at(0.0)
    S0 = np.zeros((6, 1))
    cuts, _ = model.forcing.segments(float(T[0]), float(T[-1]))
    cut_col = np.where(np.arange(cuts.size) > 0, 0, -1)
    cut_col[-1] = -1
    x, S = integrate_sensitivity(model, X0, S0, T, None, None, cut_col, np.ones(cuts.size), **TIGHT)
    h = 1e-6
    fd = (integrate(model_at(h), X0, T, **TIGHT).x - integrate(model_at(-h), X0, T, **TIGHT).x) / (2 * h)
    assert np.abs(fd).max() > 0.1  # the switch instants matter
    assert _max_rel(S[:, :, 0], fd) < 1e-5


def test_the_drive_pieces_column() -> None:
    """d tau_k / d z per drive piece (the amplitude of a square wave): the column of q."""
    base = c1_model(0.6)
    model = base
    cuts, taus = model.forcing.segments(float(T[0]), float(T[-1]))
    q = 1.718
    dtau = (taus / q)[:, None]  # tau_k = q u_k
    x, S = integrate_sensitivity(model, X0, np.zeros((6, 1)), T, np.zeros((model.packed().size, 1)), dtau, **TIGHT)

    def at(a: float) -> np.ndarray:
        return integrate(ChainModel(base.lumped, base.resistance, SquareWave(a, base.forcing.omega_rad_s)), X0, T,
                         **TIGHT).x

    h = 1e-6
    fd = (at(q + h) - at(q - h)) / (2 * h)
    assert _max_rel(S[:, :, 0], fd) < 1e-5


def test_not_covered_models_are_refused() -> None:
    lumped = c1_lumped()
    base = c1_model()
    lag = ChainModel(lumped, base.resistance, base.forcing, Effects(3, motor_lag_s=0.05))
    with pytest.raises(ValueError, match="2n"):
        integrate_sensitivity(lag, X0, np.zeros((6, 1)), T)
    bearing = ChainModel(lumped, base.resistance, base.forcing,
                         Effects(3, load_friction_m=[1e-3, 0, 0], tail_mass_kg=[3.0, 2.0, 1.0],
                                 length_m=[0.2, 0.2, 0.0]))
    with pytest.raises(ValueError, match="bearing"):
        integrate_sensitivity(bearing, X0, np.zeros((6, 1)), T)
