"""kill PID (SIGTERM) and Ctrl-C (SIGINT): the command stops with its workers, quickly, keeps
what it computed, and --resume reaches the uninterrupted answer."""

from __future__ import annotations

import json
import signal
import time
from pathlib import Path

import pytest

from .conftest import cli_process

EXIT = {signal.SIGTERM: 143, signal.SIGINT: 130}


def _children(pid: int) -> set[int]:
    kids: set[int] = set()
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            kids |= {int(c) for c in (task / "children").read_text().split()}
        except OSError:
            pass
    return kids


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def _wait_for(cond, timeout_s: float = 240.0, what: str = "") -> None:
    t0 = time.monotonic()
    while not cond():
        if time.monotonic() - t0 > timeout_s:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.1)


def _lines(path: Path) -> int:
    return path.read_text().count("\n") if path.is_file() else 0


def _interrupt(p, sig: signal.Signals, children: set[int]) -> str:
    p.send_signal(sig)
    _, err = p.communicate(timeout=60)
    assert p.returncode == EXIT[sig], err
    assert "Traceback" not in err, err
    _wait_for(lambda: not any(_alive(c) for c in children), 20, "the workers to stop")
    return err


def _bif(out: Path, *extra: str) -> list:
    return ["bifurcation", "c1", "--param", "forcing.frequency_hz", "--range", "0.13", "0.14", "--steps", "14",
            "--transient", "80", "--samples", "3", "--both-directions", "--workers", "2", "--out", out, *extra]


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_bifurcation_workers_stop_and_the_sweep_resumes(sig: signal.Signals, tmp_path: Path) -> None:
    out = tmp_path / "cut"
    p = cli_process(_bif(out))
    _wait_for(lambda: _lines(out / "up.jsonl") >= 2 or p.poll() is not None, what="the first steps")
    assert p.poll() is None, p.communicate()
    kids = _children(p.pid)
    assert len(kids) >= 2  # the two workers
    _interrupt(p, sig, kids)
    n_up, n_down = _lines(out / "up.jsonl"), _lines(out / "down.jsonl")
    assert 2 <= n_up < 14
    time.sleep(1.0)
    assert (_lines(out / "up.jsonl"), _lines(out / "down.jsonl")) == (n_up, n_down)  # nobody writes any more
    q = cli_process(_bif(out, "--resume"))
    assert q.wait(timeout=600) == 0, q.communicate()
    r = cli_process(_bif(tmp_path / "whole"))
    assert r.wait(timeout=600) == 0, r.communicate()
    for branch in ("up", "down"):
        cut = [json.loads(s) for s in (out / f"{branch}.jsonl").read_text().splitlines()]
        whole = [json.loads(s) for s in (tmp_path / "whole" / f"{branch}.jsonl").read_text().splitlines()]
        assert [c["samples"] for c in cut] == [w["samples"] for w in whole]  # bit-identical


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_lyapunov_resumes_to_the_uninterrupted_spectrum(sig: signal.Signals, tmp_path: Path) -> None:
    argv = ["lyapunov", "c1", "--periods", "300", "--transient", "1", "--h-max", "0.01", "--json", "--quiet"]
    out = tmp_path / "cut"
    p = cli_process([*argv, "--out", out])
    _wait_for(lambda: (out / "lyapunov_checkpoint.npz").is_file() or p.poll() is not None, what="a checkpoint")
    assert p.poll() is None, p.communicate()
    _interrupt(p, sig, set())
    q = cli_process([*argv, "--out", out, "--resume"])
    resumed, err = q.communicate(timeout=600)
    assert q.returncode == 0, err
    r = cli_process(argv)
    whole, err = r.communicate(timeout=600)
    assert r.returncode == 0, err
    a, b = json.loads(resumed), json.loads(whole)
    assert a["exponents"] == b["exponents"]  # bit-identical


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_close_loop_stops_with_its_workers(sig: signal.Signals, tmp_path: Path) -> None:
    out = tmp_path / "cl"
    p = cli_process(["close-loop", "example-rig", "--out", out, "--max-effects", "1"])
    kids: set[int] = set()

    def screening() -> bool:  # the effect screening runs in two worker processes
        kids.update(_children(p.pid))
        return len(kids) >= 2 or p.poll() is not None

    _wait_for(screening, 400, "the screening workers")
    assert p.poll() is None, p.communicate()
    _interrupt(p, sig, kids)  # its workers are stopped, not waited for
    assert not any(_alive(k) for k in kids)

