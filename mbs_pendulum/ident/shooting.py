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
(single shooting); chaotic ones stay at a few Lyapunov times. The window and segment fits
are independent of each other and run in threads (``mbs_pendulum.threads``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from analytic import IntegrationError, integrate

from ..data import ExperimentSet
from ..threads import serial_blas, thread_map
from .ic_window import fit_initial_state, fit_initial_state_rms
from .parameters import ModelStructure
from .problem import IdentificationProblem, RunData, drive_shifts, prepare_runs

ERROR_FACTOR = 2.0
STARTS_PER_RUN = 8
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
    #: per run: its horizon [s] (None: the whole run); empty when one horizon holds for all
    per_run_s: dict[str, float | None] = field(default_factory=dict)
    #: the validation parts' verdict on whole runs vs segments (``whole_run_check``)
    whole_run_check: dict | None = None
    longest_run_s: float = 0.0
    #: the fitting rate and the data's own rate [Hz]
    fit_rate_hz: float | None = None
    data_rate_hz: float | None = None
    #: per run: the drive timing shifts [s] of its two switch groups, fitted (``problem.drive_shifts``)
    shifts: dict[str, np.ndarray] = field(default_factory=dict)

    def to_json(self) -> dict:
        return {"horizon_s": self.horizon_s, "source": self.source, "stages": self.stages,
                "horizon_per_run_s": self.per_run_s or None, "whole_run_check": self.whole_run_check,
                "longest_run_s": self.longest_run_s, "fit_rate_hz": self.fit_rate_hz,
                "data_rate_hz": self.data_rate_hz,
                "drive_shifts_s": {k: [float(x) for x in v] for k, v in self.shifts.items()},
                "segments": "whole runs" if self.horizon_s is None else "independent windows"}

    def runs_horizon(self, extra_s: float = 0.0) -> float | None | dict[str, float | None]:
        """What ``prepare_runs(horizon_s=...)`` takes to cut the runs as this plan did, each
        horizon lengthened by extra_s [s] (e.g. an initial-state window before it)."""
        if self.per_run_s:
            return {k: None if v is None else v + extra_s for k, v in self.per_run_s.items()}
        return None if self.horizon_s is None else self.horizon_s + extra_s

    def describe(self) -> str:
        if self.per_run_s and len(set(self.per_run_s.values())) > 1:
            how = describe_horizons(self.per_run_s) + " (multiple shooting, independent windows; per run)"
        elif self.horizon_s is None:
            how = "whole runs (single shooting)"
        else:
            how = f"segments of {self.horizon_s:.3g} s (multiple shooting, independent windows)"
        why = "set by --horizon" if self.source == "option" else (
            ("whole runs predict most validation parts better than the predictability horizon's segments, "
             "by more than one standard error")
            if self.source == "validation" else
            f"the model's predictability horizon ({ERROR_FACTOR:g} x the noise) on the data")
        rate = ""
        if self.fit_rate_hz and self.data_rate_hz and self.data_rate_hz > 1.01 * self.fit_rate_hz:
            rate = f"; fitted at {self.fit_rate_hz:g} Hz (data at {self.data_rate_hz:g} Hz, decimated)"
        return f"horizon: {how}, {why}{rate}"


def predictability_horizon(structure: ModelStructure, values: dict[str, float], runs: list[RunData],
                           level_rad2: float, factor: float = ERROR_FACTOR, starts_per_run: int = STARTS_PER_RUN,
                           min_horizon_s: float = 0.25, jacobian: str = "auto",
                           states: dict[tuple[str, float, float], np.ndarray] | None = None) -> dict:
    """Longest window [s] over which the model, its state fitted to the window, stays at the
    error level — for each run.

    ``runs`` are whole runs (``prepare_runs`` without a horizon). Candidate horizons double
    from ``min_horizon_s`` to the longest run; for each, from ``starts_per_run`` starts per
    run, the initial state is fitted to the whole window (warm-started from the previous,
    shorter window: a continuation that follows a chaotic trajectory as far as it can) and
    the window's RMS angle error is taken. A run keeps a horizon while every one of its
    windows keeps its RMS <= factor x sqrt(level_rad2): a periodic run of a good model goes
    whole while a chaotic one of the same set stays at a few Lyapunov times. A window that a
    longer horizon leaves unchanged (both clipped at the run's end) is fitted once.

    ``states``: the windows' fitted states [rad, rad/s] by ``window_key`` from an earlier
    call (the previous stage's model), read as each window's guess in place of the
    continuation's and updated with this call's fits: between two stages of ``plan_stages``
    the model moves little, and a window started from its own earlier fit needs neither the
    growing pre-fits nor most of its iterations.

    Returns ``{"per_run": {run name: horizon [s] or None (the whole run)}, "horizon_s": the
    shortest of them (None: every run whole), "tried": [{"horizon_s", "rms_rad" (the
    WINDOW_QUANTILE quantile over the windows of the runs still tested), "runs_within"}],
    "threshold_rad", "whole_runs", "states": this call's fitted window states by
    ``window_key``}``.
    """
    threshold = factor * float(np.sqrt(max(level_rad2, 1e-30)))
    offsets = [structure.sensor_offset(values, r.record) for r in runs]
    longest = max(r.duration_s for r in runs)
    parts = structure.chain_parts(values)
    models = [structure.model_for(values, r, parts) for r in runs]
    starts = {k: [int(a) for a in np.linspace(0, 0.6 * r.n_samples, starts_per_run, endpoint=False)]
              for k, r in enumerate(runs)}
    guesses = {(k, a): _guess(runs[k], a) for k, aa in starts.items() for a in aa}
    accepted: dict[int, float | None] = {k: None for k in starts}
    open_runs = set(starts)
    earlier = {} if states is None else dict(states)
    done: dict[tuple[int, int, int], tuple[np.ndarray, float]] = {}  # (k, a, b): this model's fit
    fitted: dict[tuple[str, float, float], np.ndarray] = {}
    tried, h = [], min_horizon_s
    while open_runs:
        h_eff = min(h, longest)
        pooled = []
        windows = [(k, a, int(np.searchsorted(runs[k].t, runs[k].t[a] + h_eff, side="right")))
                   for k in sorted(open_runs) for a in starts[k]]
        windows = [(k, a, b) for k, a, b in windows if b - a >= 8]

        def window_fit(kab: tuple[int, int, int]) -> tuple[np.ndarray, float]:
            k, a, b = kab
            t, psi = runs[k].t[a:b], runs[k].psi[a:b]
            prior = earlier.get(window_key(runs[k].name, t))
            fit = fit_state_growing_rms if not tried and prior is None else fit_initial_state_rms
            guess = guesses[(k, a)] if prior is None else prior
            x0, rms = fit(models[k], t, psi, guess, offsets[k], h_eff, jacobian=jacobian)
            if rms is not None:  # the fit's last residual: the window's error at x0
                return x0, rms
            try:
                sim = integrate(models[k], x0, t, rtol=1e-9, atol=1e-11, max_steps=2_000_000).psi
                return x0, float(np.sqrt(np.mean((sim + offsets[k] - psi) ** 2)))
            except IntegrationError:
                return x0, float("inf")

        todo = [w for w in windows if w not in done]
        done.update(zip(todo, thread_map(window_fit, todo)))
        by_run: dict[int, list[float]] = {k: [] for k in open_runs}
        for k, a, b in windows:
            x0, e = done[(k, a, b)]
            guesses[(k, a)] = x0
            by_run[k].append(e)
            fitted[window_key(runs[k].name, runs[k].t[a:b])] = x0
        for k in sorted(open_runs):
            run, rms = runs[k], by_run[k]
            pooled += rms
            if not (rms and max(rms) <= threshold):
                open_runs.discard(k)  # this run's horizon stays at the last accepted
            else:
                accepted[k] = h_eff
                if h_eff >= run.duration_s:
                    open_runs.discard(k)
        tried.append({"horizon_s": h_eff, "rms_rad": float(np.quantile(pooled, WINDOW_QUANTILE)) if pooled
                      else float("inf"), "runs_within": sum(1 for k in accepted if accepted[k] == h_eff)})
        if h_eff >= longest:
            break
        h *= 2.0
    per_run = {}
    for k, run in enumerate(runs):
        hk = accepted[k] or min_horizon_s
        per_run[run.name] = None if hk >= run.duration_s else hk
    finite = [v for v in per_run.values() if v is not None]
    if states is not None:
        states.update(fitted)
    return {"per_run": per_run, "horizon_s": min(finite) if finite else None, "tried": tried,
            "threshold_rad": threshold, "whole_runs": not finite, "states": fitted}


def window_key(run_name: str, t: np.ndarray) -> tuple[str, float, float]:
    """A window's identity across stages and cuts: its run and its first and last instants [s]."""
    return run_name, round(float(t[0]), 9), round(float(t[-1]), 9)


def horizon_grows(new: dict[str, float | None], old: dict[str, float | None] | None, factor: float = 1.5) -> bool:
    """Whether some run's horizon grew by ``factor`` or more (None: the whole run, the longest)."""
    if old is None:
        return True
    for k, h in new.items():
        before = old.get(k)
        if before is None:  # already whole
            continue
        if h is None or h >= factor * before:
            return True
    return False


def _segment_key(run: RunData) -> tuple[str, float]:
    """A segment's identity across stages: its run and its first instant [s]."""
    return run.parent, round(float(run.t[0]), 9)


def warm_start(runs: list[RunData], previous, parents: set[str] | None = None) -> None:
    """Start each new segment from the previous stage's fitted state of the segment that began
    at the same instant (horizons double from one stage to the next, so boundaries align):
    a chaotic record followed over a longer window needs the state the shorter fit found.
    ``parents``: only the segments of these runs."""
    n = previous.structure.n
    fitted = {_segment_key(r): x[: 2 * n] for r, x in zip(previous.problem.runs, previous.x0s)}
    for run in runs:
        x = None if parents is not None and run.parent not in parents else fitted.get(_segment_key(run))
        if x is not None:
            run.x0 = np.concatenate([x, run.x0[2 * n:]])


def fit_segment_states(structure: ModelStructure, values: dict[str, float], runs: list[RunData],
                       jacobian: str = "auto", fitted: dict[tuple[str, float, float], np.ndarray] | None = None
                       ) -> None:
    """Replace each segment's data estimate of its initial state by the state-only fit of the
    current model to the whole segment (``ic_window.fit_initial_state``), in place.

    The joint fit then starts where every segment already follows its data as well as the
    model allows: from the data's cubic estimate, a fast segment (a rotating link, a swing
    through the top) can set off on another branch and cost the shared parameters tens of
    iterations. A warm start (``warm_start``) is the guess of the continuation.

    ``fitted``: window states [rad, rad/s] by ``window_key`` that this model's horizon test
    fitted (``predictability_horizon``'s "states"; ``plan_stages`` tests whole runs with the
    drive shifts it cuts the segments with, so the window and the segment share their drive);
    a segment that one of them covers exactly (the same run, first and last sample: a whole
    run) takes it as it is."""
    n = structure.n
    fitted = fitted or {}

    parts = structure.chain_parts(values)  # one parameter set for all segments

    def segment_fit(run: RunData) -> np.ndarray:
        known = fitted.get(window_key(run.parent, run.t))
        if known is not None:
            return known
        model = structure.model_for(values, run, parts)
        return fit_state_growing(model, run.t, run.psi, run.x0, structure.sensor_offset(values, run.record),
                                 run.duration_s, jacobian)

    for run, x in zip(runs, thread_map(segment_fit, runs)):
        run.x0 = np.concatenate([x, run.x0[2 * n:]])


def fit_state_growing(model, t: np.ndarray, psi: np.ndarray, x_guess: np.ndarray, offset_rad: np.ndarray,
                      window_s: float, jacobian: str = "auto") -> np.ndarray:
    """``fit_initial_state`` over window_s [s], reached by windows doubling from 5 sample
    intervals: a continuation that keeps the state on the data's branch when the chain moves
    fast between samples (a link whirling at tens of rad/s at 100 Hz), where one fit over the
    whole window from the data's cubic estimate lands on another branch."""
    return fit_state_growing_rms(model, t, psi, x_guess, offset_rad, window_s, jacobian)[0]


def fit_state_growing_rms(model, t: np.ndarray, psi: np.ndarray, x_guess: np.ndarray, offset_rad: np.ndarray,
                          window_s: float, jacobian: str = "auto") -> tuple[np.ndarray, float | None]:
    """``fit_state_growing`` and the window's RMS angle error [rad] at the fitted state
    (``ic_window.fit_initial_state_rms``)."""
    dt = float(np.median(np.diff(t[: min(t.size, 64)])))
    x, w = np.asarray(x_guess, float), 5.0 * dt
    while w < window_s:
        x = fit_initial_state(model, t, psi, x, offset_rad, w, jacobian=jacobian)
        w *= 2.0
    return fit_initial_state_rms(model, t, psi, x, offset_rad, window_s, jacobian=jacobian)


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
                max_stages: int = 3, say: Callable[[str], None] | None = None, jacobian: str = "auto"):
    """Fit ``structure`` by continuation in the horizon (see the module docstring).

    ``fit(structure, runs, **options)`` returns an ``IdentificationResult``; the structure
    passed on carries the previous stage's values; ``options`` (for ``fitting.fit_structure``)
    are ``continuation=True`` for a stage that another may follow (its fit may stop at a
    looser test, ``fit.provisional``), and ``z0`` and ``prior_fcr`` for the polish: a
    provisional fit that is kept is continued from its result to the caller's own test.
    ``jacobian`` ("auto" or "fd") is the one the state-only window fits use
    (``ic_window.fit_initial_state``); ``fit`` sets its own. ``horizon_s`` given: one stage
    at that horizon. Returns (result, runs of the last stage, HorizonPlan)."""
    with serial_blas():  # one level of parallelism: the window fits' threads (``threads.serial_blas``)
        return _plan_stages(structure, data, names, sample_rate_hz, floor_rad2, fit, horizon_s, drive_timing,
                            min_horizon_s, max_stages, say, jacobian)


def _plan_stages(structure, data, names, sample_rate_hz, floor_rad2, fit, horizon_s, drive_timing, min_horizon_s,
                 max_stages, say, jacobian):
    """``plan_stages``' body (its arguments as given)."""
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
            fit_segment_states(structure, structure.values(), runs, jacobian)
        res = fit(structure, runs)
        plan.shifts = drive_shifts(res.problem, res.x0s)
        return res, runs, plan
    plan = HorizonPlan(None, "data", longest_run_s=longest, **rates)
    values = structure.values()
    h_prev: dict[str, float | None] | None = None
    res = None
    level = floor_rad2
    base_shifts = dict(plan.shifts)  # the drive shifts res's runs were cut with
    window_states: dict[tuple[str, float, float], np.ndarray] = {}  # the horizon test's fits, stage to stage
    for stage in range(max_stages):
        pred = predictability_horizon(structure, values, whole, level, min_horizon_s=min_horizon_s,
                                      jacobian=jacobian, states=window_states)
        stage_h = pred["per_run"]
        plan.stages.append({"error_level_rad": float(np.sqrt(level)), "threshold_rad": pred["threshold_rad"],
                            "tried": pred["tried"], "horizon_s": pred["horizon_s"], "per_run_s": stage_h})
        if res is not None and not horizon_grows(stage_h, h_prev):
            break  # no run's horizon grows: keep the last stage's fit
        say(f"  horizon stage {stage + 1}: {describe_horizons(stage_h)} "
            f"(prediction within {pred['threshold_rad']:.2g} rad)")
        runs = prepare_runs(data, sample_rate_hz, names, drive_timing, stage_h, plan.shifts)
        if res is not None:
            warm_start(runs, res)
        fit_segment_states(structure, values, runs, jacobian, pred["states"])
        if res is not None:
            # every segment, its state fitted, at the shorter stage's parameters: a run that the
            # longer horizon makes worse (a chaotic run can pass the window test and still lose
            # some of its longer segments) goes back to its shorter horizon before the joint fit
            before = parent_fcr(res.problem, res.fit.z)
            trial = IdentificationProblem(structure, runs)
            after = parent_fcr(trial, trial.pack(values))
            worse = {k for k, f in after.items() if f > GROWTH_TOLERANCE * max(before.get(k, 0.0), floor_rad2)
                     and stage_h.get(k, 0) != h_prev.get(k, 0)}
            if worse:
                stage_h = {k: (h_prev[k] if k in worse else v) for k, v in stage_h.items()}
                plan.stages[-1]["reverted_runs"] = sorted(worse)
                plan.stages[-1]["per_run_s"] = stage_h
                say(f"    back to the shorter horizon for {', '.join(sorted(worse))}: {describe_horizons(stage_h)}")
                if not horizon_grows(stage_h, h_prev):
                    break  # nothing left to lengthen: the shorter stage's fit stands
                fitted_states = {_segment_key(r): r.x0 for r in runs}
                runs = prepare_runs(data, sample_rate_hz, names, drive_timing, stage_h, plan.shifts)
                for r in runs:
                    if r.parent not in worse:
                        r.x0 = fitted_states[_segment_key(r)]
                warm_start(runs, res, worse)
        continuation = stage < max_stages - 1
        new = fit(structure, runs, continuation=True) if continuation else fit(structure, runs)
        if res is not None and new.fcr > GROWTH_TOLERANCE * max(res.fcr, floor_rad2):
            worst = _worst_parents(new)
            plan.stages[-1]["rejected_fcr"] = new.fcr
            plan.stages[-1]["worst_runs"] = worst
            say(f"  the fit over {describe_horizons(stage_h)} is worse "
                f"(F_cr {new.fcr:.3e} vs {res.fcr:.3e}; worst: "
                + ", ".join(f"{k} {v:.2e}" for k, v in worst.items()) + "): keeping the shorter horizons")
            break
        res = new
        structure = res.structure
        values = res.values
        level = max(floor_rad2, res.fcr)
        base_shifts = dict(plan.shifts)
        plan.shifts = _add_shifts(base_shifts, drive_shifts(res.problem, res.x0s))
        whole = prepare_runs(data, sample_rate_hz, names, drive_timing, None, plan.shifts)
        finite = [v for v in stage_h.values() if v is not None]
        plan.horizon_s, plan.per_run_s = (min(finite) if finite else None), dict(stage_h)
        if not finite:
            break
        h_prev = stage_h
    if res.fit.provisional:  # the kept fit stopped at a continuation stage's test: on to the caller's own
        say("  continuing the kept stage's fit to its stopping test")
        res = fit(res.structure, res.problem.runs, z0=res.fit.z, prior_fcr=[h["fcr"] for h in res.fit.history])
        plan.shifts = _add_shifts(base_shifts, drive_shifts(res.problem, res.x0s))
    return res, res.problem.runs, plan  # the runs the kept fit was made on


def _add_shifts(base: dict[str, np.ndarray], fitted: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The drive shifts [s] of each run after a fit on runs cut with ``base``: base + fitted."""
    return {k: base.get(k, 0.0) + v for k, v in fitted.items()}


def _worst_parents(res, count: int = 3) -> dict[str, float]:
    """The runs (parents of segments) with the largest F_cr [rad^2] in a fit."""
    f = parent_fcr(res.problem, res.fit.z)
    return dict(sorted(f.items(), key=lambda kv: -kv[1])[:count])


def parent_fcr(problem: IdentificationProblem, z: np.ndarray) -> dict[str, float]:
    """F_cr [rad^2] of each run (its segments together) at the unknowns z of ``problem``."""
    sq: dict[str, list[float]] = {}
    r = problem.residuals(z)
    i = 0
    for run in problem.runs:
        m = run.n_samples * problem.n
        acc = sq.setdefault(run.parent, [0.0, 0.0])
        acc[0] += float(r[i:i + m] @ r[i:i + m])
        acc[1] += m
        i += m
    return {k: v[0] / v[1] for k, v in sq.items()}


def describe_horizons(per_run: dict[str, float | None]) -> str:
    """'whole runs', 'segments of 0.25 s' or e.g. 'segments of 0.5 s (2 runs), whole runs (4 runs)'."""
    groups: dict[float | None, int] = {}
    for h in per_run.values():
        groups[h] = groups.get(h, 0) + 1
    def one(h):
        return "whole runs" if h is None else f"segments of {h:.3g} s"
    if len(groups) == 1:
        return one(next(iter(groups)))
    order = sorted(groups, key=lambda h: float("inf") if h is None else h)
    return ", ".join(f"{one(h)} ({groups[h]} run{'s' if groups[h] > 1 else ''})" for h in order)
