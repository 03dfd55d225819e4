"""Ctrl-C / kill PID of a command whose jobs run on a Dask cluster (``--scheduler``): the
jobs it started stop on the cluster too, nobody writes into its folder afterwards, and no
process that ran them is left behind; the cluster itself stays usable."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import pytest

from .conftest import cli_process
from .test_interrupts import EXIT, _alive, _lines, _wait_for

distributed = pytest.importorskip("distributed", reason="the dask extra (dask[distributed]) is not installed")
psutil = pytest.importorskip("psutil")


#: steps per branch: enough that a branch is still running when the signal comes (at 40 the
#: faster integrator let both branches finish between the check and the signal)
STEPS = 400


def _bif(out: Path, scheduler: str) -> list:
    return ["bifurcation", "c1", "--param", "forcing.frequency_hz", "--range", "0.13", "0.14", "--steps", str(STEPS),
            "--transient", "80", "--samples", "3", "--both-directions", "--scheduler", scheduler, "--quiet",
            "--out", out]


def _descendants(pid: int) -> set[int]:
    try:
        return {p.pid for p in psutil.Process(pid).children(recursive=True)}
    except psutil.NoSuchProcess:
        return set()


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_interrupt_cancels_the_tasks_running_on_a_local_cluster(sig: signal.Signals, tmp_path: Path) -> None:
    out = tmp_path / "cut"
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster.scheduler_address) as client:
        ran_on = set(client.run(os.getpid).values())  # the worker processes (children of their nannies)
        assert len(ran_on) == 2
        p = cli_process(_bif(out, cluster.scheduler_address))
        _wait_for(lambda: (_lines(out / "up.jsonl") >= 2 and _lines(out / "down.jsonl") >= 2)
                  or p.poll() is not None, what="both branches running on the cluster")
        assert p.poll() is None, p.communicate()
        assert not _descendants(p.pid)  # the command itself starts no process: the cluster runs the jobs
        p.send_signal(sig)
        _, err = p.communicate(timeout=120)
        assert p.returncode == EXIT[sig], err
        assert "Traceback" not in err, err
        # the tasks are gone from the scheduler and the processes that ran them are stopped
        _wait_for(lambda: not any(client.processing().values()), 30, "the scheduler to drop the tasks")
        _wait_for(lambda: not any(_alive(q) for q in ran_on), 30, "the workers that ran the tasks to stop")
        n = (_lines(out / "up.jsonl"), _lines(out / "down.jsonl"))
        assert n[0] < STEPS and n[1] < STEPS
        time.sleep(3.0)  # a step takes ~0.2 s: a task still running would have written by now
        assert (_lines(out / "up.jsonl"), _lines(out / "down.jsonl")) == n
        # the cluster is still there for its other users: its nannies started fresh workers
        client.wait_for_workers(2, timeout=60)
        assert set(client.run(os.getpid).values()).isdisjoint(ran_on)
        assert client.submit(pow, 2, 10).result(timeout=30) == 1024
