"""Where jobs run: this process, forked local processes, a real Dask distributed cluster."""

from __future__ import annotations

import numpy as np
import pytest

from mbs_pendulum.analysis import bifurcation as bif
from mbs_pendulum.executors import ExecutorError, map_tasks


def _power(x: float, k: int) -> float:
    return float(x) ** k


def test_map_tasks_keeps_the_order_in_process_and_in_processes():
    jobs = [(x, 3) for x in range(7)]
    expected = [float(x) ** 3 for x in range(7)]
    assert map_tasks(_power, jobs, workers=1) == expected
    assert map_tasks(_power, jobs, workers=2) == expected


def _threads_in_worker(_: int) -> int:
    from mbs_pendulum.threads import thread_count

    return thread_count()


def test_local_worker_processes_run_one_thread_each(monkeypatch):
    """The processes share the cores already: inside them ``thread_map`` runs serially."""
    monkeypatch.setenv("MBS_PENDULUM_THREADS", "2")
    assert map_tasks(_threads_in_worker, [(k,) for k in range(3)], workers=2) == [1, 1, 1]


def test_an_unreachable_scheduler_is_one_clear_error():
    pytest.importorskip("distributed")
    with pytest.raises(ExecutorError, match="scheduler"):
        map_tasks(_power, [(1, 1), (2, 1)], scheduler="tcp://127.0.0.1:9", timeout_s=2.0)


def _sweep(out, **kw):
    return bif.sweep("c1", "forcing.frequency_hz", 0.13, 0.14, 4, out, transient_periods=3, samples=2, **kw)


def test_sweep_on_a_real_dask_local_cluster(tmp_path):
    """A real ``distributed.LocalCluster`` (2 worker processes): the branches of a sweep run
    on the cluster's workers and give the same samples as the in-process run."""
    distributed = pytest.importorskip("distributed", reason="the dask extra (dask[distributed]) is not installed")
    reference = _sweep(tmp_path / "local", both_directions=True, workers=1)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        res = _sweep(tmp_path / "dask", both_directions=True, workers=None, scheduler=cluster.scheduler_address)
        with distributed.Client(cluster.scheduler_address) as client:
            assert len(client.scheduler_info()["workers"]) == 2
    for name in ("up", "down"):
        assert len(res[name]) == 4
        np.testing.assert_allclose([r["samples"] for r in res[name]], [r["samples"] for r in reference[name]],
                                   atol=1e-12)
