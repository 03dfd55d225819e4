"""Multiple shooting on a chaotic record (issue 9, item 3): a free double pendulum swinging
from large angles, recorded with noise, identified from a start several per cent off.
Single shooting over the whole record fails (a few per cent of model error part the
trajectories within a few Lyapunov times); the horizon chosen from the data reaches the
noise floor."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from analytic import integrate
from mbs_pendulum.config import build_config
from mbs_pendulum.data import read_experiments, write_manifest, write_run_csv
from mbs_pendulum.ident.closeloop import estimate_noise_floor
from mbs_pendulum.ident.fitting import build_structure, fit_structure
from mbs_pendulum.ident.problem import prepare_runs, segment_run
from mbs_pendulum.ident import ic_window, shooting
from mbs_pendulum.ident.ic_window import window_samples
from mbs_pendulum.ident.shooting import describe_horizons, horizon_grows, plan_stages, predictability_horizon

FLOOR_FACTOR = 1.5
RATE_HZ = 100.0


def double_doc(scale: float = 1.0) -> dict:
    """A 2-link rig in physical form: moderate joint friction, as the Multi-Arm pendulum."""
    return {"name": "double", "gravity_mps2": 9.81,
            "chain": {"links": [{"mass_kg": 0.10 * scale, "com_m": 0.10, "inertia_com_kgm2": 4.5e-4 * scale,
                                 "length_m": 0.17},
                                {"mass_kg": 0.14, "com_m": 0.115 * scale, "inertia_com_kgm2": 1.25e-3,
                                 "length_m": 0.25}]},
            "resistance": {"units": "si", "convention": "per_joint", "dry_torque": [1.5e-3, 6e-4],
                           "eps_s": [60.0, 60.0], "viscous": [2.5e-4, 2e-5]},
            "forcing": {"type": "none"}}


@pytest.fixture(scope="module")
def chaotic_rig(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("chaotic")
    truth = build_config(double_doc())
    rng = np.random.default_rng(7)
    entries = []
    for k, (a, b) in enumerate(((2.2, 2.8), (-1.9, 2.6))):
        t = np.arange(0.0, 6.0 + 1e-9, 1.0 / RATE_HZ)
        psi = integrate(truth.model, np.array([a, b, 0.0, 0.0]), t, rtol=1e-11, atol=1e-13).psi
        psi = psi + rng.normal(0.0, 1e-3, psi.shape)
        write_run_csv(folder / f"swing_{k}.csv", t, psi)
        entries.append({"name": f"swing_{k}", "file": f"swing_{k}.csv", "kind": "free"})
    write_manifest(folder, 2, entries, rig="virtual chaotic double pendulum", sample_rate_hz=RATE_HZ,
                   amplitude_nm=None)
    return folder


def test_segments_cover_the_run(chaotic_rig: Path) -> None:
    run = read_experiments(chaotic_rig).runs[0]
    segs = segment_run(run, 0.7)
    assert len(segs) == 9  # 6 s / 0.7 s = 8.6: the remainder of 0.4 s is a segment of its own
    assert segs[0].t[0] == run.t[0] and segs[-1].t[-1] == run.t[-1]
    for a, b in zip(segs[:-1], segs[1:]):
        assert a.t[-1] == b.t[0]  # consecutive windows share their boundary sample


def test_chaotic_record_needs_short_horizons(chaotic_rig: Path) -> None:
    data = read_experiments(chaotic_rig)
    start = build_config(double_doc(scale=1.05))  # masses, inertia and COM 5 % off
    structure, _ = build_structure(start, data)
    assert structure.gauge == "M1"
    floor = estimate_noise_floor(prepare_runs(data, RATE_HZ))

    calls: list[tuple[dict, object]] = []

    def fit(s, runs, **options):
        res = fit_structure(s, runs, max_iterations=30, uncertainty=False, **options)
        calls.append((options, res))
        return res

    single = fit(structure, prepare_runs(data, RATE_HZ))
    assert single.fcr > 10 * floor  # single shooting is lost on the chaotic record
    calls.clear()
    res, runs, plan = plan_stages(structure, data, None, RATE_HZ, floor, fit)
    # the stages before the last may stop at the continuation's looser test (provisional);
    # the fit kept stopped at the caller's own test (the last stage's, a stage's own, or the
    # continued kept stage's, which starts from that stage's result)
    assert calls[0][0] == {"continuation": True}
    assert not res.fit.provisional, [(o.keys(), r.fit.provisional) for o, r in calls]
    for (options, r), (after, _) in zip(calls, calls[1:]):
        if r.fit.provisional and "z0" in after:
            assert np.array_equal(after["z0"], r.fit.z)
            assert after["prior_fcr"] == [h["fcr"] for h in r.fit.history]
    assert plan.source == "data" and plan.horizon_s is not None and plan.horizon_s < 3.0
    # a run in segments (with the exact sensitivity Jacobian the continuation carries the
    # milder swing whole: 3 segments + 1 run, at 0.97 x the floor)
    assert len(runs) > len(data.runs), (len(runs), plan.to_json(), res.fcr / floor)
    assert res.fcr <= FLOOR_FACTOR * floor, (res.fcr / floor, plan.to_json())


def test_horizon_test_fits_each_window_once(chaotic_rig: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Within one call a window is fitted once (a longer horizon that leaves it unchanged,
    clipped at the run's end, reuses the fit); a call given an earlier call's states starts
    every window from them: no growing pre-fits, and (least squares from the earlier
    optimum of the same window never ends worse) no run's horizon shorter."""
    data = read_experiments(chaotic_rig)
    structure, _ = build_structure(build_config(double_doc()), data)
    runs = prepare_runs(data, RATE_HZ)
    floor = estimate_noise_floor(runs)
    seen: list[tuple[int, float, int]] = []
    real = shooting.fit_initial_state_rms

    def counted(model, t, psi, guess, offset, window_s, *args, **kw):
        seen.append((id(model), float(t[0]), window_samples(t, window_s, model.n_links)))
        return real(model, t, psi, guess, offset, window_s, *args, **kw)

    monkeypatch.setattr(shooting, "fit_initial_state_rms", counted)
    monkeypatch.setattr(ic_window, "fit_initial_state_rms", counted)  # the growing pre-fits'
    states: dict = {}
    first = predictability_horizon(structure, structure.values(), runs, 4 * floor, states=states)
    assert any(t["horizon_s"] >= 2.0 for t in first["tried"])  # long windows were tested
    assert len(seen) == len(set(seen)), "a window was fitted twice by the same model"
    assert set(states) == set(first["states"]) and states
    shortest = int(0.25 * RATE_HZ) + 1  # the first level's window [samples]
    assert min(w for _, _, w in seen) < shortest  # the continuation's pre-fits
    seen.clear()
    again = predictability_horizon(structure, structure.values(), runs, 4 * floor, states=states)
    assert len(seen) == len(set(seen)) and min(w for _, _, w in seen) >= shortest  # no pre-fits

    def longest(h):
        return float("inf") if h is None else h

    assert all(longest(again["per_run"][k]) >= longest(h) for k, h in first["per_run"].items()), (first, again)


def test_per_run_horizons_cut_each_run_by_its_own(chaotic_rig: Path) -> None:
    data = read_experiments(chaotic_rig)
    names = [r.name for r in data.runs]
    per_run = {names[0]: 0.5, names[1]: None}
    runs = prepare_runs(data, 100.0, None, "zoh", per_run)
    by_parent = {n: [r for r in runs if r.parent == n] for n in names}
    assert len(by_parent[names[1]]) == 1  # None: the whole run
    assert len(by_parent[names[0]]) >= 10
    assert all(r.duration_s <= 0.75 + 1e-9 for r in by_parent[names[0]])


def test_horizon_growth_and_description() -> None:
    assert horizon_grows({"a": 0.5, "b": None}, None)
    assert horizon_grows({"a": 0.5, "b": None}, {"a": 0.25, "b": None})  # a doubled
    assert horizon_grows({"a": 0.25, "b": None}, {"a": 0.25, "b": 4.0})  # b went whole
    assert not horizon_grows({"a": 0.25, "b": None}, {"a": 0.25, "b": None})
    assert not horizon_grows({"a": 0.3, "b": None}, {"a": 0.25, "b": None})  # less than 1.5 x
    assert describe_horizons({"a": None, "b": None}) == "whole runs"
    assert describe_horizons({"a": 0.25, "b": None, "c": None}) == "segments of 0.25 s (1 run), whole runs (2 runs)"


def test_continued_fit_counts_the_provisional_iterations(chaotic_rig: Path) -> None:
    """A fit stopped at the continuation's looser stall test is provisional and no longer
    than the strict fit; continued from its result, the strict test stops it at the strict
    fit's F_cr, no later than a fit from the same point not told the iterations behind it."""
    data = read_experiments(chaotic_rig)
    structure, _ = build_structure(build_config(double_doc(scale=1.02)), data)
    runs = prepare_runs(data, RATE_HZ, horizon_s=0.5)
    loose = fit_structure(structure, runs, max_iterations=40, uncertainty=False, continuation=True)
    strict = fit_structure(structure, runs, max_iterations=40, uncertainty=False)
    assert loose.fit.provisional and not strict.fit.provisional
    assert loose.fit.iterations <= strict.fit.iterations < 40
    prior = [h["fcr"] for h in loose.fit.history]
    more = fit_structure(loose.structure, loose.problem.runs, max_iterations=40, uncertainty=False,
                         z0=loose.fit.z, prior_fcr=prior)
    assert not more.fit.provisional and more.fcr <= loose.fcr
    assert more.fcr <= 1.0001 * strict.fcr  # the continued fit reaches the strict fit's F_cr
    # the stall test counts the provisional fit's iterations: on TRF's same path from the
    # same point it fires no later than in a fit given no history, at the same F_cr then
    fresh = fit_structure(loose.structure, loose.problem.runs, max_iterations=40, uncertainty=False, z0=loose.fit.z)
    assert more.fit.iterations <= fresh.fit.iterations
    if more.fit.iterations == fresh.fit.iterations:
        assert more.fcr == fresh.fcr
