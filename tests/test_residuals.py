"""Residual analysis: compare / resid statistics, noise floor, state bins, equation error."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from analytic import (
    ChainModel,
    JointResistance,
    RecordedForcing,
    chain_rhs,
    gravity_torque,
    integrate,
    mass_matrix,
    physical_from_lumped,
    resistance_torque,
    velocity_matrix,
)
from analytic.chain import reaction_forces
from analytic.dynamics import Effects
from mbs_pendulum.plotting.residuals import (
    plot_residuals,
    plot_state_bins,
    plot_whiteness,
)
from mbs_pendulum.residuals import (
    autocorrelation,
    binned,
    chain_lhs,
    cross_correlation,
    equation_error,
    fcr,
    fit_percent,
    lagged_drive,
    noise_floor,
    noise_floor_report,
    run_diagnostics,
    state_bins,
    whiteness,
)
from tests.conftest import c1_model

FS = 200.0
T_END = 10.0


def doubled_t1(model: ChainModel) -> ChainModel:
    r = model.resistance
    T = r.dry_torque_nm.copy()
    T[0] *= 2.0
    return replace(model, resistance=JointResistance(T, r.eps_s, r.viscous_nms))


@pytest.fixture(scope="module")
def c1_run():
    """C1 from rest, 10 s at 200 Hz: t, psi, omega, applied torque, u, model."""
    model = c1_model()
    t = np.arange(0.0, T_END, 1.0 / FS)  # 2000 samples; the last switch (t = 10 s) is not in the record
    tr = integrate(model, np.zeros(6), t)
    torque = np.array([model.forcing.value(x) for x in t])
    return t, tr.psi.copy(), tr.omega.copy(), torque, np.sign(torque), model


def away_from_switches(model: ChainModel, t: np.ndarray, margin_s: float) -> np.ndarray:
    keep = np.ones(t.size, dtype=bool)
    for s in model.forcing.switch_times(t[0], t[-1]):
        keep &= np.abs(t - s) > margin_s
    return keep


# ----------------------------------------------------------------------------- compare


def test_fit_percent_perfect_mean_and_scaled_error() -> None:
    rng = np.random.default_rng(0)
    y = np.cumsum(rng.standard_normal((500, 3)), axis=0)
    mean = np.broadcast_to(y.mean(axis=0), y.shape)
    np.testing.assert_allclose(fit_percent(y, y), 100.0)
    np.testing.assert_allclose(fit_percent(y, mean), 0.0, atol=1e-12)
    # error = a (y - mean): fit = 100 (1 - a), per column
    a = np.array([0.5, 0.1, 2.0])
    yhat = y - a * (y - y.mean(axis=0))
    np.testing.assert_allclose(fit_percent(y, yhat), 100 * (1 - a), rtol=1e-12)
    assert fit_percent(y[:, 0], yhat[:, 0]).shape == (1,)
    assert np.isnan(fit_percent(np.ones(10), np.zeros(10))[0])


def test_fcr_is_mean_over_samples_and_channels() -> None:
    e = np.array([[1.0, 2.0], [3.0, 4.0], [0.0, 0.0]])
    assert fcr(e) == pytest.approx(30.0 / 6.0)
    assert fcr(e[:, 0]) == pytest.approx(10.0 / 3.0)


# ----------------------------------------------------------------------------- resid


def test_autocorrelation_white_noise_within_band_sine_outside() -> None:
    rng = np.random.default_rng(1)
    n = 20_000
    e = rng.standard_normal(n)
    lags, r, band = autocorrelation(e, 50)
    assert lags[0] == 0 and lags[-1] == 50 and r[0] == pytest.approx(1.0)
    assert band == pytest.approx(2.576 / np.sqrt(n), rel=1e-3)
    assert np.mean(np.abs(r[1:]) > band) <= 0.04
    # against the direct (biased) definition
    x = e[:300] - e[:300].mean()
    direct = np.array([np.dot(x[: 300 - k], x[k:]) for k in range(11)]) / np.dot(x, x)
    np.testing.assert_allclose(autocorrelation(e[:300], 10)[1], direct, atol=1e-12)
    t = np.arange(n) / 100.0
    _, rs, _ = autocorrelation(np.sin(2 * np.pi * 0.5 * t), 50)
    assert np.mean(np.abs(rs[1:]) > band) > 0.9
    # 2-D input: one column per channel
    _, r2, _ = autocorrelation(np.column_stack([e, np.sin(t)]), 5)
    assert r2.shape == (6, 2)
    np.testing.assert_allclose(r2[:, 0], r[:6], atol=1e-12)


def test_whiteness_white_noise_vs_ar1() -> None:
    rng = np.random.default_rng(2)
    n = 5000
    w = whiteness(rng.standard_normal(n), 25)
    assert w["white"] and w["p_value"] > 0.01 and w["fraction_outside_band"] <= 0.08
    z = rng.standard_normal(n)
    ar = np.empty(n)
    ar[0] = z[0]
    for k in range(1, n):
        ar[k] = 0.9 * ar[k - 1] + z[k]
    w = whiteness(ar, 25)  # r(k) = 0.9^k: 0.07 at k = 25, band 0.036
    assert not w["white"] and w["p_value"] < 1e-10 and w["fraction_outside_band"] > 0.7


@pytest.mark.parametrize("delay", [7, -4])
def test_cross_correlation_peaks_at_delay(delay: int) -> None:
    rng = np.random.default_rng(3)
    n = 4000
    u = np.repeat(rng.choice([-1.0, 1.0], size=n // 4), 4)  # random telegraph, 4-sample hold
    e = np.roll(u, delay) + 0.3 * rng.standard_normal(n)  # e(t) = u(t - delay) + noise
    lags, r, band = cross_correlation(e, u, 30)
    assert lags[0] == -30 and lags[-1] == 30 and r.size == 61
    assert lags[np.argmax(r)] == delay
    assert r.max() > 0.9
    # against the direct definition at a few lags
    x, v = e - e.mean(), u - u.mean()
    den = np.sqrt(np.dot(x, x) * np.dot(v, v))
    for k in (-5, 0, 3):
        direct = (np.dot(x[k:], v[: n - k]) if k >= 0 else np.dot(x[: n + k], v[-k:])) / den
        assert r[lags == k][0] == pytest.approx(direct, abs=1e-12)


# ----------------------------------------------------------------------------- binning


def test_binned_recovers_sign_dependence_and_scores_noise_low() -> None:
    rng = np.random.default_rng(4)
    x = rng.uniform(-2.0, 2.0, 20_000)
    e = 0.01 * np.sign(x) + 0.001 * rng.standard_normal(x.size)
    b = binned(e, x, n_bins=20)
    assert b["count"].sum() == x.size
    np.testing.assert_allclose(b["mean"][:9], -0.01, atol=3e-4)
    np.testing.assert_allclose(b["mean"][11:], 0.01, atol=3e-4)
    np.testing.assert_allclose(b["std"][11:], 0.001, rtol=0.1)
    assert b["structure"] > 0.95
    noise = binned(rng.standard_normal(x.size), x, n_bins=20)
    assert noise["structure"] < 0.005
    assert noise["structure"] == pytest.approx(noise["structure_if_independent"], abs=0.003)
    # sparse bins are NaN, samples outside range_ are left out
    xs = np.concatenate([np.zeros(100), [0.95, 0.96]])
    s = binned(np.ones(xs.size), xs, n_bins=10, range_=(0.0, 1.0))
    assert s["count"][-1] == 2 and np.isnan(s["mean"][-1]) and s["mean"][0] == 1.0
    assert binned(e, x, 4, range_=(0.0, 1.0))["count"].sum() == np.sum((x >= 0) & (x <= 1))


def test_state_bins_points_at_the_joint_and_the_phase() -> None:
    rng = np.random.default_rng(5)
    n = 20_000
    t = np.arange(n) / 100.0
    omega = rng.standard_normal((n, 3))
    psi = 0.5 * rng.standard_normal((n, 3))
    w2 = omega[:, 1] - omega[:, 0]
    e = 1e-4 * rng.standard_normal((n, 3))
    e[:, 0] += 0.01 * np.sign(w2)  # a friction-like error of joint 2 seen by link 1
    e[:, 2] += 0.01 * (np.mod(t, 5.0) < 2.5)  # a forcing-phase error seen by link 3
    sb = state_bins(t, psi, omega, None, e, forcing_period=5.0)
    assert set(sb["bins"]["link1"]) == {"w1", "w2", "w3", "psi1", "psi2", "psi3", "phase"}
    assert sb["dominant"]["link1"]["variable"] == "w2" and sb["structure"]["link1"]["w2"] > 0.9
    assert sb["dominant"]["link3"]["variable"] == "phase" and sb["structure"]["link3"]["phase"] > 0.9
    assert max(sb["structure"]["link2"].values()) < 0.01
    assert sb["structure"]["link1"]["w1"] < 0.5  # w1 = omega1 only partly predicts sign(w2)


# ----------------------------------------------------------------------------- noise floor


def _smooth_signals(fs: float, seed: int, duration_s: float = 10.0) -> np.ndarray:
    """Three pendulum-like channels: sums of 4 sines, 0.2..3 Hz, total amplitude 0.5 rad
    (channel 0: a single 3 Hz sine of 0.5 rad, the hardest case for the differences)."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration_s, 1.0 / fs)
    f = rng.uniform(0.2, 3.0, (4, 3))
    f[:, 0] = 3.0
    a = rng.uniform(0.5, 1.0, (4, 3))
    a *= 0.5 / a.sum(axis=0)
    ph = rng.uniform(0, 2 * np.pi, (4, 3))
    return np.sum(a * np.sin(2 * np.pi * f * t[:, None, None] + ph), axis=1)


@pytest.mark.parametrize("fs", [100.0, 1000.0])
@pytest.mark.parametrize("sigma", [1e-4, 1e-3, 1e-2])
def test_noise_floor_white_noise_within_20_percent(fs: float, sigma: float) -> None:
    y = _smooth_signals(fs, seed=int(sigma * 1e6) + int(fs))
    rng = np.random.default_rng(6)
    est = noise_floor(y + sigma * rng.standard_normal(y.shape), 1.0 / fs)
    assert est == pytest.approx(sigma**2, rel=0.2)
    # and without the noise, the smooth motion alone reads far below the smallest sigma
    assert noise_floor(y, 1.0 / fs) < 0.05 * 1e-8


@pytest.mark.parametrize("fs", [100.0, 1000.0])
def test_noise_floor_pure_quantisation(fs: float) -> None:
    q = 1e-3
    y = q * np.round(_smooth_signals(fs, seed=7) / q)
    rep = noise_floor_report(y, 1.0 / fs)
    assert rep["noise_floor"] == pytest.approx(q * q / 12.0, rel=0.3)
    assert all(qq == pytest.approx(q, rel=1e-9) for qq in rep["quantum"])


def test_noise_floor_ignores_a_few_impacts() -> None:
    fs, sigma = 100.0, 1e-3
    y = _smooth_signals(fs, seed=8)
    for k in (200, 450, 700):  # velocity reversals: kinks in psi
        y[k:] = 2 * y[k] - y[k:]
    y = y + sigma * np.random.default_rng(9).standard_normal(y.shape)
    assert noise_floor(y, 1.0 / fs) == pytest.approx(sigma**2, rel=0.2)


# ----------------------------------------------------------------------------- equation error


def test_vectorised_lhs_matches_closed_form() -> None:
    model = c1_model()
    rng = np.random.default_rng(10)
    psi, v, a = rng.uniform(-3, 3, (3, 50, 3))
    ours = chain_lhs(model, psi, v, a)
    K, Mg = model.lumped.K, model.lumped.M
    ref = np.array([mass_matrix(K, p) @ aa + velocity_matrix(K, p) @ (w * w) + resistance_torque(model.resistance, w)
                    + gravity_torque(Mg, p) for p, w, aa in zip(psi, v, a)])
    np.testing.assert_allclose(ours, ref, rtol=1e-12, atol=1e-12)


def test_lhs_with_effects_balances_the_kernel() -> None:
    """With Stribeck, stiffness and air drag on, lhs(psi, psi_dot, rhs accelerations) = e_1 tau."""
    base = c1_model()
    eff = Effects(3, stribeck_torque_nm=[0.05, 0.02, 0.01], stribeck_velocity_rad_s=[0.1, 0.2, 0.3],
                  joint_stiffness_nm_per_rad=[0.0, 0.3, 0.1], joint_rest_angle_rad=[0.0, 0.1, -0.2],
                  air_drag_nms2=[1e-3, 2e-3, 5e-4])
    model = ChainModel(base.lumped, base.resistance, base.forcing, eff)
    rng = np.random.default_rng(12)
    X = rng.uniform(-2, 2, (40, 6))
    p = model.packed(1.0)
    acc = np.array([chain_rhs(0.0, x, p)[3:] for x in X])
    lhs = chain_lhs(model, X[:, :3], X[:, 3:], acc)
    lhs[:, 0] -= 1.0
    assert np.abs(lhs).max() < 1e-10
    assert np.abs(chain_lhs(base, X[:, :3], X[:, 3:], acc)[:, 0] - 1.0).max() > 1e-2  # the effects matter
    # load-dependent friction: the reaction forces, evaluated with the given accelerations
    phys = physical_from_lumped(base.lumped)
    tail = np.cumsum(phys.mass_kg[::-1])[::-1]
    mu = np.array([2e-3, 1e-3, 1e-3])
    loaded = ChainModel(base.lumped, base.resistance, base.forcing,
                        Effects(3, load_friction_m=mu, tail_mass_kg=tail, length_m=phys.length_m))
    w = np.diff(X[:, 3:], axis=1, prepend=0.0)
    F = np.array([np.linalg.norm(reaction_forces(phys, x[:3], x[3:], a), axis=1) for x, a in zip(X, acc)])
    mr = mu * F * (2 / np.pi) * np.arctan(6.77 * w)
    expect = chain_lhs(base, X[:, :3], X[:, 3:], acc) + mr - np.concatenate([mr[:, 1:], np.zeros((40, 1))], axis=1)
    np.testing.assert_allclose(chain_lhs(loaded, X[:, :3], X[:, 3:], acc), expect, rtol=1e-12, atol=1e-12)


def test_lagged_drive_matches_integrated_motor_state() -> None:
    """A recorded control (zero-order hold, as the data format has it) through a motor lag."""
    base = c1_model()
    t = np.arange(0.0, 6.0, 1.0 / FS)
    u = np.array([base.forcing.control(x) for x in t])
    rec = RecordedForcing(t, u, 1.718)
    lagged = ChainModel(base.lumped, base.resistance, rec, Effects(3, motor_lag_s=0.05))
    tr = integrate(lagged, np.zeros(6), t)
    torque = 1.718 * u
    tau_m = lagged_drive(torque, 1.0 / FS, 0.05)
    assert tau_m[0] == torque[0]
    np.testing.assert_allclose(tau_m, tr.extra[:, 0], atol=1e-8)
    # equation error: the lag-aware model balances, the lag-free one does not
    good = equation_error(lagged, t, tr.psi, torque, window_s=0.035, polyorder=5)
    plain = equation_error(ChainModel(base.lumped, base.resistance, rec), t, tr.psi, torque,
                           window_s=0.035, polyorder=5)
    assert not good["near_jump"].any() and plain["near_jump"].any()  # the lagged drive has no jumps
    k = away_from_switches(base, good["t"], 0.15)
    r_good = np.sqrt(np.mean(good["tau_residual"][k] ** 2, axis=0))
    r_plain = np.sqrt(np.mean(plain["tau_residual"][k] ** 2, axis=0))
    assert r_good[0] < 2e-3 and r_plain[0] > 5 * r_good[0], (r_good, r_plain)


def test_equation_error_exact_motion_small(c1_run) -> None:
    t, psi, omega, torque, _, model = c1_run
    ee = equation_error(model, t, psi, torque, window_s=0.035, polyorder=5)
    w = ee["window_samples"]
    assert w == 7 and ee["tau_residual"].shape == (t.size - 6, 3) and ee["noise_rms_nm"] is None
    np.testing.assert_array_equal(ee["t"], t[3:-3])
    keep = away_from_switches(model, ee["t"], w / FS)
    rms = np.sqrt(np.mean(ee["tau_residual"][keep] ** 2, axis=0))
    assert np.all(rms < 1e-3), rms
    # the automatic jump mask covers the switching instants and little else
    assert not np.any(ee["near_jump"] & keep & away_from_switches(model, ee["t"], (w + 2) / FS))
    for s in model.forcing.switch_times(t[0], t[-1]):
        assert np.all(ee["near_jump"][np.abs(ee["t"] - s) < 0.5 * w / FS])
    np.testing.assert_allclose(ee["rms_nm"], rms, rtol=0.2)
    np.testing.assert_allclose(ee["psi_dot"][keep], omega[3:-3][keep], atol=2e-3)


def test_equation_error_doubled_dry_torque(c1_run) -> None:
    t, psi, omega, torque, _, model = c1_run
    good = equation_error(model, t, psi, torque, window_s=0.035, polyorder=5)
    bad = equation_error(doubled_t1(model), t, psi, torque, window_s=0.035, polyorder=5)
    keep = away_from_switches(model, good["t"], 7 / FS)
    r_good = np.sqrt(np.mean(good["tau_residual"][keep] ** 2, axis=0))
    r_bad = np.sqrt(np.mean(bad["tau_residual"][keep] ** 2, axis=0))
    assert r_bad[0] > 20 * r_good[0] and r_bad[0] > 0.02
    # joint 1 acts on link 1 only (tau_R = D^T M_R): links 2 and 3 unchanged
    np.testing.assert_allclose(bad["tau_residual"][:, 1:], good["tau_residual"][:, 1:], atol=1e-12)
    w1 = bad["psi_dot"][keep, 0]
    c = np.corrcoef(bad["tau_residual"][keep, 0], np.sign(w1))[0, 1]
    assert c > 0.9
    sb = state_bins(bad["t"][keep], bad["psi"][keep], bad["psi_dot"][keep], None, bad["tau_residual"][keep],
                    forcing_period=5.0, e_unit="N m")
    assert sb["dominant"]["link1"]["variable"] == "w1" and sb["structure"]["link1"]["w1"] > 0.8


# ----------------------------------------------------------------------------- one run + plots


def test_run_diagnostics_and_plots(c1_run, tmp_path) -> None:
    t, psi, omega, torque, u, model = c1_run
    rng = np.random.default_rng(11)
    meas = psi + 1e-3 * rng.standard_normal(psi.shape)
    d_true = run_diagnostics(t, meas, psi, omega, u, torque, model, forcing_period=5.0)
    text = json.dumps(d_true, allow_nan=False)
    assert len(text) < 500_000
    assert d_true["n_links"] == 3 and d_true["n_samples"] == t.size and d_true["max_lag"] == 100
    assert d_true["fcr_over_noise_floor"] == pytest.approx(1.0, abs=0.2)
    assert all(lk["whiteness"]["white"] for lk in d_true["links"])
    assert all(lk["fit_percent"] > 99 for lk in d_true["links"])
    assert d_true["links"][0]["cross_correlation"]["r"][d_true["max_lag"]] == pytest.approx(0.0, abs=0.05)
    # at 1e-3 rad and 200 Hz the torque residual is the differentiated noise, as predicted
    np.testing.assert_allclose(d_true["equation_error"]["rms_over_noise"], 1.0, atol=0.2)

    wrong = doubled_t1(model)
    sim = integrate(wrong, np.zeros(6), t).psi
    d_bad = run_diagnostics(t, meas, sim, None, u, torque, wrong, forcing_period=5.0)
    json.dumps(d_bad, allow_nan=False)
    assert d_bad["fcr_over_noise_floor"] > 10
    assert not any(lk["whiteness"]["white"] for lk in d_bad["links"])

    # encoder-grade noise and a wider quintic window: the equation error sees the friction
    quiet = psi + 1e-5 * rng.standard_normal(psi.shape)
    kw = dict(forcing_period=5.0, window_s=0.15, polyorder=5)
    q_true = run_diagnostics(t, quiet, psi, omega, u, torque, model, **kw)["equation_error"]
    q_bad = run_diagnostics(t, quiet, sim, None, u, torque, wrong, **kw)["equation_error"]
    assert q_bad["rms_nm"][0] > 3 * q_true["rms_nm"][0]
    np.testing.assert_allclose(q_bad["rms_nm"][1:], q_true["rms_nm"][1:], rtol=1e-9)
    assert q_bad["state_bins"]["dominant"]["link1"]["variable"] == "w1"

    p1 = plot_residuals(t, meas - sim, tmp_path / "e.png", "C1, T1 doubled")
    p2 = plot_whiteness(d_bad, tmp_path / "white.png")
    p3 = plot_state_bins(d_bad, tmp_path / "bins.png")
    p4 = plot_state_bins(d_bad, tmp_path / "bins_eq.png", which="equation")
    for p in (p1, p2, p3, p4):
        assert p.stat().st_size > 10_000
