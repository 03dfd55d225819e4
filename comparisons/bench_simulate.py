"""Benchmark: 20 s of C1 motion from rest at f = 0.6 Hz, three integrators at equal accuracy.

Every method runs on a ladder of tolerances; for each, the loosest tolerance whose max
angle error against a tight reference (analytic DOP853, rtol 1e-13) is <= --target rad is
timed (best of --repeat) and reported. All timings are taken in this one process and
reported as ratios:

    analytic_speedup_vs_scipy = t(scipy solve_ivp DOP853, Python rhs) / t(analytic)
    exudyn_realtime_factor    = 20 s / t(Exudyn)

The scipy baseline restarts at the forcing's jumps too (it would otherwise be penalised by
the discontinuity, not by its speed) and uses a numpy right-hand side built from
analytic.chain / analytic.resistance.

Peers, each skipped with a line on stderr where its package is absent: numbalsoda's DOP853
and LSODA on our own kernel as a cfunc (``simulate_peers``), MuJoCo's RK4 with eq. 3 in a
compiled passive callback, its mass matrix checked against the closed form
(``mujoco_peer``; its "tolerance" is the largest step [s]). The integrator's limit is its
RHS calls x the cost of one kernel call in a compiled loop, measured here, calls chained as a
Runge-Kutta step's stages are (``rhs_ns``: each argument waits for the previous derivative)
and, beside it, independent calls (``rhs_ns_independent``, throughput):

    limit_ratio = limit_seconds / (rhs_calls * rhs_ns)
    limit_ratio_independent = limit_seconds / (rhs_calls * rhs_ns_independent)

where ``limit_seconds`` is the integrator's best of 60 runs back to back, timed as the
kernel's loop is; ``limit_ratio_in_turns`` divides by the same limit its time in turns (below),
where each run follows the other methods' and starts on cold caches.

``same_tolerance``: the DOP853 implementations at one rtol (1e-7), beside the ladder's picks.

The ladder times each method in its own stretch of time, so a slow spell of a busy machine
can land on one method alone. The compiled runs the ratios compare (analytic, the
numbalsoda and MuJoCo peers, the same-tolerance rows) are therefore timed again in turns,
each once per turn for ``--rounds`` turns, and their ``seconds`` are the best over the turns
(``rounds_in_turn``); Exudyn and scipy keep the ladder's best of ``--repeat``.

    python comparisons/bench_simulate.py [--json] [--target 1e-6] [--repeat 3] [--rounds 15]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable

import numpy as np
from scipy.integrate import solve_ivp

from analytic import (
    ChainModel,
    gravity_torque,
    integrate,
    mass_matrix,
    resistance_torque,
    velocity_matrix,
)
from mbs_pendulum.config import load_config
from mujoco_peer import mujoco_maker
from simulate_peers import numbalsoda_makers, rhs_ns

LADDER = [1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12]
#: rtol of the same-tolerance comparison of the DOP853 implementations (atol 1e-2 rtol)
SAME_TOLERANCE = 1e-7
#: back-to-back runs of the integrator whose best is the limit ratio's numerator
LIMIT_RUNS = 60
#: MuJoCo's fixed RK4 steps [s]
STEP_LADDER = [8e-3, 4e-3, 2e-3, 1e-3, 5e-4, 2.5e-4, 1.25e-4]


def python_rhs(model: ChainModel):
    """A plain numpy right-hand side (what a user writes by hand for solve_ivp)."""
    K, Mg, res = model.lumped.K, model.lumped.M, model.resistance

    def f(t: float, x: np.ndarray, tau: float) -> np.ndarray:
        n = Mg.size
        psi, w = x[:n], x[n:]
        r = -velocity_matrix(K, psi) @ (w * w) - resistance_torque(res, w) - gravity_torque(Mg, psi)
        r[0] += tau
        return np.concatenate([w, np.linalg.solve(mass_matrix(K, psi), r)])

    return f


def run_scipy(model: ChainModel, x0: np.ndarray, t_eval: np.ndarray, tol: float) -> np.ndarray:
    f = python_rhs(model)
    t0, t1 = t_eval[0], t_eval[-1]
    cuts = np.concatenate([[t0], model.forcing.switch_times(t0, t1), [t1]])
    out = np.empty((t_eval.size, x0.size))
    y = x0
    for a, b in zip(cuts[:-1], cuts[1:]):
        sol = solve_ivp(f, (a, b), y, method="DOP853", rtol=tol, atol=tol * 1e-2, dense_output=True,
                        args=(model.forcing.segment_value(a, b),))
        sel = (t_eval >= a) & (t_eval <= b)
        out[sel] = sol.sol(t_eval[sel]).T
        y = sol.y[:, -1]
    return out[:, : model.n_links]


def best_time(fn, repeat: int) -> tuple[float, np.ndarray]:
    """Best of ``repeat`` runs, in CPU time of this thread (every method here runs on one
    thread): on a busy machine wall time mostly measures the other processes."""
    best, res = np.inf, None
    for _ in range(repeat):
        t0 = time.thread_time()
        res = fn()
        best = min(best, time.thread_time() - t0)
    return best, res


def in_turns(runs: dict[str, Callable[[], object]], rounds: int) -> dict[str, float]:
    """Best thread CPU time [s] of each run over ``rounds`` turns, every run once per turn."""
    best = dict.fromkeys(runs, np.inf)
    for _ in range(rounds):
        for name, fn in runs.items():
            t0 = time.thread_time()
            fn()
            best[name] = min(best[name], time.thread_time() - t0)
    return best


def at_tolerance(make, ref: np.ndarray, tol: float, repeat: int) -> dict:
    """Time and error at one tolerance (after a warm-up run); "run": the timed callable."""
    fn = make(tol)
    fn()
    sec, psi = best_time(fn, repeat)
    return {"tolerance": tol, "seconds": sec, "max_err_rad": float(np.abs(psi - ref).max()), "run": fn}


def at_target(name: str, make, ref: np.ndarray, target: float, repeat: int, ladder=LADDER) -> dict:
    """Loosest tolerance (or step) of the ladder reaching the target; its time and error
    ("run": the timed callable)."""
    last = None
    for tol in ladder:
        fn = make(tol)
        fn()  # warm-up (compilation, caches)
        sec, psi = best_time(fn, repeat)
        err = float(np.abs(psi - ref).max())
        last = {"tolerance": tol, "seconds": sec, "max_err_rad": err, "run": fn}
        if err <= target:
            return last
    last["target_missed"] = True
    return last


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--target", type=float, default=1e-6, help="max angle error [rad] every method must reach")
    ap.add_argument("--repeat", type=int, default=3, help="best of this many runs per ladder rung")
    ap.add_argument("--rounds", type=int, default=15, help="turns of the compiled runs timed in turn")
    ap.add_argument("--frequency", type=float, default=0.6)
    ap.add_argument("--t-end", type=float, default=20.0)
    args = ap.parse_args(argv)

    from mbs_pendulum.engines.exudyn import ExudynChain

    cfg = load_config("c1", {"forcing.frequency_hz": args.frequency, "simulation.t_end_s": args.t_end})
    m, x0, te = cfg.model, cfg.x0, cfg.t_eval
    ref = integrate(m, x0, te, rtol=1e-13, atol=1e-15).psi
    ex = {}

    def make_exudyn(tol: float):
        if tol not in ex:
            ex[tol] = ExudynChain(m, cfg.physical, rtol=tol)
        return lambda: ex[tol].simulate(x0, te).psi

    res = {
        "analytic": at_target("analytic", lambda tol: (lambda: integrate(m, x0, te, rtol=tol, atol=tol * 1e-2).psi),
                              ref, args.target, args.repeat),
        "exudyn": at_target("exudyn", make_exudyn, ref, args.target, args.repeat),
        "scipy": at_target("scipy", lambda tol: (lambda: run_scipy(m, x0, te, tol)), ref, args.target,
                           args.repeat),
    }
    peers = {}
    # the same DOP853 at the same tolerance: the achieved error of this problem moves 5x with
    # round-off (FMA grouping), which moves the ladder's pick by a decade; at one tolerance
    # the two implementations do the same work
    same = {"tolerance": SAME_TOLERANCE,
            "analytic": at_tolerance(lambda tol: (lambda: integrate(m, x0, te, rtol=tol, atol=tol * 1e-2).psi), ref,
                                     SAME_TOLERANCE, args.repeat)}
    makers = numbalsoda_makers(m, x0, te)
    if isinstance(makers, str):
        print(f"peers skipped: {makers}", file=sys.stderr)
    else:
        for name, make in makers.items():
            r = at_target(name, make, ref, args.target, args.repeat)
            peers[name] = {"seconds": r["seconds"], "max_err_rad": r["max_err_rad"], "tolerance": r["tolerance"],
                           "run": r["run"]}
            q = at_tolerance(make, ref, SAME_TOLERANCE, args.repeat)
            same[name] = q
    mj = mujoco_maker(m, x0, te)
    if isinstance(mj, str):
        print(f"MuJoCo peer skipped: {mj}", file=sys.stderr)
    else:
        make_mj, mass_err = mj
        r = at_target("mujoco_rk4", make_mj, ref, args.target, args.repeat, STEP_LADDER)
        peers["mujoco_rk4"] = {"seconds": r["seconds"], "max_err_rad": r["max_err_rad"], "tolerance": r["tolerance"],
                               "mass_matrix_rel_err": mass_err, "run": r["run"]}
    # the compiled runs again, in turns; then every ratio is of times taken side by side
    rows = {"analytic": res["analytic"], **peers,
            **{f"same:{k}": v for k, v in same.items() if k != "tolerance"}}
    for name, sec in in_turns({k: r["run"] for k, r in rows.items()}, args.rounds).items():
        rows[name]["seconds"] = sec
    analytic_run = rows["analytic"]["run"]
    for r in (*res.values(), *peers.values(), *(v for k, v in same.items() if k != "tolerance")):
        r.pop("run", None)
    for r in peers.values():
        r["ratio"] = r["seconds"] / res["analytic"]["seconds"]
    for name, r in same.items():
        if name not in ("tolerance", "analytic"):
            r["ratio"] = r["seconds"] / same["analytic"]["seconds"]
    tol = res["analytic"]["tolerance"]
    run = integrate(m, x0, te, rtol=tol, atol=tol * 1e-2)
    # the limit's two factors are timed alike: the integrator back to back (best of
    # LIMIT_RUNS), as rhs_ns times the kernel's loop; in the turns above every other method
    # runs between two of its runs, and its first steps meet cold caches each time
    limit_sec, _ = best_time(analytic_run, LIMIT_RUNS)
    ns = rhs_ns(m, run.x)
    ns_ind = rhs_ns(m, run.x, chained=False)
    limit_s = run.n_fev * ns * 1e-9
    span = float(te[-1] - te[0])
    out = {
        "case": f"C1, from rest, square wave f = {args.frequency} Hz, {span:g} s, samples at 100 Hz",
        "target_max_err_rad": args.target,
        "analytic_speedup_vs_scipy": res["scipy"]["seconds"] / res["analytic"]["seconds"],
        "exudyn_speedup_vs_scipy": res["scipy"]["seconds"] / res["exudyn"]["seconds"],
        "exudyn_realtime_factor": span / res["exudyn"]["seconds"],
        "analytic_realtime_factor": span / res["analytic"]["seconds"],
        "analytic_max_err_rad": res["analytic"]["max_err_rad"],
        "exudyn_max_err_rad": res["exudyn"]["max_err_rad"],
        "scipy_max_err_rad": res["scipy"]["max_err_rad"],
        "methods": res,
        "peers": peers,
        "rhs_calls": int(run.n_fev),
        "rhs_ns": ns,
        "rhs_ns_independent": ns_ind,
        "limit_seconds": limit_sec,
        "limit_ratio": limit_sec / limit_s,
        "limit_ratio_independent": limit_sec / (run.n_fev * ns_ind * 1e-9),
        "limit_ratio_in_turns": res["analytic"]["seconds"] / limit_s,
        "same_tolerance": same,
        "rounds_in_turn": args.rounds,
    }
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(out["case"])
        for k in ("analytic", "exudyn", "scipy"):
            r = res[k]
            print(f"  {k:9s} tol {r['tolerance']:.0e}  {r['seconds'] * 1e3:9.2f} ms  max err {r['max_err_rad']:.2e} rad")
        for k, r in peers.items():
            print(f"  {k:18s} tol {r['tolerance']:.0e}  {r['seconds'] * 1e3:9.2f} ms"
                  f"  max err {r['max_err_rad']:.2e} rad  ({r['ratio']:.2f} x analytic)")
        for k, r in same.items():
            if k != "tolerance":
                print(f"  at rtol {SAME_TOLERANCE:.0e}: {k:18s} {r['seconds'] * 1e3:9.2f} ms  max err {r['max_err_rad']:.2e} rad"
                      + (f"  ({r['ratio']:.2f} x analytic)" if "ratio" in r else ""))
        print(f"  analytic vs scipy: {out['analytic_speedup_vs_scipy']:.0f}x faster;"
              f" Exudyn: {out['exudyn_realtime_factor']:.0f}x real time")
        print(f"  analytic: {out['rhs_calls']} RHS calls x {ns:.0f} ns (chained) = {limit_s * 1e3:.2f} ms limit;"
              f" {limit_sec * 1e3:.2f} ms back to back, {out['limit_ratio']:.2f} x the limit"
              f" ({out['limit_ratio_independent']:.2f} x against independent calls, {ns_ind:.0f} ns;"
              f" {out['limit_ratio_in_turns']:.2f} x with the time in turns)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
