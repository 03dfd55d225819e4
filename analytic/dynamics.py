"""Right-hand side of the chain's first-order equations and its analytic Jacobian.

State x = (psi, psi_dot) in R^{2n} [rad, rad/s]. With the closed-form matrices of
``analytic.chain`` and the joint resistance of ``analytic.resistance``,

    psi_ddot = M(psi)^{-1} ( e_1 M_e(t) - S(psi) psi_dot^2 - D^T M_R(D psi_dot) - G(psi) ).

Jacobian (alpha = psi_ddot, C = K o cos(dpsi), S = K o sin(dpsi), w = psi_dot):

    d psi_ddot / d psi     = M^{-1} ( -diag(C w^2) + C diag(w^2) - diag(M_i cos psi_i)
                                      - S diag(alpha) + diag(S alpha) )
    d psi_ddot / d psi_dot = M^{-1} ( -2 S diag(w) - D^T diag(M_R'(D w)) D )
    d psi_ddot / d t       = M^{-1} e_1 dM_e/dt

The compiled kernels take the model as ONE flat parameter vector ``p`` (see
``ChainModel.packed``) and scratch space as one flat ``work`` vector. The integrator uses
the unrolled kernels of ``analytic._unrolled`` (written by ``analytic.codegen``); ``rhs_into_loops`` here is the loop form
they are tested against, and ``chain_jacobian`` shares its force computation.

Layout of p for n links (``analytic.layout``): [n, K (n*n, row-major), M_g (n), T (n), eps (n),
c (n), tau_const, q_sine, omega_sine, phi_sine, R (n), input_on, t_ref, A (n), B (n) | effects_on,
effect parameters (see ``Effects``)]; M_e(t) = tau_const + q_sine sin(omega_sine t + phi_sine) on
link 1; the rotor couplings R_j add to the mass matrix's (j-1, j) entries; a recorded joint-torque
input adds Q_in(t) = A + B (t - t_ref) to the generalized forces while input_on is 1:

    M(psi)_ij = K_ij cos(psi_i - psi_j) + R_j [j = i + 1] + R_i [i = j + 1],
    r = e_1 M_e(t) + Q_in(t) - S(psi) psi_dot^2 - D^T M_R(D psi_dot) - G(psi).

Effects (``Effects``; all off by default, switched on by a non-zero parameter) add to eq. 3:

    Stribeck       M_Rj += Ts_j exp(-(w_j / vs_j)^2) (2/pi) arctan(eps_j w_j)
    load friction  M_Rj += mu_j |F_j| (2/pi) arctan(eps_j w_j), F_j [N] the reaction force in
                   joint j (closed form below), mu_j [m]
    stiffness      M_Rj += k_j (phi_j - phi0_j), phi_j = psi_j - psi_{j-1} [rad]
    air drag       tau_i += -kd_i |psi_dot_i| psi_dot_i on the absolute angle i, kd_i [N m s^2]
    motor lag      the drive torque tau_m is a state: tau_m' = (M_e(t) - tau_m) / T_lag, T_lag [s]

Reaction force in joint j (the force on links j..n from link j-1 or the frame), with tail
mass m_j^tail = sum_{k>=j} m_k [kg], e(psi) = (sin psi, -cos psi) and
e'' = psi_ddot (cos psi, sin psi) - psi_dot^2 e:

    F_j = sum_{i>=j} a_i e''_i + m_j^tail sum_{i<j} l_i e''_i + m_j^tail (0, g).

It depends on psi_ddot, which depends on the friction: one fixed-point step is taken
(accelerations without the load term, then with it); the neglected part is O(mu^2).
Loads (``loads``, after the effects' block, switched on by p[packed_size(n)]): the cylinder gas
load of ``analytic.gas_load`` adds its generalised forces Q_i to r (the kernels call
``gas_load.generalised_forces``); ``chain_jacobian`` does not carry it (``smooth_effects`` is then
False and ``ChainModel.jacobian`` differences).

With effects on, ``chain_jacobian`` adds the joint and link terms' derivatives
(``_effect_terms.effect_jacobian``, generated from each effect's ``torque`` by forward-mode
differentiation); with a bearing term or a drive lag it is replaced by central differences
(``smooth_effects``, ``ChainModel.jacobian``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numba as nb
import numpy as np

from ._effect_terms import (
    DRIVE_LAG_FIELD,
    FLAG_EFFECTS,
    INDEX_FIELDS,
    JOINT_STATE_EFFECT,
    SCALAR_FIELDS,
    bearing_on,
    bearing_torques,
    effect_forces,
    effect_jacobian,
)
from .chain import Array, LumpedChain
from .effects_block import Effects
from .forcing import Forcing, NoForcing
from .gas_load import GasLoad, generalised_forces
from .layout import base_size, base_size_nb, coupling_offset, drive_offset
from .resistance import JointResistance

TWO_OVER_PI = 2.0 / np.pi


def packed_size(n: int) -> int:
    """Length of the base section and the effects' block; p[packed_size(n)] is the loads' switch."""
    return base_size(n) + 1 + len(FLAG_EFFECTS) + len(INDEX_FIELDS) * n + len(SCALAR_FIELDS) + 1


_N_FLAGS, _N_INDEX, _N_SCALAR = len(FLAG_EFFECTS), len(INDEX_FIELDS), len(SCALAR_FIELDS)


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True, inline="always")
def loads_offset(n):
    """packed_size(n) in the kernels: the offset of the loads' block of p."""
    return base_size_nb(n) + 1 + _N_FLAGS + _N_INDEX * n + _N_SCALAR + 1


def work_size(n: int) -> int:
    return 3 * n * n + 4 * n


def kernel_work(p: Array) -> Array | None:
    """The scratch array the kernels need with p: None where no effect and no load is on and
    n <= MAX_UNROLLED (``rhs_into`` and ``jacobian_with`` then compile and run without the
    effects' and the gas load's terms: a run without them never compiles them), else
    work_size(n) floats."""
    from ._unrolled import MAX_UNROLLED  # generated module; imports this one

    n = int(p[0])
    if p[base_size(n)] == 0.0 and p[packed_size(n)] == 0.0 and n <= MAX_UNROLLED:
        return None
    return np.empty(work_size(n))



@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True, inline="always", fastmath={"contract", "arcp"})
def _generalised_force(t, x, p, work):
    """Fill work with M(psi) | C | S | r | slope | cos psi | sin psi, where M psi_ddot = r.

    C = K o cos(dpsi), S = K o sin(dpsi), slope = M_R'(w), M = C + the rotor couplings R
    (``layout``), r with the drive and the joint-torque input Q_in(t). Uses cos(a - b) =
    ca cb + sa sb and sin(a - b) = sa cb - ca sb (n trigonometric pairs, not n^2).
    """
    n = int(p[0])
    nn = n * n
    oK = 1
    oMg = oK + nn
    oT = oMg + n
    oE = oT + n
    oC = oE + n
    oF = oC + n
    wM, wC, wS = 0, nn, 2 * nn
    wr = 3 * nn
    wsl = wr + n
    wcp = wsl + n
    wsp = wcp + n
    for i in range(n):
        work[wcp + i] = np.cos(x[i])
        work[wsp + i] = np.sin(x[i])
    for i in range(n):
        kii = p[oK + i * n + i]
        work[wM + i * n + i] = kii
        work[wC + i * n + i] = kii
        work[wS + i * n + i] = 0.0
        ci = work[wcp + i]
        si = work[wsp + i]
        for j in range(i + 1, n):
            cj = work[wcp + j]
            sj = work[wsp + j]
            kij = p[oK + i * n + j]
            cd = kij * (ci * cj + si * sj)
            sd = kij * (si * cj - ci * sj)
            work[wM + i * n + j] = cd
            work[wM + j * n + i] = cd
            work[wC + i * n + j] = cd
            work[wC + j * n + i] = cd
            work[wS + i * n + j] = sd
            work[wS + j * n + i] = -sd
    oR = oF + 4
    for j in range(1, n):  # the rotor couplings (+ 0.0 where there is none: M unchanged)
        work[wM + (j - 1) * n + j] += p[oR + j]
        work[wM + j * n + j - 1] += p[oR + j]
    for i in range(n):
        s = p[oMg + i] * work[wsp + i]
        for j in range(n):
            w = x[n + j]
            s += work[wS + i * n + j] * w * w
        work[wr + i] = -s
    prev = 0.0
    for j in range(n):
        w = x[n + j] - prev
        prev = x[n + j]
        eps = p[oE + j]
        ew = eps * w
        tj = p[oT + j]
        cj = p[oC + j]
        mr = tj * TWO_OVER_PI * np.arctan(ew) + cj * w
        work[wsl + j] = tj * TWO_OVER_PI * eps / (1.0 + ew * ew) + cj
        work[wr + j] -= mr
        if j > 0:
            work[wr + j - 1] += mr
    work[wr] += p[oF]
    if p[oF + 1] != 0.0:
        work[wr] += p[oF + 1] * np.sin(p[oF + 2] * t + p[oF + 3])
    oI = oR + n
    if p[oI] != 0.0:  # the joint-torque input on this piece: Q_in = A + B (t - t_ref)
        dt = t - p[oI + 1]
        for i in range(n):
            work[wr + i] += p[oI + 2 + i] + p[oI + 2 + n + i] * dt


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True, inline="always")
def _cholesky_inplace(A, o, n):
    """Overwrite the lower triangle of the SPD n x n matrix stored row-major at A[o:] by L,
    keeping 1 / L_jj on the diagonal (the solves then multiply instead of divide)."""
    for j in range(n):
        s = A[o + j * n + j]
        for k in range(j):
            s -= A[o + j * n + k] * A[o + j * n + k]
        d = 1.0 / np.sqrt(s)
        A[o + j * n + j] = d
        for i in range(j + 1, n):
            s = A[o + i * n + j]
            for k in range(j):
                s -= A[o + i * n + k] * A[o + j * n + k]
            A[o + i * n + j] = s * d


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True, inline="always")
def _chol_solve_inplace(A, o, n, b, ob):
    """Solve L L^T y = b in place (b[ob:ob+n] overwritten), L from _cholesky_inplace."""
    for i in range(n):
        s = b[ob + i]
        for k in range(i):
            s -= A[o + i * n + k] * b[ob + k]
        b[ob + i] = s * A[o + i * n + i]
    for i in range(n - 1, -1, -1):
        s = b[ob + i]
        for k in range(i + 1, n):
            s -= A[o + k * n + i] * b[ob + k]
        b[ob + i] = s * A[o + i * n + i]


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True)
def rhs_into_loops(t, x, out, p, work):
    """dx/dt into ``out`` without allocation (p: ChainModel.packed(), work: work_size(n)).

    The loop form, for any n: the reference that the unrolled kernels of
    ``analytic.codegen`` (used by the integrator) are tested against.
    """
    n = int(p[0])
    _generalised_force(t, x, p, work)
    wr = 3 * n * n
    oX = base_size_nb(n)
    effects = p[oX] != 0.0
    if effects:
        effect_forces(t, x, out, p, work, n, oX)
    oL = loads_offset(n)
    if p[oL] != 0.0:  # the gas load (analytic.gas_load), Q through out[n:2n]
        generalised_forces(x, p, oL, n, out, n)
        for i in range(n):
            work[wr + i] += out[n + i]
    _cholesky_inplace(work, 0, n)
    if effects and bearing_on(p, n, oX):
        _bearing_step(t, x, p, work, n, oX)
    else:
        _chol_solve_inplace(work, 0, n, work, wr)
    for i in range(n):
        out[i] = x[n + i]
        out[n + i] = work[wr + i]


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True)
def _bearing_step(t, x, p, work, n, oX):
    """Solve for psi_ddot with the bearing terms (they read the reaction forces, which read
    psi_ddot): one fixed-point step, accelerations without them, then with them.

    work holds the Cholesky factor and r; on return work[r] is psi_ddot.
    """
    wr = 3 * n * n
    r0 = work[wr:wr + n].copy()
    acc = r0.copy()
    _chol_solve_inplace(work, 0, n, acc, 0)
    mr = np.empty(n)
    bearing_torques(t, x, p, acc, mr, n, oX)
    for j in range(n):
        r0[j] -= mr[j]
        if j > 0:
            r0[j - 1] += mr[j]
    _chol_solve_inplace(work, 0, n, r0, 0)
    for i in range(n):
        work[wr + i] = r0[i]


def field_kernel(p: Array, work: Array | None):
    """The compiled field f(t, x, out, p, work) to call from Python for the packed model p:
    the free kernel of n = p[0] alone where ``work`` is None (``kernel_work``: no effect, no
    load, n <= MAX_UNROLLED; a first call then compiles that kernel only, not ``rhs_into``'s
    dispatch over every n), else ``rhs_into``."""
    from . import _unrolled  # generated module; imports this one

    if work is None:
        kernel = getattr(_unrolled, f"rhs_free_{int(p[0])}")
        return lambda t, x, out, p, work: kernel(t, x, out, p)
    return _unrolled.rhs_into


def chain_rhs(t: float, x: Array, p: Array) -> Array:
    """dx/dt for x = (psi, psi_dot) [rad, rad/s], by the compiled kernel for this n."""
    x = np.ascontiguousarray(x, dtype=float)
    out = np.empty(x.size)
    work = kernel_work(p)
    field_kernel(p, work)(float(t), x, out, p, work)
    return out


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True)
def chain_jacobian(t, x, p):
    """(d f/d x [2n x 2n], d f/d t [2n]) of ``chain_rhs`` (see the module docstring)."""
    return jacobian_with(t, x, p, np.empty(0))


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True)
def jacobian_with(t, x, p, fx):
    """``chain_jacobian`` with the effects' terms compiled only where ``fx`` is not None (None:
    the caller's promise that no effect is on, as ``kernel_work`` gives it)."""
    n = int(p[0])
    Jf = np.zeros((2 * n, 2 * n))
    dt = np.zeros(2 * n)
    jacobian_into(t, x, p, fx, np.empty(3 * n * n + 4 * n), np.empty((n, n)), np.empty((n, n)), np.empty(2 * n + 1),
                  Jf, dt, np.empty(n))
    return Jf, dt


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True)
def jacobian_into(t, x, p, fx, work, Rp, Rw, vec, Jf, dt, acc):
    """``jacobian_with`` without allocation: writes Jf = d f / d x (2n x 2n; its upper-left
    block is left as the caller set it, zero), dt = d f / d t (2n) and acc = psi_ddot (n);
    Rp, Rw, vec and work as ``force_jacobian`` leaves them."""
    n = int(p[0])
    force_jacobian(t, x, p, fx, work, Rp, Rw, vec, acc)
    col = vec[n:2 * n]
    for i in range(n):
        Jf[i, n + i] = 1.0
    for k in range(n):
        for i in range(n):
            col[i] = Rp[i, k]
        _chol_solve_inplace(work, 0, n, col, 0)
        for i in range(n):
            Jf[n + i, k] = col[i]
            col[i] = Rw[i, k]
        _chol_solve_inplace(work, 0, n, col, 0)
        for i in range(n):
            Jf[n + i, n + k] = col[i]
    for i in range(n):
        col[i] = vec[i]
    _chol_solve_inplace(work, 0, n, col, 0)
    for i in range(n):
        dt[i] = 0.0
        dt[n + i] = col[i]


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True)
def force_jacobian(t, x, p, fx, work, Rp, Rw, vec, acc):
    """The generalised force's derivatives at fixed alpha = psi_ddot: Rp = d r / d psi -
    (d M / d psi) alpha and Rw = d r / d psi_dot (n x n), vec[:n] = d r / d t; acc = alpha.
    Then d psi_ddot / d (psi, psi_dot, t) = M^{-1} (Rp, Rw, vec[:n]).

    work (``work_size(n)``) keeps on return the Cholesky factor L of M(psi) (``_cholesky_inplace``:
    1 / L_jj on the diagonal) | C | S | r | slope | cos psi | sin psi, for the caller's solves
    (``jacobian_into``, ``analytic.sensitivity``); vec holds 2n + 1 floats (d r / d t, a
    column, the effects' extra-state output)."""
    n = int(p[0])
    nn = n * n
    _generalised_force(t, x, p, work)
    oX = base_size_nb(n)
    effects = False
    if fx is not None:
        effects = p[oX] != 0.0
        if effects:  # the joint and link terms (no bearing term or drive lag: see ``smooth_effects``)
            effect_forces(t, x, vec, p, work, n, oX)  # writes only vec[2n]
    wC, wS, wr = nn, 2 * nn, 3 * nn
    _cholesky_inplace(work, 0, n)
    for i in range(n):
        acc[i] = work[wr + i]
    _chol_solve_inplace(work, 0, n, acc, 0)
    rt = vec[:n]
    for i in range(n):
        sa = 0.0
        cw2 = 0.0
        for k in range(n):
            c_ik = work[wC + i * n + k]
            s_ik = work[wS + i * n + k]
            wk = x[n + k]
            sa += s_ik * acc[k]
            cw2 += c_ik * wk * wk
            Rp[i, k] = c_ik * wk * wk - s_ik * acc[k]
            Rw[i, k] = -2.0 * s_ik * wk
        Rp[i, i] += -cw2 - p[1 + nn + i] * np.cos(x[i]) + sa
        rt[i] = 0.0
    for j in range(n):  # - D^T diag(slope) D, tridiagonal
        sl = work[3 * nn + n + j]
        Rw[j, j] -= sl
        if j > 0:
            Rw[j - 1, j - 1] -= sl
            Rw[j - 1, j] += sl
            Rw[j, j - 1] += sl
    if fx is not None:
        if effects:
            effect_jacobian(t, x, p, Rp, Rw, rt, n, oX)
    oF = 1 + nn + 4 * n
    rt[0] += p[oF + 1] * p[oF + 2] * np.cos(p[oF + 2] * t + p[oF + 3])
    oI = oF + 4 + n
    if p[oI] != 0.0:  # the input's slope B
        for i in range(n):
            rt[i] += p[oI + 2 + n + i]


#: index of the drive lag's time constant among the scalar fields (-1: no drive lag)
_LAG_SCALAR = [f[0] for f in SCALAR_FIELDS].index(DRIVE_LAG_FIELD) if DRIVE_LAG_FIELD else -1
#: the joint-state term's flag among the effects' (-1: none)
_STATE_FLAG = FLAG_EFFECTS.index(JOINT_STATE_EFFECT) if JOINT_STATE_EFFECT else -1


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True)
def smooth_effects(p):
    """Whether ``chain_jacobian`` is exact for p: no effect on, or only joint and link terms
    (a bearing term reads the accelerations, a drive lag and the joint-state term add states:
    differenced), and no load (the gas load is not in it)."""
    n = int(p[0])
    oX = base_size_nb(n)
    if p[loads_offset(n)] != 0.0:
        return False
    if p[oX] == 0.0:
        return True
    if bearing_on(p, n, oX):
        return False
    if _LAG_SCALAR >= 0 and p[oX + 1 + len(FLAG_EFFECTS) + len(INDEX_FIELDS) * n + _LAG_SCALAR] > 0.0:
        return False
    if _STATE_FLAG >= 0 and p[oX + 1 + _STATE_FLAG] != 0.0:
        return False
    return True


@dataclass
class ChainModel:
    """Everything the compiled kernels need: lumped chain, joint resistance, forcing, effects,
    loads (the gas load on the piston pin, ``analytic.gas_load``; None: none) and the rotor
    couplings ``coupling_kgm2`` R_j [kg m^2] (n,; None: none): M_{j-1,j} += R_j, the rotor of
    a geared motor at joint j (``mbs_pendulum.effects.rotor_inertia``; R_1 must be 0)."""

    lumped: LumpedChain
    resistance: JointResistance
    forcing: Forcing = field(default_factory=NoForcing)
    effects: Effects | None = None
    loads: GasLoad | None = None
    coupling_kgm2: Array | None = None

    def __post_init__(self) -> None:
        if self.resistance.n_joints != self.lumped.n_links:
            raise ValueError(
                f"resistance has {self.resistance.n_joints} joints, chain has {self.lumped.n_links} links"
            )
        if self.effects is None:
            self.effects = Effects(self.lumped.n_links)
        elif self.effects.n != self.lumped.n_links:
            raise ValueError(f"effects are for {self.effects.n} links, chain has {self.lumped.n_links}")
        if self.coupling_kgm2 is not None:
            R = np.asarray(self.coupling_kgm2, dtype=float).reshape(-1)
            if R.size != self.lumped.n_links or R[0] != 0.0 or not np.all(np.isfinite(R)):
                raise ValueError(f"coupling_kgm2 needs {self.lumped.n_links} finite entries with R_1 = 0, got {R}")
            self.coupling_kgm2 = None if not np.any(R) else R

    def mass_matrix(self, psi: Array) -> Array:
        """M(psi) [kg m^2]: K o cos(psi_i - psi_j) plus the rotor couplings (module docstring)."""
        psi = np.asarray(psi, float)
        M = self.lumped.K * np.cos(psi[:, None] - psi[None, :])
        if self.coupling_kgm2 is not None:
            R = self.coupling_kgm2[1:]
            M[np.arange(1, self.n_links), np.arange(self.n_links - 1)] += R
            M[np.arange(self.n_links - 1), np.arange(1, self.n_links)] += R
        return M

    @property
    def n_links(self) -> int:
        return self.lumped.n_links

    @property
    def n_state(self) -> int:
        """2n (+1 with motor lag: the drive torque tau_m [N m]; +n with presliding friction: its
        deflections z_j [rad], last)."""
        return 2 * self.n_links + self.effects.n_extra_states

    def packed(self, tau_const: float = 0.0, piece: tuple[float, Array] | None = None) -> Array:
        """The flat parameter vector p of the kernels, with a constant torque tau_const [N m]
        on link 1 added to the forcing's sine term and, with ``piece`` = (t_ref [s], (A, B) of
        2n entries [N m, N m/s]), the joint-torque input of one piece switched on (see the
        module docstring for the layout; without it the input block is off)."""
        q, w, ph = self.forcing.sine_parameters()
        r = self.resistance
        n = self.n_links
        R = np.zeros(n) if self.coupling_kgm2 is None else self.coupling_kgm2
        inp = np.zeros(2 + 2 * n)
        if piece is not None:
            inp[0], inp[1], inp[2:] = 1.0, piece[0], piece[1]
        return np.concatenate([
            [float(n)], self.lumped.K.ravel(), self.lumped.M, r.dry_torque_nm, r.eps_s,
            r.viscous_nms, [tau_const, q, w, ph], R, inp, self.effects.packed(),
            [0.0] if self.loads is None else self.loads.packed(n),
        ])

    def packed_at(self, t0: float, t1: float | None = None) -> Array:
        """p on the smooth piece of the forcing that starts at t0 [s] (ends at t1, default t0):
        its link-1 torque and, for a recorded joint-torque input, the input's piece."""
        t1 = t0 if t1 is None else t1
        cuts = np.array([t0, t1])
        inputs = self.forcing.input_pieces(cuts, n=self.n_links)
        piece = (float(t0), inputs[0]) if inputs.shape[1] else None
        return self.packed(self.forcing.segment_value(t0, t1), piece)

    def rhs(self, t: float, x: Array) -> Array:
        """dx/dt at time t [s] (forcing evaluated at t)."""
        return chain_rhs(t, np.asarray(x, float), self.packed_at(t))

    def jacobian(self, t: float, x: Array) -> Array:
        """d f / d x at time t (away from switching instants): closed form (``chain_jacobian``,
        the effects' terms differentiated by ``analytic.codegen``), central differences with a
        bearing term or a drive lag on."""
        p = self.packed_at(t)
        x = np.asarray(x, float)
        if smooth_effects(p):
            return chain_jacobian(t, x, p)[0]
        h = 1e-6 * np.maximum(1.0, np.abs(x))
        cols = [(chain_rhs(t, x + hk * e, p) - chain_rhs(t, x - hk * e, p)) / (2 * hk)
                for hk, e in zip(h, np.eye(x.size))]
        return np.column_stack(cols)
