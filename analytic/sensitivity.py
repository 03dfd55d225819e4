"""Forward sensitivities of the free chain: d x(t) / d z for parameters and initial states.

For x' = f(t, x, p(z)) with x(t0) = x0(z), the sensitivity S = d x / d z (2n x m) obeys

    S' = J(t, x) S + (d f / d p) (d p / d z),     S(t0) = d x0 / d z,

J = d f / d x the closed-form Jacobian: with the force derivatives Rp, Rw of
``dynamics.force_jacobian``, dS_psi_dot = M^{-1} (Rp S_psi + Rw S_psi_dot + Q V), one solve
with M for all m columns. For the base section of
the kernels' parameter vector p (``dynamics`` module docstring), with alpha = psi_ddot held,
M alpha = r and w = psi_dot,

    d alpha / d p_e = M^{-1} (d r / d p_e - (d M / d p_e) alpha) = M^{-1} Q_e,

    K_ii      Q_i = -alpha_i
    K_ij, i<j Q_i = -sin(psi_i - psi_j) w_j^2 - cos(psi_i - psi_j) alpha_j,
              Q_j = +sin(psi_i - psi_j) w_i^2 - cos(psi_i - psi_j) alpha_i
              (the kernels read the upper triangle of K: the lower entries have no effect)
    M_g,i     Q_i = -sin psi_i
    T_j, eps_j, c_j (M_Rj = T_j (2/pi) arctan(eps_j v_j) + c_j v_j, v_j = w_j - w_{j-1}):
              Q_j = -d M_Rj / d p_e,  Q_{j-1} = +d M_Rj / d p_e, with
              d M_Rj / d T_j = (2/pi) arctan(eps_j v_j),
              d M_Rj / d eps_j = T_j (2/pi) v_j / (1 + (eps_j v_j)^2),  d M_Rj / d c_j = v_j
    drive     Q_1 = 1 (tau_const), sin(omega t + phi) (q), q t cos(omega t + phi) (omega),
              q cos(omega t + phi) (phi).

With an effect on (joint and link terms), its entries of the effects' block add their own
columns, d r / d p_e of each term by its coefficients and by the eps_j it may read (Stribeck
does), generated from each effect's ``torque`` by forward-mode differentiation
(``_effect_terms.effect_parameter_forces``, ``analytic.codegen``). A bearing term or a drive
lag (``dynamics.smooth_effects`` false) is not covered.

At a switch of a piecewise-constant drive at t_s(z) the state is continuous and f jumps
from f- to f+; a later switch runs longer on f-:

    S+ = S- + (f- - f+) d t_s / d z.

The augmented state (x, S) is advanced by the package's DOP853 (``dop853``), its error
measured on x at the given tolerances and on S at ``SENSITIVITY_RTOL_FACTOR`` x rtol with
the same atol (measured on x alone, the steps miss what moves only S: a term whose
coefficient is 0 forces its column in pulses at the velocity reversals the state does not
see, 3e-3 off at rtol 1e-9); the samples come from the same dense output.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .chain import Array
from ._dop853_steps import error_norm
from .dop853_wide import dense_coefficients_wide, error_norm_wide, stage_sum_wide
from .dop853 import ONE, ZERO, C, N_STAGES, state_token, copy_into, copy_row, eval_dense_row, start_step, start_step_trial, step_factor
from .dynamics import ChainModel, force_jacobian, kernel_work, smooth_effects, work_size
from .integrate import IntegrationError, set_piece
from .layout import base_size, base_size_nb, drive_offset, input_offset
from ._effect_terms import effect_parameter_forces
from .parameter_derivatives import parameter_forces
from .kernel_select import rhs_sized, sensitivity_free_sized

TWO_OVER_PI = 2.0 / np.pi
#: the sensitivities' error is controlled at this multiple of the state's rtol (1e3: ~1e-6 of
#: the Jacobian at the identification's rtol 1e-9) and at the state's atol (a column of a
#: weak parameter is small: its entries need the absolute bound)
SENSITIVITY_RTOL_FACTOR = 1e3


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True)
def sensitivity_field(t, y, out, p, fx, V, m_p, rows, buf):
    """out = d/dt (x, S) for y = (x, S row-major), S of shape (2n, m), m = (y.size - 2n) / 2n.

    V (p.size x m_p): d p / d z of the first m_p columns (the parameters); the other columns
    (initial states, switch instants) have no forcing term. rows: the base entries of p
    where V has a nonzero row (the others add nothing to Q V). fx: the kernels' scratch
    (None without effects, ``kernel_work``). buf: ``sensitivity_buffers(p)``."""
    work, Rp, Rw, vec, acc, Q = buf
    n = int(p[0])
    ns = 2 * n
    m = (y.size - ns) // ns
    x = y[:ns]
    S = y[ns:].reshape((ns, m))
    dS = out[ns:].reshape((ns, m))
    force_jacobian(t, x, p, fx, work, Rp, Rw, vec, acc)
    for i in range(n):
        out[i] = x[n + i]
        out[n + i] = acc[i]
    # dS_psi = S_psi_dot; dS_psi_dot = M^{-1} (Rp S_psi + Rw S_psi_dot + Q V): one solve of n x m
    for i in range(n):
        for c in range(m):
            dS[i, c] = S[n + i, c]
            dS[n + i, c] = 0.0
        for k in range(n):
            rp = Rp[i, k]
            rw = Rw[i, k]
            for c in range(m):
                dS[n + i, c] += rp * S[k, c] + rw * S[n + k, c]
    oX = base_size_nb(n)
    effects = fx is not None and p[oX] != 0.0  # the effects switch
    if m_p > 0:
        parameter_forces(t, x, p, acc, work, Q)
        if effects:  # the joint and link terms' d r / d p (generated): their entries, and eps
            for i in range(n):
                for e in range(oX, p.size):
                    Q[i, e] = 0.0
            effect_parameter_forces(t, x, p, Q, n, oX)
        for r in range(rows.size):
            e = rows[r]
            for i in range(n):
                q = Q[i, e]
                if q != 0.0:
                    for c in range(m_p):
                        dS[n + i, c] += q * V[e, c]
    _chol_solve_columns(work, n, dS[n:], m)


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True)
def _chol_solve_columns(L, n, B, m):
    """Solve L L^T X = B for the n x m block B in place (L from ``dynamics._cholesky_inplace``
    at L[0:], row-major n x n, 1 / L_jj on its diagonal), all columns in each sweep."""
    for i in range(n):
        for k in range(i):
            lik = L[i * n + k]
            for c in range(m):
                B[i, c] -= lik * B[k, c]
        d = L[i * n + i]
        for c in range(m):
            B[i, c] *= d
    for i in range(n - 1, -1, -1):
        for k in range(i + 1, n):
            lki = L[k * n + i]
            for c in range(m):
                B[i, c] -= lki * B[k, c]
        d = L[i * n + i]
        for c in range(m):
            B[i, c] *= d


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True)
def _stages(s0, s1, t, y, h, Kst, ynew, ytmp, p, fx, V, m_p, rows, buf):
    """Stages s0 <= s < s1 of a DOP853 step of the augmented system (stage 12 into ynew)."""
    for s in range(s0, s1):
        if s == N_STAGES:
            stage_sum_wide(Kst, s, y, h, ynew, y.size)
            sensitivity_field(t + h, ynew, Kst[s], p, fx, V, m_p, rows, buf)
        else:
            stage_sum_wide(Kst, s, y, h, ytmp, y.size)
            sensitivity_field(t + C[s] * h, ytmp, Kst[s], p, fx, V, m_p, rows, buf)


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True, _nrt=False)
def _stages_free(s0, s1, t, y, h, Kst, ynew, ytmp, p, V, m_p, n2):
    """``_stages`` with the generated free field (``_sensitivity_free``, no effect on, n <=
    MAX_UNROLLED; n2: the state x's ``dop853.state_token``, ``kernel_select``), without
    reference counting."""
    ns = 2 * int(p[0])
    m = (y.size - ns) // ns
    for s in range(s0, s1):
        if s == N_STAGES:
            stage_sum_wide(Kst, s, y, h, ynew, y.size)
            sensitivity_free_sized(n2, t + h, ynew, Kst[s], p, m, m_p, V)
        else:
            stage_sum_wide(Kst, s, y, h, ytmp, y.size)
            sensitivity_free_sized(n2, t + C[s] * h, ytmp, Kst[s], p, m, m_p, V)


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True, inline="always")
def _field(t, y, out, p, fx, V, m_p, rows, buf, n2):
    """The variational field: the generated free one where fx is None (numba prunes by its
    type), else ``sensitivity_field``."""
    if fx is None:
        ns = 2 * int(p[0])
        sensitivity_free_sized(n2, t, y, out, p, (y.size - ns) // ns, m_p, V)
    else:
        sensitivity_field(t, y, out, p, fx, V, m_p, rows, buf)


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True, inline="always")
def _advance(s0, s1, t, y, h, Kst, ynew, ytmp, p, fx, V, m_p, rows, buf, n2):
    """Stages s0 <= s < s1 by ``_stages_free`` where fx is None, else ``_stages``."""
    if fx is None:
        _stages_free(s0, s1, t, y, h, Kst, ynew, ytmp, p, V, m_p, n2)
    else:
        _stages(s0, s1, t, y, h, Kst, ynew, ytmp, p, fx, V, m_p, rows, buf)


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True)
def _segment(t0, t1, y, h, rtol, atol, t_eval, out, i_out, max_steps, p, fx, V, m_p, rows, buf, n2):
    """Advance y in place from t0 to t1, writing the samples t_eval in (t0, t1] (and t0 if
    i_out is at it); error measured on the state x = y[:2n]. Returns (h_next, i_out, n_fev,
    status): 0 ok, 1 step underflow, 2 non-finite, 3 too many steps."""
    N = y.size
    ns = 2 * int(p[0])
    Kst = np.zeros((16, N))
    F = np.zeros((7, N))
    ytmp = np.empty(N)
    ynew = np.empty(N)
    _field(t0, y, Kst[0], p, fx, V, m_p, rows, buf, n2)
    nfev = 1
    if h <= 0.0:
        h_, d1 = start_step_trial(y[:ns], Kst[0, :ns], rtol, atol)
        for i in range(N):
            ytmp[i] = y[i] + h_ * Kst[0, i]
        _field(t0 + h_, ytmp, F[0], p, fx, V, m_p, rows, buf, n2)
        nfev += 1
        h = start_step(y[:ns], Kst[0, :ns], F[0, :ns], h_, d1, rtol, atol)
    n_eval = t_eval.size
    while i_out < n_eval and t_eval[i_out] <= t0:
        if t_eval[i_out] == t0:
            copy_into(out[i_out], y)
        i_out += 1
    t = t0
    steps = 0
    while t < t1:
        if steps >= max_steps:
            return h, i_out, nfev, 3
        steps += 1
        min_step = 10.0 * abs(np.nextafter(t, np.inf) - t)
        if h < min_step:
            return h, i_out, nfev, 1
        last = False
        if t + h >= t1:
            h = t1 - t
            last = True
        rejected = False
        while True:
            _advance(ONE, N_STAGES + ONE, t, y, h, Kst, ynew, ytmp, p, fx, V, m_p, rows, buf, n2)
            nfev += N_STAGES
            err, finite = error_norm(Kst, y, ynew, h, rtol, atol, ZERO, n2)  # the free loop's, n2 its token
            if N > ns:  # the sensitivities at SENSITIVITY_RTOL_FACTOR x rtol, the state's atol
                err_s, finite_s = error_norm_wide(Kst, y, ynew, h, SENSITIVITY_RTOL_FACTOR * rtol, atol, ns, N)
                err = max(err, err_s)
                finite = finite and finite_s
            fac = step_factor(err, rejected)
            if err < 1.0:
                break
            rejected = True
            h *= fac
            last = False
            if h < min_step:
                return h, i_out, nfev, (1 if finite else 2)
        t_new = t1 if last else t + h
        if i_out < n_eval and t_eval[i_out] <= t_new:
            _advance(N_STAGES + ONE, ONE * 16, t, y, h, Kst, ytmp, ytmp, p, fx, V, m_p, rows, buf, n2)
            nfev += 3
            dense_coefficients_wide(h, y, ynew, Kst, F, N)
            while i_out < n_eval and t_eval[i_out] <= t_new:
                eval_dense_row(F, y, (t_eval[i_out] - t) / h, out, i_out, N)
                i_out += 1
        h_used = h
        t = t_new
        copy_into(y, ynew)
        copy_row(Kst, 0, N_STAGES, N)
        h = h_used * fac
    return h, i_out, nfev, 0


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True, nogil=True)
def _segments(cuts, taus, dtaus, inputs, dinputs, cut_col, cut_dt, y0, rtol, atol, t_eval, out, max_steps, p, fx,
              V, m_p, i_tau, rows, buf, n2):
    """All smooth pieces [cuts_k, cuts_k+1] (drive taus_k, d taus_k / d z = dtaus[k]; joint-torque
    input row inputs_k, d inputs_k / d z = dinputs[k] (2n x m_p; no rows: the input depends on no
    unknown)), with the switch jump of the sensitivities at each inner cut (column cut_col[k],
    d t_s / d z_col = cut_dt[k]; cut_col -1: the instant depends on no unknown). Returns (i_out,
    n_fev, status, failed piece or -1)."""
    n = int(p[0])
    ns = 2 * n
    m = (y0.size - ns) // ns
    y = y0.copy()
    fm = np.empty(ns)
    fp = np.empty(ns)
    h = -1.0
    i_out = ZERO
    nfev = 0
    i_in = i_tau + 4 + n  # the input block (``layout.input_offset``)
    for k in range(cuts.size - 1):
        a = cuts[k]
        b = cuts[k + 1]
        if b <= a:
            continue
        if k > 0 and cut_col[k] >= 0:
            rhs_sized(n2, a, y[:ns], fm, p, fx)  # p still holds the previous piece's drive
            p[i_tau] = taus[k]
            rhs_sized(n2, a, y[:ns], fp, p, fx)
            c = cut_col[k]
            for i in range(ns):
                y[ns + i * m + c] += (fm[i] - fp[i]) * cut_dt[k]
        p[i_tau] = taus[k]
        set_piece(p, k, a, inputs, i_in)
        for c in range(m_p):
            V[i_tau, c] = dtaus[k, c]
        if dinputs.shape[0] > 0:
            for r in range(dinputs.shape[1]):
                for c in range(m_p):
                    V[i_in + 2 + r, c] = dinputs[k, r, c]
        left = max_steps - nfev // N_STAGES  # the budget bounds the whole call (a piece per recorded sample)
        if left <= 0:
            return i_out, nfev, 3, k
        h, i_out, nf, status = _segment(a, b, y, h, rtol, atol, t_eval, out, i_out, left, p, fx, V, m_p, rows,
                                       buf, n2)
        nfev += nf
        if status != 0:
            return i_out, nfev, status, k
    return i_out, nfev, 0, -1


def sensitivity_buffers(p: Array) -> tuple:
    """Scratch of ``sensitivity_field`` for p: (work, Rp, Rw, vec, acc, Q)."""
    n = int(p[0])
    return (np.empty(work_size(n)), np.zeros((n, n)), np.zeros((n, n)), np.zeros(2 * n + 1), np.zeros(n),
            np.zeros((n, p.size)))


class SensitivityRun:
    """``integrate_sensitivity`` prepared for one model, sample grid and set of columns, to be
    run from many initial states (a window fit calls it at every iterate): the kernels' p,
    the drive pieces and the scratch are built once, a call costs the integration and a few
    microseconds. Not to be shared between threads (a call writes the drive slot of its p).
    The arguments are ``integrate_sensitivity``'s, without x0 and with m the number of
    columns of S0."""

    def __init__(self, model: ChainModel, t_eval: Array, m: int, dp_dz: Array | None = None,
                 dtau_dz: Array | None = None, cut_col: Array | None = None, cut_dt: Array | None = None,
                 rtol: float = 1e-10, atol: float = 1e-12, max_steps: int = 10_000_000,
                 packed: Array | None = None, dinput_dz: Array | None = None) -> None:
        self.t_eval = np.ascontiguousarray(t_eval, dtype=float)
        n = model.n_links
        self.ns, self.m = 2 * n, int(m)
        if model.n_state != self.ns:
            raise ValueError(f"integrate_sensitivity needs x0 of 2n = {self.ns} entries and S0 of 2n rows "
                             "(no drive lag)")
        p = model.packed(0.0) if packed is None else np.array(packed, dtype=float)
        if not smooth_effects(p):
            raise ValueError("integrate_sensitivity: a bearing term or a drive lag is not covered (smooth_effects)")
        self.m_p = 0 if dp_dz is None else dp_dz.shape[1]
        V = np.zeros((p.size, max(self.m_p, 1)))
        if self.m_p:
            V[:, :self.m_p] = dp_dz
        t0, t1 = float(self.t_eval[0]), float(self.t_eval[-1])
        self.cuts, self.taus = model.forcing.segments(t0, t1)
        pieces = self.taus.size
        self.dtaus = (np.zeros((pieces, max(self.m_p, 1))) if dtau_dz is None
                      else np.ascontiguousarray(dtau_dz, dtype=float))
        self.cut_col = (np.full(self.cuts.size, -1, dtype=np.int64) if cut_col is None
                        else np.asarray(cut_col, dtype=np.int64))
        self.cut_dt = np.zeros(self.cuts.size) if cut_dt is None else np.asarray(cut_dt, dtype=float)
        self.i_tau = drive_offset(n)
        self.inputs = model.forcing.input_pieces(self.cuts, n)
        self.dinputs = (np.zeros((0, 0, max(self.m_p, 1))) if dinput_dz is None or not self.m_p
                        else np.ascontiguousarray(dinput_dz, dtype=float))
        if self.dinputs.shape[0] and self.dinputs.shape != (pieces, 2 * n, self.m_p):
            raise ValueError(f"dinput_dz needs shape ({pieces}, {2 * n}, {self.m_p}), got {self.dinputs.shape}")
        self.fx = kernel_work(p)
        varying = np.arange(p.size) == self.i_tau
        if self.dinputs.shape[0]:  # the input's rows are written per piece
            varying[input_offset(n) + 2:base_size(n)] = True
        # the rows of V that move p: the base section's (``parameter_derivatives``) and, with an
        # effect on, its block's (``_effect_terms.effect_parameter_forces``)
        self.rows = np.flatnonzero(np.any(V != 0.0, axis=1) | varying).astype(np.int64)
        self.p, self.V, self.buf = p, V, sensitivity_buffers(p)
        self.n2 = state_token(self.ns)  # the kernels of this n only (``kernel_select``)
        self.rtol, self.atol, self.max_steps = float(rtol), float(atol), int(max_steps)

    def __call__(self, x0: Array, S0: Array) -> tuple[Array, Array]:
        """(x (samples, 2n), S (samples, 2n, m)) from x0 (2n,) and S0 = d x0 / d z (2n, m)."""
        ns, m, t_eval = self.ns, self.m, self.t_eval
        if x0.size != ns or S0.shape != (ns, m):
            raise ValueError(f"integrate_sensitivity needs x0 of 2n = {ns} entries and S0 of 2n rows (no drive lag)")
        y0 = np.concatenate([np.ravel(x0), np.ravel(S0)]).astype(float, copy=False)
        out = np.full((t_eval.size, y0.size), np.nan)
        i_out, _, status, k = _segments(self.cuts, self.taus, self.dtaus, self.inputs, self.dinputs, self.cut_col,
                                        self.cut_dt, y0, self.rtol, self.atol, t_eval, out, self.max_steps, self.p,
                                        self.fx, self.V, self.m_p, self.i_tau, self.rows, self.buf, self.n2)
        if status != 0:
            why = {1: "step size underflow", 2: "non-finite state", 3: "too many steps"}[status]
            raise IntegrationError(f"sensitivity integration failed at t = {self.cuts[k]:.6g}..{self.cuts[k + 1]:.6g} s:"
                                   f" {why}")
        if t_eval[0] == t_eval[-1]:
            out[:] = y0
        return out[:, :ns], out[:, ns:].reshape(t_eval.size, ns, m)


def integrate_sensitivity(model: ChainModel, x0: Array, S0: Array, t_eval: Array, dp_dz: Array | None = None,
                          dtau_dz: Array | None = None, cut_col: Array | None = None, cut_dt: Array | None = None,
                          rtol: float = 1e-10, atol: float = 1e-12, max_steps: int = 10_000_000,
                          packed: Array | None = None, dinput_dz: Array | None = None) -> tuple[Array, Array]:
    """States and sensitivities of the free chain at t_eval [s].

    Parameters
    ----------
    model : ChainModel
        The chain (no bearing term, no drive lag: ``dynamics.smooth_effects``).
    x0 : (2n,) initial state (psi [rad], psi_dot [rad/s]) at t_eval[0].
    S0 : (2n, m) d x0 / d z; its first m_p columns are the parameters.
    dp_dz : (p.size, m_p) d p / d z, p = ``model.packed()`` (the drive slot's row is replaced
        per piece by dtau_dz); None: no parameter columns (m_p = 0).
    dtau_dz : (pieces, m_p) d tau_k / d z of the drive on each piece of
        ``model.forcing.segments`` (None: zero).
    cut_col, cut_dt : per cut of ``segments`` (first entry unused), the column whose unknown
        moves the switch instant and d t_s / d z of it (None or -1: none).
    packed : the kernels' p to use instead of ``model.packed()``: the same model with the
        switches of effects whose coefficients are zero turned on (the term then adds
        exactly zero, but its d f / d p is evaluated; with the switch off it is not).
    dinput_dz : (pieces, 2n, m_p) d (A, B) / d z of the joint-torque input on each piece of
        ``segments`` (``forcing.input_pieces``; None: it depends on no unknown).

    Returns
    -------
    x : (samples, 2n) states; S : (samples, 2n, m) sensitivities.

    Raises IntegrationError as ``integrate`` does; ``SensitivityRun`` is the same prepared
    for many initial states.
    """
    x0 = np.ascontiguousarray(x0, dtype=float)
    S0 = np.ascontiguousarray(S0, dtype=float)
    if S0.ndim != 2 or x0.size != 2 * model.n_links:
        raise ValueError(f"integrate_sensitivity needs x0 of 2n = {2 * model.n_links} entries and S0 of 2n rows "
                         "(no drive lag)")
    run = SensitivityRun(model, t_eval, S0.shape[1], dp_dz, dtau_dz, cut_col, cut_dt, rtol, atol, max_steps, packed,
                         dinput_dz)
    return run(x0, S0)
