"""Numba's cache is cleared where it was made from other sources (``analytic.cache_guard``):
a compiled caller does not keep the old code of a callee whose file changed."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from analytic.cache_guard import STAMP, cache_dirs, clear_stale

CALLEE = "import numba as nb\n\n\n@nb.njit(cache=True)\ndef f():\n    return {value}\n"
CALLER = "import numba as nb\n\nfrom .callee import f\n\n\n@nb.njit(cache=True)\ndef g():\n    return f() + 0\n"


def _package(root: Path, value: int) -> Path:
    pkg = root / "pkgx"
    pkg.mkdir(exist_ok=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "callee.py").write_text(CALLEE.format(value=value))
    (pkg / "caller.py").write_text(CALLER)
    return pkg


def _caller_value(root: Path, guard: bool, env: dict[str, str]) -> int:
    """g() in a fresh process (its compiled code from numba's cache where there is one)."""
    pre = f"from analytic.cache_guard import clear_stale; clear_stale([{str(root / 'pkgx')!r}]); " if guard else ""
    code = f"import sys; sys.path.insert(0, {str(root)!r}); {pre}from pkgx.caller import g; print(g())"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert out.returncode == 0, out.stderr
    return int(out.stdout.strip())


@pytest.mark.parametrize("cache_env", [False, True], ids=["pycache", "NUMBA_CACHE_DIR"])
def test_a_caller_of_a_changed_callee_is_compiled_again(tmp_path: Path, cache_env: bool) -> None:
    """The callee's file changes, the caller's does not: without the guard numba runs the
    caller's cached code with the old callee inside; with it, the caller compiles again."""
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    if cache_env:
        env["NUMBA_CACHE_DIR"] = str(tmp_path / "cache")
    for guard in (False, True):
        root = tmp_path / ("guarded" if guard else "plain")
        root.mkdir()
        _package(root, 1)
        assert _caller_value(root, guard, env) == 1
        _package(root, 2)
        value = _caller_value(root, guard, env)
        if guard:
            assert value == 2
        else:
            assert value == 1, "numba itself recompiled the stale caller: the setup no longer shows the hazard"


def test_an_edit_without_numba_keeps_the_caches(tmp_path: Path) -> None:
    """Only the sources that mention numba count: editing another file keeps the caches; a
    missing stamp, or a changed numba source, removes them and writes the new stamp."""
    src = tmp_path / "pkg"
    src.mkdir()
    (src / "kernel.py").write_text("import numba\n")
    (src / "plots.py").write_text("x = 1\n")
    cache = cache_dirs(src)[0]
    cache.mkdir()
    fake = [cache / "kernel.f-1.py311.nbi", cache / "kernel.f-1.py311.1.nbc"]

    def fill() -> None:
        for f in fake:
            f.write_bytes(b"x")

    fill()
    assert sorted(clear_stale([src])) == sorted(fake)  # no stamp yet: not known to be current
    assert (cache / STAMP).is_file()
    fill()
    (src / "plots.py").write_text("x = 2\n")
    assert clear_stale([src]) == [] and all(f.is_file() for f in fake)
    (src / "kernel.py").write_text("import numba  # changed\n")
    assert sorted(clear_stale([src])) == sorted(fake)
    assert not any(f.exists() for f in fake)
