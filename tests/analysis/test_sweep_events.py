"""Bifurcations located along sweeps, and shooting / Floquet multipliers through impacts."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from mbs_pendulum.analysis.bifurcation import BIFURCATIONS, sweep
from mbs_pendulum.analysis.poincare import find_periodic_orbit, off_contact_start
from mbs_pendulum.analysis.sweep_events import attractor_period, detect_along_branch
from mbs_pendulum.config import load_config, load_yaml, resolve

B, MG = 0.05, 0.5
W0 = math.sqrt(MG / B)


def _driven_pendulum() -> dict:
    """The damped driven pendulum of Taylor's Classical Mechanics ch. 12 / Baker & Gollub
    (q = 2, drive 2/3 of the natural frequency): period doublings at drive strength
    gamma = 1.0663 (1 -> 2) and 1.0793 (2 -> 4), chaos from ~1.0829."""
    return {"name": "driven pendulum", "chain": {"lumped": {"B": [B], "M": [MG]}},
            "resistance": {"convention": "per_joint", "dry_torque": [0.0], "eps_s": 1.0, "viscous": B * W0 / 2},
            "forcing": {"type": "sine", "amplitude_nm": 1.06 * MG, "frequency_hz": (2 / 3) * W0 / (2 * math.pi)},
            "initial": {"psi_rad": [0.2], "omega_rad_s": [0.0]},
            "simulation": {"t_end_s": 10.0, "sample_rate_hz": 10.0}}


def test_period_doubling_cascade_of_the_driven_pendulum(tmp_path):
    gammas = np.array([1.060, 1.065, 1.070, 1.075, 1.080, 1.085])
    res = sweep(_driven_pendulum(), "forcing.amplitude_nm", gammas[0] * MG, gammas[-1] * MG, gammas.size,
                tmp_path, both_directions=False, workers=1, transient_periods=150, samples=16, floquet=True)
    recs = res["up"]
    assert [r["period"] for r in recs[:5]] == [1, 1, 2, 2, 4]
    mu = complex(*recs[1]["multipliers"][0])  # gamma = 1.065: one multiplier close to -1
    assert mu.real < -0.9 and abs(mu.imag) < 1e-9
    found = json.loads((tmp_path / BIFURCATIONS).read_text())
    pd = [(e["between"][0] / MG, e["between"][1] / MG) for e in found if e["kind"] == "period doubling"]
    assert pd == [pytest.approx((1.065, 1.070)), pytest.approx((1.075, 1.080))]  # 1.0663, 1.0793
    assert any(e["kind"] == "loss of periodicity" for e in found)
    assert not any(e["kind"] == "fold" for e in found)  # a steep smooth drift is not a jump


def test_grazing_where_impacts_begin(tmp_path):
    doc, _, _ = load_yaml(resolve("c1"))
    doc["forcing"]["frequency_hz"] = 0.5
    doc["limiters"] = [{"type": "angle_stop", "name": "stop", "link": 1, "side": "max", "angle_rad": 0.2,
                        "restitution": 0.8}]
    res = sweep(doc, "forcing.amplitude_nm", 0.45, 0.6, 4, tmp_path, both_directions=False, workers=1,
                transient_periods=30, samples=8)
    recs = res["up"]
    first = next(i for i, r in enumerate(recs) if r["impacts_per_period"] > 0)
    assert first > 0 and recs[first - 1]["impacts_per_period"] == 0
    graze = [e for e in detect_along_branch(recs) if e["kind"] == "grazing"]
    assert graze and graze[0]["between"] == [recs[first - 1]["value"], recs[first]["value"]]


def test_fold_is_a_jump_against_smooth_neighbours():
    def rec(v, x):
        return {"value": v, "samples": [[x, 0.0]] * 4, "period": 1}

    smooth = [rec(0.1 * i, 0.05 * i) for i in range(6)]
    assert not detect_along_branch(smooth, jump_tol=0.01)
    jump = smooth[:3] + [rec(0.1 * i, 0.05 * i + 1.0) for i in range(3, 6)]
    ev = detect_along_branch(jump, jump_tol=0.01)
    assert [e["kind"] for e in ev] == ["fold"] and ev[0]["between"] == [pytest.approx(0.2), pytest.approx(0.3)]


def test_attractor_period():
    x = np.array([[0.0], [1.0], [0.0], [1.0], [0.0], [1.0]])
    assert attractor_period(x) == 2
    assert attractor_period(np.ones((4, 2))) == 1
    assert attractor_period(np.random.default_rng(0).standard_normal((8, 2))) is None


def test_shooting_through_sliding_finds_the_fig3_periodic_orbit():
    """Newton on the stroboscopic map with the monodromy through impacts and sliding: fast
    convergence from a perturbed start; two zero multipliers (the -inf pair)."""
    cfg = load_config("fig3_periodic")
    contacts = cfg.limiters
    t0, x = off_contact_start(cfg.model, contacts, cfg.x0, 20)
    orbit = find_periodic_orbit(cfg.model, x + 1e-4, 1, t0, contacts=contacts)
    assert orbit.converged and orbit.iterations <= 5 and orbit.stable
    assert np.abs(orbit.x - x).max() < 1e-6  # the attractor's point
    lam = orbit.exponents(cfg.model.forcing.period_s)
    assert np.sum(np.isneginf(lam)) == 2 and np.all(lam[np.isfinite(lam)] < 0)


def test_cli_floquet(capsys):
    from mbs_pendulum.cli import main

    assert main(["floquet", "fig3_periodic", "--transient", "40", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["period"] == 1 and out["stable"] and out["exponents"][-2:] == ["-inf", "-inf"]
    assert out["residual"] < 1e-10
    np.testing.assert_allclose(sorted(out["moduli"])[-4:], [0.29913, 0.29913, 0.49257, 0.49257], atol=1e-4)
    assert main(["floquet", "fig3_chaotic", "--transient", "5"]) == 2  # no periodic attractor: one line
    assert "no periodic attractor" in capsys.readouterr().err


def test_sweep_of_a_limiter_parameter(tmp_path):
    """Any config path is a sweep parameter, list entries included: the restitution of c1_stop."""
    res = sweep("c1_stop", "limiters[0].restitution", 0.6, 0.8, 3, tmp_path, both_directions=False, workers=1,
                transient_periods=10, samples=4)
    recs = res["up"]
    assert [r["value"] for r in recs] == pytest.approx([0.6, 0.7, 0.8])
    assert all(r["failed"] is None and r["impacts_per_period"] > 0 for r in recs)
