"""Independent pieces of work on the machine's cores, in threads of this process.

The compiled integrators (``analytic.integrate``, ``analytic.sensitivity``) release the GIL
while they run (numba ``nogil``), so the window and segment fits of identification, each a
small least-squares problem whose time is almost all integration, overlap in threads
without the copies and start-up of processes. Results come back in the order of the items
and do not depend on the number of threads (each piece reads only its own inputs).

The number of threads is the cores this process may use (``os.sched_getaffinity``), or
``MBS_PENDULUM_THREADS`` (1: everything in the calling thread).
"""

from __future__ import annotations

import itertools
import os
import threading
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from typing import TypeVar

from .errors import MbsPendulumError

T = TypeVar("T")
R = TypeVar("R")

#: environment variable fixing the number of threads (a positive integer)
THREADS_ENV = "MBS_PENDULUM_THREADS"

_pool: ThreadPoolExecutor | None = None
_pool_size = 0
_lock = threading.Lock()
_inside = threading.local()


class ThreadCountError(MbsPendulumError, ValueError):
    """``MBS_PENDULUM_THREADS`` is not a positive integer (the CLI checks it before it starts)."""


def thread_count() -> int:
    """Threads to use: ``MBS_PENDULUM_THREADS`` if set, else the cores available to the process."""
    raw = os.environ.get(THREADS_ENV, "").strip()
    if raw:
        try:
            k = int(raw)
        except ValueError:
            k = 0
        if k < 1:
            raise ThreadCountError(f"{THREADS_ENV}={raw!r}: expected a positive integer (the number of threads)")
        return k
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def _executor(size: int) -> ThreadPoolExecutor:
    global _pool, _pool_size
    with _lock:
        if _pool is None or _pool_size < size:
            if _pool is not None:
                _pool.shutdown(wait=False)
            _pool = ThreadPoolExecutor(max_workers=size, thread_name_prefix="mbs-pendulum",
                                       initializer=_mark_worker)
            _pool_size = size
        return _pool


def _mark_worker() -> None:
    _inside.worker = True


def _forget_pool() -> None:
    """In a forked child the pool's threads do not exist: start a new pool there."""
    global _pool, _pool_size, _lock
    _pool, _pool_size, _lock = None, 0, threading.Lock()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_pool)


def thread_map(fn: Callable[[T], R], items: Iterable[T]) -> list[R]:
    """[fn(x) for x in items], the calls spread over ``thread_count()`` threads.

    The calling thread works too; each thread takes the next item not yet taken (one shared
    counter, not a task per item: a queued task costs tens of microseconds of hand-over,
    as much as a short window's integration). Called from inside a map (a nested map), it
    runs in its thread. On an exception (or an interrupt) no further item is started, the
    threads finish the item they hold, and the first exception is raised.
    """
    items = list(items)
    size = min(thread_count(), len(items))
    if size <= 1 or getattr(_inside, "worker", False):
        return [fn(x) for x in items]
    results: list = [None] * len(items)
    taken = itertools.count()
    stop = threading.Event()
    errors: list[BaseException] = []

    def drain() -> None:
        try:
            while not stop.is_set():
                i = next(taken)
                if i >= len(items):
                    return
                results[i] = fn(items[i])
        except BaseException as exc:  # noqa: BLE001 - handed to the caller's thread
            errors.append(exc)
            stop.set()

    helpers = [_executor(size - 1).submit(drain) for _ in range(size - 1)]
    _inside.worker = True
    try:
        drain()
        for h in helpers:
            if not h.cancel():  # a helper that has not started has nothing left to take
                h.result()
    except BaseException:
        stop.set()
        raise
    finally:
        _inside.worker = False
    if errors:
        raise errors[0]
    return results


@contextmanager
def serial_blas() -> Iterator[None]:
    """BLAS and LAPACK in the calling thread only, within the block (``threadpoolctl``).

    Identification alternates ``thread_map`` over the cores with vector and sparse algebra
    in one thread (the trust-region solver's LSMR, the residuals' sums). OpenBLAS spreads a
    dot product of the ~10^4 residuals over its own threads, which then spin waiting for
    the next call: on 2 cores they took a third of the benchmark's CPU from the compiled
    integrations running next to them. One level of parallelism, this module's."""
    from threadpoolctl import threadpool_limits  # imported here: ~20 ms of every command's start otherwise

    with threadpool_limits(limits=1, user_api="blas"):
        yield
