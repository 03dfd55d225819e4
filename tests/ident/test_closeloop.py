"""close-loop on virtual-rig data (issue 3, item 7; issue 9): it names an undeclared library
effect and reaches the noise floor; on clean data it says `none`; on an effect outside the
library it says `unexplained` (or really removes the residual), never claiming a library
effect that does not bring F_cr near the floor. The drive runs in continuous time with a
random phase per run (its switches between samples, as on a real rig), the runs span the
paper's frequency range, and the fit starts several per cent off the truth. Kept short:
3 runs, 20 s of data at 40 Hz."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from mbs_pendulum.cli import main
from mbs_pendulum.config import load_config
from mbs_pendulum.data import read_experiments
from mbs_pendulum.ident.closeloop import CloseLoopSettings, close_loop
from mbs_pendulum.virtual_rig import RigDesign, write_virtual_rig

FLOOR_FACTOR = 1.5


def rig(tmp: Path, effects: dict | None = None, dq: float = 0.0, **design) -> Path:
    over = {"effects": effects or {}, "forcing.asymmetry_nm": dq}
    truth = load_config("c1", over)
    d = RigDesign(periodic_hz=(0.2, 0.93), record_s=6.0, transient_s=100.0, decaying_record_s=8.0,
                  sample_rate_hz=40.0, max_shift_hz=0.0, **design)
    return write_virtual_rig(truth, tmp, d)


#: the start: C1 with its friction and inertia several per cent off
START = {"identification.sample_rate_hz": 40.0, "resistance.dry_torque": [90.0, 14.5, 7.0],
         "resistance.viscous": 0.56, "resistance.eps_s": 7.2, "chain.lumped.B": [1690.0, 1350.0, 170.0]}


def run(folder: Path):
    cfg = load_config("c1", START)
    return close_loop(cfg, read_experiments(folder), CloseLoopSettings(max_effects=2), quiet=True)


CASES = {
    "air_drag": ({"air_drag": {"kd_nms2": [0.0, 0.0, 2e-3]}}, 0.0, {"name": "air_drag", "link": 3}),
    "motor_lag": ({"motor_lag": {"time_constant_s": 0.04}}, 0.0, {"name": "motor_lag", "channel": 1}),
    "forcing_asymmetry": ({}, 0.12, {"name": "forcing_asymmetry", "channel": 1}),
}
OFFSET = {"sensor_offset": {"offset_rad": [0.0, 0.03, 0.0]}}


#: the default run keeps forcing_asymmetry (and the sensor offset below); the other two are slow (~2 min)
@pytest.mark.parametrize("case", [pytest.param(c, marks=pytest.mark.slow) if c in ("air_drag", "motor_lag") else c
                                  for c in CASES])
def test_undeclared_effect_is_found(case: str, tmp_path: Path) -> None:
    effects, dq, expected = CASES[case]
    res = run(rig(tmp_path, effects, dq))
    assert res.verdict == "effect_found", (res.verdict, [t.label() for t in res.partial])
    assert expected in [t.to_json() for t in res.accepted]
    assert res.final.fcr <= FLOOR_FACTOR * res.noise_floor
    assert res.base.fcr > 3 * res.noise_floor  # the effect was visible before


def test_clean_data_gives_none(tmp_path: Path) -> None:
    res = run(rig(tmp_path))
    assert res.verdict == "none" and res.accepted == []
    assert res.base.fcr <= FLOOR_FACTOR * res.noise_floor


def test_effect_outside_library_is_not_claimed(tmp_path: Path) -> None:
    res = run(rig(tmp_path, disturbance_nm=0.05, disturbance_hz=1.7))
    if res.verdict == "effect_found":  # allowed only if it really removes the residual
        assert res.final.fcr <= FLOOR_FACTOR * res.noise_floor
    else:
        assert res.verdict == "unexplained" and res.accepted == []
        assert res.localisation is not None and 1 <= res.localisation["worst_link"] <= 3
    assert res.base.fcr > 3 * res.noise_floor


@pytest.fixture(scope="module")
def offset_report(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, Path]:
    """close-loop through the CLI on data with an undeclared sensor offset on link 2."""
    tmp = tmp_path_factory.mktemp("offset")
    folder = rig(tmp / "data", OFFSET)
    out = tmp / "out"
    assert main(["close-loop", str(folder), "--out", str(out), "--quiet", "--max-effects", "2",
                 "--set", "identification.sample_rate_hz=40"]) == 0
    return json.loads((out / "report.json").read_text()), out


def test_sensor_offset_is_found(offset_report: tuple[dict, Path]) -> None:
    doc, _ = offset_report
    assert doc["verdict"] == "effect_found"
    assert {"name": "sensor_offset", "channel": 2} in doc["effect_added"]
    assert doc["fcr_after"] <= FLOOR_FACTOR * doc["noise_floor_estimate"] < doc["fcr_before"] / 3


def test_cli_report_contract(offset_report: tuple[dict, Path]) -> None:
    doc, out = offset_report
    for key in ("fcr_before", "fcr_after", "noise_floor_estimate", "effect_added", "verdict", "effects_ranked",
                "parameters_before", "parameters_after", "fit_percent_before", "fit_percent_after"):
        assert key in doc, key
    assert doc["verdict"] in ("effect_found", "none", "unexplained")
    assert all({"name", "score"} <= set(d) for d in doc["effects_ranked"])
    assert any(p["standard_error"] is not None for p in doc["parameters_after"])
    assert (out / "report.md").is_file() and (out / "fig5_decay.png").is_file()
    assert load_config(out / "final_model.yaml").n_links == 3  # simulate accepts it
    # issue 9: the start came from the data (no --model), held-out error before and after each step
    assert doc["start"]["document"]["chain"]["lumped"]["units"] == "si"
    assert doc["validation"]["heldout_rms_before"] > doc["validation"]["heldout_rms_after"] > 0
    assert all({"heldout_rms_before", "heldout_rms_after", "kept"} <= set(r) for r in doc["rounds"])
    assert doc["shooting"]["source"] == "data" and doc["noise_floor_with_unknowns"] <= doc["noise_floor_estimate"]


@pytest.mark.parametrize("offset_rad, removed", [(0.0, True), (0.03, False)])
def test_backward_step_removes_a_term_the_next_one_made_redundant(tmp_path: Path, offset_rad: float,
                                                                  removed: bool) -> None:
    """Stepwise regression's backward step (``drop_redundant``): with a drive asymmetry in the
    data, a sensor offset on link 1 accepted first is removed once the asymmetry is in (it
    tilts the same equilibrium); when the data do hold an offset, it stays."""
    from mbs_pendulum.ident.closeloop import drop_redundant
    from mbs_pendulum.ident.fitting import build_structure, fit_structure
    from mbs_pendulum.ident.parameters import EffectTerm
    from mbs_pendulum.ident.problem import estimate_noise_floor, prepare_runs

    effects = {"sensor_offset": {"offset_rad": [offset_rad, 0.0, 0.0]}} if offset_rad else {}
    data = read_experiments(rig(tmp_path, effects, 0.12))
    # the start: the accepted pair off the truth (offset 20 mrad, asymmetry half its value)
    cfg = load_config("c1", {**START, "forcing.asymmetry_nm": 0.06,
                             "effects": {"sensor_offset": {"offset_rad": [0.02, 0.0, 0.0]}}})
    structure, _ = build_structure(cfg, data)
    offset, asym = EffectTerm("sensor_offset", 1), EffectTerm("forcing_asymmetry", 1)
    assert {offset, asym} <= set(structure.terms)
    runs = prepare_runs(data, 40.0)
    floor = estimate_noise_floor(runs)
    fit = fit_structure(structure, runs, max_iterations=40)
    accepted = [offset, asym]
    kept, _, tests, gone = drop_redundant(fit, None, accepted, runs, FLOOR_FACTOR * floor, 0.05, 40,
                                          lambda r: None)
    assert [t["term"] for t in tests] == [offset.to_json()]
    assert (gone == [offset]) is removed and (accepted == [asym]) is removed
    assert asym in kept.structure.terms
    assert (offset in kept.structure.terms) is not removed
    if removed:  # the reduced model explains the data
        assert kept.fcr <= FLOOR_FACTOR * floor
    else:  # the fit handed in is kept as it was
        assert kept is fit and tests[0]["fcr_without"] > 1.05 * fit.fcr


def test_the_verdict_names_partial_effects_as_such() -> None:
    """Below the floor the kept terms are partial improvements, not 'none' (they are in
    final_model.yaml); above it they are the effects added."""
    from mbs_pendulum.ident.closeloop import CloseLoopResult
    from mbs_pendulum.ident.parameters import EffectTerm

    terms = [EffectTerm("link_damping", 2), EffectTerm("sensor_offset", 2)]
    found = CloseLoopResult(None, None, terms, "effect_found", 1.0)
    partial = CloseLoopResult(None, None, [], "unexplained", 1.0, partial=terms)
    nothing = CloseLoopResult(None, None, [], "unexplained", 1.0)
    assert found.effects_summary() == "link_damping[link 2], sensor_offset[channel 2]"
    assert partial.effects_summary() == ("none claimed; kept as partial improvements: "
                                         "link_damping[link 2], sensor_offset[channel 2]")
    assert nothing.effects_summary() == "none"
