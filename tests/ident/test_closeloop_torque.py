"""close-loop on a virtual rig driven by motors that record their torques (issue 29).

The rig is unlike the model's conventions: the torque acts in continuous time (the model
interpolates the record between samples), the samples come late by up to 1.5 ms and 1 % of
them are lost, the recorded torques carry 0.01 N m of noise and the angles noise and encoder
quantisation. The fit starts several per cent off the truth (or from the data alone). On clean
data close-loop answers ``none``; a rotor inertia, a torque gain and a motor lag left out of
the start are each named, with F_cr within 1.5 x the floor (the floor that a perfect model
fed the noisy record reaches, ``ident.input_noise``). Kept small: 3 runs of 4 s at 250 Hz.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mbs_pendulum.cli import main
from mbs_pendulum.config import build_config
from mbs_pendulum.data import read_experiments
from mbs_pendulum.ident.closeloop import CloseLoopSettings, close_loop
from mbs_pendulum.published import dfki_config
from mbs_pendulum.virtual_torque_rig import TorqueRigDesign, write_torque_rig
from tests.test_published_dfki import SYNTHETIC

FLOOR_FACTOR = 1.5


def truth_document(effects: dict | None) -> dict:
    """A DFKI-like double pendulum (both joints driven) with the given effects."""
    doc = dfki_config({"dfki_parameters": SYNTHETIC}, 2, "synthetic", "synthetic")
    doc.pop("effects", None)
    if effects:
        doc["effects"] = effects
    return doc


def rig(tmp: Path, effects: dict | None = None, seed: int = 0, zero_spread_rad: float = 0.0,
        zeros: dict | None = None) -> Path:
    """The rig's folder; ``zeros`` receives each run's zero offsets [rad] by name."""
    design = TorqueRigDesign(runs=3, record_s=4.0, sample_rate_hz=250.0, seed=seed, zero_spread_rad=zero_spread_rad)
    out = write_torque_rig(build_config(truth_document(effects)), tmp, design)
    if zeros is not None:
        zeros.update(design.zeros)
    return out


def start_config():
    """The truth without effects, every inertial and friction number several per cent off."""
    doc = truth_document(None)
    lumped = doc["chain"]["lumped"]
    lumped["B"] = [1.06 * lumped["B"][0], 0.95 * lumped["B"][1]]
    lumped["N"] = {"12": 1.04 * lumped["N"]["12"]}
    lumped["M"] = [0.96 * lumped["M"][0], 1.05 * lumped["M"][1]]
    res = doc["resistance"]
    res["dry_torque"] = [1.1 * res["dry_torque"][0], 0.9 * res["dry_torque"][1]]
    res["viscous"] = [2e-3, 2e-3]
    res["eps_s"] = [70.0, 130.0]
    doc["identification"] = {"sample_rate_hz": 125.0}
    return build_config(doc)


def run(folder: Path):
    return close_loop(start_config(), read_experiments(folder), CloseLoopSettings(max_effects=2), quiet=True)


CASES = {
    "rotor_inertia": ({"rotor_inertia": {"inertia_kgm2": [7e-5, 7e-5], "gear_ratio": [6.0, -6.0]}},
                      [{"name": "rotor_inertia", "joint": 2}]),
    "torque_gain": ({"torque_gain": {"gain": [1.0, 0.9]}},
                    [{"name": "torque_gain", "joint": 1}, {"name": "torque_gain", "joint": 2}]),
    "motor_lag": ({"motor_lag": {"time_constant_s": 0.03}}, [{"name": "motor_lag", "channel": 1}]),
}


PRESLIDING = ({"presliding_friction": {"torque_nm": [0.08, 0.05], "deflection_rad": [3e-3, 2e-3]}},
              [{"name": "presliding_friction", "joint": 1}, {"name": "presliding_friction", "joint": 2}])


@pytest.mark.slow  # forward differences: the Dahl states are not in the variational equations (~3 min)
def test_presliding_friction_is_named(tmp_path: Path) -> None:
    effects, expected = PRESLIDING
    res = run(rig(tmp_path, effects))
    assert res.verdict == "effect_found", (res.verdict, [t.label() for t in res.partial])
    assert any(e in [t.to_json() for t in res.accepted] for e in expected)
    assert res.final.fcr <= FLOOR_FACTOR * res.floor_with_unknowns < res.base.fcr / 1.5


@pytest.mark.parametrize("case", list(CASES))
def test_a_motor_rig_effect_is_named(case: str, tmp_path: Path) -> None:
    effects, expected = CASES[case]
    res = run(rig(tmp_path, effects))
    assert res.verdict == "effect_found", (res.verdict, [t.label() for t in res.partial])
    named = [t.to_json() for t in res.accepted]
    assert any(e in named for e in expected), named
    assert res.final.fcr <= FLOOR_FACTOR * res.floor_with_unknowns
    assert res.base.fcr > 3 * res.floor_with_unknowns  # the effect was visible before
    v = res.final.values
    if case == "torque_gain":  # only the gains' ratio is determined (every torque scales with them)
        ratio = (1.0 + v.get("dgain2", 0.0)) / (1.0 + v.get("dgain1", 0.0))
        assert abs(ratio - 0.9) < 0.01, ratio
    if case == "motor_lag":
        assert abs(v["T_lag"] - 0.03) < 0.003, v["T_lag"]
    if case == "rotor_inertia":  # R_2 = J r (1 - r) = 7e-5 (-6) (7)
        assert abs(v["Rc2"] - (-2.94e-3)) < 3e-4, v["Rc2"]


def test_each_record_zero_is_named_and_predicts_its_record(tmp_path: Path) -> None:
    """Every run zeroed off its rest position (0.03 rad spread): record_zero is named, its
    offsets found, and predict applies them to a later part of the same record only."""
    zeros: dict = {}
    folder = rig(tmp_path / "data", zero_spread_rad=0.03, seed=3, zeros=zeros)
    res = run(folder)
    assert res.verdict == "effect_found"
    assert {"name": "record_zero"} in [t.to_json() for t in res.accepted]
    assert res.final.fcr <= FLOOR_FACTOR * res.floor_with_unknowns
    from mbs_pendulum.ident.model_yaml import model_document

    cfg = build_config(model_document(res.final.structure, res.final.values, start_config(), "final"))
    data = read_experiments(folder)
    assert set(cfg.record_offsets) == {r.record for r in data.runs}
    for r in data.runs:  # each record's zero found (to a few mrad)
        np.testing.assert_allclose(cfg.measurement_offset(r.record), zeros[r.name], atol=3e-3)
    assert not np.any(cfg.measurement_offset("a record the model has not seen.csv"))


@pytest.mark.parametrize("seed", [0, 1])
def test_clean_motor_rig_gives_none(seed: int, tmp_path: Path) -> None:
    res = run(rig(tmp_path, seed=seed))
    assert res.verdict == "none" and res.accepted == []
    assert res.input_noise_floor > 0  # the record's noise was accounted for
    assert abs(res.torque_noise_sigma_nm[0] - 0.01) < 0.002  # and estimated from the record


def test_cli_from_the_data_alone_on_a_motor_rig(tmp_path: Path) -> None:
    """No --model: the equation-error start of a torque rig (its drive D^T tau, no gauge)
    and the report's contract, the input named, the compare figure written."""
    folder = rig(tmp_path / "data", seed=2)
    out = tmp_path / "out"
    assert main(["close-loop", str(folder), "--out", str(out), "--quiet", "--max-effects", "1",
                 "--set", "identification.sample_rate_hz=125"]) == 0
    doc = json.loads((out / "report.json").read_text())
    assert doc["verdict"] == "none"
    assert doc["start"]["gauge"]["applied"] is False
    assert "tau1, tau2" in doc["input"] and doc["input_noise_floor"] > 0
    assert (out / "compare.png").is_file()
    final = (out / "final_model.yaml").read_text()
    assert "joint_torque" in final
    assert main(["predict", str(out / "final_model.yaml"), str(folder), "--json"]) == 0
    assert np.isfinite(doc["fcr_after"])
