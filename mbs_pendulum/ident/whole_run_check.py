"""Whole runs or segments? Asked of the validation parts.

The predictability horizon (``shooting``) keeps a run in segments while a longer window
lets the model's error grow beyond twice its short-window level. On a rig with chaos that
growth is the attractor's, and segments are right. On a real rig whose model is merely
imperfect, the error also grows with the window — from the model's own bias, not from
chaos — and the rule then keeps short segments where a fit over whole runs would predict
better: a short-horizon fit tunes the model to a quarter second, a user simulates it for
minutes.

So, once, after the continuation, when the validation part is whole runs
(``validation.split_for_validation``: a long free record in pieces): the same structure is fitted over whole runs (each
run's state warm-started from its first segment, then fitted to the run with the model
held), and both fits predict each run's held-out validation part whole (its state fitted
to the first ``ic_window_s``, the rest scored). With r_k = log(RMS_whole,k / RMS_segments,k)
over the m parts, the whole-run fit is kept when it predicts the *majority* better
(median r < 0: a chaotic run's validation error is a coin toss for any model, and a pooled
RMS would let it decide) *and* its advantage exceeds one standard error,
mean r + s_r / sqrt(m) < 0 (s_r the parts' sample deviation; the one-standard-error rule:
the segments are the default, left only on evidence). On the Multi-Arm double, whole runs
predicted 3 of 5 parts better, r = -0.05 +- 0.12: the majority alone chose whole runs,
where an earlier build of the package, on the same data, had kept the segments. On the
triple, 4 of 4, r = -0.16 +- 0.02.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Callable

import numpy as np

from ..data import ExperimentSet
from .problem import drive_shifts, prepare_runs
from .shooting import HorizonPlan, fit_segment_states, warm_start
from .validation import heldout_rms


def per_run_heldout(result, held_runs: list, ic_window_s: float) -> dict[str, float]:
    """Each held-out run's prediction RMS [rad] (its state fitted to the first ic_window_s)."""
    return {r.parent: heldout_rms(result.structure, result.values, [r], ic_window_s) for r in held_runs}


def log_ratio_summary(log_ratios: list[float]) -> tuple[float, float, float]:
    """(median, mean, standard error s_r / sqrt(m) of the mean) of the parts' log RMS ratios;
    (inf, inf, 0) for no part, a standard error of 0 for one."""
    r = np.asarray(log_ratios, dtype=float)
    if r.size == 0:
        return float("inf"), float("inf"), 0.0
    se = float(np.std(r, ddof=1) / np.sqrt(r.size)) if r.size > 1 else 0.0
    return float(np.median(r)), float(r.mean()), se


def prefer_whole_runs(log_ratios: list[float]) -> bool:
    """Whether the whole-run fit is kept, from the parts' r_k = log(RMS_whole / RMS_segments):
    median r < 0 and mean r + s_r / sqrt(m) < 0 (module docstring). No part: False."""
    median, mean, se = log_ratio_summary(log_ratios)
    return bool(median < 0 and mean + se < 0)


def check_whole_runs(result, plan: HorizonPlan, fit_data: ExperimentSet, held_data: ExperimentSet,
                     sample_rate_hz: float, drive_timing: str, ic_window_s: float,
                     fit: Callable, say: Callable[[str], None]) -> tuple[object, HorizonPlan, dict]:
    """(result, plan, record): the whole-run fit and its plan if it predicts most validation
    parts better by more than one standard error (``prefer_whole_runs``), else the segmented
    ones; the record goes to report.json ``shooting``."""
    held = prepare_runs(held_data, sample_rate_hz, None, drive_timing, None, plan.shifts)
    runs = prepare_runs(fit_data, sample_rate_hz, None, drive_timing, None, plan.shifts)
    warm_start(runs, result)
    fit_segment_states(result.structure, result.values, runs)
    say("  whole runs instead of segments? fitting them and predicting the validation parts")
    whole = fit(result.structure, runs)
    before = per_run_heldout(result, held, ic_window_s)
    after = per_run_heldout(whole, held, ic_window_s)
    ratios = [np.log(after[k] / before[k]) for k in before if before[k] > 0 and np.isfinite(after[k])]
    median, mean, se = log_ratio_summary(ratios)
    kept = prefer_whole_runs(ratios)
    record = {"fcr_segments": result.fcr, "fcr_whole_runs": whole.fcr,
              "median_log_ratio": median, "mean_log_ratio": mean, "log_ratio_standard_error": se,
              "runs_better": int(sum(x < 0 for x in ratios)), "runs": len(ratios),
              "heldout_rms_segments": before, "heldout_rms_whole_runs": after, "kept": kept}
    if kept:
        fitted = drive_shifts(whole.problem, whole.x0s)
        shifts = {k: plan.shifts.get(k, 0.0) + v for k, v in fitted.items()}
        plan = replace(plan, horizon_s=None, per_run_s={k: None for k in plan.per_run_s} if plan.per_run_s else {},
                       source="validation", shifts=shifts)
        say(f"  whole runs kept: {record['runs_better']} of {len(ratios)} validation parts predicted better "
            f"(F_cr {result.fcr:.3e} -> {whole.fcr:.3e} rad^2 over longer windows)")
        return whole, plan, record
    say(f"  segments kept: whole runs predict {record['runs_better']} of {len(ratios)} validation parts better "
        f"(mean log RMS ratio {mean:+.3f} +- {se:.3f}: not better by one standard error)")
    return result, plan, record
