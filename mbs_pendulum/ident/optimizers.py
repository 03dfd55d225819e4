"""Optimisers for ``IdentificationProblem``: a fast default and the paper's baseline.

* ``least_squares_fit`` (default): trust-region reflective least squares (scipy) on the
  residual vector with the problem's Jacobian (``ident.jacobian``: sensitivity equations
  where they cover the model, else block forward differences).
* ``paper_simplex_fit``: the paper's method, Nelder-Mead on F_cr interrupted from time to
  time by a random search around the best point, after which the simplex restarts.

Both report progress through a callback, write a checkpoint (JSON) after every step and
resume from one: an interrupted fit loses at most the step in progress.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
from scipy.optimize import least_squares, minimize

from ..errors import MbsPendulumError
from .jacobian import jacobian
from .problem import IdentificationProblem

Progress = Callable[[dict], None]

#: an intermediate stage of a continuation (``shooting.plan_stages``: another fit starts from
#: its result) stops when this many iterations together lower F_cr by less than this
#: (relative), marked provisional; a provisional fit that is kept is continued to the
#: caller's own test. One iteration below 0.1 %: the next stage's horizon test sees no
#: difference, and on bench_identify (1e-3, 2) cost a Jacobian more in each of the first two
#: stages for a final F_cr lower by 3e-6 (relative), within the strict test's 1e-5
CONTINUATION_STALL = (1e-3, 1)


@dataclass
class FitResult:
    z: np.ndarray
    fcr: float
    method: str
    evaluations: float
    seconds: float
    iterations: int
    history: list[dict] = field(default_factory=list)
    message: str = ""
    #: stopped at a continuation stage's looser stall test (``least_squares_fit``'s
    #: ``continuation``), not at the fit's own tests: to be continued if it is kept
    provisional: bool = False


def _stalled(fcr: list[float], rtol: float, iterations: int) -> bool:
    """Whether the last ``iterations`` iterations together lowered F_cr by less than rtol (relative)."""
    return len(fcr) > iterations and fcr[-1 - iterations] - fcr[-1] < rtol * fcr[-1]


class CheckpointError(MbsPendulumError, ValueError):
    """A checkpoint written by the fit of another problem (data, unknowns)."""


def problem_key(problem: IdentificationProblem) -> str:
    """sha256 of what a checkpoint must belong to: the unknowns' names and every run's
    samples (times, angles, control)."""
    h = hashlib.sha256(json.dumps([problem.free_names, int(problem.n_unknowns)]).encode())
    for r in problem.runs:
        h.update(r.name.encode())
        for a in (r.t, r.psi, r.u):
            if a is not None:
                h.update(np.ascontiguousarray(a, float).tobytes())
    return h.hexdigest()


class Checkpoint:
    """A JSON file holding the best point so far, the method and the counters; ``key``
    (``problem_key``) ties it to its problem: loading another problem's checkpoint is a
    ``CheckpointError``."""

    def __init__(self, path: Path | None, key: str | None = None) -> None:
        self.path = path
        self.key = key

    def load(self, method: str, n_unknowns: int) -> dict | None:
        if self.path is None or not self.path.is_file():
            return None
        try:
            doc = json.loads(self.path.read_text())
        except (OSError, json.JSONDecodeError):
            return None
        if self.key is not None and doc.get("problem") not in (None, self.key):
            raise CheckpointError(f"{self.path}: the checkpoint of another fit (other data or unknowns); "
                                  "remove it or use another folder")
        if doc.get("method") != method or len(doc.get("z", [])) != n_unknowns:
            return None
        return doc

    def save(self, **doc) -> None:
        if self.path is None:
            return
        doc = {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in doc.items()}
        if self.key is not None:
            doc["problem"] = self.key
        tmp = self.path.with_suffix(".tmp")
        tmp.write_text(json.dumps(doc))
        tmp.replace(self.path)


def _clip(z: np.ndarray, problem: IdentificationProblem) -> np.ndarray:
    lo, hi = problem.bounds()
    span = np.where(np.isfinite(hi - lo), hi - lo, 1.0)
    return np.clip(z, lo + 1e-12 * span, hi - 1e-12 * span)


def least_squares_fit(problem: IdentificationProblem, z0: np.ndarray, max_iterations: int = 60,
                      progress: Progress | None = None, checkpoint: Checkpoint | None = None,
                      resume: bool = False, ftol: float = 1e-8, stall_rtol: float = 1e-5,
                      stall_iterations: int = 3, continuation: tuple[float, int] | None = None,
                      prior_fcr: Sequence[float] = ()) -> FitResult:
    """TRF least squares; one iteration = one Jacobian. Stops on scipy's tests (ftol) or when
    ``stall_iterations`` iterations together lowered F_cr by less than ``stall_rtol``
    (relative). Resumable from its checkpoint: a resumed fit restarts scipy's TRF from the
    best iterate saved (its trust radius and column scale start afresh, so it may take other
    steps than the uninterrupted fit and stop elsewhere within the stopping tests).

    ``continuation``: (rtol, iterations) of a looser stall test for a stage that another fit
    follows (``CONTINUATION_STALL``); stopped there, the result is ``provisional``.
    ``prior_fcr``: F_cr of the iterations of the fit this one continues from its last iterate
    (z0; this fit's first iteration evaluates it again): the stall tests count them, so the
    continued fit stops as soon as they hold over both fits' iterations, not only once it has
    taken ``stall_iterations`` steps of its own."""
    checkpoint = checkpoint or Checkpoint(None)
    checkpoint.key = checkpoint.key or problem_key(problem)
    t_start = time.perf_counter()
    history: list[dict] = []
    done_iters, evals0, secs0 = 0, 0.0, 0.0
    if resume and (doc := checkpoint.load("least_squares", z0.size)):
        z0, history = np.array(doc["z"]), doc.get("history", [])
        done_iters, evals0, secs0 = doc.get("iterations", 0), doc.get("evaluations", 0.0), doc.get("seconds", 0.0)
        if doc.get("finished"):
            return FitResult(z0, problem.fcr(z0), "least_squares", evals0, secs0, done_iters, history, "resumed: done",
                             bool(doc.get("provisional", False)))
    problem.evaluations = evals0
    z0 = _clip(z0, problem)
    state = {"it": done_iters, "provisional": False}
    earlier = [float(f) for f in prior_fcr][:-1]

    def jac(z: np.ndarray) -> np.ndarray:
        J = jacobian(problem, z)
        state["it"] += 1
        f = problem.fcr(z)
        rec = {"iteration": state["it"], "fcr": f, "evaluations": problem.evaluations,
               "seconds": secs0 + time.perf_counter() - t_start}
        history.append(rec)
        checkpoint.save(method="least_squares", z=z, fcr=f, iterations=state["it"], history=history,
                        evaluations=problem.evaluations, seconds=rec["seconds"], finished=False)
        if progress:
            progress(rec)
        return J

    def stalled(intermediate_result=None) -> None:
        f = earlier + [h["fcr"] for h in history]
        if _stalled(f, stall_rtol, stall_iterations):
            raise StopIteration
        if continuation is not None and _stalled(f, *continuation):
            state["provisional"] = True
            raise StopIteration

    lo, hi = problem.bounds()
    # multiple shooting: a sparse Jacobian (ident.jacobian), solved by LSMR in the trust region
    solver = {"tr_solver": "lsmr"} if problem.estimate_initial_conditions and z0.size > problem.SPARSE_ABOVE else {}
    remaining = max(1, max_iterations - done_iters)
    sol = least_squares(problem.residuals, z0, jac=jac, bounds=(lo, hi), method="trf", x_scale="jac",
                        ftol=ftol, xtol=1e-10, gtol=1e-12, max_nfev=remaining + 2, callback=stalled, **solver)
    seconds = secs0 + time.perf_counter() - t_start
    f = problem.fcr(sol.x)
    checkpoint.save(method="least_squares", z=sol.x, fcr=f, iterations=state["it"], history=history,
                    evaluations=problem.evaluations, seconds=seconds, finished=True,
                    provisional=state["provisional"])
    return FitResult(sol.x, f, "least_squares", problem.evaluations, seconds, state["it"], history, sol.message,
                     state["provisional"])


def paper_simplex_fit(problem: IdentificationProblem, z0: np.ndarray, max_evaluations: float = 2000.0,
                      simplex_evaluations: int = 400, random_samples: int = 40, seed: int = 0,
                      progress: Progress | None = None, checkpoint: Checkpoint | None = None,
                      resume: bool = False) -> FitResult:
    """Nelder-Mead on F_cr, stopped every ``simplex_evaluations`` for a random search of
    ``random_samples`` points (Gaussian, spread = the last simplex's size) around the best,
    then restarted from the best point; until ``max_evaluations`` whole-data simulations."""
    checkpoint = checkpoint or Checkpoint(None)
    checkpoint.key = checkpoint.key or problem_key(problem)
    rng = np.random.default_rng(seed)
    t_start = time.perf_counter()
    history: list[dict] = []
    rounds, evals0, secs0 = 0, 0.0, 0.0
    best_z = _clip(z0, problem)
    radius = np.full(z0.size, 0.05)
    if resume and (doc := checkpoint.load("paper_simplex", z0.size)):
        best_z, history = np.array(doc["z"]), doc.get("history", [])
        rounds, evals0, secs0 = doc.get("iterations", 0), doc.get("evaluations", 0.0), doc.get("seconds", 0.0)
        radius = np.array(doc.get("radius", radius))
        rng = np.random.default_rng(seed + rounds)
    problem.evaluations = evals0
    best_f = problem.fcr(best_z)
    lo, hi = problem.bounds()
    bounds = list(zip(np.where(np.isfinite(lo), lo, None), np.where(np.isfinite(hi), hi, None)))
    while problem.evaluations < max_evaluations:
        rounds += 1
        step = np.maximum(radius, 1e-6) * np.maximum(np.abs(best_z), 1.0)
        simplex = np.vstack([best_z] + [best_z + np.eye(z0.size)[i] * step[i] for i in range(z0.size)])
        simplex = np.array([_clip(s, problem) for s in simplex])
        res = minimize(problem.fcr, best_z, method="Nelder-Mead", bounds=bounds,
                       options={"maxfev": simplex_evaluations, "initial_simplex": simplex,
                                "xatol": 1e-10, "fatol": 1e-16, "adaptive": True})
        if res.fun < best_f:
            best_z, best_f = res.x, float(res.fun)
        sim = res.final_simplex[0]
        radius = np.maximum(np.ptp(sim, axis=0) / np.maximum(np.abs(best_z), 1.0), 1e-8)
        # random search around the best point, spread by the simplex's last size
        for _ in range(random_samples):
            cand = _clip(best_z + rng.normal(size=z0.size) * 3 * radius * np.maximum(np.abs(best_z), 1.0), problem)
            f = problem.fcr(cand)
            if f < best_f:
                best_z, best_f = cand, f
        rec = {"iteration": rounds, "fcr": best_f, "evaluations": problem.evaluations,
               "seconds": secs0 + time.perf_counter() - t_start}
        history.append(rec)
        checkpoint.save(method="paper_simplex", z=best_z, fcr=best_f, iterations=rounds, history=history,
                        evaluations=problem.evaluations, seconds=rec["seconds"], radius=radius, finished=False)
        if progress:
            progress(rec)
        if np.max(radius) < 1e-9:
            break
    seconds = secs0 + time.perf_counter() - t_start
    checkpoint.save(method="paper_simplex", z=best_z, fcr=best_f, iterations=rounds, history=history,
                    evaluations=problem.evaluations, seconds=seconds, radius=radius, finished=True)
    return FitResult(best_z, best_f, "paper_simplex", problem.evaluations, seconds, rounds, history)


OPTIMIZERS = {"least_squares": least_squares_fit, "paper_simplex": paper_simplex_fit}
