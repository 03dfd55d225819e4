"""Held-out validation inside the loop: the later fraction of every run.

close-loop fits on the first (1 - f) of each run and keeps the last fraction f
(default 0.25) aside. A model is scored there by its prediction error: the held-out part
is cut into windows of S + H seconds (S = ``ic_window_s``, H the fit's shooting horizon,
or the whole held-out part for single shooting); in each the state is fitted to the first S
seconds of angles (``ic_window.fit_initial_state``) and the RMS angle error over the next
H seconds is scored — the same protocol as ``predict --ic-window S --horizon H``.

Holding out the later part of every run (rather than whole runs) keeps every frequency
and every kind of run in both halves: a paper-design set has only six runs, and a run left
out whole would leave the fit without its frequency.

A set of many unforced runs of one kind — a long free-swing record cut into pieces, as
the Multi-Arm sets are — has no frequency to lose, and its later quarters are too short
to judge a model that will be simulated over whole pieces. There (``split_for_validation``:
at least MIN_RUNS_FOR_WHOLE runs, all ``free``, none forced) every k-th run is held out
whole instead, k = round(1 / fraction), and a model is scored on whole runs.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from analytic import IntegrationError, integrate

from ..data import ExperimentSet, Run
from .ic_window import fit_initial_state, window_samples
from .parameters import ModelStructure
from .problem import RunData

DEFAULT_FRACTION = 0.25
DEFAULT_IC_WINDOW_S = 0.05


def split_later_fraction(data: ExperimentSet, fraction: float,
                         names: list[str] | None = None) -> tuple[ExperimentSet, ExperimentSet]:
    """(fit part, held-out part): each run's samples before and after (1 - fraction) of its span."""
    fit_runs, held_runs = [], []
    for run in data.runs:
        if names is not None and run.name not in names:
            continue
        t_cut = run.t[0] + (1.0 - fraction) * (run.t[-1] - run.t[0])
        k = int(np.searchsorted(run.t, t_cut))
        fit_runs.append(_slice(run, 0, k + 1))
        if fraction > 0 and run.t.size - k >= 8:
            held_runs.append(_slice(run, k, run.t.size))
    return replace(data, runs=fit_runs), replace(data, runs=held_runs)


#: unforced sets of at least this many runs hold out whole runs (every k-th) instead of later parts
MIN_RUNS_FOR_WHOLE = 8
#: the protocol of ``split_later_fraction`` (report.json "validation"."protocol" begins with it)
LATER_FRACTION = "later fraction of every fit run"


def split_for_validation(data: ExperimentSet, fraction: float,
                         names: list[str] | None = None) -> tuple[ExperimentSet, ExperimentSet, str]:
    """(fit part, held-out part, protocol): whole runs (every k-th) for a set of many free
    runs, else the later fraction of every run (``split_later_fraction``)."""
    runs = [r for r in data.runs if names is None or r.name in names]
    whole = (fraction > 0 and len(runs) >= MIN_RUNS_FOR_WHOLE and data.amplitude_nm is None
             and not data.torque_driven and all(r.kind == "free" for r in runs))
    if not whole:
        fit, held = split_later_fraction(data, fraction, names)
        return fit, held, LATER_FRACTION
    k = max(2, int(round(1.0 / fraction)))
    held = [r for i, r in enumerate(runs) if i % k == k - 1]
    fit = [r for i, r in enumerate(runs) if i % k != k - 1]
    return replace(data, runs=fit), replace(data, runs=held), f"every {k}th fit run held out whole"


def _slice(run: Run, a: int, b: int) -> Run:
    def part(x):
        return None if x is None else x[a:b]

    return replace(run, t=run.t[a:b], psi=run.psi[a:b], omega=part(run.omega), u=part(run.u), tau=part(run.tau),
                   tau_cmd=part(run.tau_cmd))


def heldout_rms(structure: ModelStructure, values: dict[str, float], runs: list[RunData],
                ic_window_s: float = DEFAULT_IC_WINDOW_S) -> float:
    """RMS angle error [rad] of the model's predictions on held-out windows (``runs``, e.g.
    ``prepare_runs(held, rate, horizon_s=S + H)``), the first ic_window_s of each not scored."""
    sq, count = 0.0, 0
    for run in runs:
        offset = structure.sensor_offset(values, run.record)
        model = structure.model_for(values, run)
        x0 = fit_initial_state(model, run.t, run.psi, run.x0, offset, ic_window_s)
        k = window_samples(run.t, ic_window_s, structure.n)
        try:
            sim = integrate(model, x0, run.t, rtol=1e-9, atol=1e-11, max_steps=2_000_000).psi
            e = (sim + offset - run.psi)[k:]
        except IntegrationError:
            e = np.full((run.n_samples - k, structure.n), 1.0)
        sq += float(np.sum(e**2))
        count += e.size
    return float(np.sqrt(sq / count)) if count else float("nan")
