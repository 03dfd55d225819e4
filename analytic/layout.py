"""The layout of the base section of the kernels' parameter vector p: one home for its offsets.

For a chain of n links the base section is

    p[0]                     n
    p[oK  : oK + n^2]        K, the lumped matrix M(psi = 0) row-major (B_i, N_ij)   [kg m^2]
    p[oMg : oMg + n]         M_g,i, gravity moments                                  [N m]
    p[oT, oE, oC : + n]      eq. 3 per joint: T_j [N m], eps_j [s/rad], c_j [N m s/rad]
    p[oF : oF + 4]           the link-1 drive M_e(t) = tau_const + q sin(omega t + phi):
                             tau_const [N m], q [N m], omega [rad/s], phi [rad]
    p[oR : oR + n]           rotor coupling R_j [kg m^2]: M_{j-1,j} = M_{j,j-1} += R_j (j >= 2;
                             R_1 has no partner and is 0) -- a motor's rotor reflected through
                             its gear (``mbs_pendulum.effects.rotor_inertia``)
    p[oI]                    1.0 while a recorded joint-torque input drives the chain (else 0)
    p[oI + 1]                t_ref [s], the start of the input's current piece
    p[oI + 2 : + n]          A_i [N m], the input's generalized force on psi_i at t_ref
    p[oI + 2 + n : + n]      B_i [N m/s], its slope on the piece:
                             Q_in,i(t) = A_i + B_i (t - t_ref)

followed by the effects' block at ``base_size(n)`` (its layout: ``mbs_pendulum.effects.
kernel_source``) and the loads' block (``dynamics.packed_size``). The input is affine on each
piece between the record's samples (``forcing.JointTorqueInput``): the integrators restart at
every sample and write A, B and t_ref per piece, so a kink of the interpolated record costs
no accuracy. The offsets are plain functions of n for Python and inline compiled ones for
the kernels (``*_nb``); the code generators write them as constants.
"""

from __future__ import annotations

import numba as nb

_NB = dict(cache=True, error_model="numpy", no_cfunc_wrapper=True, inline="always")


def drive_offset(n: int) -> int:
    """oF: tau_const, the first of the link-1 drive's four entries."""
    return 1 + n * n + 4 * n


def coupling_offset(n: int) -> int:
    """oR: the rotor couplings R_1..R_n [kg m^2]."""
    return drive_offset(n) + 4


def input_offset(n: int) -> int:
    """oI: the joint-torque input's switch; then t_ref, A (n), B (n)."""
    return coupling_offset(n) + n


def input_size(n: int) -> int:
    """Entries of the input block behind its switch and t_ref: A (n) and B (n)."""
    return 2 * n


def base_size(n: int) -> int:
    """Length of the base section; p[base_size(n)] is the effects switch."""
    return input_offset(n) + 2 + input_size(n)


@nb.njit(**_NB)
def drive_offset_nb(n):
    """``drive_offset`` in the kernels."""
    return 1 + n * n + 4 * n


@nb.njit(**_NB)
def coupling_offset_nb(n):
    """``coupling_offset`` in the kernels."""
    return 1 + n * n + 4 * n + 4


@nb.njit(**_NB)
def input_offset_nb(n):
    """``input_offset`` in the kernels."""
    return 1 + n * n + 5 * n + 4


@nb.njit(**_NB)
def base_size_nb(n):
    """``base_size`` in the kernels: the offset oX of the effects' block."""
    return 1 + n * n + 7 * n + 6
