"""predict: --ic-window (state fitted to the first seconds, not scored), --horizon (windows
scored k seconds ahead) and a data folder's own published_model.yaml as the model."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from analytic import integrate
from mbs_pendulum.cli import main
from mbs_pendulum.config import build_config
from mbs_pendulum.data import read_experiments, write_manifest, write_run_csv
from mbs_pendulum.prediction import predict
from tests.conftest import SHARED_DATA

DOC = {"name": "double", "gravity_mps2": 9.81,
       "chain": {"links": [{"mass_kg": 0.1, "com_m": 0.1, "inertia_com_kgm2": 4.5e-4, "length_m": 0.17},
                           {"mass_kg": 0.14, "com_m": 0.115, "inertia_com_kgm2": 1.25e-3, "length_m": 0.25}]},
       "resistance": {"units": "si", "convention": "per_joint", "dry_torque": [1e-3, 5e-4],
                      "eps_s": [50.0, 50.0], "viscous": [2e-4, 2e-5]},
       "forcing": {"type": "none"}}


@pytest.fixture(scope="module")
def rig(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two runs of a moderate free swing whose omega columns are badly filtered at the start
    (as a filter's edge effect): the first-sample velocity is 0.3 rad/s off."""
    folder = tmp_path_factory.mktemp("predict")
    truth = build_config(DOC)
    entries = []
    for k, x0 in enumerate(([0.6, -0.4, 0.0, 0.0], [-0.5, 0.8, 0.2, 0.0])):
        t = np.arange(0.0, 4.0 + 1e-9, 0.005)
        x = integrate(truth.model, np.array(x0), t, rtol=1e-11, atol=1e-13).x
        psi = x[:, :2] + np.random.default_rng(k).normal(0.0, 2e-4, (t.size, 2))
        omega = x[:, 2:].copy()
        omega[:10] += 0.3 * np.linspace(1, 0, 10)[:, None]
        write_run_csv(folder / f"r{k}.csv", t, psi, omega)
        entries.append({"name": f"r{k}", "file": f"r{k}.csv", "kind": "free"})
    write_manifest(folder, 2, entries, rig="virtual double", sample_rate_hz=200.0, amplitude_nm=None)
    return folder


def test_ic_window_removes_the_initial_state_error(rig: Path) -> None:
    cfg, data = build_config(DOC), read_experiments(rig)
    plain = predict(cfg, data)
    fitted = predict(cfg, data, ic_window_s=0.05)
    assert fitted["protocol"]["ic_window_s"] == 0.05
    assert fitted["rms_rad"] < 0.2 * plain["rms_rad"]
    assert fitted["rms_rad"] < 5 * 2e-4  # the true model is then scored at its noise
    n_total = sum(r.t.size for r in data.runs)
    assert sum(r["samples"] for r in fitted["runs"]) < n_total  # the window is not scored


def test_horizon_scores_windows(rig: Path) -> None:
    cfg, data = build_config(DOC), read_experiments(rig)
    res = predict(cfg, data, ic_window_s=0.05, horizon_s=0.5)
    assert all(r["windows"] == 7 for r in res["runs"])  # 4 s / 0.55 s windows
    assert res["rms_rad"] < 5 * 2e-4
    wrong = build_config({**DOC, "gravity_mps2": 9.0})
    short = predict(wrong, data, ic_window_s=0.05, horizon_s=0.2)["rms_rad"]
    long = predict(wrong, data, ic_window_s=0.05, horizon_s=1.0)["rms_rad"]
    assert short < long  # a wrong model's error grows with the horizon


def test_cli_predict_options(rig: Path, capsys: pytest.CaptureFixture) -> None:
    model = rig / "model.yaml"
    model.write_text(yaml.safe_dump(DOC))
    assert main(["predict", str(model), str(rig), "--json", "--ic-window", "0.05", "--horizon", "1"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert {"rms_rad", "runs"} <= set(doc) and doc["protocol"]["horizon_s"] == 1.0
    assert main(["predict", str(model), str(rig), "--ic-window", "-1"]) == 2
    assert "--ic-window" in capsys.readouterr().err


def test_published_model_is_accepted() -> None:
    folder = SHARED_DATA / "multiarm" / "single"
    if not (folder / "published_model.yaml").is_file():
        pytest.skip(f"no Multi-Arm data at {folder} (set MBS_PENDULUM_DATA)")
    data = read_experiments(folder)
    from mbs_pendulum.prediction import load_model

    cfg = load_model(folder / "published_model.yaml", data.links)
    assert cfg.n_links == 1
    res = predict(cfg, data, [data.runs[0].name], ic_window_s=0.05)
    swing = float(np.sqrt(np.mean((data.runs[0].psi - data.runs[0].psi.mean()) ** 2)))
    assert np.isfinite(res["rms_rad"]) and res["rms_rad"] < 0.5 * swing  # it predicts the swing
