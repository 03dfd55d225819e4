"""Generator of ``analytic/_sensitivity_free.py``: the variational field of the free chain, unrolled.

For x = (psi, w) [rad, rad/s] with M(psi) alpha = r(t, psi, w) (eq. 2 with the joint
resistance of eq. 3 and the drive, no effect on) and a sensitivity block S = d x / d z
(2n x m, row-major behind x in y), the field is

    x' = (w, alpha),
    S_psi' = S_w,
    S_w'   = M^{-1} (Rp S_psi + Rw S_w + Q V)     (Q V on the first m_p columns only),

    Rp[i, k] = c_ik w_k^2 - s_ik alpha_k                        (k != i)
    Rp[i, i] = -Mg_i cos psi_i - sum_{k != i} (c_ik w_k^2 - s_ik alpha_k)
    Rw[i, k] = -2 s_ik w_k (k != i),  Rw[i, i] = 0,  minus D^T diag(M_R') D

with c_ik = K_ik cos(psi_i - psi_k) (symmetric), s_ik = K_ik sin(psi_i - psi_k)
(antisymmetric), M_R'(v_j) = T_j (2/pi) eps_j / (1 + (eps_j v_j)^2) + c_j the slope of the
resistance at the relative velocity v_j = w_j - w_{j-1}, and D the difference operator of
those velocities: the same derivatives as ``dynamics.force_jacobian`` (its module and
``analytic.sensitivity`` give them), written out for one n with every product of the mass
matrix, its Cholesky factor and the derivative blocks a scalar, and one loop over the m
columns. Q V (d r / d p times d p / d z, the entries of ``parameter_derivatives.parameter_forces``)
is added on the first m_p columns, its non-zero entries written out as scalars.

The general field (``sensitivity.sensitivity_field``) costs 571 ns per call for n = 3, m = 6
(``force_jacobian`` 278 ns of it, against 68 ns for the whole unrolled state field); the
window fits of multiple shooting make most of identification's calls. The generated
functions allocate nothing and are compiled without reference counting (``_nrt=False``).

Regenerate with ``python -m analytic.codegen`` (it writes this module's output too).
"""

from __future__ import annotations

from pathlib import Path

try:
    from .codegen_lines import GENERATOR_VERSION, MAX_UNROLLED, cholesky_lines, inertia_lines, input_lines
    from .layout import coupling_offset, input_offset
except ImportError:  # run as a script (python analytic/codegen.py)
    from codegen_lines import (GENERATOR_VERSION, MAX_UNROLLED, cholesky_lines,  # type: ignore[no-redef]
                               inertia_lines, input_lines)
    from layout import coupling_offset, input_offset  # type: ignore[no-redef]

MODULE_PATH = Path(__file__).with_name("_sensitivity_free.py")
#: numba options of every generated function
JIT = 'cache=True, error_model="numpy", no_cfunc_wrapper=True, _nrt=False'


def _offsets(n: int) -> dict[str, int]:
    """Offsets of the base section of the kernels' p (``analytic.layout``)."""
    nn = n * n
    oK, oMg = 1, 1 + nn
    return {"K": oK, "Mg": oMg, "T": oMg + n, "E": oMg + 2 * n, "C": oMg + 3 * n, "F": oMg + 4 * n,
            "R": coupling_offset(n), "I": input_offset(n)}


def _c(i: int, k: int) -> str:
    """c_ik (symmetric): K_ik cos(psi_i - psi_k) for i != k."""
    return f"C{min(i, k)}_{max(i, k)}"


def _s(i: int, k: int) -> str:
    """s_ik (antisymmetric): K_ik sin(psi_i - psi_k) for i != k."""
    return f"S{i}_{k}" if i < k else f"(-S{k}_{i})"


def field_source(n: int) -> str:
    """Python source of ``sensitivity_free_<n>``."""
    o = _offsets(n)
    ns = 2 * n
    L: list[str] = [f"@nb.njit({JIT})",
                    f"def sensitivity_free_{n}(t, y, out, p, m, m_p, V):",
                    f'    """d/dt (x, S) of the {n}-link chain, no effect on, into out (see the module docstring).',
                    "",
                    "    y = (x, S row-major (2n x m)); V (p.size x m_p): d p / d z of the first m_p columns",
                    '    (its base rows are read)."""']
    a = L.append
    L += inertia_lines(n, "y", differences=True)
    for j in range(n):
        a(f"    u{j} = {'w0' if j == 0 else f'(w{j} - w{j - 1})'}")
        a(f"    e{j} = p[{o['E'] + j}] * u{j}")
        a(f"    m{j} = p[{o['T'] + j}] * TWO_OVER_PI * np.arctan(e{j}) + p[{o['C'] + j}] * u{j}")
        a(f"    sl{j} = p[{o['T'] + j}] * TWO_OVER_PI * p[{o['E'] + j}] / (1.0 + e{j} * e{j}) + p[{o['C'] + j}]")
        a(f"    r{j} -= m{j}")
        if j > 0:
            a(f"    r{j - 1} += m{j}")
    a(f"    me = p[{o['F']}]")
    a(f"    if p[{o['F'] + 1}] != 0.0:")
    a(f"        me += p[{o['F'] + 1}] * np.sin(p[{o['F'] + 2}] * t + p[{o['F'] + 3}])")
    a("    r0 += me")
    L += input_lines(n)

    L += cholesky_lines(n)
    L += _solve_lines(n, "r", "a")
    for i in range(n):
        a(f"    out[{i}] = w{i}")
        a(f"    out[{n + i}] = a{i}")
    for i in range(n):  # Rp and Rw as scalars
        diag = [f"-p[{o['Mg'] + i}] * c{i}"]
        for k in range(n):
            if k == i:
                continue
            a(f"    P{i}_{k} = {_c(i, k)} * w{k} * w{k} - {_s(i, k)} * a{k}")
            diag.append(f" - P{i}_{k}")
            a(f"    W{i}_{k} = -2.0 * {_s(i, k)} * w{k}")
        a(f"    P{i}_{i} = {''.join(diag)}")
        a(f"    W{i}_{i} = 0.0")
    for j in range(n):  # - D^T diag(slope) D, tridiagonal
        a(f"    W{j}_{j} -= sl{j}")
        if j > 0:
            a(f"    W{j - 1}_{j - 1} -= sl{j}")
            a(f"    W{j - 1}_{j} += sl{j}")
            a(f"    W{j}_{j - 1} += sl{j}")
    if_params = _parameter_lines(n, o)
    L += if_params[0]
    a("    for c in range(m):")
    for k in range(ns):
        a(f"        S{k} = y[{ns} + {k} * m + c]")
    for i in range(n):
        a(f"        out[{ns} + {i} * m + c] = S{n + i}")
        terms = " + ".join(f"P{i}_{k} * S{k} + W{i}_{k} * S{n + k}" for k in range(n))
        a(f"        b{i} = {terms}")
    L += if_params[1]
    L += ["    " + line for line in _solve_lines(n, "b", "z")]
    for i in range(n):
        a(f"        out[{ns} + {n + i} * m + c] = z{i}")
    return "\n".join(L) + "\n"


def _parameter_lines(n: int, o: dict[str, int]) -> tuple[list[str], list[str]]:
    """The parameter forcing Q V: the non-zero entries Q_ie = d r_i / d p_e - (d M / d p_e)_i. alpha
    of the base entries e as scalars (before the column loop), and per column c < m_p the sums
    b_i += sum_e Q_ie V[e, c] (inside it). Entries (module docstring of ``analytic.sensitivity``):
    K_ii: -alpha_i; K_ij: -sd_ij w_j^2 - cd_ij alpha_j (row i), sd_ij w_i^2 - cd_ij alpha_i (row j);
    Mg_i: -sin psi_i; T_j, eps_j, c_j: -/+ d M_Rj / d p_e on rows j / j-1; the drive's tau_const,
    q, omega, phi on row 0; the rotor coupling R_j: -alpha_j (row j-1), -alpha_{j-1} (row j); the
    joint-torque input's A_i, B_i: 1, t - t_ref on row i."""
    q: dict[int, list[tuple[int, str]]] = {i: [] for i in range(n)}  # row -> (e, scalar)
    pre = ["    if m_p > 0:  # the non-zero entries of Q"]
    for i in range(n):
        q[i].append((o["K"] + i * n + i, f"(-a{i})"))
        for j in range(i + 1, n):
            e = o["K"] + i * n + j
            pre += [f"        qa{i}_{j} = -sd{i}_{j} * w{j} * w{j} - cd{i}_{j} * a{j}",
                    f"        qb{i}_{j} = sd{i}_{j} * w{i} * w{i} - cd{i}_{j} * a{i}"]
            q[i].append((e, f"qa{i}_{j}"))
            q[j].append((e, f"qb{i}_{j}"))
        q[i].append((o["Mg"] + i, f"(-s{i})"))
    for j in range(n):
        pre += [f"        dT{j} = TWO_OVER_PI * np.arctan(e{j})",
                f"        dE{j} = p[{o['T'] + j}] * TWO_OVER_PI * u{j} / (1.0 + e{j} * e{j})"]
        for e, name in ((o["T"] + j, f"dT{j}"), (o["E"] + j, f"dE{j}"), (o["C"] + j, f"u{j}")):
            q[j].append((e, f"(-{name})"))
            if j > 0:
                q[j - 1].append((e, name))
    pre += [f"        ph = p[{o['F'] + 2}] * t + p[{o['F'] + 3}]",
            "        sph = np.sin(ph)",
            f"        qcph = p[{o['F'] + 1}] * np.cos(ph)",
            "        qtcph = qcph * t",
            f"        inp = p[{o['I']}] != 0.0",
            f"        dtv = t - p[{o['I'] + 1}]"]
    q[0] += [(o["F"], "1.0"), (o["F"] + 1, "sph"), (o["F"] + 2, "qtcph"), (o["F"] + 3, "qcph")]
    for j in range(1, n):  # the rotor coupling R_j on M_{j-1,j}: Q_{j-1} = -alpha_j, Q_j = -alpha_{j-1}
        q[j - 1].append((o["R"] + j, f"(-a{j})"))
        q[j].append((o["R"] + j, f"(-a{j - 1})"))
    body = ["        if c < m_p:"]
    for i in range(n):
        terms = " + ".join(f"{expr} * V[{e}, c]" for e, expr in sorted(q[i]))
        body.append(f"            b{i} += {terms}")
    # the joint-torque input's A_i (1) and B_i (t - t_ref) on row i, while the input is on
    oA, oB = o["I"] + 2, o["I"] + 2 + n
    body.append("            if inp:")
    body += [f"                b{i} += V[{oA + i}, c] + dtv * V[{oB + i}, c]" for i in range(n)]
    return pre, body


def _solve_lines(n: int, rhs: str, res: str) -> list[str]:
    """L L^T res = rhs with the scalars L_i_k, d_i = 1 / L_ii (forward, then back)."""
    L = []
    for i in range(n):
        s = f"{rhs}{i}" + "".join(f" - L{i}_{k} * f{k}" for k in range(i))
        L.append(f"    f{i} = ({s}) * d{i}")
    for i in range(n - 1, -1, -1):
        s = f"f{i}" + "".join(f" - L{k}_{i} * {res}{k}" for k in range(i + 1, n))
        L.append(f"    {res}{i} = ({s}) * d{i}")
    return L


def module_source() -> str:
    """Source of analytic/_sensitivity_free.py: one field per n <= MAX_UNROLLED and its dispatch."""
    parts = [f'"""Variational fields of the free chain, n = 1..{MAX_UNROLLED}. GENERATED by '
             f"analytic.codegen_sensitivity (version {GENERATOR_VERSION}): do not edit, run "
             '`python -m analytic.codegen`."""\n',
             "# fmt: off\n# ruff: noqa\nimport numba as nb\nimport numpy as np\n\n"
             "TWO_OVER_PI = 2.0 / np.pi\n"]
    for n in range(1, MAX_UNROLLED + 1):
        parts.append("\n\n" + field_source(n))
    lines = ["", "", f'@nb.njit({JIT}, inline="always")',
             "def sensitivity_free(t, y, out, p, m, m_p, V):",
             f'    """``sensitivity_free_<n>`` for n = int(p[0]) <= {MAX_UNROLLED} (``dynamics.kernel_work`` None);',
             '    other n leave out untouched."""',
             "    n = int(p[0])"]
    for n in range(1, MAX_UNROLLED + 1):
        lines += [f"    {'if' if n == 1 else 'elif'} n == {n}:",
                  f"        sensitivity_free_{n}(t, y, out, p, m, m_p, V)"]
    parts.append("\n".join(lines) + "\n")
    return "".join(parts)


def main() -> None:
    MODULE_PATH.write_text(module_source())
