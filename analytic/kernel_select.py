"""The free kernels picked when a caller is compiled, from the state's size token.

``rhs_free`` and ``sensitivity_free`` choose the unrolled kernel of n = int(p[0]) at run
time, so every caller compiles all of them (n = 1..MAX_UNROLLED): on a first run of the
triple pendulum ~2.3 s of compilation for the three state fields it never calls and ~3.2 s
for the three variational fields. The stepping loops already carry the state's size as a
type (``dop853.state_token``, a tuple of n2 zeros); these selectors read n = n2 / 2 from it
while the caller is typed (numba ``overload``) and call that kernel only. With an int n2, or
a token that is not 2n of an unrolled n, they fall back to the run-time dispatch. The
caller's promise is the one ``rhs_free`` already asks: p describes an n-link chain without
effects (``dynamics.kernel_work`` None), here with n2 = 2n.
"""

from __future__ import annotations

import numba as nb
from numba.core import types
from numba.extending import overload

from . import _sensitivity_free, _unrolled
from ._sensitivity_free import sensitivity_free
from ._unrolled import MAX_UNROLLED, rhs_free, rhs_into


def token_links(n2) -> int:
    """n of a state token (numba type) of 2n entries with n <= MAX_UNROLLED; 0 otherwise."""
    if isinstance(n2, types.BaseTuple) and len(n2) % 2 == 0 and 1 <= len(n2) // 2 <= MAX_UNROLLED:
        return len(n2) // 2
    return 0


def rhs_free_sized(n2, t, x, out, p):
    """``rhs_free(t, x, out, p)``, the kernel chosen from the token n2 (module docstring)."""
    rhs_free(t, x, out, p)


@overload(rhs_free_sized, inline="always")
def _rhs_free_sized(n2, t, x, out, p):
    n = token_links(n2)
    if not n:
        return lambda n2, t, x, out, p: rhs_free(t, x, out, p)
    kernel = getattr(_unrolled, f"rhs_free_{n}")
    return lambda n2, t, x, out, p: kernel(t, x, out, p)


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True)
def _rhs_with_work(t, x, out, p, work):
    """``rhs_into`` with a work array, called (not IR-inlined) from ``rhs_sized``: numba's
    inlining of the inline="always" ``rhs_into`` into an inlined overload leaves a variable
    out of scope (a NumbaIRAssumptionWarning on every compile)."""
    rhs_into(t, x, out, p, work)


def rhs_sized(n2, t, x, out, p, work):
    """``rhs_into(t, x, out, p, work)``; with ``work`` None (no effect or load on, n <= MAX_UNROLLED)
    and a state token n2, ``rhs_free_sized``: the free kernel of n = n2 / 2 only."""
    rhs_into(t, x, out, p, work)


@overload(rhs_sized, inline="always")
def _rhs_sized(n2, t, x, out, p, work):
    if not isinstance(work, types.NoneType):
        return lambda n2, t, x, out, p, work: _rhs_with_work(t, x, out, p, work)
    return lambda n2, t, x, out, p, work: rhs_free_sized(n2, t, x, out, p)


def sensitivity_free_sized(n2, t, y, out, p, m, m_p, V):
    """``sensitivity_free(t, y, out, p, m, m_p, V)``, the kernel chosen from the token n2 of
    the state x = y[:2n] (module docstring)."""
    sensitivity_free(t, y, out, p, m, m_p, V)


@overload(sensitivity_free_sized, inline="always")
def _sensitivity_free_sized(n2, t, y, out, p, m, m_p, V):
    n = token_links(n2)
    if not n:
        return lambda n2, t, y, out, p, m, m_p, V: sensitivity_free(t, y, out, p, m, m_p, V)
    kernel = getattr(_sensitivity_free, f"sensitivity_free_{n}")
    return lambda n2, t, y, out, p, m, m_p, V: kernel(t, y, out, p, m, m_p, V)
