"""Experiment-folder reader: every defect names file, line and column."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mbs_pendulum.data import (
    read_experiments,
    read_run_csv,
    write_manifest,
    write_run_csv,
)
from mbs_pendulum.errors import DataError
from tests.conftest import SHARED_DATA

GOOD = "# a comment\nt,u,psi1,psi2\n0,1,0.0,0.1\n0.01,1,0.01,0.1\n0.02,-1,0.02,0.1\n"


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "run.csv"
    p.write_text(text)
    return p


def test_reads_good_file(tmp_path: Path) -> None:
    cols = read_run_csv(_write(tmp_path, GOOD), links=2, require_u=True)
    np.testing.assert_array_equal(cols["u"], [1, 1, -1])
    assert cols["psi2"].shape == (3,)


@pytest.mark.parametrize(
    "text,line,column,fragment",
    [
        ("t,u,psi1\n0,1,0\n0.01,1,abc\n", 3, "psi1", "not a number"),
        ("t,u,psi1\n0,1,0\n0.01,1,nan\n", 3, "psi1", "finite"),
        ("t,u,psi1\n0,1,0\n0,1,0.1\n", 3, "t", "does not increase"),
        ("t,u,psi1\n0,1,0\n0.01,0.5,0.1\n", 3, "u", "not one of"),
        ("u,psi1\n1,0\n1,0\n", 1, "t", "missing required column"),
        ("t,u\n0,1\n0.1,1\n", 1, "psi1", "missing required column"),
        ("t,psi1\n0,0\n0.1,0\n", 1, "u", "forced"),
        ("t,u,psi1\n0,1,0\n0.01,1\n", 3, None, "fields"),
    ],
)
def test_defects_are_located(tmp_path: Path, text: str, line: int, column: str | None, fragment: str) -> None:
    with pytest.raises(DataError) as info:
        read_run_csv(_write(tmp_path, text), links=1, require_u=True)
    e = info.value
    assert e.line == line and e.column == column and fragment in str(e)
    assert "run.csv" in str(e)


def test_psi_count_must_match_links(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="links: 3"):
        read_run_csv(_write(tmp_path, GOOD), links=3)


def test_write_read_round_trip(tmp_path: Path) -> None:
    t = np.linspace(0, 1, 11)
    psi = np.column_stack([np.sin(t), np.cos(t)])
    write_run_csv(tmp_path / "a.csv", t, psi, psi * 2, np.sign(np.sin(7 * t)).astype(int), comment="test")
    write_manifest(tmp_path, 2, [{"name": "a", "file": "a.csv", "kind": "periodic", "frequency_hz": 1.0}],
                   rig="test", sample_rate_hz=10.0, amplitude_nm=1.0)
    es = read_experiments(tmp_path)
    assert es.links == 2 and es.amplitude_nm == 1.0
    np.testing.assert_allclose(es.runs[0].psi, psi, rtol=1e-9)
    np.testing.assert_allclose(es.runs[0].omega, 2 * psi, rtol=1e-9)


@pytest.mark.skipif(not (SHARED_DATA / "multiarm" / "double").is_dir(),
                    reason="real measurements not present (set MBS_PENDULUM_DATA or place shared/data beside the repo)")
def test_reads_real_unforced_sets() -> None:
    for rig, n in (("single", 1), ("double", 2), ("triple", 3)):
        es = read_experiments(SHARED_DATA / "multiarm" / rig)
        assert es.links == n and es.amplitude_nm is None and es.runs[0].u is None
        assert es.runs[0].omega is not None and es.runs[0].psi.shape[1] == n
