"""close-loop cut by kill PID or Ctrl-C and continued with --resume reaches the uninterrupted
run's answer: the finished fits are replayed from OUT/fits (``ident.fit_store``)."""

from __future__ import annotations

import json
import math
import signal
from pathlib import Path

import pytest

from .conftest import cli_process
from .test_interrupts import _interrupt, _wait_for

ARGV = ["close-loop", "example-rig", "--quiet"]


def _numbers(doc, path: str = ""):
    """(path, value) of every leaf of a JSON document."""
    if isinstance(doc, dict):
        for k in sorted(doc):
            yield from _numbers(doc[k], f"{path}.{k}")
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from _numbers(v, f"{path}[{i}]")
    else:
        yield path, doc


def _same_report(a: dict, b: dict, rtol: float = 1e-6) -> list[str]:
    """The fields of two report.json documents that differ (numbers beyond rtol), apart from
    the run's wall time."""
    la, lb = dict(_numbers(a)), dict(_numbers(b))
    bad = sorted(set(la) ^ set(lb))
    for k in set(la) & set(lb):
        x, y = la[k], lb[k]
        if k == ".seconds":
            continue
        if isinstance(x, float) or isinstance(y, float):
            if not (x == y or (math.isnan(x) and math.isnan(y))
                    or abs(x - y) <= rtol * max(abs(x), abs(y))):
                bad.append(f"{k}: {x!r} vs {y!r}")
        elif x != y:
            bad.append(f"{k}: {x!r} vs {y!r}")
    return bad


@pytest.fixture(scope="module")
def whole(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("close_loop") / "whole"
    p = cli_process([*ARGV, "--out", out])
    _, err = p.communicate(timeout=1200)
    assert p.returncode == 0, err
    return out


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_close_loop_resumes_to_the_uninterrupted_answer(sig: signal.Signals, whole: Path, tmp_path: Path) -> None:
    out = tmp_path / "cut"
    p = cli_process([*ARGV, "--out", out])
    fits = out / "fits"
    # past the base fit's stages, into the screening of the candidate effects
    _wait_for(lambda: len(list(fits.glob("*.json"))) >= 8 or p.poll() is not None, 900, "finished fits")
    assert p.poll() is None, p.communicate()
    _interrupt(p, sig, set())
    assert not (out / "report.json").exists()
    stored = {f.name: f.read_bytes() for f in fits.glob("*.json")}
    q = cli_process([*ARGV, "--out", out, "--resume"])
    _, err = q.communicate(timeout=1200)
    assert q.returncode == 0, err
    for name, data in stored.items():  # replayed, not fitted again
        assert (fits / name).read_bytes() == data
    a, b = (json.loads((d / "report.json").read_text()) for d in (whole, out))
    assert a["fcr_after"] == pytest.approx(b["fcr_after"], rel=1e-6)
    assert a["effect_added"] == b["effect_added"] and a["verdict"] == b["verdict"]
    assert _same_report(a, b) == []
    assert (whole / "final_model.yaml").read_text() == (out / "final_model.yaml").read_text()
