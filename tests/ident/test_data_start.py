"""Starting model from data alone (mbs_pendulum.ident.data_start) on virtual-rig and real data.

Every test prints what it measured (run with -s to see it): per-parameter relative errors
of the start against the true model, eps against the truth, and the runtime.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest

from analytic import check_realisable, integrate
from mbs_pendulum.config import build_config, load_config
from mbs_pendulum.data import ExperimentSet, Run, read_experiments
from mbs_pendulum.errors import MbsPendulumError
from mbs_pendulum.ident.data_start import (
    DataStartError,
    regressor,
    start_from_data,
    theta_names,
)
from mbs_pendulum.published import published_config
from mbs_pendulum.residuals import chain_lhs, equation_error
from mbs_pendulum.virtual_rig import RigDesign, write_virtual_rig
from tests.conftest import SHARED_DATA


def chain_doc(links: list[tuple[float, float, float, float]], T: list[float], eps: float, c: list[float]) -> dict:
    """A physical chain (mass, com, inertia about the COM, length) with per-joint resistance."""
    return {
        "name": f"{len(links)}-link test chain", "gravity_mps2": 9.81,
        "chain": {"links": [{"mass_kg": m, "com_m": s, "inertia_com_kgm2": J, "length_m": ell}
                            for m, s, J, ell in links]},
        "resistance": {"units": "si", "convention": "per_joint", "dry_torque": T, "eps_s": eps, "viscous": c},
        "forcing": {"type": "none"},
    }


# gravity torque scales M_i: 2.40, 0.49 N m (two); 3.34, 1.77, 0.78, 0.21 N m (four)
TWO = chain_doc([(1.0, 0.12, 0.004, 0.25), (0.5, 0.10, 0.002, 0.20)], [0.05, 0.02], 30.0, [2e-3, 1e-3])
FOUR = chain_doc([(0.8, 0.10, 0.003, 0.20), (0.6, 0.09, 0.002, 0.18), (0.4, 0.08, 0.001, 0.16),
                  (0.3, 0.07, 6e-4, 0.14)], [0.04, 0.02, 0.01, 0.005], 50.0, [2e-3, 1e-3, 1e-3, 5e-4])
CHAINS = {  # truth config, square-wave amplitude q [N m], sample rate [Hz]
    "c1": (lambda: load_config("c1"), 1.718, 100.0),
    "two": (lambda: build_config(TWO), 0.3, 100.0),
    "four": (lambda: build_config(FOUR), 0.6, 200.0),
}


def lumped_values(model) -> dict[str, float]:
    """B_i, N_ij, M_i (all n), T_j, c_j of a model, by name."""
    L, r, n = model.lumped, model.resistance, model.n_links
    v = {f"B{i + 1}": L.K[i, i] for i in range(n)}
    v.update({f"N{i + 1}{j + 1}": L.K[i, j] for i in range(n) for j in range(i + 1, n)})
    v.update({f"M{i + 1}": L.M[i] for i in range(n)})
    v.update({f"T{j + 1}": r.dry_torque_nm[j] for j in range(n)})
    v.update({f"c{j + 1}": r.viscous_nms[j] for j in range(n)})
    return {k: float(x) for k, x in v.items()}


def relative_errors(ds, truth_model) -> dict[str, float]:
    est = lumped_values(build_config(ds.document).model)
    return {k: est[k] / t - 1.0 for k, t in lumped_values(truth_model).items() if t != 0}


def report(label: str, err: dict[str, float], ds, eps_true: float, seconds: float) -> float:
    inertial = {k: e for k, e in err.items() if k[0] in "BNM"}
    worst = max(inertial, key=lambda k: abs(inertial[k]))
    print(f"\n[{label}] " + "  ".join(f"{k} {100 * e:+.2f}%" for k, e in err.items()))
    print(f"[{label}] worst inertial {worst} {100 * inertial[worst]:+.2f}%; eps {ds.eps_s[0]:.3g} s (truth "
          f"{eps_true:.3g}); relative residual {ds.relative_residual:.4f}; {seconds:.2f} s")
    return abs(inertial[worst])


def equation_error_rms(model, data: ExperimentSet, forced: bool) -> np.ndarray:
    sq, cnt = 0.0, 0
    for run in data.runs:
        drive = data.amplitude_nm * run.u if forced else None
        ee = equation_error(model, run.t, run.psi, drive)
        good = ~ee["near_jump"]
        sq, cnt = sq + np.sum(ee["tau_residual"][good] ** 2, axis=0), cnt + int(good.sum())
    return np.sqrt(sq / cnt)


@pytest.fixture(scope="module")
def rigs(tmp_path_factory) -> dict:
    """Short virtual-rig folders (3 periodic runs of 10 s and a decaying run) for every chain."""
    out = {}
    for name, (make, q, rate) in CHAINS.items():
        cfg = make()
        design = RigDesign(periodic_hz=(0.3, 0.6, 0.9), record_s=10.0, transient_s=30.0, sample_rate_hz=rate,
                           noise_rad=5e-4, max_shift_hz=0.0, decaying_hz=0.5, decaying_record_s=10.0, amplitude_nm=q)
        out[name] = (cfg, read_experiments(write_virtual_rig(cfg, tmp_path_factory.mktemp(name), design)))
    return out


@pytest.mark.parametrize("convention", ["per_joint", "paper"])
def test_regressor_is_the_left_hand_side(convention):
    cfg = load_config("c1") if convention == "paper" else build_config(FOUR)
    m, n = cfg.model, cfg.n_links
    rng = np.random.default_rng(3)
    psi, dot, ddot = rng.normal(0, 1.5, (3, 200, n))
    v = lumped_values(m)
    if convention == "paper":
        v["c"] = float(m.resistance.viscous_nms[1])
    theta = np.array([v[k] for k in theta_names(n, convention)])
    Phi = regressor(psi, dot, ddot, m.resistance.eps_s, convention)
    assert Phi.shape == (200, n, len(theta))
    np.testing.assert_allclose(Phi @ theta, chain_lhs(m, psi, dot, ddot), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("name", list(CHAINS))
def test_forced_chain_recovered(rigs, name):
    cfg, data = rigs[name]
    t0 = time.perf_counter()
    ds = start_from_data(data)
    seconds = time.perf_counter() - t0
    err = relative_errors(ds, cfg.model)
    worst = report(name, err, ds, float(cfg.model.resistance.eps_s[0]), seconds)
    assert worst <= 0.02  # measured <= 0.8 % over seeds, 100/200 Hz, 5e-4/1e-3 rad noise
    T = cfg.model.resistance.dry_torque_nm
    for j in np.nonzero(T >= 0.2 * T.max())[0]:
        assert abs(err[f"T{j + 1}"]) <= 0.25, f"T{j + 1}"
    c_max = 20 * max(cfg.model.resistance.viscous_nms)
    assert all(0.0 <= ds.values[f"c{j}"] < c_max for j in range(1, cfg.n_links + 1))
    assert 0.5 <= ds.eps_s[0] / cfg.model.resistance.eps_s[0] <= 2.0
    start = build_config(ds.document)
    check_realisable(start.model.lumped)
    assert not ds.gauge["applied"] and ds.document["forcing"] == {"type": "none"}
    assert len(ds.eps_scan) == 16 and ds.relative_residual < 0.1
    assert set(ds.values) >= {f"eps{j}" for j in range(1, cfg.n_links + 1)}
    # the start explains the data as well as the truth does (both are at the noise level)
    ee_truth = equation_error_rms(cfg.model, data, forced=True)
    print(f"[{name}] equation error RMS start {np.round(ds.equation_error_rms_nm, 4)} N m, "
          f"truth {np.round(ee_truth, 4)} N m")
    assert np.all(np.asarray(ds.equation_error_rms_nm) <= 1.05 * ee_truth)
    json.dumps(ds.to_json(), allow_nan=False)


def test_paper_convention_on_c1(rigs):
    cfg, data = rigs["c1"]
    ds = start_from_data(data, convention="paper", max_samples=1000)  # also: rows subsampled
    assert any("every 3. usable row" in s for s in ds.notes)
    r = cfg.model.resistance
    err = relative_errors(ds, cfg.model)
    report("c1 paper convention", err, ds, float(r.eps_s[0]), float("nan"))
    assert max(abs(e) for k, e in err.items() if k[0] in "BNM") <= 0.02
    assert max(abs(err[f"T{j}"]) for j in (1, 2, 3)) <= 0.15
    assert abs(ds.values["c"] / r.viscous_nms[1] - 1) <= 0.3
    assert 0.5 <= ds.values["eps"] / r.eps_s[0] <= 2.0
    assert ds.document["resistance"]["convention"] == "paper"


def free_swing(cfg, starts, rate: float = 200.0, seconds: float = 15.0, noise: float = 5e-4) -> ExperimentSet:
    """Unforced runs from large initial angles, with noise and 12-bit quantisation (in memory)."""
    rng = np.random.default_rng(7)
    t = np.arange(0.0, seconds, 1.0 / rate)
    q = 2 * np.pi / 4096
    runs = []
    for k, psi0 in enumerate(starts):
        psi = integrate(cfg.model, np.concatenate([psi0, np.zeros(cfg.n_links)]), t).psi
        runs.append(Run(f"free_{k}", t, np.round((psi + rng.normal(0, noise, psi.shape)) / q) * q))
    return ExperimentSet(Path("in-memory"), cfg.n_links, runs, rate, None)


def test_unforced_free_swing_up_to_the_gauge():
    cfg = build_config(TWO)
    data = free_swing(cfg, [np.array([1.6, -1.0]), np.array([2.2, 0.5])])
    t0 = time.perf_counter()
    ds = start_from_data(data)
    seconds = time.perf_counter() - t0
    assert ds.gauge["applied"] and ds.gauge["name"] == "M1" and ds.values["M1"] == 1.0
    assert any("M1 held at 1" in s for s in ds.notes)
    truth, est = lumped_values(cfg.model), lumped_values(build_config(ds.document).model)
    ratio_err = {k: (est[k] / est["M1"]) / (truth[k] / truth["M1"]) - 1 for k in truth if k != "M1"}
    worst = report("two, unforced, ratios to M1", ratio_err, ds, 30.0, seconds)
    assert worst <= 0.02
    assert abs(ratio_err["T1"]) <= 0.25 and abs(ratio_err["T2"]) <= 0.25
    # the gauge from a reference model, here on B1: the set comes out in absolute units
    ds2 = start_from_data(data, gauge="B1", reference=cfg.model)
    assert ds2.values["B1"] == pytest.approx(truth["B1"], rel=1e-12)
    err2 = relative_errors(ds2, cfg.model)
    report("two, unforced, gauge B1 from the truth", err2, ds2, 30.0, float("nan"))
    assert max(abs(e) for k, e in err2.items() if k[0] in "BNM") <= 0.02


def test_failures_are_one_line_errors(rigs):
    cfg, data = rigs["two"]
    with pytest.raises(DataStartError, match="no run named nope"):
        start_from_data(data, run_names=["nope"])
    with pytest.raises(DataStartError, match="convention"):
        start_from_data(data, convention="both")
    free = free_swing(cfg, [np.array([1.0, 0.5])], seconds=4.0)
    with pytest.raises(DataStartError, match="gauge 'T1'"):
        start_from_data(free, gauge="T1")
    # link 2 clamped (psi2 = 0 throughout): its gravity term is not excited, so no consistent set
    clamped = ExperimentSet(free.folder, 2, [Run("clamped", r.t, np.column_stack([r.psi[:, 0], 0 * r.t]))
                                             for r in free.runs], 200.0, None)
    with pytest.raises(MbsPendulumError) as info:
        start_from_data(clamped)
    assert "M2" in str(info.value) and "\n" not in str(info.value)
    print(f"\n[failure] {info.value}")


MULTIARM_DOUBLE = SHARED_DATA / "multiarm" / "double"


@pytest.mark.skipif(not MULTIARM_DOUBLE.is_dir(), reason=f"no Multi-Arm double data at {MULTIARM_DOUBLE}")
def test_multiarm_double_smoke():
    data = read_experiments(MULTIARM_DOUBLE)
    published = build_config(published_config(MULTIARM_DOUBLE, data.links))
    g = published.model.lumped.gravity_mps2
    t0 = time.perf_counter()
    ds = start_from_data(data, gravity_mps2=g, reference=published.model)
    seconds = time.perf_counter() - t0
    start = build_config(ds.document)
    check_realisable(start.model.lumped)
    assert all(np.isfinite(v) for v in ds.values.values()) and np.all(np.isfinite(ds.equation_error_rms_nm))
    pub, est = lumped_values(published.model), lumped_values(start.model)
    print(f"\n[multiarm double] {len(data.runs)} pieces, {seconds:.2f} s; gauge: {ds.gauge['reason']}")
    for k in pub:
        rel = f"{100 * (est[k] / pub[k] - 1):+.2f}%" if pub[k] else "(published 0)"
        print(f"[multiarm double] {k:4s} start {est[k]:.5g}  published {pub[k]:.5g}  {rel}")
    print(f"[multiarm double] eps {ds.eps_s[0]:.4g} s; relative residual {ds.relative_residual:.4f}; equation "
          f"error RMS {np.round(ds.equation_error_rms_nm, 5)} N m")
    for line in ds.notes[-4:]:
        print(f"[multiarm double] {line}")
