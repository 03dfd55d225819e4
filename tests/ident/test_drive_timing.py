"""Drive timing: eq. 4's switch instants recovered from the sampled control record."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from analytic import ChainModel, RecordedForcing, SquareWave, SwitchedForcing, integrate
from analytic.forcing import Forcing
from mbs_pendulum.config import load_config
from mbs_pendulum.data import read_experiments
from mbs_pendulum.ident.drive_timing import (
    drive_forcing,
    drive_switches,
    estimate_square_wave,
)
from mbs_pendulum.virtual_rig import RigDesign, write_virtual_rig

DT = 0.01  # 100 Hz
T_REC = np.arange(2001) * DT  # 20 s


def sampled(forcing: Forcing, t: np.ndarray) -> np.ndarray:
    """u_k = the drive's state at t_k (a switch shows at the first sample after it)."""
    return np.array([forcing.control(tk) for tk in t])


def switch_error_samples(est_s: np.ndarray, true_s: np.ndarray) -> np.ndarray:
    assert est_s.size == true_s.size
    return (est_s - true_s) / DT


def with_forcing(model: ChainModel, forcing: Forcing) -> ChainModel:
    return ChainModel(model.lumped, model.resistance, forcing, model.effects)


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def test_switched_forcing_levels_and_switches(c1: ChainModel) -> None:
    f = SwitchedForcing([0.3, 0.71, 1.2], [1, -1, 0, 1], 2.0, 0.25)
    assert [f.control(t) for t in (0.0, 0.5, 1.0, 1.5)] == [1.0, -1.0, 0.0, 1.0]
    assert [f.value(t) for t in (0.0, 0.5, 1.0)] == [2.25, -1.75, 0.0]
    assert np.array_equal(f.switch_times(0.3, 1.3), [0.71, 1.2])
    with pytest.raises(ValueError):
        SwitchedForcing([0.3, 0.2], [1, -1, 1], 1.0)
    with pytest.raises(ValueError):
        SwitchedForcing([0.3], [1, -1, 1], 1.0)
    # the integrator restarts at sub-sample instants: the same law as eq. 4 integrates the same
    sq = SquareWave(1.718, 2 * math.pi * 0.93, 1.234)
    s = sq.switch_times(-1.0, 6.0)
    levels = [sq.control(x) for x in 0.5 * (np.r_[-2.0, s] + np.r_[s, 7.0])]
    x0 = np.array([0.1, -0.2, 0.3, 0.0, 0.5, -0.4])
    a = integrate(with_forcing(c1, sq), x0, T_REC[:501]).x
    b = integrate(with_forcing(c1, SwitchedForcing(s, levels, 1.718)), x0, T_REC[:501]).x
    assert np.max(np.abs(a - b)) < 1e-10


@pytest.mark.parametrize("f_true, f_nominal, prefer_nominal, estimator", [
    (0.93, 0.93, False, "free_period"),
    (1.07, 1.07, False, "free_period"),
    (0.93, 0.93, True, "nominal_period"),
    (1.07 * 1.002, 1.07, True, "free_period"),  # the drive's clock 0.2 % off the nominal
])
def test_square_wave_estimate(f_true: float, f_nominal: float, prefer_nominal: bool, estimator: str) -> None:
    rng = np.random.default_rng(int(1000 * f_true))
    for _ in range(5):
        sq = SquareWave(1.0, 2 * math.pi * f_true, rng.uniform(0, 2 * math.pi), 0.5)
        u = sampled(sq, T_REC)
        est = estimate_square_wave(T_REC, u, f_nominal, prefer_nominal=prefer_nominal)
        err = switch_error_samples(est.edge_s, sq.switch_times(T_REC[0], T_REC[-1]))
        print(f"{f_true:.4f} Hz {est.method}: f rel {abs(est.frequency_hz / f_true - 1):.1e}, "
              f"switch RMS {rms(err):.3f} max {np.max(np.abs(err)):.3f} samples")
        assert est.consistent and est.method == estimator
        assert abs(est.frequency_hz / f_true - 1) < 1e-4
        assert rms(err) < 0.1
        assert est.duty == pytest.approx(0.5, abs=1e-3)
        assert np.array_equal(sampled(est.square_wave(), T_REC), u)  # phase in SquareWave's convention


@pytest.mark.parametrize("f_hz", [0.2, 0.5])
def test_square_wave_estimate_commensurate(f_hz: float) -> None:
    """An integer number of samples per period: all edges share one sub-sample phase, which
    the record cannot show; the estimate puts them at their interval midpoints."""
    rng = np.random.default_rng(7)
    for _ in range(5):
        sq = SquareWave(1.0, 2 * math.pi * f_hz, rng.uniform(0, 2 * math.pi), 0.5)
        u = sampled(sq, T_REC)
        est = estimate_square_wave(T_REC, u, f_hz, prefer_nominal=False)
        err = switch_error_samples(est.edge_s, sq.switch_times(T_REC[0], T_REC[-1]))
        assert est.consistent and abs(est.frequency_hz / f_hz - 1) < 1e-4
        assert np.max(np.abs(err)) <= 0.5 + 1e-6
        assert est.rms_residual_samples < 1e-3 and est.margin_samples == pytest.approx(0.5, abs=1e-3)


def test_decaying_record() -> None:
    rng = np.random.default_rng(3)
    sq = SquareWave(1.0, 2 * math.pi * 0.93, rng.uniform(0, 2 * math.pi), 0.5)
    t_off = 5.0 + rng.uniform(0, DT)
    cut = sq.switch_times(-1.0, t_off)
    levels = [sq.control(x) for x in 0.5 * (np.r_[-2.0, cut] + np.r_[cut, t_off])] + [0.0]
    truth = SwitchedForcing(np.r_[cut, t_off], levels, 1.0)
    u = sampled(truth, T_REC)
    assert u[T_REC > t_off].max() == 0 and u[T_REC < t_off].min() == -1
    est = estimate_square_wave(T_REC, u, 0.93)
    assert est.consistent and est.frequency_hz == pytest.approx(0.93, rel=1e-4)
    assert np.max(np.abs(switch_error_samples(est.edge_s, cut[cut > 0]))) < 0.5
    forcing, rep = drive_forcing(T_REC, u, 1.5, 0.1, frequency_hz=0.93)
    assert isinstance(forcing, SwitchedForcing) and rep["method"] == "square_wave"
    assert np.array_equal(sampled(forcing, T_REC), u)
    k_off = int(np.argmax(T_REC > t_off))
    assert forcing.switch_s[-1] == pytest.approx(0.5 * (T_REC[k_off - 1] + T_REC[k_off]))  # off at a midpoint
    assert forcing.levels[-1] == 0 and forcing.value(10.0) == 0.0 and forcing.value(0.0) in (1.6, -1.4)
    assert 0.5 <= rep["max_shift_samples"] < 1.0


def test_inconsistent_record_falls_back_to_midpoints() -> None:
    rng = np.random.default_rng(4)
    sq = SquareWave(1.0, 2 * math.pi * 0.93, 0.3, 0.5)
    edges = sq.switch_times(-1.0, 21.0)
    jittered = edges + rng.uniform(-0.8, 0.8, edges.size) * DT  # a drive with timing jitter
    levels = [sq.control(-1.0) * (-1) ** i for i in range(edges.size + 1)]
    u = sampled(SwitchedForcing(jittered, levels, 1.0), T_REC)
    est = estimate_square_wave(T_REC, u, 0.93)
    assert est.method == "least_squares" and not est.consistent and est.margin_samples < 0
    forcing, rep = drive_forcing(T_REC, u, 1.0, frequency_hz=0.93)
    k = np.nonzero(np.diff(u))[0] + 1
    assert rep["method"] == "midpoint" and not rep["consistent"]
    assert np.allclose(forcing.switch_s, 0.5 * (T_REC[k - 1] + T_REC[k]), rtol=0, atol=1e-12)
    assert drive_forcing(T_REC, u, 1.0)[1]["method"] == "midpoint"  # no frequency known


def test_zoh_is_recorded_forcing(c1: ChainModel) -> None:
    sq = SquareWave(1.0, 2 * math.pi * 0.93, 2.0, 0.5)
    u = sampled(sq, T_REC[:301])
    forcing, rep = drive_forcing(T_REC[:301], u, 1.718, 0.05, frequency_hz=0.93, timing="zoh")
    assert type(forcing) is RecordedForcing and rep["method"] == "zoh"
    assert np.array_equal(forcing.t_s, T_REC[:301])
    assert np.array_equal(forcing.u, u) and (forcing.amplitude_nm, forcing.asymmetry_nm) == (1.718, 0.05)
    s, lv = drive_switches(T_REC[:301], u, 0.93, "zoh")
    x0 = np.zeros(6)
    a = integrate(with_forcing(c1, forcing), x0, T_REC[:301]).x
    b = integrate(with_forcing(c1, SwitchedForcing(s, lv, 1.718, 0.05)), x0, T_REC[:301]).x
    assert np.array_equal(a, b)
    const, rep = drive_forcing(T_REC[:50], np.ones(50), 1.0, frequency_hz=0.93)
    assert type(const) is RecordedForcing and rep["n_switches"] == 0
    with pytest.raises(ValueError):
        drive_forcing(T_REC, u, 1.0, timing="late")


def test_virtual_rig_continuous_drive_end_to_end(tmp_path: Path) -> None:
    truth = load_config("c1")
    m = truth.model
    design = RigDesign(periodic_hz=(0.2, 0.93), record_s=20, transient_s=20, sample_rate_hz=100, noise_rad=0,
                       quantisation_rad=0, max_shift_hz=0, decaying_hz=0.93, decaying_record_s=10,
                       decaying_forced_s=6, drive="continuous", seed=11)
    data = read_experiments(write_virtual_rig(truth, tmp_path, design))
    for run in data.runs:
        rt = design.truth[run.name]
        true_s = rt.forcing.switch_times(run.t[0], run.t[-1] + DT)
        assert np.all(np.abs(true_s / DT - np.round(true_s / DT)) > 1e-6)  # switches between samples
        ref = integrate(with_forcing(m, rt.forcing), rt.x0, run.t).psi
        assert np.max(np.abs(ref - run.psi)) < 1e-6  # the rig's truth reproduces its record
        psi_err, sw_err = {}, {}
        for timing in ("zoh", "estimated"):
            f, rep = drive_forcing(run.t, run.u, data.amplitude_nm, 0.0, run.frequency_hz, timing)
            psi_err[timing] = rms(integrate(with_forcing(m, f), rt.x0, run.t).psi - ref)
            sw_err[timing] = switch_error_samples(f.switch_times(run.t[0], run.t[-1] + DT), true_s)
        print(f"{run.name}: {rep['method']} ({rep.get('estimator')}), switch RMS zoh {rms(sw_err['zoh']):.3f} "
              f"estimated {rms(sw_err['estimated']):.3f} samples; angle RMS zoh {psi_err['zoh']:.2e} "
              f"estimated {psi_err['estimated']:.2e} rad")
        assert rep["method"] == "square_wave"
        assert np.all((sw_err["zoh"] > 0) & (sw_err["zoh"] <= 1))  # ZOH: every switch late, within a sample
        if run.frequency_hz == 0.2:  # 500 samples per period: only the midpoint bound holds
            assert np.max(np.abs(sw_err["estimated"])) <= 0.5 + 1e-6
        elif run.kind == "periodic":
            assert rms(sw_err["estimated"]) < 0.1 and psi_err["estimated"] * 10 <= psi_err["zoh"]
        else:  # 11 transitions, and the switch-off at its interval's midpoint
            assert rms(sw_err["estimated"]) < 0.3 and psi_err["estimated"] * 2 <= psi_err["zoh"]
