"""identify: recovers parameters from virtual-rig data, handles the unforced gauge, resumes."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from analytic import ChainModel, NoForcing, integrate
from mbs_pendulum.cli import main
from mbs_pendulum.config import load_config
from mbs_pendulum.data import read_experiments, write_manifest, write_run_csv
from mbs_pendulum.errors import ConfigError
from mbs_pendulum.ident.fitting import build_structure, fit_structure
from mbs_pendulum.ident.identify import identify
from mbs_pendulum.ident.parameters import values_from_lumped
from mbs_pendulum.ident.problem import prepare_runs
from mbs_pendulum.virtual_rig import RigDesign, write_virtual_rig

PERTURBED = {"resistance.dry_torque": [80.0, 18.0, 5.0], "resistance.viscous": 0.8,
             "chain.lumped.B": [1600.0, 1420.0, 170.0], "identification.sample_rate_hz": 40.0}


@pytest.fixture(scope="module")
def rig_data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A clocked drive (u held on the sample clock), identified with the zero-order hold: these
    tests are about the fit itself; the drive timing of real rigs is tested below and in
    test_drive_timing / test_closeloop."""
    d = RigDesign(periodic_hz=(0.2, 0.35), record_s=6.0, transient_s=100.0, decaying_record_s=8.0,
                  sample_rate_hz=40.0, max_shift_hz=0.0, drive="clocked")
    return write_virtual_rig(load_config("c1"), tmp_path_factory.mktemp("rig"), d)


def test_identify_recovers_c1(rig_data: Path, tmp_path: Path) -> None:
    cfg = load_config("c1", PERTURBED)
    res = identify(cfg, read_experiments(rig_data), tmp_path, quiet=True, drive_timing="zoh")
    truth = values_from_lumped(load_config("c1").model.lumped)
    for k, v in truth.items():
        assert res.values[k] == pytest.approx(v, rel=0.01), k
    assert res.values["T1"] == pytest.approx(0.09753, rel=0.05)
    assert res.values["eps"] == pytest.approx(6.77, rel=0.1)
    doc = json.loads((tmp_path / "report.json").read_text())
    assert doc["fcr"] == pytest.approx(res.fcr) and doc["optimizer"]["method"] == "least_squares"
    se = {p["name"]: p["standard_error"] for p in doc["parameters"] if p["free"]}
    assert all(s is not None and s > 0 for s in se.values())
    # the identified model is a config `simulate` accepts
    assert main(["simulate", str(tmp_path / "identified_model.yaml"), "--out", str(tmp_path / "sim"),
                 "--no-plots", "--set", "simulation.t_end_s=1"]) == 0


def test_paper_simplex_improves(rig_data: Path) -> None:
    cfg = load_config("c1", PERTURBED)
    data = read_experiments(rig_data)
    s, _ = build_structure(cfg, data)
    runs = prepare_runs(data, 40.0, drive_timing="zoh")
    res = fit_structure(s, runs, "paper_simplex", max_evaluations=60, uncertainty=False)
    from mbs_pendulum.ident.fitting import initial_fcr

    assert res.fcr < 0.5 * initial_fcr(s, runs)
    assert res.fit.evaluations >= 60


def test_interrupted_identify_resumes(rig_data: Path, tmp_path: Path) -> None:
    cfg = load_config("c1", PERTURBED)
    data = read_experiments(rig_data)
    s, _ = build_structure(cfg, data)
    runs = prepare_runs(data, 40.0, drive_timing="zoh")
    ckpt = tmp_path / "checkpoint.json"

    def interrupt(rec: dict) -> None:
        if rec["iteration"] == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        fit_structure(s, runs, checkpoint=ckpt, progress=interrupt)
    saved = json.loads(ckpt.read_text())
    assert saved["iterations"] == 3 and not saved["finished"]
    seen = []
    res = fit_structure(s, runs, checkpoint=ckpt, resume=True, progress=lambda r: seen.append(r["iteration"]),
                        uncertainty=False)
    assert seen and seen[0] == 4  # continued, not restarted
    assert res.fcr < saved["fcr"]
    assert res.fit.evaluations > saved["evaluations"]


def test_unforced_data_fix_the_gauge(tmp_path: Path) -> None:
    """Free decays determine the model only up to a common torque scale: M1 is held."""
    base = load_config("c1", {"forcing": {"type": "none"}})
    m = base.model
    rng = np.random.default_rng(0)
    entries = []
    for k in range(2):
        x0 = np.concatenate([rng.uniform(-0.6, 0.6, 3), rng.uniform(-1, 1, 3)])
        t = np.arange(0, 6.0, 0.025)
        tr = integrate(ChainModel(m.lumped, m.resistance, NoForcing()), x0, t)
        psi = tr.psi + rng.normal(0, 5e-4, tr.psi.shape)
        write_run_csv(tmp_path / f"free{k}.csv", t, psi)
        entries.append({"name": f"free{k}", "file": f"free{k}.csv", "kind": "free"})
    write_manifest(tmp_path, 3, entries, rig="test", sample_rate_hz=40.0, amplitude_nm=None)
    data = read_experiments(tmp_path)
    cfg = load_config("c1", {**PERTURBED, "forcing": {"type": "none"}})
    s, notes = build_structure(cfg, data)
    assert s.gauge == "M1" and not s.parameter("M1").free
    assert any("gauge M1" in n for n in notes)
    res = fit_structure(s, prepare_runs(data, 40.0), uncertainty=False)
    assert res.values["M1"] == 8.75  # held at the starting value (= truth here)
    assert res.fcr <= 1.5 * (5e-4) ** 2  # down to the noise
    assert res.values["B1"] == pytest.approx(0.16413, rel=0.1)


def test_identification_block_errors_name_the_field(rig_data: Path) -> None:
    data = read_experiments(rig_data)
    with pytest.raises(ConfigError) as info:
        build_structure(load_config("c1", {"identification.fixed": ["T1", "Q7"]}), data)
    assert info.value.field == "identification.fixed[1]"
    with pytest.raises(ConfigError) as info:
        build_structure(load_config("c1", {"identification.bounds": {"T2": [1.0, 0.5]}}), data)
    assert info.value.field == "identification.bounds.T2"
    s, _ = build_structure(load_config("c1", {"identification.fixed": ["eps"],
                                             "identification.bounds": {"T1": [0.0, 0.05]}}), data)
    assert not s.parameter("eps").free and s.parameter("T1").upper == 0.05 and s.parameter("T1").value <= 0.05


def test_predict_command(rig_data: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["predict", "c1", str(rig_data), "--json", "--drive-timing", "zoh"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc) >= {"rms_rad", "runs"} and len(doc["runs"]) == 3
    # the true model predicts to about the noise (states estimated from 20 noisy samples)
    assert doc["rms_rad"] < 0.05


def test_multistart_identification_resumes(rig_data: Path, tmp_path: Path) -> None:
    """Three starts (the configured one + two log-normal scatters), streamed to
    multistart.jsonl; a rerun with more starts and resume fits only the new ones; the
    reported fit is at least as good as the best start."""
    from mbs_pendulum.ident.multistart import read_log

    cfg = load_config("c1", {**PERTURBED, "identification.max_iterations": 6})
    data = read_experiments(rig_data)
    identify(cfg, data, tmp_path, quiet=True, starts=2, workers=1, drive_timing="zoh")
    first = read_log(tmp_path / "multistart.jsonl")
    assert [r["start"] for r in first] == [0, 1]
    res = identify(cfg, data, tmp_path, quiet=True, starts=3, workers=1, resume=True, drive_timing="zoh")
    log = read_log(tmp_path / "multistart.jsonl")
    assert [r["start"] for r in log] == [0, 1, 2] and log[:2] == first  # only start 2 was fitted
    assert len({json.dumps(r["values"]) for r in log}) == 3  # different starting points
    doc = json.loads((tmp_path / "report.json").read_text())
    assert doc["multistart"]["starts"] == 3
    assert res.fcr <= min(r["fcr"] for r in log) * (1 + 1e-9)
    assert doc["multistart"]["best_fcr"] == pytest.approx(min(r["fcr"] for r in log))


def test_identify_replays_its_fits_on_resume_only(rig_data: Path, tmp_path: Path, monkeypatch) -> None:
    """identify stores its fits in OUT/fits: with resume they are replayed (no fitting, the
    same point bit for bit), without it the store is emptied and everything fitted again."""
    from mbs_pendulum.ident import optimizers

    cfg = load_config("c1", {**PERTURBED, "identification.max_iterations": 4})
    data = read_experiments(rig_data)
    calls = []
    fit = optimizers.OPTIMIZERS["least_squares"]
    monkeypatch.setitem(optimizers.OPTIMIZERS, "least_squares", lambda *a, **k: calls.append(1) or fit(*a, **k))
    opts = dict(quiet=True, drive_timing="zoh", horizon_s=1.0)
    first = identify(cfg, data, tmp_path, **opts)
    fitted = len(calls)
    assert fitted >= 1 and len(list((tmp_path / "fits").glob("*.json"))) == fitted
    again = identify(cfg, data, tmp_path, resume=True, **opts)
    assert len(calls) == fitted  # replayed
    np.testing.assert_array_equal(again.fit.z, first.fit.z)
    assert again.fcr == first.fcr
    identify(cfg, data, tmp_path, **opts)
    assert len(calls) == 2 * fitted  # not resumed: fitted afresh


def test_continuous_drive_from_the_data_alone(tmp_path: Path) -> None:
    """A drive whose switches fall between samples (random phase per run), no starting model:
    the equation-error start, the estimated switch instants (with their fitted shifts) and the
    horizon chosen from the data reach the noise floor and the true lumped set."""
    from mbs_pendulum.ident.closeloop import estimate_noise_floor
    from mbs_pendulum.ident.start_model import start_config

    d = RigDesign(periodic_hz=(0.35, 0.6), record_s=6.0, transient_s=100.0, decaying_record_s=8.0,
                  sample_rate_hz=50.0, max_shift_hz=0.0, seed=3)
    folder = write_virtual_rig(load_config("c1"), tmp_path / "rig", d)
    data = read_experiments(folder)
    cfg, start = start_config(folder, data, None, {"identification.sample_rate_hz": 50.0})
    assert start is not None and start["relative_residual"] < 0.1
    res = identify(cfg, data, tmp_path / "out", quiet=True, data_start=start)
    floor = estimate_noise_floor(prepare_runs(data, 50.0))
    assert res.fcr <= 1.5 * floor, (res.fcr / floor, res.plan.to_json())
    truth = values_from_lumped(load_config("c1").model.lumped)
    for k, v in truth.items():
        assert res.values[k] == pytest.approx(v, rel=0.02), k
    doc = json.loads((tmp_path / "out" / "report.json").read_text())
    assert doc["start"]["relative_residual"] == start["relative_residual"]
    assert doc["shooting"]["source"] == "data"
