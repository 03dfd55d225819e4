"""Kernel lines shared by the generators of the unrolled fields (``codegen``: the state field,
``codegen_sensitivity``: the variational field): the inertia, gravity and velocity terms of
eq. 2 and the Cholesky factor of the mass matrix, each a list of source lines for n links
with every product a scalar."""

from __future__ import annotations

try:
    from .layout import coupling_offset, input_offset
except ImportError:  # run as a script (python analytic/codegen.py)
    from layout import coupling_offset, input_offset  # type: ignore[no-redef]

#: the generators' version (written into the generated modules' docstrings)
GENERATOR_VERSION = 7
#: the largest n with an unrolled kernel
MAX_UNROLLED = 4


def inertia_lines(n: int, state: str, differences: bool = False) -> list[str]:
    """Kernel lines for n links reading the state array ``state``: w_i, cos/sin psi_i, the
    mass matrix's off-diagonal C_ij = K_ij cos(psi_i - psi_j) and S_ij = K_ij sin(psi_i -
    psi_j), and r_i = -(Mg_i sin psi_i + sum_j S_ij w_j^2) (gravity and the velocity terms of
    eq. 2); with ``differences`` also cd_ij, sd_ij = cos, sin(psi_i - psi_j) themselves."""
    oK, oMg = 1, 1 + n * n
    L = []
    for i in range(n):
        L += [f"    w{i} = {state}[{n + i}]", f"    c{i} = np.cos({state}[{i}])", f"    s{i} = np.sin({state}[{i}])"]
    for i in range(n):
        for j in range(i + 1, n):
            L.append(f"    k{i}_{j} = p[{oK + i * n + j}]")
            if differences:
                L += [f"    cd{i}_{j} = c{i} * c{j} + s{i} * s{j}", f"    sd{i}_{j} = s{i} * c{j} - c{i} * s{j}",
                      f"    C{i}_{j} = k{i}_{j} * cd{i}_{j}", f"    S{i}_{j} = k{i}_{j} * sd{i}_{j}"]
            else:
                L += [f"    C{i}_{j} = k{i}_{j} * (c{i} * c{j} + s{i} * s{j})",
                      f"    S{i}_{j} = k{i}_{j} * (s{i} * c{j} - c{i} * s{j})"]
    for i in range(n):
        terms = [f"p[{oMg + i}] * s{i}"]
        for j in range(n):
            if j > i:
                terms.append(f" + S{i}_{j} * w{j} * w{j}")
            elif j < i:
                terms.append(f" - S{j}_{i} * w{j} * w{j}")
        L.append(f"    r{i} = -({''.join(terms)})")
    return L


def input_lines(n: int) -> list[str]:
    """Kernel lines adding the joint-torque input of the current piece, Q_in,i = A_i + B_i (t -
    t_ref), to r_i while its switch is on (``analytic.layout``); dti = t - t_ref is kept."""
    oI = input_offset(n)
    L = [f"    if p[{oI}] != 0.0:", f"        dti = t - p[{oI + 1}]"]
    L += [f"        r{i} += p[{oI + 2 + i}] + p[{oI + 2 + n + i}] * dti" for i in range(n)]
    return L


def cholesky_lines(n: int) -> list[str]:
    """Kernel lines of the Cholesky factor M = L L^T of the mass matrix (diagonal K_ii,
    off-diagonal C_ij from ``inertia_lines``, plus the rotor coupling R_j on (j-1, j):
    ``analytic.layout``) as scalars L_i_j, keeping d_j = 1 / L_jj."""
    oK, oR = 1, coupling_offset(n)

    def mij(i: int, j: int) -> str:
        if i == j:
            return f"p[{oK + i * n + i}]"
        a, b = min(i, j), max(i, j)
        return f"(C{a}_{b} + p[{oR + b}])" if b == a + 1 else f"C{a}_{b}"

    L = []
    for j in range(n):
        s = mij(j, j) + "".join(f" - L{j}_{k} * L{j}_{k}" for k in range(j))
        L.append(f"    d{j} = 1.0 / np.sqrt({s})")
        for i in range(j + 1, n):
            s = mij(i, j) + "".join(f" - L{i}_{k} * L{j}_{k}" for k in range(j))
            L.append(f"    L{i}_{j} = ({s}) * d{j}")
    return L
