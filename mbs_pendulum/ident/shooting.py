"""Multiple shooting with a horizon chosen from the data.

An open-loop simulation error over a long record of a chaotic (or merely sensitive) rig
is not a usable criterion: two trajectories from nearly the same state part within a few
Lyapunov times, and a fit that starts a few per cent off sits on another stretch of the
attractor. Multiple shooting cuts every run into segments of horizon H, each with its own
initial state (estimated from its first samples, then fitted with the parameters). The
segments are *independent windows* (no continuity residual between them): the criterion
stays the paper's F_cr, only over segments, and a segment's state touches only its own
rows of the Jacobian.

The horizon. Unless given (``--horizon``), H is the **predictability horizon** of the
current model on the data: the longest window (doubling from ``min_horizon_s``) over which
the model, its state fitted to the window (``ic_window.fit_initial_state``, warm-started
from the shorter window), keeps the median RMS angle error of a few windows per run within
``factor`` x sigma. sigma [rad] is the error level the model reaches: sqrt(noise floor)
for the start model, sqrt(max(floor, F_cr of the fit)) after a fit — on a real rig, where
no model reaches the encoders' floor, H is the window over which the model stays within
a few times its short-horizon error. The fit is a continuation in H: fit at the start
model's H, recompute H with the fitted model, and re-fit on the longer segments (each
started from the shorter fit's states) while H grows (at most ``max_stages`` stages) and
the longer fit's F_cr stays within GROWTH_TOLERANCE of the shorter one's. Periodic records of a good model end as whole runs
(single shooting); chaotic ones stay at a few Lyapunov times.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from analytic import IntegrationError, integrate

from ..data import ExperimentSet
from .ic_window import fit_initial_state
from .parameters import ModelStructure
from .problem import RunData, drive_shifts, prepare_runs

ERROR_FACTOR = 2.0
STARTS_PER_RUN = 3
#: fewest samples (at the fitting rate) a shooting segment holds
MIN_SEGMENT_SAMPLES = 16
#: the share of the test windows that must stay within the error band
WINDOW_QUANTILE = 0.8
#: a longer horizon's fit is kept only if its F_cr stays within this factor of the shorter one's
GROWTH_TOLERANCE = 1.5


@dataclass
class HorizonPlan:
    """How the runs were cut: ``horizon_s`` (None: whole runs), how it was chosen
    ("option" | "data"), the predictability horizon of each stage's model [s]."""

    horizon_s: float | None
    source: str
    stages: list[dict] = field(default_factory=list)
    longest_run_s: float = 0.0
    #: the fitting rate and the data's own rate [Hz]
    fit_rate_hz: float | None = None
    data_rate_hz: float | None = None
    #: per run: the drive timing shifts [s] of its two switch groups, fitted (``problem.drive_shifts``)
    shifts: dict[str, np.ndarray] = field(default_factory=dict)

    def to_json(self) -> dict:
        return {"horizon_s": self.horizon_s, "source": self.source, "stages": self.stages,
                "longest_run_s": self.longest_run_s, "fit_rate_hz": self.fit_rate_hz,
                "data_rate_hz": self.data_rate_hz,
                "drive_shifts_s": {k: [float(x) for x in v] for k, v in self.shifts.items()},
                "segments": "whole runs" if self.horizon_s is None else "independent windows"}

    def describe(self) -> str:
        if self.horizon_s is None:
            how = "whole runs (single shooting)"
        else:
            how = f"segments of {self.horizon_s:.3g} s (multiple shooting, independent windows)"
        why = "set by --horizon" if self.source == "option" else (
            f"the model's predictability horizon ({ERROR_FACTOR:g} x the noise) on the data")
        rate = ""
        if self.fit_rate_hz and self.data_rate_hz and self.data_rate_hz > 1.01 * self.fit_rate_hz:
            rate = f"; fitted at {self.fit_rate_hz:g} Hz (data at {self.data_rate_hz:g} Hz, decimated)"
        return f"horizon: {how}, {why}{rate}"


def predictability_horizon(structure: ModelStructure, values: dict[str, float], runs: list[RunData],
                           level_rad2: float, factor: float = ERROR_FACTOR, starts_per_run: int = STARTS_PER_RUN,
                           min_horizon_s: float = 0.25) -> dict:
    """Longest window [s] over which the model, its state fitted to the window, stays at the error level.

    ``runs`` are whole runs (``prepare_runs`` without a horizon). Candidate horizons double
    from ``min_horizon_s`` to the longest run; for each, from ``starts_per_run`` starts per
    run, the initial state is fitted to the whole window (warm-started from the previous,
    shorter window: a continuation that follows a chaotic trajectory as far as it can) and
    the window's RMS angle error is taken. A horizon is accepted while WINDOW_QUANTILE of the
    windows keep their RMS <= factor x sqrt(level_rad2). Returns ``{"horizon_s" (None: whole
    runs), "tried": [{"horizon_s", "rms_rad"}], "threshold_rad"}``."""
    threshold = factor * float(np.sqrt(max(level_rad2, 1e-30)))
    offset = structure.sensor_offset(values)
    longest = max(r.duration_s for r in runs)
    models = [structure.chain_model(values, r.u_t, r.u_full, r.switch_s, r.levels) for r in runs]
    starts = [(k, int(a)) for k, r in enumerate(runs)
              for a in np.linspace(0, 0.6 * r.n_samples, starts_per_run, endpoint=False)]
    guesses = {key: _guess(runs[key[0]], key[1]) for key in starts}
    tried, accepted, h = [], None, min_horizon_s
    while True:
        h_eff = min(h, longest)
        rms = []
        for key in starts:
            run = runs[key[0]]
            a = key[1]
            b = int(np.searchsorted(run.t, run.t[a] + h_eff, side="right"))
            if b - a < 8:
                continue
            t, psi = run.t[a:b], run.psi[a:b]
            fit = fit_state_growing if len(tried) == 0 else fit_initial_state
            x0 = fit(models[key[0]], t, psi, guesses[key], offset, h_eff)
            guesses[key] = x0
            try:
                sim = integrate(models[key[0]], x0, t, rtol=1e-9, atol=1e-11, max_steps=2_000_000).psi
                rms.append(float(np.sqrt(np.mean((sim + offset - psi) ** 2))))
            except IntegrationError:
                rms.append(float("inf"))
        med = float(np.quantile(rms, WINDOW_QUANTILE)) if rms else float("inf")
        tried.append({"horizon_s": h_eff, "rms_rad": med})
        if not med <= threshold:
            break
        accepted = h_eff
        if h_eff >= longest:
            break
        h *= 2.0
    whole = accepted is not None and accepted >= longest
    return {"horizon_s": None if whole else (accepted or min_horizon_s), "tried": tried, "threshold_rad": threshold,
            "whole_runs": whole}


def _warm_start(runs: list[RunData], previous) -> list[bool]:
    """Start each new segment from the previous stage's fitted state of the segment that began
    at the same instant (horizons double from one stage to the next, so boundaries align):
    a chaotic record followed over a longer window needs the state the shorter fit found.
    Returns, per run, whether it was warm-started."""
    n = previous.structure.n
    fitted = {(r.parent, round(float(r.t[0]), 9)): x[: 2 * n] for r, x in zip(previous.problem.runs, previous.x0s)}
    done = []
    for run in runs:
        x = fitted.get((run.parent, round(float(run.t[0]), 9)))
        if x is not None:
            run.x0 = np.concatenate([x, run.x0[2 * n:]])
        done.append(x is not None)
    return done


def fit_segment_states(structure: ModelStructure, values: dict[str, float], runs: list[RunData],
                       which: list[bool] | None = None) -> None:
    """Replace each segment's data estimate of its initial state by the state-only fit of the
    current model to the whole segment (``ic_window.fit_initial_state``), in place.

    The joint fit then starts where every segment already follows its data as well as the
    model allows: from the data's cubic estimate, a fast segment (a rotating link, a swing
    through the top) can set off on another branch and cost the shared parameters tens of
    iterations. ``which``: only the runs marked True (default all)."""
    offset = structure.sensor_offset(values)
    n = structure.n
    for k, run in enumerate(runs):
        if which is not None and not which[k]:
            continue
        model = structure.chain_model(values, run.u_t, run.u_full, run.switch_s, run.levels)
        x = fit_state_growing(model, run.t, run.psi, run.x0, offset, run.duration_s)
        run.x0 = np.concatenate([x, run.x0[2 * n:]])


def fit_state_growing(model, t: np.ndarray, psi: np.ndarray, x_guess: np.ndarray, offset_rad: np.ndarray,
                      window_s: float) -> np.ndarray:
    """``fit_initial_state`` over window_s [s], reached by windows doubling from 5 sample
    intervals: a continuation that keeps the state on the data's branch when the chain moves
    fast between samples (a link whirling at tens of rad/s at 100 Hz), where one fit over the
    whole window from the data's cubic estimate lands on another branch."""
    dt = float(np.median(np.diff(t[: min(t.size, 64)])))
    x, w = np.asarray(x_guess, float), 5.0 * dt
    while w < window_s:
        x = fit_initial_state(model, t, psi, x, offset_rad, w)
        w *= 2.0
    return fit_initial_state(model, t, psi, x, offset_rad, window_s)


def _guess(run: RunData, a: int) -> np.ndarray:
    """A state guess at sample a of a decimated run: the run's estimate at its start, else a
    cubic fit through the samples around a."""
    if a == 0:
        return run.x0[: 2 * run.psi.shape[1]]
    lo, hi = max(0, a - 4), min(run.n_samples, a + 5)
    tt = run.t[lo:hi] - run.t[a]
    coef = np.polyfit(tt, run.psi[lo:hi], min(3, hi - lo - 2))
    return np.concatenate([coef[-1], coef[-2]])


def plan_stages(structure: ModelStructure, data: ExperimentSet, names: list[str] | None, sample_rate_hz: float,
                floor_rad2: float, fit: Callable[[ModelStructure, list[RunData]], "object"],
                horizon_s: float | None = None, drive_timing: str = "estimated", min_horizon_s: float | None = None,
                max_stages: int = 3, say: Callable[[str], None] | None = None):
    """Fit ``structure`` by continuation in the horizon (see the module docstring).

    ``fit(structure, runs)`` returns an ``IdentificationResult``; the structure passed on
    carries the previous stage's values. ``horizon_s`` given: one stage at that horizon.
    Returns (result, runs of the last stage, HorizonPlan)."""
    say = say or (lambda s: None)
    whole = prepare_runs(data, sample_rate_hz, names, drive_timing)
    longest = max(r.duration_s for r in whole)
    rates = dict(fit_rate_hz=float(1.0 / np.median([np.median(np.diff(r.t)) for r in whole])),
                 data_rate_hz=float(1.0 / np.median([np.median(np.diff(r.t)) for r in data.runs])))
    if min_horizon_s is None:  # enough samples that a segment's 2n (+2) unknowns take little of its data
        dt = float(np.median([np.median(np.diff(r.t)) for r in whole]))
        min_horizon_s = max(MIN_SEGMENT_SAMPLES * dt, 0.25)
    if horizon_s is not None:
        plan = HorizonPlan(None if horizon_s >= longest else float(horizon_s), "option", longest_run_s=longest,
                           **rates)
        runs = prepare_runs(data, sample_rate_hz, names, drive_timing, plan.horizon_s)
        if plan.horizon_s is not None:
            fit_segment_states(structure, structure.values(), runs)
        res = fit(structure, runs)
        plan.shifts = drive_shifts(res.problem, res.x0s)
        return res, runs, plan
    plan = HorizonPlan(None, "data", longest_run_s=longest, **rates)
    values = structure.values()
    h_prev = "start"
    res = runs = prev_runs = None
    level = floor_rad2
    for stage in range(max_stages):
        pred = predictability_horizon(structure, values, whole, level, min_horizon_s=min_horizon_s)
        stage_h = pred["horizon_s"]
        plan.stages.append({"error_level_rad": float(np.sqrt(level)), "threshold_rad": pred["threshold_rad"],
                            "tried": pred["tried"], "horizon_s": stage_h})
        if res is not None and (stage_h == h_prev or (stage_h is not None and h_prev is not None
                                                     and stage_h < 1.5 * h_prev)):
            break  # the horizon no longer grows: keep the last stage's fit
        say(f"  horizon stage {stage + 1}: " + ("whole runs" if stage_h is None else f"segments of {stage_h:.3g} s")
            + f" (prediction within {pred['threshold_rad']:.2g} rad)")
        runs = prepare_runs(data, sample_rate_hz, names, drive_timing, stage_h, plan.shifts)
        warm = _warm_start(runs, res) if res is not None else [False] * len(runs)
        if stage_h is not None:
            fit_segment_states(structure, values, runs, [not w for w in warm])
        new = fit(structure, runs)
        if res is not None and new.fcr > GROWTH_TOLERANCE * max(res.fcr, floor_rad2):
            plan.stages[-1]["rejected_fcr"] = new.fcr
            say(f"  the fit over {'whole runs' if stage_h is None else f'{stage_h:.3g} s'} is worse "
                f"(F_cr {new.fcr:.3e} vs {res.fcr:.3e}): keeping the shorter horizon")
            runs = prev_runs
            break
        res, prev_runs = new, runs
        structure = res.structure
        values = res.values
        level = max(floor_rad2, res.fcr)
        fitted = drive_shifts(res.problem, res.x0s)
        plan.shifts = {k: plan.shifts.get(k, 0.0) + v for k, v in fitted.items()}
        whole = prepare_runs(data, sample_rate_hz, names, drive_timing, None, plan.shifts)
        plan.horizon_s = stage_h
        if stage_h is None:
            break
        h_prev = stage_h
    return res, runs, plan
