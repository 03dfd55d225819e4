"""Discovery's sparse regression (``mbs_pendulum.ident.discovery``) on clean data: nothing is
proposed (false-discovery check over seeds), and every dictionary term is listed with why."""

from __future__ import annotations

import numpy as np
import pytest

from analytic import integrate
from mbs_pendulum.config import load_config
from mbs_pendulum.ident.discovery import dictionary_terms, discover
from mbs_pendulum.ident.parameters import ModelStructure
from mbs_pendulum.ident.problem import RunData


def free_runs(model, seed: int, n_runs: int = 2, duration_s: float = 30.0, rate_hz: float = 200.0,
              noise_rad: float = 2e-4) -> list[RunData]:
    """Free (unforced) runs of the model from large random angles, white angle noise."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n_runs):
        t = np.arange(0.0, duration_s, 1.0 / rate_hz)
        x0 = np.concatenate([rng.uniform(-2.5, 2.5, 3), np.zeros(3)])
        psi = integrate(model, x0, t, rtol=1e-10, atol=1e-12).psi + rng.normal(0.0, noise_rad, (t.size, 3))
        out.append(RunData(f"free{k}", t, psi, None, x0, "free"))
    return out


@pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")
@pytest.mark.parametrize("seed", [1, 2, 3, 11])
def test_clean_data_propose_nothing(seed: int) -> None:
    """Seed 11: 'joint 1: sin(2 phi1)' explains 2.3 % (> min_explained) of the residual of
    clean data, selected in 80 % of the resamples; it explains as much on the model's own
    motion with noise of the data's spread, so it is not proposed (it was before that check)."""
    cfg = load_config("c1")
    structure = ModelStructure.from_model(cfg.model, True, None)
    res = discover(structure, structure.values(), free_runs(cfg.model, seed))
    assert res.proposals == [], [c.expression() for c in res.proposals]
    assert len(res.candidates) == len(dictionary_terms(3)) == 42
    assert all(c.reason for c in res.candidates)
    doc = res.to_json()
    assert {"expression", "inclusion", "explained_share", "explained_share_null", "proposed",
            "reason"} <= set(doc["candidates"][0])


def test_noise_spread_reads_white_noise_off_a_swing() -> None:
    """The fourth-difference estimate recovers the spread of white noise added to a large
    swing of C1 (200 Hz) to within 5 %, and a noise-free swing reads far below it."""
    from mbs_pendulum.ident.discovery import noise_spread

    cfg = load_config("c1")
    t = np.arange(0.0, 20.0, 1.0 / 200.0)
    clean = integrate(cfg.model, np.array([2.0, -1.5, 1.0, 0.0, 0.0, 0.0]), t, rtol=1e-10, atol=1e-12).psi
    sigma = np.array([1e-4, 3e-4, 1e-3])
    noisy = clean + np.random.default_rng(5).normal(0.0, 1.0, clean.shape) * sigma
    assert np.all(np.abs(noise_spread(noisy) / sigma - 1.0) < 0.05), noise_spread(noisy)
    assert np.all(noise_spread(clean) < 0.3 * sigma[0])


def _rig_folder(tmp, **design):
    from mbs_pendulum.virtual_rig import RigDesign, write_virtual_rig

    d = RigDesign(periodic_hz=(0.2, 0.93), record_s=6.0, transient_s=100.0, decaying_record_s=8.0,
                  sample_rate_hz=40.0, max_shift_hz=0.0, **design)
    return write_virtual_rig(load_config("c1"), tmp, d)


@pytest.mark.slow  # ~45 s; the default run keeps test_clean_data_propose_nothing as the false-positive guard
def test_discovery_never_claims_a_term_that_misses_the_floor(tmp_path) -> None:
    """An effect in neither the library nor the dictionary (a 1.7 Hz disturbance torque the
    record does not show): with discovery on, close-loop either removes the residual or says
    `unexplained` and lists every dictionary term with the reason it was not kept."""
    from mbs_pendulum.data import read_experiments
    from mbs_pendulum.ident.closeloop import CloseLoopSettings, close_loop

    start = load_config("c1", {"identification.sample_rate_hz": 40.0, "resistance.dry_torque": [90.0, 14.5, 7.0],
                               "resistance.viscous": 0.56, "resistance.eps_s": 7.2,
                               "chain.lumped.B": [1690.0, 1350.0, 170.0]})
    data = read_experiments(_rig_folder(tmp_path, disturbance_nm=0.05, disturbance_hz=1.7))
    res = close_loop(start, data, CloseLoopSettings(max_effects=2, discover=True), quiet=True)
    if res.verdict == "effect_found":
        assert res.final.fcr <= 1.5 * res.noise_floor
    else:
        assert res.verdict == "unexplained" and res.accepted == []
        searched = [r["discovery"] for r in res.rounds if "discovery" in r]
        assert searched, "discovery did not run"
        cands = searched[-1]["candidates"]
        assert len(cands) == 42 and all(c["reason"] for c in cands)
        refit = searched[-1].get("refit")
        assert refit is None or not refit["kept"]


def write_free_rig(folder, truth, seed: int = 0, n_runs: int = 3, duration_s: float = 12.0, rate_hz: float = 100.0,
                   noise_rad: float = 5e-4):
    """Free runs from large random angles, white noise and 12-bit quantisation, as a folder."""
    import math

    from mbs_pendulum.data import write_manifest, write_run_csv

    rng = np.random.default_rng(seed)
    entries = []
    q = 2 * math.pi / 4096
    for k in range(n_runs):
        t = np.arange(0.0, duration_s, 1.0 / rate_hz)
        x0 = np.concatenate([rng.uniform(-2.0, 2.0, 3), np.zeros(3)])
        psi = integrate(truth, x0, t, rtol=1e-10, atol=1e-12).psi + rng.normal(0.0, noise_rad, (t.size, 3))
        write_run_csv(folder / f"free{k}.csv", t, np.round(psi / q) * q)
        entries.append({"name": f"free{k}", "file": f"free{k}.csv", "kind": "free"})
    write_manifest(folder, 3, entries, rig="free-run rig", sample_rate_hz=rate_hz, amplitude_nm=None)
    return folder


def test_discovery_finds_a_cogging_torque(tmp_path) -> None:
    """A detent torque 0.04 sin(2 phi_3) N m in the third joint (in no library effect), free
    runs at 100 Hz; close-loop from C1 several per cent off, discovery on: it names the term
    in readable form, reaches the floor, predicts the held-out parts better, and report.md
    shows the residual it removes. (Measured at 200 Hz, 3 x 20 s: 6.66 -> 0.94 x the floor,
    0.0398 +- 0.00014 N m, held-out RMS 3.30e-3 -> 1.79e-3 rad, 169 s.)"""
    import json

    from analytic import ChainModel
    from analytic.dynamics import Effects
    from mbs_pendulum.api import close_loop
    from mbs_pendulum.ident.closeloop import CloseLoopSettings

    c1 = load_config("c1").model
    truth = ChainModel(c1.lumped, c1.resistance, effects=Effects(3, discovered_sin2phi_nm=[0.0, 0.0, 0.04]))
    (tmp_path / "rig").mkdir()
    folder = write_free_rig(tmp_path / "rig", truth)
    start = load_config("c1", {"resistance.dry_torque": [90.0, 14.5, 7.0], "resistance.viscous": 0.56,
                               "resistance.eps_s": 7.2, "chain.lumped.B": [1690.0, 1350.0, 170.0]})
    res = close_loop(str(folder), start, tmp_path / "out", CloseLoopSettings(max_effects=2, discover=True))
    assert res.verdict == "effect_found"
    assert res.final.fcr <= 1.5 * res.noise_floor < res.base.fcr / 1.5
    doc = json.loads((tmp_path / "out" / "report.json").read_text())
    (found,) = [d for d in doc["effect_added"] if d["name"] == "discovered"]
    assert (found["joint"], found["term"]) == (3, "sin2phi")
    assert abs(found["coefficient_nm"] - 0.04) <= 0.004 and found["standard_error_nm"] > 0
    assert found["heldout_rms_after"] < found["heldout_rms_before"]
    assert found["expression"].startswith("joint 3: +0.0")
    assert (tmp_path / "out" / found["figure"]).is_file()
    assert found["figure"] in (tmp_path / "out" / "report.md").read_text()
