"""The Python API: the README's example runs as a doctest; the exports resolve lazily."""

from __future__ import annotations

import doctest
import re
import subprocess
import sys
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def _readme_examples() -> str:
    blocks = re.findall(r"```pycon\n(.*?)```", README.read_text(), flags=re.S)
    assert blocks, "README.md has no ```pycon example"
    return "\n".join(blocks)


def test_readme_python_example_runs_as_a_doctest():
    parser = doctest.DocTestParser()
    test = parser.get_doctest(_readme_examples(), {}, "README.md", str(README), 0)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    runner.run(test)
    result = runner.summarize(verbose=False)
    assert result.attempted > 10 and result.failed == 0


def test_import_is_light_and_exports_resolve():
    """``import mbs_pendulum`` loads no engine; every exported name resolves."""
    code = ("import sys, mbs_pendulum as mp; heavy = [m for m in ('numba', 'exudyn', 'pinocchio', 'scipy') "
            "if m in sys.modules]; print(heavy); print(mp.__version__)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out[0] == "[]"
    import mbs_pendulum as mp

    for name in mp.__all__:
        assert getattr(mp, name) is not None
    with pytest.raises(AttributeError):
        mp.no_such_name  # noqa: B018
