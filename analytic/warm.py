"""Compile the stepping loops' leaf kernels ahead of the loop, from a second process.

Numba compiles a loop's callees depth first, in the order the loop calls them, one at a
time (its compiler holds one lock per process). On a first run the second core idles. A
helper process (``mbs_pendulum.precompile``) calls the functions here: each compiles the
kernels the loop calls *last* first, on small arrays of the loop's own types, and numba
writes each to the on-disk cache. The loop's own process, reaching a kernel the helper
has cached, loads it instead of compiling it. The two processes meet in the middle.

The argument types here must be the ones the loops pass, or the loop compiles its own
specialization (then no time is saved, and nothing else changes):
``tests/analytic/test_warm.py`` runs each loop after its warm-up and checks that no kernel
gained a signature. Every call here writes only into the arrays it makes.
"""

from __future__ import annotations

import numpy as np

from . import _dop853_steps as steps
from . import dop853
from . import event_location as location
from .dop853 import ZERO, state_token

Array = np.ndarray


def free_leaves(x0: Array, rtol: float = 1e-10, atol: float = 1e-12, stage_sum: bool = True) -> list[str]:
    """Compile DOP853's leaf kernels for a state like x0 (1-D, float): the stage sum first
    (``stage_sum``; the free loop reaches it after typing its own body, the helper's head
    start), then the others in the reverse of the order ``event_location.event_segment``
    first calls them.

    Returns the kernels' names, in the order compiled. The field's kernel is left out: the
    loop calls it first, so its own process compiles it.
    """
    ns = x0.size
    n2 = state_token(ns)
    y = np.ascontiguousarray(x0, dtype=float).copy()
    ynew = y.copy()
    Kst = np.zeros((16, ns))
    F = np.zeros((7, ns))
    ys = np.empty(ns)
    out = np.zeros((1, ns))
    done = []
    if stage_sum:
        steps.stage_sum(Kst, dop853.ONE, y, 1e-3, ys, n2)
        done.append("stage_sum")
    dop853.copy_into(ys, y)
    done.append("copy_into")
    steps.dense_sample(Kst, y, ynew, 1e-3, 0.5, out, ZERO, n2)
    done.append("dense_sample")
    dop853.eval_dense_row(F, y, 0.5, out, ZERO, n2)
    done.append("eval_dense_row")
    steps.dense_coefficients(1e-3, y, ynew, Kst, F, n2)
    done.append("dense_coefficients")
    dop853.step_factor(0.5, False)
    done.append("step_factor")
    steps.error_norm(Kst, y, ynew, 1e-3, rtol, atol, ZERO, n2)
    done.append("error_norm")
    h_, d1 = dop853.start_step_trial(y, Kst[0], rtol, atol)
    dop853.start_step(y, Kst[0], F[0], h_, d1, rtol, atol)
    done += ["start_step", "start_step_trial"]
    return done


def event_leaves(p: Array, work: Array | None, G: Array, x0: Array, beta: float = 10.0,
                 xtol: float = 1e-12) -> list[str]:
    """Compile the event location's kernels (root bracketing and Illinois refinement of a
    gap or a reaction) for the packed parameters p, kernel scratch ``work`` and contact
    table G (``limiters.pack``) of a run, then ``free_leaves``. Needs at least one contact.

    The values are placeholders (a bracket [0, 1] of a contact's gap at x0, one active
    contact), evaluated on zero interpolation coefficients: only the types matter.
    """
    ns = x0.size
    n2 = state_token(ns)
    n = int(p[0])
    y = np.ascontiguousarray(x0, dtype=float).copy()
    F = np.zeros((7, ns))
    ys = np.empty(ns)
    tmp = np.empty(ns)
    J = np.empty(n)
    act = np.zeros(1, dtype=np.int64)
    lam = np.zeros(1)
    location._illinois(location.GAP, 0, 0.0, 1e-3, 0.0, 1.0, 1.0, -1.0, F, y, ys, tmp, p, work, G, act, beta,
                       lam, J, xtol, n2)
    location._first_crossing(location.GAP, 0, 1.0, -1.0, np.bool_(True), 1e-9, 2.0, 0.0, 1e-3, F, y, ys, tmp, p,
                             work, G, act, beta, lam, J, xtol, n2)
    # the event loop reaches the stage sum first: its own process compiles it
    return ["_illinois", "_first_crossing"] + free_leaves(y, stage_sum=False)
