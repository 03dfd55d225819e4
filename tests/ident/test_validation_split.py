"""Validation inside close-loop: whole runs held out for a long free record in pieces, the
later fraction of every run otherwise (validation.split_for_validation)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mbs_pendulum.data import ExperimentSet, Run
from mbs_pendulum.ident.validation import split_for_validation


def _set(n_runs: int, kind: str = "free", amplitude: float | None = None) -> ExperimentSet:
    t = np.arange(0.0, 1.5, 0.01)
    runs = [Run(f"piece_{k:02d}", t + 1.5 * k, np.zeros((t.size, 2)), u=None if amplitude is None else np.ones(t.size),
                kind=kind, frequency_hz=None if kind == "free" else 0.5) for k in range(n_runs)]
    return ExperimentSet(Path("."), 2, runs, 100.0, amplitude)


def test_many_free_pieces_hold_out_every_fourth_whole() -> None:
    fit, held, protocol = split_for_validation(_set(12), 0.25)
    assert [r.name for r in held.runs] == ["piece_03", "piece_07", "piece_11"]
    assert len(fit.runs) == 9 and all(r.t.size == 150 for r in fit.runs + held.runs)
    assert protocol.endswith("held out whole")


def test_few_or_forced_runs_hold_out_the_later_part() -> None:
    for data in (_set(6), _set(12, kind="periodic", amplitude=1.7)):
        fit, held, protocol = split_for_validation(data, 0.25)
        assert protocol == "later fraction of every fit run"
        assert len(fit.runs) == len(held.runs) == len(data.runs)
        assert all(f.t[-1] == h.t[0] for f, h in zip(fit.runs, held.runs))
