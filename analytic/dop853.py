"""The DOP853 core shared by every compiled integrator of the package.

Dormand-Prince 8(5,3) (Hairer): the Runge-Kutta tableau (A, B, C), the error estimators
(E3, E5), the dense-output coefficients (D, 7th order): scipy's DOP853 constants, written
into ``analytic._dop853_tableau`` by ``analytic.codegen_dop853`` (a test checks them against
scipy's to the bit), so that all integrators share one set; Hairer's starting-step
heuristic, the step-size factor, row copies and the evaluation of the dense output,
compiled with numba.
The stage sums, the error measure and the dense-output coefficients, with the coefficients
written in, are generated from these arrays into ``analytic._dop853_steps``
(``analytic.codegen_dop853``).

A state's size n2 is passed as an int or as a tuple of n2 zeros (``state_token``): the
tuple's type carries n2, so that numba compiles the loops over the state with a known trip
count (a literal integer argument would be dispatched again on every call from Python, ~5 ms).

One stepping loop is layered over these, ``event_location.event_segment``: the constrained
field with event location, of which free flight (``integrate``) is the case with no contact
watched or active.
"""

from __future__ import annotations

import numba as nb
import numpy as np
from numba import types
from numba.extending import overload
from . import _dop853_tableau as _dop

N_STAGES = _dop.N_STAGES  # 12
#: integer arguments for compiled call sites: np.int64 values, not literals, so that a callee
#: is compiled once for all its call sites (numba compiles a specialisation of its own for a
#: literal argument: event_segment, the stage loops and the error measure were compiled two
#: and three times each on a first run)
ZERO, ONE = np.int64(0), np.int64(1)
#: every compiled function of the package is declared with ``no_cfunc_wrapper=True``: numba
#: otherwise builds a C-callable wrapper for each (none is taken as a cfunc; a compiled
#: caller calls the function itself), ~0.4 s and its LLVM time on a first run of fig3_periodic
A = np.ascontiguousarray(_dop.A, dtype=float)
B = np.ascontiguousarray(_dop.B, dtype=float)
C = np.ascontiguousarray(_dop.C, dtype=float)
E3 = np.ascontiguousarray(_dop.E3, dtype=float)
E5 = np.ascontiguousarray(_dop.E5, dtype=float)
D = np.ascontiguousarray(_dop.D, dtype=float)

SAFETY = 0.9
MIN_FACTOR = 0.2
MAX_FACTOR = 10.0


def state_token(n2: int) -> tuple[int, ...]:
    """The size n2 of a state as a type: a tuple of n2 zeros (see ``state_size``)."""
    return (0,) * int(n2)


def state_size(n2: int | tuple[int, ...]) -> int:
    """n2 itself, or the length of its token (a compile-time constant in compiled code)."""
    return n2 if isinstance(n2, int) else len(n2)


@overload(state_size, inline="always")
def _state_size(n2):
    if isinstance(n2, types.BaseTuple):
        return lambda n2: len(n2)
    return lambda n2: n2


#: the loop's small helpers allocate nothing and are compiled without reference counting
#: (an array argument of a compiled call otherwise costs two atomic operations)
@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True, _nrt=False)
def copy_into(dst, src):
    """dst[:] = src for equal-length 1-D arrays, as a plain loop (a slice assignment compiles
    numba's shape-mismatch message code: seconds of first-run compilation)."""
    for i in range(src.size):
        dst[i] = src[i]


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True, _nrt=False)
def copy_row(M, dst, src, n2):
    """M[dst, :n2] = M[src, :n2] (rows of a 2-D array, no view made)."""
    for i in range(state_size(n2)):
        M[dst, i] = M[src, i]


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True, inline="always")
def _dense_value(F, y_old, x, i):
    """Component i of y(t_old + x h) from the coefficients F of a step."""
    v = 0.0
    for k in range(7):
        v += F[6 - k, i]
        if k % 2 == 0:
            v *= x
        else:
            v *= 1.0 - x
    return v + y_old[i]


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True, _nrt=False)
def eval_dense(F, y_old, x, out, n2):
    """out[:n2] = y(t_old + x h) from the coefficients F of a step (0 <= x <= 1)."""
    for i in range(state_size(n2)):
        out[i] = _dense_value(F, y_old, x, i)


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True, _nrt=False)
def eval_dense_row(F, y_old, x, out, row, n2):
    """out[row, :n2] = y(t_old + x h): a sample written into its row of the output."""
    for i in range(state_size(n2)):
        out[row, i] = _dense_value(F, y_old, x, i)


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True)
def start_step_trial(y, f0, rtol, atol):
    """First half of Hairer's starting-step heuristic: a trial step h_ from |y| and |f(y)|
    (weighted RMS norms d0, d1); returns (h_, d1). Evaluate f at y + h_ f0, then call start_step."""
    n2 = y.size
    d0 = 0.0
    d1 = 0.0
    for i in range(state_size(n2)):
        sc = atol + abs(y[i]) * rtol
        d0 += (y[i] / sc) ** 2
        d1 += (f0[i] / sc) ** 2
    d0 = np.sqrt(d0 / n2)
    d1 = np.sqrt(d1 / n2)
    h_ = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    return h_, d1


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True)
def start_step(y, f0, f1, h_, d1, rtol, atol):
    """Second half: h = min(100 h_, (0.01 / max(d1, d2))^(1/8)), d2 ~ |f'| from f1 = f(y + h_ f0)."""
    n2 = y.size
    d2 = 0.0
    for i in range(state_size(n2)):
        sc = atol + abs(y[i]) * rtol
        d2 += ((f1[i] - f0[i]) / sc) ** 2
    d2 = np.sqrt(d2 / n2) / h_
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h_ * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1.0 / 8.0)
    return min(100.0 * h_, h1)


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True)
def step_factor(err, rejected):
    """The next step size over this one: 0.9 err^(-1/8), clipped to [0.2, 10]; at most 1 for
    an accepted step (err < 1) after a rejection of the same step (``rejected``): the step
    just rejected was too long, so the next one does not grow past the length that passed
    (Hairer's DOP853 and scipy's rule; without it a third of C1's steps were rejected, 829
    of 2212 at rtol 1e-7, each 12 wasted evaluations)."""
    if err == 0.0:
        fac = MAX_FACTOR
    elif not np.isfinite(err):
        return MIN_FACTOR
    else:
        fac = min(MAX_FACTOR, max(MIN_FACTOR, SAFETY * err ** (-1.0 / 8.0)))
    if rejected and err < 1.0:
        return min(fac, 1.0)
    return fac


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True, _nrt=False, inline="always")
def error_measure(e5n, e3n, finite, h, count):
    """Hairer's 5th/3rd-order blend of DOP853's weighted error sums over count components,

        err = h E5^2 / sqrt((E5^2 + 0.01 E3^2) count),  E5^2 = e5n, E3^2 = e3n (dimensionless),

    as (err, finite): err < 1 accepts the step; err = inf where the new state is not finite.
    The end of both error measures (``_dop853_steps.error_norm``, ``dop853_wide.error_norm_wide``)."""
    if not finite:
        return np.inf, False
    if e5n == 0.0 and e3n == 0.0:
        return 0.0, True
    return h * e5n / np.sqrt((e5n + 0.01 * e3n) * count), True
