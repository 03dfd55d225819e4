"""A folder whose run did not finish says so: run.json is "finished": false until every output
is written; a new run without --overwrite and animate name it, --overwrite replaces it."""

from __future__ import annotations

import json
import signal
import time
from pathlib import Path

import pytest

from .conftest import assert_one_line_error, cli_process, run
from .test_interrupts import EXIT, _wait_for

LONG = ["--backend", "exudyn", "--set", "simulation.t_end_s=400", "--no-plots"]


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_an_interrupted_simulate_leaves_a_folder_that_says_so(sig: signal.Signals, tmp_path: Path,
                                                             capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "sim"
    p = cli_process(["simulate", "fig3_periodic", "--out", out, *LONG])
    _wait_for(lambda: (out / "run.json").is_file() or p.poll() is not None, 120, "run.json")
    time.sleep(1.0)  # into the integration (400 s of simulated time: ~40 s of wall time)
    assert p.poll() is None, p.communicate()
    p.send_signal(sig)
    _, err = p.communicate(timeout=60)
    assert p.returncode == EXIT[sig], err
    marker = json.loads((out / "run.json").read_text())
    assert marker["finished"] is False and marker["command"] == "simulate"
    assert not (out / "experiments.yaml").exists()
    # a new run is told what the folder holds, animate refuses it: one line each
    rc, _, err = run(["simulate", "c1", "--out", out, "--no-plots"], capsys)
    assert_one_line_error(rc, err, "--out", "simulate run that did not finish", "--overwrite")
    rc, _, err = run(["animate", out, "--out", tmp_path / "a.gif"], capsys)
    assert_one_line_error(rc, err, "did not finish", "--overwrite")
    assert not (tmp_path / "a.gif").exists()
    # --overwrite replaces it with a finished run
    rc, _, err = run(["simulate", "c1", "--out", out, "--no-plots", "--overwrite",
                      "--set", "simulation.t_end_s=1"], capsys)
    assert rc == 0, err
    assert json.loads((out / "run.json").read_text())["finished"] is True
    assert sorted(p.name for p in out.iterdir()) == ["C1.csv", "experiments.yaml", "run.json"]


def test_a_failed_command_leaves_its_folder_unfinished_and_resume_keeps_the_identity(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["lyapunov", "c1", "--periods", "3", "--transient", "1", "--h-max", "0.01", "--quiet", "--out",
            tmp_path / "ly"]
    assert run(argv, capsys)[0] == 0
    marker = tmp_path / "ly" / "run.json"
    assert json.loads(marker.read_text())["finished"] is True
    rc, _, err = run([*argv, "--resume"], capsys)  # the finished flag is not part of the identity
    assert rc == 0, err
    assert json.loads(marker.read_text())["finished"] is True
    rc, _, err = run(argv, capsys)
    assert_one_line_error(rc, err, "not empty")  # a finished run is not called interrupted
    assert "did not finish" not in err


def test_a_folder_from_before_the_flag_counts_as_finished(tmp_path: Path) -> None:
    from mbs_pendulum.run_folder import unfinished

    (tmp_path / "run.json").write_text(json.dumps({"command": "simulate", "options": {}}))
    assert not unfinished(tmp_path)
    (tmp_path / "run.json").write_text(json.dumps({"command": "simulate", "options": {}, "finished": False}))
    assert unfinished(tmp_path)
