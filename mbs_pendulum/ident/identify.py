"""`identify`: fit a model structure to an experiment folder and write the results.

Outputs in DIR: ``identified_model.yaml`` (accepted by `simulate`), ``report.json``,
``report.md``, figures, and ``fits/`` (every finished fit, ``fit_store``, for ``--resume``).

Resume. Every fit ``identify`` makes (each horizon stage's, the polish of a multistart)
is stored in ``DIR/fits`` under the digest of its inputs and replayed by ``--resume``; the
fit that was cut is redone from its start, and the multistart's finished starts come from
``DIR/multistart.jsonl``, a cut one is redone from its start. Everything else (the
equation-error start, the noise floor, the predictability horizons and the segments'
state fits of ``shooting.plan_stages``) is a deterministic recomputation: on
``example-rig`` 0.9 s of horizons and 0.75 s of segment-state fits against 2.2 s for the
stage fit. The resumed run takes the uninterrupted run's decisions on the same fits and
writes the same report, bit for bit apart from wall times. (Resuming a fit from its last
iterate, as ``fit_structure(checkpoint=, resume=True)`` does for a single fit, restarts
scipy's TRF with a fresh trust radius: it ends near, not at, the uninterrupted fit's
point, and a later stage's decision can change.)
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from ..config import ChainConfig
from ..data import ExperimentSet
from . import fit_store
from .fitting import (
    IdentificationResult,
    build_structure,
    fit_structure,
    print_progress,
)
from .parameters import ModelStructure
from .problem import RunData, estimate_noise_floor, prepare_runs


def identify(cfg: ChainConfig, data: ExperimentSet, out: str | Path, optimizer: str | None = None,
             resume: bool = False, quiet: bool = False, run_names: list[str] | None = None, starts: int = 1,
             spread: float = 0.3, seed: int = 0, workers: int | None = None,
             scheduler: str | None = None, horizon_s: float | None = None, drive_timing: str = "estimated",
             data_start: dict | None = None) -> IdentificationResult:
    """Identify cfg's structure on data; write model YAML, report.json, report.md, figures into out.

    ``starts`` > 1: multistart (``multistart``: the configured start plus starts - 1
    log-normal scatters of the free parameters by ``spread``, fitted as parallel jobs on
    ``workers`` processes or the Dask ``scheduler``); the best one is polished and reported.
    ``horizon_s``: multiple-shooting horizon [s]; None: chosen from the data by continuation
    (``shooting.plan_stages``). ``resume``: replay the fits stored in ``out/fits`` (the
    module docstring); without it the store is emptied first.
    ``drive_timing``: "estimated" or "zoh" (``drive_timing``). ``data_start``: the report of
    the equation-error start, when the start came from the data (report.json ``start``)."""
    from .report import write_identification_outputs
    from .shooting import plan_stages

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    structure, notes = build_structure(cfg, data)
    ident = cfg.spec.identification
    rate = ident.sample_rate_hz
    optimizer = optimizer or ident.optimizer
    estimate_ic = ident.initial_conditions == "estimate"
    t0 = time.perf_counter()
    summary = None
    say = (lambda s: None) if quiet else (lambda s: print(s, file=sys.stderr, flush=True))
    floor = estimate_noise_floor(prepare_runs(data, rate, run_names, drive_timing))
    stage = {"k": 0}

    def fit(s: ModelStructure, runs: list[RunData], z0: np.ndarray | None = None, **options) -> IdentificationResult:
        nonlocal summary
        stage["k"] += 1
        if starts > 1 and stage["k"] == 1:
            from .multistart import run_multistart
            from .multistart import summary as multistart_summary

            records = run_multistart(s, runs, optimizer, ident.max_iterations, estimate_ic, out, starts,
                                     spread, seed, workers, scheduler, resume, quiet)
            summary = multistart_summary(records)
            z0 = np.array(records[0]["z"], float)
        before = fit_store.replayed()
        # no checkpoint: the fit goes through the store (stored when it finishes, replayed on resume)
        res = fit_structure(s, runs, optimizer, ident.max_iterations, estimate_ic, None, False,
                            None if quiet else print_progress(), z0=z0, jacobian=ident.jacobian, **options)
        if fit_store.replayed() > before:
            say(f"    fit replayed from {fits}: F_cr {res.fcr:.6e} rad^2 ({res.fit.iterations} iterations)")
        return res

    fits = out / fit_store.FOLDER
    if not resume:
        fit_store.clear(fits)
    with fit_store.using(fits):
        # multistart fits at one horizon (the start model's), so that its starts compare
        res, runs, plan = plan_stages(structure, data, run_names, rate, floor, fit, horizon_s, drive_timing,
                                      say=say, max_stages=1 if starts > 1 else 3, jacobian=ident.jacobian)
    res.notes = notes + [plan.describe()]
    res.plan = plan
    res.data_start = data_start
    res.model_name = cfg.name
    if summary:
        res.multistart = summary
        res.notes.append(f"multistart: {summary['starts']} starts (spread {spread:g}), best F_cr "
                         f"{summary['best_fcr']:.4e} rad^2 from start {summary['best_start']}, worst "
                         f"{summary['worst_fcr']:.4e}; {summary['starts_within_1_percent']} starts within 1 % of the "
                         "best (OUT/multistart.jsonl).")
    res.notes.append(f"{optimizer}: F_cr {res.fcr:.4e} rad^2 after {res.fit.evaluations:.0f} whole-data "
                     f"simulations in {time.perf_counter() - t0:.1f} s.")
    write_identification_outputs(res, cfg, data, out)
    return res
