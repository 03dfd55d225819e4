"""Generator of the unrolled right-hand-side kernels in ``analytic/_unrolled.py``.

Effects other than the load-dependent friction are in the unrolled kernels too.

A loop over n with n unknown at compile time keeps every entry of M, C, S in memory
and re-reads it after each store; unrolled for a given n, the same arithmetic lives in
registers and a right-hand side of the triple pendulum costs ~70 ns instead of ~180 ns.
The kernels are generated for n = 1 .. MAX_UNROLLED and committed (numba's on-disk
cache then works as for any module); ``rhs_into`` in that module dispatches on n and falls
back to ``analytic.dynamics.rhs_into_loops`` beyond. A test checks that the committed
file is what this generator writes, and that both forms agree.

The effects' terms come from the effect registry (``mbs_pendulum.effects``): each
effect's ``torque`` is traced into source (``mbs_pendulum.effects.kernel_source``) and
written into the unrolled kernels and into ``analytic/_effect_terms.py`` (the loop form
and the layout of the effects' block of p). Adding an effect to the registry and running
the generator is all the kernels need.

Regenerate after changing the model terms:  python -m analytic.codegen  (or, when the
generated files are out of step with the package and it cannot import, python analytic/codegen.py)
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

try:
    from .codegen_lines import GENERATOR_VERSION, MAX_UNROLLED, cholesky_lines, inertia_lines, input_lines
    from .layout import base_size
except ImportError:  # run as a script (python analytic/codegen.py)
    from codegen_lines import (GENERATOR_VERSION, MAX_UNROLLED, cholesky_lines,  # type: ignore[no-redef]
                               inertia_lines, input_lines)
    from layout import base_size  # type: ignore[no-redef]

MODULE_PATH = Path(__file__).with_name("_unrolled.py")
EFFECT_MODULE_PATH = Path(__file__).with_name("_effect_terms.py")


def _registry():  # the generator reads the effect library; the generated kernels do not
    from mbs_pendulum.effects import REGISTRY

    return REGISTRY


def _fields() -> tuple[Callable[[str, int | str], str], str | None]:
    """The loop form's expressions of the effect fields: ``at(name, j)`` for a per-index
    field at index j (offsets o<k> as local names), and the drive lag's time constant (None:
    no lag effect, else the scalar s<m>)."""
    from mbs_pendulum.effects.kernel_source import kernel_layout

    per, scalar = kernel_layout(_registry())
    k_of = {f.name: k for k, f in enumerate(per)}

    def at(name: str, j: int | str) -> str:
        return f"p[o{k_of[name]} + {j}]"

    sca = {f.name: f"p[s{m}]" for m, f in enumerate(scalar)}
    lag = _lag_field()
    return at, (sca[lag] if lag in sca else at(lag, 0)) if lag else None


def _lag_field() -> str | None:
    """The kernel field of the drive-lag effect's time constant (None: no such effect)."""
    from mbs_pendulum.effects.kernel_source import kernel_effects

    lag = [c.kernel_field for e in kernel_effects(_registry()) if e.kernel_term == "drive_lag"
           for c in e.kernel_coefficients()]
    return lag[0] if lag else None


def _terms(at: Callable[[str, int | str], str], j: int | str, phi: str, w: str, psi: str, psi_dot: str,
           eps: str, load: str | None = None) -> list[Any]:
    """The traced terms at index j: joint and link terms, or with ``load`` the bearing terms."""
    from mbs_pendulum.effects.kernel_source import term_sources
    from mbs_pendulum.effects.terms import Source, State

    S = Source
    state = State(phi=S(phi), w=S(w), psi=S(psi), psi_dot=S(psi_dot), eps=S(eps), t=S("t"),
                  load=S(load) if load else None)
    kinds = ("bearing",) if load else ("joint", "link")
    return term_sources(_registry(), state, lambda name: at(name, j), kinds)


_NB = '@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True, inline="always")'
#: the effect terms are compiled once, not inlined into every kernel and integrator (with the
#: dictionary's terms, inlining them took the first compilation from ~40 s to ~210 s)
_NB_CALL = '@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True)'
#: the free kernels allocate nothing: compiled without reference counting (each array
#: argument of a compiled call otherwise costs an atomic increment and decrement, ~15 ns
#: of a ~70 ns field of the triple pendulum); what they call compiles the same way
_NB_FREE = '@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True, _nrt=False)'


def _flip(sign: str) -> str:
    return "+" if sign == "-" else "-"


def _row(sign: str, row: str, col: str = "j") -> str:
    """Source adding a term's derivatives to row ``row`` of Rp, Rw (column ``col``: j for
    d/dphi + d/dpsi, j - 1 for the d/dphi of phi_j = psi_j - psi_{j-1}) and rt."""
    if col == "j":
        return f"Rp[{row}, j] {sign}= dphi + dpsi; Rw[{row}, j] {sign}= dw + dpd; rt[{row}] {sign}= dt"
    return f"Rp[{row}, {col}] {sign}= dphi; Rw[{row}, {col}] {sign}= dw"


def _jacobian_lines(at: Callable[[str, int | str], str], flags: list[str]) -> list[str]:
    """``effect_jacobian``: the joint and link terms' derivatives added to d r / d psi (Rp),
    d r / d psi_dot (Rw) and d r / d t (rt). With phi_j = psi_j - psi_{j-1}, w_j likewise, a
    term's derivative by psi_j is d/dphi + d/dpsi and by psi_{j-1} is -d/dphi; a joint term
    enters r_j with -1 and r_{j-1} with +1 (D^T), a link term r_j with +1."""
    from mbs_pendulum.effects.kernel_source import term_jacobians
    from mbs_pendulum.effects.terms import Source, State

    S = Source
    state = State(phi=S("phi"), w=S("w"), psi=S("psi"), psi_dot=S("psi_dot"), eps=S("eps"), t=S("t"))
    jac = term_jacobians(_registry(), state, lambda name: at(name, "j"))
    L = ["", "", _NB_CALL, "def effect_jacobian(t, x, p, Rp, Rw, rt, n, oX):",
         '    """Add the joint and link terms\' derivatives to d r/d psi (Rp), d r/d psi_dot (Rw) and',
         '    d r/d t (rt) (n x n, n x n, n), r the generalized force of analytic.dynamics."""',
         "    oE = 1 + n * n + 2 * n", "#OFFSETS"]
    for tj in jac:
        d = tj.derivatives
        L += [f"    if p[oX + {1 + flags.index(tj.effect)}] != 0.0:  # {tj.effect}",
              "        for j in range(n):",
              "            psi = x[j]", "            psi_dot = x[n + j]",
              "            phi = psi - (x[j - 1] if j > 0 else 0.0)",
              "            w = psi_dot - (x[n + j - 1] if j > 0 else 0.0)", "            eps = p[oE + j]",
              f"            if {tj.guard}:",
              f"                dphi = {d['phi']}", f"                dw = {d['w']}", f"                dpsi = {d['psi']}",
              f"                dpd = {d['psi_dot']}", f"                dt = {d['t']}"]
        ind = " " * 16
        own = "-" if tj.kind == "joint" else "+"  # the term's sign in r_j
        L += [f"{ind}{_row(own, 'j')}"]
        L += [f"{ind}if j > 0:", f"{ind}    {_row(_flip(own), 'j', 'j - 1')}"]
        if tj.kind == "joint":  # D^T: the joint torque also acts, reversed, on link j - 1
            L += [f"{ind}    {_row(_flip(own), 'j - 1')}", f"{ind}    {_row(own, 'j - 1', 'j - 1')}"]
    return L


def _joint_state_lines(at: Callable[[str, int | str], str], flags: list[str], lag: str | None) -> list[str]:
    """The joint-state term (presliding friction) in ``effect_forces``: its torque M_Rj (with
    the signs of a joint term) and its states' rates z_j' into out[oz + j], oz = 2n (+1 behind a
    drive lag state), written whenever the effect is on (no amplitude guard: the state runs)."""
    from mbs_pendulum.effects.kernel_source import joint_state_sources
    from mbs_pendulum.effects.terms import Source, State

    S = Source
    state = State(phi=S("phi"), w=S("w"), psi=S("psi"), psi_dot=S("psi_dot"), eps=S("eps"), t=S("t"), z=S("z"))
    found = joint_state_sources(_registry(), state, lambda name: at(name, "j"))
    if found is None:
        return []
    name, torque, rate = found
    oz = "2 * n" if lag is None else f"2 * n + (1 if {lag} > 0.0 else 0)"
    return [f"    if p[oX + {1 + flags.index(name)}] != 0.0:  # {name}: states z_j behind (psi, psi_dot[, tau_m])",
            f"        oz = {oz}", "        prev_w = 0.0", "        prev_q = 0.0", "        for j in range(n):",
            "            psi = x[j]", "            psi_dot = x[n + j]", "            w = psi_dot - prev_w",
            "            phi = psi - prev_q", "            prev_w = psi_dot", "            prev_q = psi",
            "            eps = p[oE + j]", "            z = x[oz + j]", f"            v = {torque}",
            "            work[wr + j] -= v", "            if j > 0:", "                work[wr + j - 1] += v",
            f"            out[oz + j] = {rate}"]


def _joint_state_field() -> tuple[str | None, tuple[str, ...]]:
    """(the joint-state effect's name, its kernel fields), or (None, ())."""
    from mbs_pendulum.effects.kernel_source import JOINT_STATE, kernel_effects

    for e in kernel_effects(_registry()):
        if e.kernel_term == JOINT_STATE:
            return e.name, tuple(c.kernel_field for c in e.kernel_coefficients())
    return None, ()


def _parameter_lines(at: Callable[[str, int | str], str], flags: list[str]) -> list[str]:
    """``effect_parameter_forces``: the joint and link terms' derivatives by their coefficients'
    entries of p and by eps_j, added to the columns of Q (d r / d p, n x p.size), with the
    signs of r: a joint term enters r_j with -1 and r_{j-1} with +1, a link term r_j with +1."""
    from mbs_pendulum.effects.kernel_source import kernel_layout, term_parameter_jacobians
    from mbs_pendulum.effects.terms import Source, State

    per, _ = kernel_layout(_registry())
    k_of = {f.name: k for k, f in enumerate(per)}
    S = Source
    state = State(phi=S("phi"), w=S("w"), psi=S("psi"), psi_dot=S("psi_dot"), eps=S("eps"), t=S("t"))
    jac = term_parameter_jacobians(_registry(), state, lambda name: at(name, "j"))
    L = ["", "", _NB_CALL, "def effect_parameter_forces(t, x, p, Q, n, oX):",
         '    """Add d r / d p of the joint and link terms of the effects that are on (their',
         "    coefficients' entries of p, and eps_j) to the columns of Q (n x p.size), r the generalized",
         '    force of analytic.dynamics (no amplitude guard: the derivative at a zero amplitude counts)."""',
         "    oE = 1 + n * n + 2 * n", "#OFFSETS"]
    for tj in jac:
        L += [f"    if p[oX + {1 + flags.index(tj.effect)}] != 0.0:  # {tj.effect}",
              "        for j in range(n):",
              "            psi = x[j]", "            psi_dot = x[n + j]",
              "            phi = psi - (x[j - 1] if j > 0 else 0.0)",
              "            w = psi_dot - (x[n + j - 1] if j > 0 else 0.0)", "            eps = p[oE + j]"]
        own = "-" if tj.kind == "joint" else "+"
        cols = [(f"o{k_of[name]} + j", expr) for name, expr in tj.derivatives.items()]
        if tj.d_eps != "0.0":
            cols.append(("oE + j", tj.d_eps))
        for col, expr in cols:
            L += [f"            d = {expr}", f"            Q[j, {col}] {own}= d"]
            if tj.kind == "joint":
                L += ["            if j > 0:", f"                Q[j - 1, {col}] {_flip(own)}= d"]
    return L


def effect_module_source() -> str:
    """Source of analytic/_effect_terms.py: the layout of the effects' block of p and the
    loop form of the effect terms (any n)."""
    from mbs_pendulum.effects.kernel_source import flag_effects, kernel_effects, kernel_layout

    per, scalar = kernel_layout(_registry())
    flags = flag_effects(_registry())
    at, lag = _fields()
    K, E = len(per), len(flags)
    offsets = [f"    o{k} = oX + {1 + E} + {k} * n" for k in range(K)]
    offsets += [f"    s{m} = oX + {1 + E} + {K} * n + {m}" for m in range(len(scalar))]
    offsets.append(f"    og = oX + {1 + E} + {K} * n + {len(scalar)}  # gravity g [m/s^2]")
    L: list[str] = [
        f'"""Effect terms of the kernels (loop form) and the layout of their block of p. GENERATED by '
        f'analytic.codegen (version {GENERATOR_VERSION}) from the effect registry: do not edit, run '
        f'`python -m analytic.codegen`."""',
        "# fmt: off\n# ruff: noqa\nimport numba as nb\nimport numpy as np\n",
        "#: effects with a term in the equations of motion: p[oX + 1 + e] is 1.0 where effect e is on",
        "FLAG_EFFECTS = (" + "".join(f"\n    {name!r}," for name in flags) + "\n)",
        "#: per-index fields of the effects' block of p, after the flags: (name, default, amplitude, effect)",
        "INDEX_FIELDS = (" + "".join(f"\n    ({f.name!r}, {f.default!r}, {f.amplitude!r}, {f.effect!r})," for f in per) + "\n)",
        "#: scalar fields, after the per-index ones: (name, default, amplitude, effect)",
        "SCALAR_FIELDS = (" + "".join(f"\n    ({f.name!r}, {f.default!r}, {f.amplitude!r}, {f.effect!r})," for f in scalar) + "\n)",
        "#: fields of the chain an effect's term reads (not identified): effect -> field names",
        "CONTEXT_FIELDS = {" + "".join(f"\n    {e.name!r}: {tuple(n for n, _ in e.context_fields)!r},"
                                      for e in kernel_effects(_registry()) if e.context_fields) + "\n}",
        "#: the field whose positive value makes the drive torque a lag state (None: none)",
        f"DRIVE_LAG_FIELD = {_lag_field()!r}",
        "#: the effect whose term has a state per joint (z_j behind psi, psi_dot[, tau_m]), and its fields",
        f"JOINT_STATE_EFFECT = {_joint_state_field()[0]!r}",
        f"JOINT_STATE_FIELDS = {_joint_state_field()[1]!r}",
        "",
        "",
        _NB_CALL,
        "def effect_forces(t, x, out, p, work, n, oX):",
        '    """Add the joint and link terms of the effects that are on to r (work[3n^2:3n^2+n]) and,',
        '    with a drive lag, write tau_m\' into out[2n]."""',
        "    wr = 3 * n * n",
        "    oE = 1 + n * n + 2 * n",
        "    oF = oE + 2 * n",
        "#OFFSETS",
    ]
    terms = _terms(at, "j", "phi", "w", "psi", "psi_dot", "eps")
    for ts in terms:
        L += [f"    if p[oX + {1 + flags.index(ts.effect)}] != 0.0:  # {ts.effect}",
              "        prev_w = 0.0", "        prev_q = 0.0", "        for j in range(n):",
              "            psi = x[j]", "            psi_dot = x[n + j]", "            w = psi_dot - prev_w",
              "            phi = psi - prev_q", "            prev_w = psi_dot", "            prev_q = psi",
              "            eps = p[oE + j]", f"            if {ts.guard}:", f"                v = {ts.expression}"]
        if ts.kind == "joint":
            L += ["                work[wr + j] -= v", "                if j > 0:", "                    work[wr + j - 1] += v"]
        else:
            L += ["                work[wr + j] += v"]
    L += _joint_state_lines(at, flags, lag)
    if lag is not None:  # the drive applies the state tau_m = x[2n], tau_m' = (M_e - tau_m) / T_lag
        L += [f"    if {lag} > 0.0:", "        me = p[oF]", "        if p[oF + 1] != 0.0:",
              "            me += p[oF + 1] * np.sin(p[oF + 2] * t + p[oF + 3])",
              "        work[wr] += x[2 * n] - me  # the drive applies tau_m, not M_e",
              f"        out[2 * n] = (me - x[2 * n]) / {lag}"]
    L += _jacobian_lines(at, flags)
    L += _parameter_lines(at, flags)
    bearing = _terms(at, "j", "phi", "w", "x[j]", "x[n + j]", "p[oE + j]", load="load")
    on = " or ".join(f"p[oX + {1 + flags.index(ts.effect)}] != 0.0" for ts in bearing) or "False"
    L += ["", "", _NB, "def bearing_on(p, n, oX):", '    """Whether a bearing term (it reads the reaction force) is on."""',
          f"    return {on}", "", ""]
    L += [_NB_CALL, "def bearing_torques(t, x, p, acc, mr, n, oX):",
          '    """M_Rj [N m] of the bearing terms into mr, the reaction forces F_j from the accelerations',
          '    acc = psi_ddot (analytic.dynamics: F_j = sum_{i>=j} a_i e\'\'_i + m_j^tail sum_{i<j} l_i',
          '    e\'\'_i + m_j^tail (0, g), a_i = M_i / g)."""',
          "    oMg = 1 + n * n", "    oE = oMg + 2 * n", "#OFFSETS", "    g = p[og]"]
    if bearing:
        tail, ell = at("tail_mass_kg", "j"), at("length_m", "i")
        L += ["    ex = np.empty(n)", "    ey = np.empty(n)", "    for i in range(n):",
              "        c, s_ = np.cos(x[i]), np.sin(x[i])", "        w2 = x[n + i] * x[n + i]",
              "        ex[i] = acc[i] * c - w2 * s_", "        ey[i] = acc[i] * s_ + w2 * c",
              "    for j in range(n):", "        fx = 0.0", f"        fy = {tail} * g", "        for i in range(n):",
              f"            coef = p[oMg + i] / g if i >= j else {tail} * {ell}",
              "            fx += coef * ex[i]", "            fy += coef * ey[i]",
              "        load = np.sqrt(fx * fx + fy * fy)",
              "        w = x[n + j] - (x[n + j - 1] if j > 0 else 0.0)",
              "        phi = x[j] - (x[j - 1] if j > 0 else 0.0)",
              "        m = 0.0"]
        for ts in bearing:
            L += [f"        if {ts.guard}:  # {ts.effect}", f"            m += {ts.expression}"]
        L += ["        mr[j] = m"]
    else:
        L += ["    for j in range(n):", "        mr[j] = 0.0"]
    return _with_offsets(L, offsets) + "\n"


def _with_offsets(lines: list[str], offsets: list[str]) -> str:
    """Replace each "#OFFSETS" marker by the offset assignments its function uses."""
    import re

    text = "\n".join(lines)
    out = []
    for k, chunk in enumerate(text.split("#OFFSETS")):
        if k > 0:
            body = chunk.split("\n\n\n")[0]
            used = [o for o in offsets if re.search(rf"\b{o.split()[0]}\b", body)]
            chunk = "\n".join(used) + chunk if used else chunk.lstrip("\n")
        out.append(chunk)
    return "".join(out)


def _loads_offset(n: int) -> int:
    """analytic.dynamics.packed_size(n) from the registry's layout (the generator does not
    import the kernels it writes)."""
    from mbs_pendulum.effects.kernel_source import flag_effects, kernel_layout

    per, scalar = kernel_layout(_registry())
    return base_size(n) + 1 + len(flag_effects(_registry())) + len(per) * n + len(scalar) + 1


def rhs_source(n: int, effects: bool = True) -> str:
    """Python source of the unrolled kernel for n links (eq. 2 + eq. 3 + forcing + the gas
    load where its block is on): with the effects' terms and the gas load (``rhs_into_<n>``) or
    without either (``rhs_free_<n>``, no work array)."""
    nn = n * n
    oMg = 1 + nn
    oT, oE, oC, oF = oMg + n, oMg + 2 * n, oMg + 3 * n, oMg + 4 * n
    L: list[str] = []
    a = L.append
    # compiled once each and called from rhs_into (IR-inlining the four free kernels took ~14 s
    # of a first run's ~20 s of compilation; warm runs +3 %)
    a(_NB_CALL if effects else _NB_FREE)
    if effects:
        a(f"def rhs_into_{n}(t, x, out, p, work):")
        a(f'    """dx/dt of the {n}-link chain into out (work: scratch of analytic.dynamics.work_size(n), used with effects on)."""')
    else:
        a(f"def rhs_free_{n}(t, x, out, p):")
        a(f'    """dx/dt of the {n}-link chain into out, no effect on (p\'s effects block is not read)."""')
    L += inertia_lines(n, "x")
    for j in range(n):
        rel = f"w{j}" if j == 0 else f"(w{j} - w{j - 1})"
        a(f"    u{j} = {rel}")
        a(f"    m{j} = p[{oT + j}] * TWO_OVER_PI * np.arctan(p[{oE + j}] * u{j}) + p[{oC + j}] * u{j}")
        a(f"    r{j} -= m{j}")
        if j > 0:
            a(f"    r{j - 1} += m{j}")
    a(f"    me = p[{oF}]")
    a(f"    if p[{oF + 1}] != 0.0:")
    a(f"        me += p[{oF + 1}] * np.sin(p[{oF + 2}] * t + p[{oF + 3}])")
    a("    r0 += me")
    L += input_lines(n)
    # effects (analytic._effect_terms, generated from mbs_pendulum.effects): joint and link
    # terms and the drive lag through r in work; a bearing term needs the loop form
    wr = 3 * n * n
    oX = base_size(n)
    if effects:
        a(f"    if p[{oX}] != 0.0:")
        for i in range(n):
            a(f"        work[{wr + i}] = r{i}")
        a(f"        effect_forces(t, x, out, p, work, {n}, {oX})")
        for i in range(n):
            a(f"        r{i} = work[{wr + i}]")

    # the gas load (analytic.gas_load): its generalised forces through out[n:2n], at the
    # loads' block behind the effects' block (p[packed_size(n)] its switch); not in the free
    # kernels (a load on gives a work array, ``dynamics.kernel_work``), whose first run then
    # does not compile the gas load's three functions (~0.9 s)
    if effects:
        oL = _loads_offset(n)
        a(f"    if p[{oL}] != 0.0:")
        a(f"        generalised_forces(x, p, {oL}, {n}, out, {n})")
        for i in range(n):
            a(f"        r{i} += out[{n + i}]")

    L += cholesky_lines(n)
    for i in range(n):
        s = f"r{i}" + "".join(f" - L{i}_{k} * y{k}" for k in range(i))
        a(f"    y{i} = ({s}) * d{i}")
    for i in range(n - 1, -1, -1):
        s = f"y{i}" + "".join(f" - L{k}_{i} * z{k}" for k in range(i + 1, n))
        a(f"    z{i} = ({s}) * d{i}")
    for i in range(n):
        a(f"    out[{i}] = w{i}")
        a(f"    out[{n + i}] = z{i}")
    return "\n".join(L) + "\n"


def module_source(max_n: int = MAX_UNROLLED) -> str:
    """Source of analytic/_unrolled.py: one kernel per n and the dispatching rhs_into."""
    parts = [
        f'"""Unrolled right-hand-side kernels, n = 1..{max_n}. GENERATED by analytic.codegen '
        f'(version {GENERATOR_VERSION}): do not edit, run `python -m analytic.codegen`."""\n',
        "# fmt: off\n# ruff: noqa\nimport numba as nb\nimport numpy as np\n\n"
        "from ._effect_terms import bearing_on, effect_forces\nfrom .dynamics import rhs_into_loops\n"
        "from .gas_load import generalised_forces\nfrom .layout import base_size_nb\n\nTWO_OVER_PI = 2.0 / np.pi\n"
        f"#: the largest n with an unrolled kernel\nMAX_UNROLLED = {max_n}\n",
    ]
    for n in range(1, max_n + 1):
        parts.append("\n\n" + rhs_source(n))
    for n in range(1, max_n + 1):
        parts.append("\n\n" + rhs_source(n, effects=False))
    lines = ["\n\n@nb.njit(cache=True, error_model=\"numpy\", no_cfunc_wrapper=True, inline=\"always\")", "def rhs_into(t, x, out, p, work):",
             '    """dx/dt into out for any n: the unrolled kernel where there is one, else the loop form.',
             "",
             f"    ``work`` None (a caller's promise: no effect on and n <= {max_n}) compiles the kernels without",
             "    the effects' terms only; numba prunes the other branch per type of ``work``, so a run",
             '    without effects never compiles them."""',
             "    n = int(p[0])",
             "    if work is None:",
             f"        if n > {max_n}:",
             f'            raise ValueError("rhs_into: work None needs n <= {max_n} (analytic.dynamics.kernel_work)")',
             "        rhs_free(t, x, out, p)",
             "    else:",
             "        ox = base_size_nb(n)",
             "        if p[ox] != 0.0 and bearing_on(p, n, ox):  # a bearing term: only the loop form has it",
             "            rhs_into_loops(t, x, out, p, work)"]
    for n in range(1, max_n + 1):
        lines += [f"        elif n == {n}:", f"            rhs_into_{n}(t, x, out, p, work)"]
    lines += ["        else:", "            rhs_into_loops(t, x, out, p, work)"]
    parts.append("\n".join(lines) + "\n")
    free = ["", "", _NB_FREE[:-1] + ', inline="always")', "def rhs_free(t, x, out, p):",
            f'    """dx/dt into out without effects, n <= {max_n} (``analytic.dynamics.kernel_work`` None):',
            "    the free kernels' dispatch for callers compiled without reference counting (the",
            '    stepping loop\'s free field); other n leave out untouched (kernel_work rules them out)."""',
            "    n = int(p[0])"]
    for n in range(1, max_n + 1):
        free += [f"    {'if' if n == 1 else 'elif'} n == {n}:", f"        rhs_free_{n}(t, x, out, p)"]
    parts.append("\n".join(free) + "\n")
    return "".join(parts)


def main() -> None:
    try:
        from . import codegen_dop853, codegen_sensitivity
        from .cache_guard import clear_stale
    except ImportError:  # run as a script (python analytic/codegen.py)
        import codegen_dop853  # type: ignore[no-redef]
        import codegen_sensitivity  # type: ignore[no-redef]
        from cache_guard import clear_stale  # type: ignore[no-redef]

    EFFECT_MODULE_PATH.write_text(effect_module_source())
    MODULE_PATH.write_text(module_source())
    codegen_dop853.main()
    codegen_sensitivity.main()
    # numba checks only a cached function's own file: drop the compiled caches made from
    # other sources, so callers of the kernels (integrator, variational equations) recompile
    stale = clear_stale()
    print(f"wrote {EFFECT_MODULE_PATH}, {MODULE_PATH}, {codegen_dop853.MODULE_PATH} and "
          f"{codegen_sensitivity.MODULE_PATH}; removed {len(stale)} cached numba files")


if __name__ == "__main__":
    main()
