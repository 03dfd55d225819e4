"""Progress: bars only on a terminal and without --quiet; one line when numba compiles."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from mbs_pendulum import progress


def test_no_bars_off_a_terminal_or_when_quiet(monkeypatch, capsys: pytest.CaptureFixture[str]) -> None:
    assert isinstance(progress.bar(10, "x"), progress._NoBar)  # pytest's stderr is no terminal
    monkeypatch.setattr(progress.sys.stderr, "isatty", lambda: True, raising=False)
    b = progress.bar(10, "x")
    assert not isinstance(b, progress._NoBar)
    b.close()
    progress.enable_bars(False)
    try:
        assert isinstance(progress.bar(10, "x"), progress._NoBar)
    finally:
        progress.enable_bars(True)


def test_compile_notice_once_when_numba_compiles(monkeypatch, capsys: pytest.CaptureFixture[str]) -> None:
    import numba
    from numba.core import event

    monkeypatch.setattr(progress.sys.stderr, "isatty", lambda: True, raising=False)
    before = list(event._registered["numba:compile"])
    compiled = progress.compile_notice()
    listeners = [("numba:compile", x) for x in event._registered["numba:compile"] if x not in before]
    try:
        assert not compiled()
        twice = numba.njit(lambda x: 2 * x)
        assert twice(3) == 6 and compiled()
        assert numba.njit(lambda x: x + 1)(1) == 2  # a second compile: no second line
        assert twice(4) == 8
    finally:
        for kind, lsn in listeners:
            event.unregister(kind, lsn)
    assert capsys.readouterr().err.splitlines() == [progress.COMPILE_NOTICE]


def test_a_kernel_loaded_from_the_cache_is_no_compile(tmp_path: Path) -> None:
    """The second process loads the kernel from numba's cache: no compile event, no notice."""
    (tmp_path / "cached_kernel.py").write_text("import numba\n\n@numba.njit(cache=True)\ndef f(x):\n    return x + 1\n")
    code = ("import sys; sys.path.insert(0, sys.argv[1]); from mbs_pendulum import progress; "
            "c = progress.compile_notice(); import cached_kernel; cached_kernel.f(1); print(c())")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    runs = [subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True, text=True, env=env,
                           check=True).stdout.split() for _ in range(2)]
    assert runs == [["True"], ["False"]]
