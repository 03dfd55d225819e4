"""Multistart identification: the same fit from several starting points, in parallel.

Start 0 is the configured model; start k >= 1 multiplies every free model parameter by
exp(spread * N(0, 1)) (a log-normal scatter, ``spread`` = 0.3 -> ~30 %; signs kept, clipped
into the bounds), with the initial states of the runs taken from the data. Each start is
one job of ``mbs_pendulum.executors.map_tasks`` (local processes, or Dask with a scheduler
address), fitted with the configured optimiser and iteration budget; every finished start
is appended to ``OUT/multistart.jsonl`` (one JSON line: start, F_cr [rad^2], evaluations,
seconds, the fitted model parameters and the whole fitted vector, exact through JSON), so
a rerun with ``--resume`` only fits the starts not yet done. A start cut part way is
redone from its start (no checkpoint: a fit resumed from its last iterate takes other
steps), so the resumed multistart ranks the same fits as an uninterrupted one.

``summary`` compares the finished starts: the best F_cr, how many starts reached it within
1 % (the same basin), and the relative spread of each parameter over those (a parameter
that varies between equally good fits is not determined by the data).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from .problem import IdentificationProblem, RunData

LOG = "multistart.jsonl"


def start_points(problem: IdentificationProblem, n_starts: int, spread: float = 0.3, seed: int = 0) -> list:
    """n_starts packed start vectors (module docstring)."""
    z0 = problem.pack()
    lo, hi = problem.bounds()
    m = problem.n_model
    rng = np.random.default_rng(seed)
    out = [z0.copy()]
    for _ in range(1, n_starts):
        z = z0.copy()
        z[:m] = z0[:m] * np.exp(spread * rng.standard_normal(m))
        span = np.where(np.isfinite(hi - lo), hi - lo, 1.0)
        z[:m] = np.clip(z[:m], lo[:m] + 1e-6 * span[:m], hi[:m] - 1e-6 * span[:m])
        out.append(z)
    return out


def fit_start(structure, runs: list[RunData], optimizer: str, max_iterations: int, estimate_ic: bool,
              z0: np.ndarray, k: int) -> dict:
    """One start (a job): fit without uncertainty; a JSON-able record."""
    from .fitting import fit_structure

    res = fit_structure(structure, runs, optimizer, max_iterations, estimate_ic, None, False,
                        None, z0=np.asarray(z0, float), uncertainty=False)
    return {"start": k, "fcr": res.fcr, "evaluations": res.fit.evaluations, "seconds": res.fit.seconds,
            "values": {p.name: res.values[p.name] for p in structure.free}, "z": res.fit.z.tolist()}


def read_log(path: Path) -> list[dict]:
    """The finished starts of OUT/multistart.jsonl."""
    from mbs_pendulum.jsonl import read_jsonl

    return read_jsonl(path)


def run_multistart(structure, runs: list[RunData], optimizer: str, max_iterations: int, estimate_ic: bool,
                   out: Path, n_starts: int, spread: float = 0.3, seed: int = 0, workers: int | None = None,
                   scheduler: str | None = None, resume: bool = False, quiet: bool = False) -> list[dict]:
    """Fit all starts not yet in OUT/multistart.jsonl (all of them without ``resume``);
    returns the records of every start, sorted by F_cr."""
    from mbs_pendulum.executors import map_tasks

    problem = IdentificationProblem(structure, runs, estimate_initial_conditions=estimate_ic)
    starts = start_points(problem, n_starts, spread, seed)
    log = out / LOG
    done = read_log(log) if resume else []
    if not resume and log.exists():
        log.unlink()
    have = {r["start"] for r in done}
    jobs = [(structure, runs, optimizer, max_iterations, estimate_ic, starts[k], k)
            for k in range(n_starts) if k not in have]
    if not quiet and jobs:
        print(f"multistart: {len(jobs)} of {n_starts} starts to fit ({len(done)} done)", file=sys.stderr, flush=True)
    # in batches of the worker count, so that finished starts reach the log (and survive an
    # interruption) while the others run
    batch = max(1, workers or 1) if not scheduler else max(1, len(jobs))
    for i in range(0, len(jobs), batch):
        for rec in map_tasks(fit_start, jobs[i:i + batch], workers, scheduler):
            with log.open("a") as fh:
                fh.write(json.dumps(rec) + "\n")
            done.append(rec)
            if not quiet:
                print(f"multistart: start {rec['start']:3d}  F_cr {rec['fcr']:.6e} rad^2  "
                      f"{rec['seconds']:.1f} s", file=sys.stderr, flush=True)
    return sorted(done, key=lambda r: r["fcr"])


def summary(records: list[dict], rel_tol: float = 0.01) -> dict:
    """Best F_cr, the starts within rel_tol of it, and the parameters' relative spread there."""
    recs = sorted(records, key=lambda r: r["fcr"])
    best = recs[0]["fcr"]
    same = [r for r in recs if r["fcr"] <= best * (1.0 + rel_tol)]
    spread = {}
    for name in recs[0]["values"]:
        v = np.array([r["values"][name] for r in same])
        spread[name] = float(np.ptp(v) / max(abs(float(np.median(v))), 1e-300)) if v.size > 1 else 0.0
    return {"starts": len(recs), "best_start": recs[0]["start"], "best_fcr": best,
            "worst_fcr": recs[-1]["fcr"], "starts_within_1_percent": len(same),
            "relative_spread_within_1_percent": spread}
