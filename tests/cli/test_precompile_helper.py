"""The first-run helper process (``mbs_pendulum.precompile``) as the CLI starts it: a
``simulate`` whose kernels look uncached starts one, and it is gone when the command
returns, whether the helper had finished or not; a command it does not serve starts none."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from mbs_pendulum import precompile
from mbs_pendulum.cli import main
from mbs_pendulum.presets import preset_path


@pytest.fixture
def started(monkeypatch) -> list:
    procs: list = []
    real = precompile.start

    def record(args):
        proc = real(args)
        procs.append(proc)
        return proc

    monkeypatch.setattr(precompile, "_cached", lambda module, name: False)
    monkeypatch.setattr(precompile, "start", record)
    return procs


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="the helper runs only with a second core")
def test_simulate_starts_a_helper_and_leaves_none_behind(started: list, tmp_path: Path) -> None:
    assert main(["simulate", "c1", "--quiet", "--no-plots", "--out", str(tmp_path / "o")]) == 0
    assert (tmp_path / "o" / "C1.csv").is_file()
    assert len(started) == 1 and started[0] is not None
    assert started[0].poll() is not None  # terminated or finished, and reaped


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="the helper runs only with a second core")
def test_bad_input_still_stops_the_helper(started: list, tmp_path: Path, capsys) -> None:
    bad = tmp_path / "bad.yaml"  # valid YAML, so the helper starts; a field the config rejects
    bad.write_text(preset_path("c1").read_text().replace("t_end_s: 20.0", "t_end_s: -1.0"))
    assert main(["simulate", str(bad), "--quiet", "--out", str(tmp_path / "o")]) == 2
    assert "bad.yaml" in capsys.readouterr().err
    assert started and started[0] is not None and started[0].poll() is not None


def test_an_unreadable_config_starts_none(started: list, tmp_path: Path, capsys) -> None:
    assert main(["simulate", str(tmp_path / "missing.yaml"), "--quiet", "--out", str(tmp_path / "o")]) == 2
    assert "missing.yaml" in capsys.readouterr().err
    assert started == [None]


def test_other_commands_start_none(started: list, tmp_path: Path) -> None:
    assert main(["crosscheck", str(tmp_path / "missing.yaml")]) == 2
    assert started == [None]
