"""The command line as a user meets it: every preset runs; bad input gives one line, exit 2."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from mbs_pendulum.cli import main
from mbs_pendulum.config import PRESETS
from mbs_pendulum.data import read_experiments


@pytest.mark.parametrize("preset", PRESETS)
def test_simulate_every_preset(preset: str, tmp_path: Path) -> None:
    rc = main(["simulate", preset, "--out", str(tmp_path), "--set", "simulation.t_end_s=2"])
    assert rc == 0
    es = read_experiments(tmp_path)
    run = es.runs[0]
    assert run.psi.shape == (201, 3) and run.u is not None and run.omega is not None
    assert np.abs(run.psi).max() > 1e-3  # it moved
    assert (tmp_path / "angles.png").stat().st_size > 1000 and (tmp_path / "phase.png").stat().st_size > 1000


def _bad_configs(tmp_path: Path) -> list[tuple[str, str]]:
    base = yaml.safe_load(Path(__file__).resolve().parents[1].joinpath("mbs_pendulum/presets/c1.yaml").read_text())
    cases = []

    def add(label: str, field: str, mutate) -> None:
        doc = yaml.safe_load(yaml.safe_dump(base))
        mutate(doc)
        p = tmp_path / f"{label}.yaml"
        p.write_text(yaml.safe_dump(doc))
        cases.append((str(p), field))

    add("unknown", "colour", lambda d: d.update(colour=1))
    add("negB", "chain.lumped.B[0]", lambda d: d["chain"]["lumped"]["B"].__setitem__(0, -1))
    add("notpd", "chain.lumped", lambda d: d["chain"]["lumped"]["N"].__setitem__("12", 9999.0))
    add("freq", "forcing.frequency_hz", lambda d: d["forcing"].__setitem__("frequency_hz", -2))
    add("missingM", "chain.lumped.M", lambda d: d["chain"]["lumped"].pop("M"))
    add("eps", "resistance.eps_s", lambda d: d["resistance"].__setitem__("eps_s", [1, 2]))
    add("init", "initial.omega_rad_s", lambda d: d["initial"].__setitem__("omega_rad_s", [0]))
    add("backend", "simulation.backend", lambda d: d["simulation"].__setitem__("backend", "x"))
    add("file", "forcing.file", lambda d: d.__setitem__("forcing", {"type": "recorded", "file": "x.csv",
                                                                      "amplitude_nm": 1}))
    add("units", "resistance.units", lambda d: d["resistance"].__setitem__("units", "imperial"))
    add("span", "simulation.t_end_s", lambda d: d["simulation"].__setitem__("t_start_s", 50))
    cases.append((str(tmp_path / "does_not_exist.yaml"), "(file)"))
    return cases


def test_bad_configs_give_one_line_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cases = _bad_configs(tmp_path)
    assert len(cases) >= 10
    for path, field in cases:
        rc = main(["simulate", path, "--out", str(tmp_path / "o"), "--no-plots"])
        err = capsys.readouterr().err
        assert rc == 2, path
        assert err.count("\n") == 1 and "Traceback" not in err, err
        assert f"{field}:" in err, (field, err)


def test_console_script_reports_error_without_traceback(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("chain: {lumped: {B: [1], M: [1]}}\nforcing: {type: square, amplitude_nm: 1}\n")
    p = subprocess.run([sys.executable, "-m", "mbs_pendulum.cli", "simulate", str(bad)], capture_output=True, text=True)
    assert p.returncode == 2
    assert "Traceback" not in p.stderr and "forcing" in p.stderr and "exactly one" in p.stderr


def test_bundled_example_rig_is_readable(capsys: pytest.CaptureFixture[str]) -> None:
    import json

    assert main(["predict", "c1", "example-rig", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert len(doc["runs"]) == 3 and doc["rms_rad"] > 0
