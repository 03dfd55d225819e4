"""``mbs_pendulum.threads.thread_map``: the serial answer in the items' order, from any number
of threads, with the compiled integrator running in them; errors and nesting."""

from __future__ import annotations

import subprocess
import sys
import threading

import numpy as np
import pytest

from analytic import integrate
from mbs_pendulum import threads
from mbs_pendulum.threads import THREADS_ENV, ThreadCountError, thread_count, thread_map
from tests.conftest import c1_model

T = np.linspace(0.0, 1.0, 101)


def _final_state(x0: np.ndarray) -> np.ndarray:
    return integrate(c1_model(0.6), x0, T, rtol=1e-9, atol=1e-11).x[-1]


@pytest.mark.parametrize("count", ["1", "2", "3"])
def test_same_answer_in_order_for_any_thread_count(monkeypatch: pytest.MonkeyPatch, count: str) -> None:
    starts = [np.array([0.1 * k, -0.2, 0.3, 0.0, 0.5 * k, -1.0]) for k in range(12)]
    serial = [_final_state(x) for x in starts]
    monkeypatch.setenv(THREADS_ENV, count)
    assert thread_count() == int(count)
    out = thread_map(_final_state, starts)
    assert len(out) == len(starts)
    for a, b in zip(out, serial):
        assert np.array_equal(a, b)  # bit for bit: each item reads only its own inputs


def test_more_than_one_thread_works(monkeypatch: pytest.MonkeyPatch) -> None:
    """With two threads both take items (the caller and a helper)."""
    monkeypatch.setenv(THREADS_ENV, "2")
    seen: set[str] = set()
    gate = threading.Barrier(2, timeout=20)

    def item(k: int) -> int:
        seen.add(threading.current_thread().name)
        if k < 2:
            gate.wait()  # the first two items must run at the same time
        return k * k

    assert thread_map(item, range(8)) == [k * k for k in range(8)]
    assert len(seen) == 2


def test_first_error_is_raised_and_no_new_item_starts(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(THREADS_ENV, "2")
    started: list[int] = []

    def item(k: int) -> int:
        started.append(k)
        if k == 3:
            raise RuntimeError("item 3 failed")
        return k

    with pytest.raises(RuntimeError, match="item 3 failed"):
        thread_map(item, range(200))
    assert len(started) < 200


def test_nested_map_runs_in_its_thread(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(THREADS_ENV, "2")
    out = thread_map(lambda k: sum(thread_map(lambda j: j * k, range(5))), range(6))
    assert out == [10 * k for k in range(6)]


def test_a_forked_child_starts_its_own_pool(monkeypatch: pytest.MonkeyPatch) -> None:
    """The pool's threads do not survive a fork: the child must not wait for them."""
    monkeypatch.setenv(THREADS_ENV, "2")
    thread_map(lambda k: k, range(4))  # the parent's pool exists
    assert threads._pool is not None
    code = ("import os, sys\n"
            "from mbs_pendulum.threads import thread_map\n"
            "thread_map(lambda k: k, range(4))\n"
            "pid = os.fork()\n"
            "if pid == 0:\n"
            "    os._exit(0 if thread_map(lambda k: k + 1, range(6)) == [1, 2, 3, 4, 5, 6] else 1)\n"
            "_, status = os.waitpid(pid, 0)\n"
            "sys.exit(os.waitstatus_to_exitcode(status))\n")
    if not hasattr(__import__("os"), "fork"):
        pytest.skip("no fork on this platform")
    assert subprocess.run([sys.executable, "-c", code], timeout=60, check=False).returncode == 0


@pytest.mark.parametrize("bad", ["0", "-2", "two", "1.5"])
def test_a_bad_thread_count_is_named(monkeypatch: pytest.MonkeyPatch, bad: str) -> None:
    monkeypatch.setenv(THREADS_ENV, bad)
    with pytest.raises(ThreadCountError, match=THREADS_ENV):
        thread_count()


def test_the_cli_names_a_bad_thread_count_in_one_line(tmp_path) -> None:
    env = {**__import__("os").environ, THREADS_ENV: "many"}
    r = subprocess.run([sys.executable, "-m", "mbs_pendulum", "simulate", "c1", "--quiet", "--out", str(tmp_path / "o")],
                       capture_output=True, text=True, env=env, cwd=tmp_path, timeout=300, check=False)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and THREADS_ENV in lines[0], r.stderr


def test_serial_blas_holds_blas_to_one_thread_within_its_block() -> None:
    """Inside ``serial_blas`` every loaded BLAS runs in one thread (its own threads would spin
    beside the pool's); after it, BLAS is as it was."""
    from threadpoolctl import threadpool_info

    np.ones(4) @ np.ones(4)  # BLAS loaded
    before = [(d["filepath"], d["num_threads"]) for d in threadpool_info() if d["user_api"] == "blas"]
    assert before, "numpy's BLAS is not visible to threadpoolctl"
    with threads.serial_blas():
        assert all(d["num_threads"] == 1 for d in threadpool_info() if d["user_api"] == "blas")
    assert [(d["filepath"], d["num_threads"]) for d in threadpool_info() if d["user_api"] == "blas"] == before
