"""`close-loop`: identify, read the residual, add the missing effect that explains it, repeat.

0. Hold out the later ``validation_fraction`` (default 1/4) of every run (``validation``):
   effects are accepted on what the fit did not see.
1. Fit the base structure (the config's, or the equation-error start from the data) by
   continuation in the shooting horizon (``shooting.plan_stages``: short segments first,
   longer while the model's predictions stay near its error level; whole runs for a
   periodic rig, a few Lyapunov times for a chaotic one), with the drive's switch instants
   estimated from the record and their timing fitted per run; if the runs ended in
   segments, a fit over whole runs is kept instead when it predicts most validation parts
   better (``whole_run_check``); estimate the noise floor
   from the data alone (``residuals.noise_floor``: the F_cr a perfect model would reach).
   Every comparison with the floor uses floor x (1 - unknowns / residuals), what a perfect
   model reaches when each segment's state absorbs part of the noise.
2. If F_cr <= ``floor_factor`` x floor, stop: verdict ``none``.
3. Rank every library term not in the model by how much of the excess residual it
   explains: each candidate model is re-fitted for a few iterations from the current fit
   (warm start, candidates in parallel processes), and
       score = (F_cr - F_cr,candidate) / (F_cr - floor),
   the measured share of the excess above the noise floor. (A linearised score test at
   zero amplitude is cheaper but was found to mislead: once the base fit has bent other
   parameters to mimic the missing term, every candidate's predicted share was ~0.3.)
4. Re-fit the best candidate from five starts — the current fit, and the prior model's
   values with the new term at its screened value, at 'off' and at 10 and 100 x its typical
   size (the base fit may have bent T, c, eps to mimic the missing term and trap a warm
   start in a local minimum; a short screening fit from 'off' may stall far below a large
   true size) — each briefly, the best to convergence; keep it if it explains at least ``min_share`` of the
   excess or lowers F_cr by at least ``min_drop`` (relative; on real data the floor may be
   out of reach, and a 10 % drop over thousands of samples is no accident) *and* it lowers
   the held-out prediction error (state fitted to the first ``ic_window_s`` of each
   held-out window, the next horizon scored); else stop.
   Once a second term is in, every earlier one is re-tested by a fit without it
   (``drop_redundant``, the backward step of stepwise regression) and goes if it is no
   longer needed; a term so removed is not offered again.
   When no library term is kept, ``discovery`` searches the weak-form residual over the
   dictionary of candidate terms; its best proposal is re-fitted the same way and kept on
   the same tests (``discovery_round``).
5. Verdict: ``effect_found`` if the effects added bring F_cr to <= floor_factor x floor;
   otherwise ``unexplained``, with the residual localised (link, state variable) and
   any partial improvement reported but not claimed as the missing physics.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..config import ChainConfig
from ..data import ExperimentSet
from ..residuals import state_bins
from .fitting import (
    IdentificationResult,
    build_structure,
    fit_structure,
    print_progress,
)
from .discovery import DiscoveryResult, DiscoverySettings, discover
from .input_noise import input_noise_floor
from .parameters import EffectTerm, ModelStructure
from .problem import IdentificationProblem, RunData, estimate_noise_floor, prepare_runs
from .shooting import HorizonPlan, plan_stages
from .validation import LATER_FRACTION, heldout_rms, split_for_validation
from .whole_run_check import check_whole_runs


@dataclass
class CloseLoopSettings:
    floor_factor: float = 1.5
    min_share: float = 0.3
    min_drop: float = 0.1
    max_effects: int = 3
    max_iterations: int = 40
    screen_iterations: int = 4
    workers: int = 2
    #: shooting horizon [s]; None: chosen from the data (``shooting``)
    horizon_s: float | None = None
    #: "estimated" (switches inside the sample intervals) or "zoh"
    drive_timing: str = "estimated"
    #: later fraction of every run held out for validation inside the loop (0: none)
    validation_fraction: float = 0.25
    ic_window_s: float = 0.05
    #: when no library term is kept, search the weak-form residual over the dictionary
    #: (``discovery``) and re-fit its proposals
    discover: bool = True
    discovery: DiscoverySettings = field(default_factory=DiscoverySettings)


@dataclass
class CloseLoopResult:
    base: IdentificationResult
    final: IdentificationResult
    accepted: list[EffectTerm]
    verdict: str
    noise_floor: float
    rounds: list[dict] = field(default_factory=list)
    localisation: dict | None = None
    partial: list[EffectTerm] = field(default_factory=list)
    seconds: float = 0.0
    #: how the runs were cut for fitting (``shooting.HorizonPlan``)
    plan: HorizonPlan | None = None
    #: held-out RMS [rad] of the base and final models (None without validation)
    heldout_before: float | None = None
    heldout_after: float | None = None
    #: noise floor x (1 - unknowns / residuals): what a perfect model reaches with these unknowns [rad^2]
    floor_with_unknowns: float | None = None
    #: how the validation part was taken (``validation.split_for_validation``)
    validation_protocol: str = LATER_FRACTION
    #: torque rigs: what the recorded torques' noise adds to the floor [rad^2] (``input_noise``),
    #: and that noise per joint [N m]
    input_noise_floor: float = 0.0
    torque_noise_sigma_nm: list[float] = field(default_factory=list)

    def effects_summary(self) -> str:
        """The effects of the final model as the verdict words them: those added ("a, b");
        below the floor none is claimed, and the partial improvements kept in
        final_model.yaml are named as such."""
        if self.accepted:
            return ", ".join(t.label() for t in self.accepted)
        if self.partial:
            return "none claimed; kept as partial improvements: " + ", ".join(t.label() for t in self.partial)
        return "none"


#: close-loop's fits stop when three iterations together gain less than this (relative)
STALL_RTOL = 1e-4


def _screen_one(args: tuple) -> tuple[float, np.ndarray]:
    structure, runs, z0, iterations = args
    fit = fit_structure(structure, runs, max_iterations=iterations, z0=z0, uncertainty=False, stall_rtol=STALL_RTOL)
    return fit.fcr, fit.fit.z


def _pool_map(fn, jobs: list, workers: int) -> list:
    from mbs_pendulum.executors import map_tasks
    from mbs_pendulum.progress import bar

    b = bar(len(jobs), "  re-fits")
    try:
        return map_tasks(fn, [(j,) for j in jobs], max(int(workers), 1), progress=lambda done, total: b.update(1))
    finally:
        b.close()


#: decades above its typical size at which a new term's amplitude also starts the re-fit
AMPLITUDE_DECADES = (1, 2)


def amplitude_starts(structure: ModelStructure, term: EffectTerm, base: dict[str, float]) -> list[dict[str, float]]:
    """``base`` with the new term's amplitude coefficients at 10 and 100 x their typical size
    (within their bounds): a coarse scan over the term's size. A short screening fit from
    'off' can stall far below a large true value (a 40 ms motor lag from 0.1 ms)."""
    from ..effects import REGISTRY

    effect = REGISTRY[term.name]
    if effect.per_record:  # an offset per record: its size is not one scale to scan
        return []
    names = [effect.parameter_name(c, term.index) for c in effect.coefficients if c.amplitude]
    out = []
    for k in AMPLITUDE_DECADES:
        start = dict(base)
        for name in names:
            p = structure.parameter(name)
            start[name] = min(p.scale * 10.0 ** k, p.upper)
        if all(start[n] != base[n] for n in names):
            out.append(start)
    return out


def refit_from_starts(current: IdentificationResult, prior: dict[str, float], cand: dict,
                      runs: list[RunData], iterations: int, workers: int) -> IdentificationResult:
    """Full re-fit of a candidate from its screened point, and from the prior values with the
    new term at its screened value, at 'off' and at 10 and 100 x its typical size: each start
    fitted for a quarter of the iterations (in parallel), the best one then to convergence."""
    s = cand["structure"]
    prob = IdentificationProblem(s, runs, current.problem.estimate_initial_conditions)
    screened, _ = prob.unpack(cand["z"])
    # the prior's base parameters with the screened effect values, and with the effects off
    start_prior = {**screened, **{k: v for k, v in prior.items() if k in screened}}
    start_off = {**s.values(), **{k: v for k, v in prior.items() if k in screened}}
    start_off.update({p.name: p.value for p in s.term_parameters(cand["term"])})
    values = [start_prior, start_off] + amplitude_starts(s, cand["term"], start_off)
    starts = [cand["z"]] + [prob.pack(v, current.x0s) for v in values]
    results = _pool_map(_screen_one, [(s, runs, z, max(iterations // 4, 4)) for z in starts], workers)
    f, z = min(results, key=lambda fz: fz[0])
    return fit_structure(s, runs, max_iterations=iterations, z0=z, stall_rtol=STALL_RTOL)


def screen_terms(current: IdentificationResult, runs: list[RunData], candidates: list[EffectTerm],
                 floor: float, iterations: int, workers: int) -> list[dict]:
    """Short warm-started re-fits of every candidate; sorted by the measured share explained."""
    jobs = []
    for term in candidates:
        s = current.structure.with_term(term)
        prob = IdentificationProblem(s, runs, current.problem.estimate_initial_conditions)
        jobs.append((s, runs, prob.pack(s.values(), current.x0s), iterations))
    results = _pool_map(_screen_one, jobs, workers)
    excess = max(current.fcr - floor, 1e-300)
    out = []
    for term, job, (f, z) in zip(candidates, jobs, results):
        out.append({"name": term.name, **term.to_json(), "score": float((current.fcr - f) / excess),
                    "fcr": float(f), "term": term, "structure": job[0], "z": z})
    return sorted(out, key=lambda d: -d["score"])


def drop_redundant(current: IdentificationResult, current_held: float | None, accepted: list[EffectTerm],
                   runs: list[RunData], floor_target: float, max_rise: float, iterations: int,
                   heldout) -> tuple[IdentificationResult, float | None, list[dict], list[EffectTerm]]:
    """Stepwise regression's backward step: after a term enters, every earlier term is
    re-tested by a re-fit without it (warm, from the current values). A term goes if the
    model without it still reaches the floor target, or if its F_cr rises by less than
    ``max_rise`` (relative) and its held-out error is no worse. Two library terms can mimic
    one another over short horizons (a sensor offset on link 1 and a constant drive torque
    tilt the same equilibrium); the first one in may be the wrong one, and a model holding
    both can sit in a local minimum of their near-collinear pair.

    Returns the (possibly reduced) fit, its held-out error, one record per test and the
    terms removed (``accepted`` is updated in place).
    """
    tests, removed = [], []
    for term in list(accepted[:-1]):
        s = current.structure.without_term(term)
        prob = IdentificationProblem(s, runs, current.problem.estimate_initial_conditions)
        z0 = prob.pack(current.values, current.x0s)
        fit = fit_structure(s, runs, max_iterations=iterations, z0=z0, stall_rtol=STALL_RTOL)
        held = heldout(fit)
        held_ok = held is None or current_held is None or held <= current_held
        drop = fit.fcr <= floor_target or (fit.fcr <= (1.0 + max_rise) * current.fcr and held_ok)
        tests.append({"term": term.to_json(), "fcr_without": fit.fcr, "fcr_with": current.fcr,
                      "heldout_rms_without": held, "dropped": bool(drop)})
        if drop:
            accepted.remove(term)
            removed.append(term)
            current, current_held = fit, held
    return current, current_held, tests, removed


def discovery_round(current: IdentificationResult, prior: dict[str, float], runs: list[RunData],
                    eq_runs: list[RunData], settings: "CloseLoopSettings", exclude: list[EffectTerm],
                    say) -> tuple[dict | None, IdentificationResult | None, DiscoveryResult]:
    """Discovery (``discovery.discover``) on the current fit's equation error; its proposals
    are screened from their regression coefficients (in parallel) and the best is re-fitted
    from five starts as a library term is. Returns (candidate, fit, discovery result); the
    candidate is None when nothing was proposed."""
    try:
        found = discover(current.structure, current.values, eq_runs, exclude, settings.discovery)
    except ValueError as exc:  # e.g. no run long enough for one window of the weak form
        say(f"  discovery skipped: {exc}")
        return None, None, DiscoveryResult([], 0, 0.0, [f"skipped: {exc}"])
    props = found.proposals
    say("  discovery: " + (", ".join(f"{c.expression()} (inclusion {c.inclusion:.2f}, {100 * c.explained:.0f} %)"
                                     for c in props) or "no term of the dictionary is proposed"))
    if not props:
        return None, None, found
    jobs = []
    for c in props:
        s = current.structure.with_term(c.term)
        prob = IdentificationProblem(s, runs, current.problem.estimate_initial_conditions)
        start = s.values()
        for p in s.term_parameters(c.term):
            q = s.parameter(p.name)
            start[p.name] = float(np.clip(c.coefficient_nm, q.lower, q.upper))
        jobs.append((s, runs, prob.pack(start, current.x0s), settings.screen_iterations))
    results = _pool_map(_screen_one, jobs, settings.workers)
    k = int(np.argmin([f for f, _ in results]))
    cand = {"term": props[k].term, "structure": jobs[k][0], "z": results[k][1], "fcr": results[k][0]}
    fit = refit_from_starts(current, prior, cand, runs, settings.max_iterations, settings.workers)
    return cand, fit, found


def localise(res: IdentificationResult, runs: list[RunData]) -> dict:
    """Where the residual lives: per-link share of the squared residual, and the (link,
    state variable) whose bin means explain most of it."""
    series = res.problem.per_run(res.fit.z)
    n = res.structure.n
    sq = np.zeros(n)
    best = {"structure": -1.0}
    for s, run in zip(series, runs):
        e = s["residual"]
        sq += np.nansum(e**2, axis=0)
        dt = float(np.median(np.diff(run.t)))
        omega = np.gradient(s["psi_model"], dt, axis=0)
        period = 1.0 / run.frequency_hz if run.frequency_hz and run.u is not None else None
        bins = state_bins(run.t, s["psi_model"], omega, run.u, e, period)
        for link_key, per_var in bins.get("structure", {}).items():
            for var, score in per_var.items():
                if score is not None and np.isfinite(score) and score > best["structure"]:
                    best = {"structure": float(score), "link": link_key, "variable": var, "run": run.name}
    share = sq / max(sq.sum(), 1e-300)
    return {"link_share": [float(x) for x in share], "worst_link": int(np.argmax(share)) + 1, "state": best}


def close_loop(cfg: ChainConfig, data: ExperimentSet, settings: CloseLoopSettings | None = None,
               quiet: bool = False, run_names: list[str] | None = None) -> CloseLoopResult:
    settings = settings or CloseLoopSettings()
    t_start = time.perf_counter()
    say = (lambda *a: None) if quiet else (lambda *a: print(*a, flush=True))
    structure, notes = build_structure(cfg, data)
    rate = cfg.spec.identification.sample_rate_hz
    fit_data, held_data, protocol = split_for_validation(data, settings.validation_fraction, run_names)
    whole = prepare_runs(fit_data, rate, None, settings.drive_timing)
    floor = estimate_noise_floor(whole)
    progress = None if quiet else print_progress("  base ")
    say(f"close-loop: {len(whole)} runs for the fit (validation: {protocol}, {100 * settings.validation_fraction:.0f} %), "
        f"noise floor {floor:.3e} rad^2; fitting the base model")
    prior = structure.values()
    def fit(s, r, **options):
        return fit_structure(s, r, max_iterations=settings.max_iterations, progress=progress, stall_rtol=STALL_RTOL,
                             **options)

    base, runs, plan = plan_stages(structure, fit_data, None, rate, floor, fit, settings.horizon_s,
                                   settings.drive_timing, say=say)
    # whole runs vs segments is asked only of validation parts that are whole runs: a later
    # quarter of a run cannot judge a model meant to be simulated over the whole of it
    if settings.horizon_s is None and held_data.runs and plan.horizon_s is not None and protocol != LATER_FRACTION:
        base, plan, check = check_whole_runs(base, plan, fit_data, held_data, rate, settings.drive_timing,
                                             settings.ic_window_s, fit, say)
        plan.whole_run_check = check
        runs = base.problem.runs
    notes = notes + [plan.describe()]
    base.notes = notes
    held_runs = []
    if held_data.runs:
        held_runs = prepare_runs(held_data, rate, None, settings.drive_timing,
                                 plan.runs_horizon(settings.ic_window_s))

    def heldout(res: IdentificationResult) -> float | None:
        return heldout_rms(res.structure, res.values, held_runs, settings.ic_window_s) if held_runs else None

    base_held = heldout(base)
    # the F_cr a perfect model reaches with this many unknowns (each segment's state absorbs
    # some noise): floor x (1 - unknowns / residuals), plus on a torque rig what the recorded
    # torque's own noise leaves in the angles (``input_noise``): the reference of every test below
    m, p = base.problem.n_residuals, base.problem.n_unknowns
    input_floor, torque_sigma = input_noise_floor(base.structure, base.values, runs, base.x0s)
    floor_eff = floor * max(1.0 - p / m, 0.05) + input_floor
    if input_floor > 0:
        say(f"  the recorded torques' noise ({', '.join(f'{x:.3g}' for x in torque_sigma)} N m) leaves "
            f"{input_floor:.3e} rad^2 in the angles of a perfect model: floor {floor_eff:.3e} rad^2 in all")
    current, current_held = base, base_held
    accepted: list[EffectTerm] = []
    rounds: list[dict] = []
    dropped: list[EffectTerm] = []  # a term the backward step removed is not offered again
    eq_runs: list[RunData] = []  # the fitted runs whole at full rate, prepared when discovery first runs
    rejected_discovered: list[EffectTerm] = []

    def judge(fit: IdentificationResult, fit_held: float | None) -> tuple[float, float, bool, bool]:
        excess = current.fcr - floor_eff
        share = (current.fcr - fit.fcr) / excess if excess > 0 else 0.0
        drop = 1.0 - fit.fcr / current.fcr
        held_ok = fit_held is None or current_held is None or fit_held < current_held
        return share, drop, held_ok, bool((share >= settings.min_share or drop >= settings.min_drop) and held_ok)

    while len(accepted) < settings.max_effects and current.fcr > settings.floor_factor * floor_eff:
        candidates = [t for t in current.structure.candidate_terms() if t not in dropped]
        record: dict = {"fcr_before": current.fcr, "heldout_rms_before": current_held, "ranked": []}
        kept, term = False, None
        if candidates:
            ranked = screen_terms(current, runs, candidates, floor_eff, settings.screen_iterations, settings.workers)
            say(f"  F_cr {current.fcr:.3e} = {current.fcr / floor:.2f} x floor; best: " +
                ", ".join(f"{d['term'].label()} {d['score']:.2f}" for d in ranked[:5]))
            cand = ranked[0]
            fit = refit_from_starts(current, prior, cand, runs, settings.max_iterations, settings.workers)
            fit_held = heldout(fit)
            say(f"    + {cand['term'].label()}: F_cr {fit.fcr:.3e}" +
                ("" if fit_held is None else f", held-out RMS {current_held:.3e} -> {fit_held:.3e} rad"))
            share, drop, held_ok, kept = judge(fit, fit_held)
            record.update({"ranked": [{k: v for k, v in d.items() if k not in ("term", "structure", "z")}
                                      for d in ranked],
                           "chosen": cand["term"].to_json(), "fcr_chosen": fit.fcr, "explained_share": share,
                           "fcr_drop": drop, "heldout_rms_after": fit_held, "kept": kept})
            term = cand["term"]
            if not kept:
                say(f"  {cand['term'].label()}: {100 * share:.0f} % of the excess, F_cr {100 * drop:.0f} % lower"
                    + ("" if held_ok else ", held-out error not lower") + ": not kept")
        if not kept and settings.discover:
            eq_runs = eq_runs or prepare_runs(fit_data, None, None, settings.drive_timing)
            dcand, dfit, found = discovery_round(current, prior, runs, eq_runs, settings,
                                                 rejected_discovered, say)
            record["discovery"] = found.to_json()
            if dcand is not None:
                dheld = heldout(dfit)
                share, drop, held_ok, kept = judge(dfit, dheld)
                say(f"    + {dcand['term'].label()}: F_cr {dfit.fcr:.3e}" +
                    ("" if dheld is None else f", held-out RMS {current_held:.3e} -> {dheld:.3e} rad") +
                    ("" if kept else ": not kept"))
                record.update({"chosen": dcand["term"].to_json(), "fcr_chosen": dfit.fcr, "explained_share": share,
                               "fcr_drop": drop, "heldout_rms_after": dheld, "kept": kept})
                record["discovery"]["refit"] = {"term": dcand["term"].to_json(), "fcr": dfit.fcr,
                                                "heldout_rms": dheld, "kept": kept}
                if kept:
                    fit, fit_held, term = dfit, dheld, dcand["term"]
                else:
                    rejected_discovered.append(dcand["term"])
        rounds.append(record)
        if not kept:
            break
        accepted.append(term)
        current, current_held = fit, fit_held
        say(f"  added {term.label()}: F_cr {current.fcr:.3e} ({current.fcr / floor:.2f} x floor)")
        if len(accepted) > 1:
            current, current_held, tests, removed = drop_redundant(current, current_held, accepted, runs,
                                                          settings.floor_factor * floor_eff, settings.min_drop / 2,
                                                          settings.max_iterations, heldout)
            rounds[-1]["backward"] = tests
            for t in tests:
                say(f"    without {t['term']}: F_cr {t['fcr_without']:.3e}" +
                    (" -> removed" if t["dropped"] else " -> kept"))
            dropped += removed
        current.notes = notes
    explained = current.fcr <= settings.floor_factor * floor_eff
    if not accepted:
        verdict = "none" if explained else "unexplained"
    else:
        verdict = "effect_found" if explained else "unexplained"
    loc = None if explained else localise(current, runs)
    partial = [] if explained else list(accepted)
    return CloseLoopResult(base, current, accepted if explained else [], verdict, floor, rounds, loc, partial,
                           time.perf_counter() - t_start, plan, base_held, current_held, floor_eff, protocol,
                           input_floor, [float(x) for x in torque_sigma])
