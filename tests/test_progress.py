"""Progress: bars only on a terminal and without --quiet; one line when numba compiles."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from mbs_pendulum import progress


def test_no_bars_off_a_terminal_or_when_quiet(monkeypatch, capsys: pytest.CaptureFixture[str]) -> None:
    progress.enable_bars(True)  # what a command without --quiet sets (an earlier one may have been quiet)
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
    """One line at a block's first compile, none for the second; the listener leaves with
    its block, so a second block (the next command in the same process) has its own line."""
    import numba
    from numba.core import event

    monkeypatch.setattr(progress.sys.stderr, "isatty", lambda: True, raising=False)
    before = list(event._registered["numba:compile"])
    with progress.compile_notice() as compiled:
        assert not compiled()
        twice = numba.njit(lambda x: 2 * x)
        assert twice(3) == 6 and compiled()
        assert numba.njit(lambda x: x + 1)(1) == 2  # a second compile: no second line
        assert twice(4) == 8
    assert event._registered["numba:compile"] == before
    assert capsys.readouterr().err.splitlines() == [progress.COMPILE_NOTICE]
    with progress.compile_notice() as compiled:
        assert twice(5) == 10 and not compiled()  # compiled already: no event
        assert numba.njit(lambda x: x - 1)(1) == 0 and compiled()
    assert capsys.readouterr().err.splitlines() == [progress.COMPILE_NOTICE]


def test_a_kernel_loaded_from_the_cache_is_no_compile(tmp_path: Path) -> None:
    """The second process loads the kernel from numba's cache: no compile event, no notice."""
    (tmp_path / "cached_kernel.py").write_text("import numba\n\n@numba.njit(cache=True)\ndef f(x):\n    return x + 1\n")
    code = ("import sys; sys.path.insert(0, sys.argv[1]); from mbs_pendulum import progress; "
            "import cached_kernel\nwith progress.compile_notice() as c: cached_kernel.f(1)\nprint(c())")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    runs = [subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True, text=True, env=env,
                           check=True).stdout.split() for _ in range(2)]
    assert runs == [["True"], ["False"]]
