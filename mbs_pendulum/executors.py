"""Where independent jobs run: this process, local processes, or a Dask cluster.

``map_tasks(fn, jobs, workers, scheduler)`` returns ``[fn(*job) for job in jobs]`` in order:

* in this process when ``workers == 1`` or there is a single job (and no scheduler);
* otherwise in a ``concurrent.futures.ProcessPoolExecutor`` with ``workers`` processes
  (default: the CPU count), started by fork so the compiled numba kernels of the parent
  are reused; the workers ignore Ctrl-C, die with their parent, and are stopped at once
  (``stop_pool``) when the parent is interrupted (Ctrl-C, SIGTERM) or a job fails; each
  runs its job in one thread (``MBS_PENDULUM_THREADS=1``: the processes already share the
  cores, ``mbs_pendulum.threads`` would only oversubscribe them);
* on a Dask distributed cluster when ``scheduler`` is an address (``tcp://host:8786``):
  ``dask.distributed`` must be importable, and the workers must see the same files (the
  output folders that jobs stream their results into). When the parent is interrupted
  or a job fails, its jobs are cancelled on the cluster and the jobs already running are
  stopped by restarting the workers that run them (``stop_dask``: a Python thread cannot
  be stopped otherwise, and a job left running would go on writing into the output
  folder); the cluster and its other workers stay up.

Jobs that write their results to disk as they go (sweep branches, identification starts)
make an interrupted run resumable whatever the executor.
"""

from __future__ import annotations

import multiprocessing as mp
import os
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any, Callable, Sequence

from .errors import MbsPendulumError
from .interrupts import worker_init


class ExecutorError(MbsPendulumError, RuntimeError):
    """The requested executor cannot be used (message says why)."""


def dask_client(scheduler: str, timeout_s: float = 30.0):
    """A ``dask.distributed.Client`` connected to ``scheduler`` (waits up to ``timeout_s`` [s])."""
    try:
        from dask.distributed import Client
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ExecutorError("--scheduler needs dask.distributed (pip install 'mbs-pendulum[dask]')") from exc
    try:
        return Client(scheduler, timeout=timeout_s)
    except (OSError, TimeoutError) as exc:
        raise ExecutorError(f"--scheduler {scheduler}: no Dask scheduler answered within {timeout_s:g} s") from exc


def _process_init(parent_pid: int) -> None:
    """A local worker process: ``interrupts.worker_init`` and one thread per job."""
    from .threads import THREADS_ENV

    worker_init(parent_pid)
    os.environ[THREADS_ENV] = "1"


def map_tasks(fn: Callable[..., Any], jobs: Sequence[tuple], workers: int | None = None,
              scheduler: str | None = None, timeout_s: float = 30.0,
              progress: Callable[[int, int], None] | None = None) -> list:
    """[fn(*job) for job in jobs], run as the module docstring says.

    Parameters
    ----------
    fn : callable
        A module-level function (it is pickled to the workers).
    jobs : sequence of tuple
        The positional arguments of each call.
    workers : int, optional
        Local processes (default: the CPU count; 1 runs in this process).
    scheduler : str, optional
        A Dask distributed scheduler address; the jobs run on its workers.
    timeout_s : float
        How long to wait for the scheduler to answer [s].
    progress : callable, optional
        ``progress(done, total)`` after each job that finishes.

    Returns
    -------
    list
        The results in the order of ``jobs``.
    """
    jobs = list(jobs)
    if scheduler:
        client = dask_client(scheduler, timeout_s)
        futures: list = []
        try:
            futures = [client.submit(fn, *job, pure=False) for job in jobs]
            return _wait_dask(client, futures, progress)
        except BaseException:
            stop_dask(client, futures)
            raise
        finally:
            client.close()
    n = workers or os.cpu_count() or 1
    tick = progress or (lambda done, total: None)
    if n == 1 or len(jobs) <= 1:
        out = []
        for job in jobs:
            out.append(fn(*job))
            tick(len(out), len(jobs))
        return out
    pool = ProcessPoolExecutor(max_workers=min(n, len(jobs)), mp_context=mp.get_context("fork"),
                               initializer=_process_init, initargs=(os.getpid(),))
    try:
        futures = [pool.submit(fn, *job) for job in jobs]
        for done, _ in enumerate(as_completed(futures), 1):
            tick(done, len(jobs))
        results = [f.result() for f in futures]
    except BaseException:
        stop_pool(pool)
        raise
    pool.shutdown(wait=True)
    return results


def stop_pool(pool: ProcessPoolExecutor, grace_s: float = 2.0) -> None:
    """Stop a pool at once: cancel the queued jobs, SIGTERM the workers, reap them (SIGKILL
    after ``grace_s`` [s])."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(grace_s)
        if p.is_alive():
            p.kill()
            p.join(grace_s)


def _wait_dask(client, futures: list, progress: Callable[[int, int], None] | None, poll_s: float = 0.1) -> list:
    """The futures' results, polled from this thread (not ``client.gather``, whose pending
    coroutines an interrupt would leave behind to print tracebacks); the first job that
    fails raises at once."""
    import time

    finished = 0
    while True:
        done = [f for f in futures if f.done()]
        for f in done:
            if f.status == "cancelled":
                raise ExecutorError("a job was cancelled on the Dask cluster (by another client or the scheduler)")
            if f.status != "finished":
                f.result()  # raises the job's error
        for k in range(finished + 1, len(done) + 1) if progress else ():
            progress(k, len(futures))
        finished = len(done)
        if finished == len(futures):
            return client.gather(futures)
        time.sleep(poll_s)


def stop_dask(client, futures: list, timeout_s: float = 20.0) -> list[str]:
    """Cancel ``futures`` on the cluster and restart the workers still running one of them.

    Parameters
    ----------
    client : distributed.Client
        The client that submitted them.
    futures : list of distributed.Future
        The jobs of this run.
    timeout_s : float
        How long a worker may take to restart [s].

    Returns
    -------
    list of str
        The workers restarted. A worker without a nanny cannot be restarted: a one-line
        warning on stderr names it (its job runs to its end).
    """
    import sys

    keys = {f.key for f in futures}
    try:
        busy = sorted(w for w, running in client.processing().items() if keys & set(running))
        client.cancel(futures, force=True, reason="mbs-pendulum stopped")
        if not busy:
            return []
        status = client.restart_workers(busy, timeout=timeout_s, raise_for_error=False)
    except Exception as exc:  # the scheduler is gone: nothing of ours can still run there
        print(f"mbs-pendulum: could not stop the jobs on the Dask cluster ({type(exc).__name__}: {exc})",
              file=sys.stderr)
        return []
    left = [w for w, st in status.items() if st != "OK"]
    if left:
        print(f"mbs-pendulum: warning: could not restart the Dask workers {', '.join(left)} (no nanny?); "
              "their jobs run to their end", file=sys.stderr)
    return busy
