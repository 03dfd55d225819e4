"""Generator of ``analytic/_dop853_steps.py``: DOP853's arithmetic with its tableau written in.

A step of Dormand-Prince 8(5,3) on a state of n2 components is, besides its 12 field
evaluations (15 with the dense output),

    Y_s   = y + h sum_{j<s} A_sj K_j                      (the stage sums, s = 1 .. 15)
    e5    = sum_j E5_j K_j,   e3 = sum_j E3_j K_j         (the error estimators)
    F_3+r = h sum_j D_rj K_j                              (dense output, r = 0 .. 3)

82 of the 120 coefficients A_sj (j < s) are non-zero, 8 of 13 in E3 and E5, 48 of 64 in D.
Beside a ~70 ns field of the triple pendulum these sums are a large part of a step: on
``comparisons/bench_simulate.py``'s case (29 977 field calls), in a stand-alone copy of the
stepping loop, 3.23 ms with the coefficients read from arrays and 2.76 ms with the non-zero
ones as literals, the state's size known at compile time (``n2`` a ``dop853.state_token``;
2.86 ms without). The sums are evaluated in the order of the loops they replace (j
ascending), so the results are bit-identical to them. Fused multiply-adds
(``fastmath={"contract"}``) took the copy to 2.39 ms. They were left out because they change
the last bits of every step, and round-off-sensitive checks then moved: a chaotic run's
finite-time exponent and a discovery false positive on clean data. The coefficients are
scipy's (``analytic.dop853`` takes them at import; a test checks every literal against them
to the bit). The functions allocate nothing and are compiled without reference counting
(``_nrt=False``: an array argument of a compiled call otherwise costs two atomic operations).

Regenerate with ``python -m analytic.codegen`` (it writes this module's output too).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

MODULE_PATH = Path(__file__).with_name("_dop853_steps.py")
#: the tableau itself as literals: ``analytic.dop853`` reads it from here, so that importing the
#: integrator does not import scipy.integrate (~0.4-0.7 s of every command's start)
TABLEAU_PATH = Path(__file__).with_name("_dop853_tableau.py")
TABLEAU_NAMES = ("A", "B", "C", "E3", "E5", "D")
#: numba options of every generated function
JIT = 'cache=True, error_model="numpy", no_cfunc_wrapper=True, _nrt=False'


def _dot(row: np.ndarray, k: str = "K") -> str:
    """sum_j row[j] K[j, i] over the non-zero row[j], the coefficients as exact literals."""
    return " + ".join(f"{float(row[j])!r} * {k}[{j}, i]" for j in np.flatnonzero(row))


def _stage_sum(A: np.ndarray) -> list[str]:
    L = [f"@nb.njit({JIT})", "def stage_sum(K, s, y, h, out, n2):",
         '    """out[i] = y[i] + h sum_{j<s} A[s, j] K[j, i], i < n2 (an int or a ``state_token``): the argument of stage s (0 <= s <= 15;',
         '    s = 0 is y itself, s = 12 the step\'s end, A[12] = B)."""',
         "    ns = state_size(n2)  # once: each call of the inlined overload costs compile time",
         "    if s == 0:", "        for i in range(ns):", "            out[i] = y[i]"]
    for s in range(1, A.shape[0]):
        L += [f"    elif s == {s}:", "        for i in range(ns):",
              f"            out[i] = y[i] + h * ({_dot(A[s])})"]
    return L


def _error_norm(E3: np.ndarray, E5: np.ndarray) -> list[str]:
    return [f"@nb.njit({JIT})", "def error_norm(K, y, ynew, h, rtol, atol, i0, i1):",
            '    """DOP853\'s error measure over the components i0 <= i < i1 (i1 an int or a ``state_token``;',
            "    Hairer's 5th/3rd-order blend):",
            "",
            "        sc_i = atol + max(|y_i|, |ynew_i|) rtol,  err = h E5^2 / sqrt((E5^2 + 0.01 E3^2) (i1 - i0)),",
            "",
            "    E5^2 = sum_i (e5_i / sc_i)^2, E3^2 likewise; returns (err, finite): err < 1 accepts the",
            '    step, err = inf if the new state is not finite."""',
            "    e5n = 0.0", "    e3n = 0.0", "    finite = True", "    for i in range(i0, state_size(i1)):",
            f"        e5 = {_dot(E5)}", f"        e3 = {_dot(E3)}",
            "        sc = atol + max(abs(y[i]), abs(ynew[i])) * rtol", "        e5n += (e5 / sc) ** 2",
            "        e3n += (e3 / sc) ** 2", "        if not np.isfinite(ynew[i]):", "            finite = False",
            "    return error_measure(e5n, e3n, finite, h, state_size(i1) - i0)"]


def _dense(D: np.ndarray, n_stages: int) -> list[str]:
    L = [f"@nb.njit({JIT})", "def dense_coefficients(h, y_old, y, K, F, n2):",
         '    """The 7 x n2 interpolation coefficients F of a step from its 16 stages (Hairer\'s DOP853)."""',
         "    for i in range(state_size(n2)):", "        dy = y[i] - y_old[i]", "        F[0, i] = dy", "        F[1, i] = h * K[0, i] - dy",
         f"        F[2, i] = 2.0 * dy - h * (K[{n_stages}, i] + K[0, i])"]
    L += [f"        F[{3 + r}, i] = h * ({_dot(D[r])})" for r in range(D.shape[0])]
    return L


def _dense_sample(D: np.ndarray, n_stages: int) -> list[str]:
    """The dense output at one point straight from the stages: the coefficients F_r of
    ``_dense`` are linear in (dy, K_j), so y(x) = y_old + sum_r w_r(x) F_r collects into one
    sum over the stages with weights from the w_r and the rows of D."""
    cols = sorted(set(np.flatnonzero(np.any(D != 0, axis=0)).tolist()) | {0, n_stages})
    L = [f"@nb.njit({JIT})", "def dense_sample(K, y_old, y, h, x, out, row, n2):",
         '    """out[row, :n2] = y(t_old + x h), 0 <= x <= 1, from the 16 stages K of the step from y_old to y',
         "    (Hairer's 7th-order dense output, without forming its coefficients F): with x1 = 1 - x and",
         "    the weights of F_0..F_6 in ``dop853.eval_dense``,",
         "",
         "        w = (x, x x1, x^2 x1, x^2 x1^2, x^3 x1^2, x^3 x1^3, x^4 x1^3),",
         "        y(x) = y_old + (w0 - w1 + 2 w2) dy + h sum_j c_j K_j,   dy = y - y_old,",
         "        c_j = sum_r D[r, j] w_{3+r} - w2 [j = 12] + (w1 - w2) [j = 0]",
         "",
         "    (F_0 = dy, F_1 = h K_0 - dy, F_2 = 2 dy - h (K_12 + K_0), F_3+r = h sum_j D[r, j] K_j): one",
         "    sum over 12 stages per sample instead of four over 12 per step and the Horner scheme",
         '    (C1 at 100 Hz: one or two samples a step). The values are those of F to round-off."""',
         "    x1 = 1.0 - x", "    w1 = x * x1", "    w2 = w1 * x", "    w3 = w2 * x1", "    w4 = w3 * x", "    w5 = w4 * x1",
         "    w6 = w5 * x", "    cd = x - w1 + 2.0 * w2"]
    for j in cols:
        terms = [f"{float(D[r, j])!r} * w{r + 3}" for r in range(D.shape[0]) if D[r, j] != 0]
        if j == 0:
            terms = ["w1 - w2"] + terms
        if j == n_stages:
            terms = ["-w2"] + terms
        L.append(f"    c{j} = " + " + ".join(terms))
    L += ["    for i in range(state_size(n2)):",
          "        out[row, i] = y_old[i] + cd * (y[i] - y_old[i]) + h * ("
          + " + ".join(f"c{j} * K[{j}, i]" for j in cols) + ")"]
    return L


def _literal(a: np.ndarray) -> str:
    """An array as a numpy literal whose floats read back to the same bits."""
    rows = a.tolist()
    if a.ndim == 1:
        return "np.array([" + ", ".join(repr(float(v)) for v in rows) + "])"
    return "np.array([\n" + "".join("    [" + ", ".join(repr(float(v)) for v in r) + "],\n" for r in rows) + "])"


def tableau_source() -> str:
    """Source of analytic/_dop853_tableau.py: scipy's DOP853 coefficients as literals."""
    from scipy.integrate._ivp import dop853_coefficients as dop

    L = ['"""DOP853\'s tableau (Hairer): nodes C, coefficients A (row 12 = B), weights B, error',
         "estimators E3 and E5, dense-output coefficients D.", "",
         "GENERATED by analytic.codegen_dop853 from scipy's DOP853 coefficients "
         "(scipy.integrate._ivp.dop853_coefficients): do not edit, run `python -m analytic.codegen`.\"\"\"",
         "# fmt: off", "# ruff: noqa", "import numpy as np", "", f"N_STAGES = {int(dop.N_STAGES)}"]
    L += [f"{name} = {_literal(np.asarray(getattr(dop, name), dtype=float))}" for name in TABLEAU_NAMES]
    return "\n".join(L) + "\n"


def module_source() -> str:
    """Source of analytic/_dop853_steps.py from scipy's DOP853 tableau."""
    from scipy.integrate._ivp import dop853_coefficients as dop

    A, D, E3, E5, N_STAGES = (np.asarray(dop.A, float), np.asarray(dop.D, float), np.asarray(dop.E3, float),
                              np.asarray(dop.E5, float), int(dop.N_STAGES))
    head = ['"""DOP853\'s stage sums, error measure and dense-output coefficients, the tableau written in.',
            "", "GENERATED by analytic.codegen_dop853 from scipy's DOP853 coefficients: do not edit, run",
            '`python -m analytic.codegen`."""', "# fmt: off", "# ruff: noqa", "import numba as nb", "import numpy as np", "", "from .dop853 import error_measure, state_size"]
    blocks = [_stage_sum(A), _error_norm(E3, E5), _dense(D, N_STAGES), _dense_sample(D, N_STAGES)]
    return "\n".join(head) + "".join("\n\n\n" + "\n".join(b) for b in blocks) + "\n"


def main() -> None:
    TABLEAU_PATH.write_text(tableau_source())
    MODULE_PATH.write_text(module_source())


if __name__ == "__main__":
    main()
