"""Peers of the compiled DOP853 for ``bench_simulate.py``, measured in the same process.

* numbalsoda's DOP853 (Hairer's C code) and LSODA calling *our own* kernel
  (``analytic._unrolled.rhs_into``) as a numba ``cfunc``: the same right-hand side, another
  stepper, so the ratio is the integrators' alone. Like ours and the scipy baseline, they
  restart at every jump of the square wave (one call per smooth segment).
* The limit of our integrator: RHS calls (its ``n_fev``) x the cost of one call of the
  kernel the integrator calls (``analytic._unrolled.rhs_free``), measured by a compiled loop
  over states of the run (``rhs_ns``), compiled without reference counting as the
  integrator's stages are. Two costs: calls chained (each argument waits for the previous
  output, as a Runge-Kutta stage waits for the one before: the limit of any explicit
  Runge-Kutta loop) and independent calls (throughput, which no stage sequence reaches).

numbalsoda is an optional benchmark dependency (``pip install numbalsoda``; it builds with a
Fortran compiler): where it is absent, ``numbalsoda_makers`` returns the reason instead.
"""

from __future__ import annotations

import time
from typing import Callable

import numba as nb
import numpy as np

from analytic import ChainModel
from analytic._unrolled import rhs_free, rhs_into
from analytic.dynamics import kernel_work
from analytic.layout import drive_offset

Maker = Callable[[float], Callable[[], np.ndarray]]


@nb.njit(cache=True, _nrt=False)
def _rhs_loop(xs, p, out, y, repeats, chained):
    """Call the free kernel repeats x len(xs) times on the states of a run. ``chained``: each
    call's state is the run's next state plus 1e-300 x (the sum of the previous call's
    output), so that a call cannot start before the previous one has finished, as in the
    stages of a Runge-Kutta step; else the calls are independent (the processor overlaps
    them). Returns a checksum."""
    acc = 0.0
    n2 = xs.shape[1]
    for _ in range(repeats):
        for k in range(xs.shape[0]):
            d = 0.0
            if chained:
                for i in range(n2):
                    d += out[i]
                d *= 1e-300
            for i in range(n2):
                y[i] = xs[k, i] + d
            rhs_free(0.37 * k, y, out, p)
            acc += out[n2 - 1]
    return acc


def rhs_ns(model: ChainModel, states: np.ndarray, chained: bool = True, repeats: int = 10, rounds: int = 30) -> float:
    """Cost of one call of the kernel [ns] (thread CPU time), best of ``rounds``, over
    ``states`` (k, 2n) of a run: calls in a chain (``chained``, the cost a Runge-Kutta stage
    sees: its argument needs the previous stage's derivative) or independent (throughput)."""
    p = model.packed(model.forcing.segment_value(0.0, 0.0))
    if kernel_work(p) is not None:
        raise ValueError("rhs_ns measures the kernel without effects")
    xs = np.ascontiguousarray(states, dtype=float)
    out = np.zeros(xs.shape[1])
    y = np.empty(xs.shape[1])
    _rhs_loop(xs[:2], p, out, y, 1, chained)  # compile
    best = np.inf
    for _ in range(rounds):
        t0 = time.thread_time()
        _rhs_loop(xs, p, out, y, repeats, chained)
        best = min(best, time.thread_time() - t0)
    return best / (repeats * xs.shape[0]) * 1e9


def _kernel_cfunc(n2: int, n_p: int):
    """Our kernel as a C callback f(t, u, du, data) (numbalsoda's ``lsoda_sig``); data = p."""
    from numbalsoda import lsoda_sig

    @nb.cfunc(lsoda_sig)
    def f(t, u, du, data):
        rhs_into(t, nb.carray(u, (n2,)), nb.carray(du, (n2,)), nb.carray(data, (n_p,)), None)

    return f


def numbalsoda_makers(model: ChainModel, x0: np.ndarray, t_eval: np.ndarray) -> dict[str, Maker] | str:
    """{"numbalsoda_dop853": make, "numbalsoda_lsoda": make} with make(tol) -> run() -> psi
    (samples x n) at rtol = tol, atol = 1e-2 tol; or the reason they cannot run."""
    try:
        from numbalsoda import dop853, lsoda
    except ImportError as exc:
        return f"numbalsoda not installed ({exc}); pip install numbalsoda (needs a Fortran compiler)"
    n = model.n_links
    t0, t1 = float(t_eval[0]), float(t_eval[-1])
    cuts, taus = model.forcing.segments(t0, t1)
    p = model.packed(0.0)
    if kernel_work(p) is not None:
        return "the peers run the kernel without effects; this model has effects on"
    i_tau = drive_offset(n)
    cfunc = _kernel_cfunc(2 * n, p.size)  # kept alive by the closures below: fptr is its code
    fptr = cfunc.address
    # each segment's own time grid: its ends and the samples inside; a sample within 1 ns of
    # an end takes the state there (LSODA refuses an output time that close to its start)
    grids = []
    for a, b in zip(cuts[:-1], cuts[1:]):
        inside = (t_eval > a + 1e-9) & (t_eval < b - 1e-9)
        on_end = np.abs(t_eval - b) <= 1e-9
        grids.append((np.concatenate([[a], t_eval[inside], [b]]), np.flatnonzero(inside), np.flatnonzero(on_end)))

    def make(solver) -> Maker:
        def with_tol(tol: float) -> Callable[[], np.ndarray]:
            def run(keep=cfunc) -> np.ndarray:
                out = np.empty((t_eval.size, 2 * n))
                out[0] = x0
                y = np.array(x0, dtype=float)
                data = p.copy()
                for (grid, idx, on_end), tau in zip(grids, taus):
                    data[i_tau] = tau
                    usol, ok = solver(fptr, y, grid, data=data, rtol=tol, atol=1e-2 * tol, mxstep=10_000_000)
                    if not ok:
                        raise RuntimeError(f"numbalsoda failed at tolerance {tol:g}")
                    out[idx] = usol[1:-1]
                    y = usol[-1].copy()
                    out[on_end] = y
                return out[:, :n]

            return run

        return with_tol

    return {"numbalsoda_dop853": make(dop853), "numbalsoda_lsoda": make(lsoda)}
