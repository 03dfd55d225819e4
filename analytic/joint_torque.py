"""Recorded joint torques as the drive: measured motor torques interpolated between samples.

A record gives, at sample times t_k [s] (strictly increasing, any spacing: late and dropped
samples are data), the torques tau_j(t_k) [N m] of the motors at joints j. As in the data
format, tau_j acts between link j-1 (the frame for j = 1) and link j: +tau_j on link j,
-tau_j on link j-1, positive in the +psi sense; a joint without a motor carries 0. Their
generalized forces on the absolute angles are

    Q_in = D^T tau,   Q_in,i = tau_i - tau_{i+1}   (tau_{n+1} = 0)                  [N m]

Between samples the record is interpolated linearly (default) or held from each sample to the
next (zero-order hold); before the first and after the last sample the end values hold. The
integrators restart at every sample (``switch_times``) and take the affine piece
Q_in(t) = A + B (t - t_k) of each interval (``input_pieces``, ``analytic.layout``): the
interpolant's kinks cost no accuracy, the angles are not resampled.

The applied torque is the recorded one through the motor model ``TorqueDrive``:

    tau_j = g_j y_j + o_j,      T_lag y_j' = tau_rec,j - y_j   (y_j = tau_rec,j for T_lag = 0)

a per-motor gain g_j [-] and offset o_j [N m] (the sensor's torque is not exactly the torque
on the link: current-to-torque constant, cogging mean, friction inside the gear) and a
first-order lag T_lag [s] of every motor. The lag of the interpolated record is solved exactly
from sample to sample (for a linear piece u_k + s (t - t_k) of length h,

    y_{k+1} = u_{k+1} - s T + (y_k - u_k + s T) exp(-h / T),   y_0 = u_0 (steady)

and u_k held for the zero-order hold); the lagged samples are then interpolated linearly.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numba as nb
import numpy as np

from .chain import Array
from .forcing import Forcing

INTERPOLATIONS = ("linear", "zoh")


@nb.njit(cache=True, error_model="numpy", no_cfunc_wrapper=True)
def lagged_record(t, u, lag_s, linear):
    """The first-order lag y of the record u (N, m) at its sample times t [s] (module docstring):
    exact for the linear interpolant (``linear``) or the zero-order hold of u, y_0 = u_0."""
    N, m = u.shape
    y = np.empty_like(u)
    for j in range(m):
        y[0, j] = u[0, j]
    for k in range(N - 1):
        h = t[k + 1] - t[k]
        e = np.exp(-h / lag_s)
        for j in range(m):
            if linear:
                sT = (u[k + 1, j] - u[k, j]) / h * lag_s
                y[k + 1, j] = u[k + 1, j] - sT + (y[k, j] - u[k, j] + sT) * e
            else:
                y[k + 1, j] = u[k, j] + (y[k, j] - u[k, j]) * e
    return y


@dataclass(frozen=True)
class TorqueDrive:
    """How a recorded torque becomes the torque on the link (module docstring): gain g_j [-],
    offset o_j [N m] per joint (None: 1 and 0), lag_s T_lag [s] (0: none), interpolation
    "linear" or "zoh" of the record between samples."""

    gain: Array | None = None
    offset_nm: Array | None = None
    lag_s: float = 0.0
    interpolation: str = "linear"

    def __post_init__(self) -> None:
        if self.interpolation not in INTERPOLATIONS:
            raise ValueError(f"interpolation must be one of {INTERPOLATIONS}, got {self.interpolation!r}")
        if not (np.isfinite(self.lag_s) and self.lag_s >= 0.0):
            raise ValueError(f"lag_s must be finite and >= 0, got {self.lag_s}")

    def applied(self, t_s: Array, tau_rec: Array) -> Array:
        """tau = g y + o [N m] (N, n) from the record tau_rec (N, n) at t_s [s]."""
        y = tau_rec
        if self.lag_s > 0.0 and t_s.size > 1:
            y = lagged_record(t_s, np.ascontiguousarray(tau_rec, dtype=float), float(self.lag_s),
                              self.interpolation == "linear")
        if self.gain is not None:
            y = y * np.asarray(self.gain, float)[None, :]
        if self.offset_nm is not None:
            y = y + np.asarray(self.offset_nm, float)[None, :]
        return y


def generalized_forces(tau: Array) -> Array:
    """Q_in = D^T tau [N m] on the absolute angles, row by row: Q_i = tau_i - tau_{i+1}."""
    Q = np.array(tau, dtype=float, copy=True)
    Q[..., :-1] -= tau[..., 1:]
    return Q


@dataclass(frozen=True, eq=False)
class JointTorqueInput(Forcing):
    """Applied joint torques tau [N m] (N, n) at sample times t_s [s], interpolated "linear" or
    "zoh" (module docstring). No link-1 law of its own (``value`` is 0): the torques act through
    ``input_pieces``. ``lagged``: the samples came out of a lag filter (then always linear)."""

    t_s: Array
    tau_nm: Array
    interpolation: str = "linear"
    lagged: bool = False
    _pieces: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        t = np.ascontiguousarray(self.t_s, dtype=float)
        tau = np.ascontiguousarray(np.atleast_2d(np.asarray(self.tau_nm, dtype=float)))
        if tau.shape[0] != t.size or t.ndim != 1 or t.size < 1:
            raise ValueError(f"tau_nm needs one row per sample time ({t.size}), got shape {tau.shape}")
        if np.any(np.diff(t) <= 0) or not (np.all(np.isfinite(t)) and np.all(np.isfinite(tau))):
            raise ValueError("t_s must increase strictly and t_s, tau_nm be finite")
        if self.interpolation not in INTERPOLATIONS:
            raise ValueError(f"interpolation must be one of {INTERPOLATIONS}, got {self.interpolation!r}")
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "tau_nm", tau)

    @classmethod
    def from_record(cls, t_s: Array, tau_rec: Array, drive: TorqueDrive | None = None) -> "JointTorqueInput":
        """The input of a record tau_rec (N, n) at t_s [s] through the motor model ``drive``."""
        drive = drive or TorqueDrive()
        t_s = np.ascontiguousarray(t_s, dtype=float)
        tau = drive.applied(t_s, np.asarray(tau_rec, float))
        lag = drive.lag_s > 0.0
        return cls(t_s, tau, "linear" if lag else drive.interpolation, lag)

    @property
    def n_joints(self) -> int:
        return int(self.tau_nm.shape[1])

    def joint_torques(self, t: Array | float) -> Array:
        """tau(t) [N m], (n,) or (len(t), n): the interpolated applied torques."""
        ts = np.atleast_1d(np.asarray(t, dtype=float))
        if self.interpolation == "linear":
            out = np.column_stack([np.interp(ts, self.t_s, self.tau_nm[:, j]) for j in range(self.n_joints)])
        else:
            k = np.clip(np.searchsorted(self.t_s, ts, side="right") - 1, 0, self.t_s.size - 1)
            out = self.tau_nm[k]
        return out[0] if np.ndim(t) == 0 else out

    def value(self, t: float) -> float:
        return 0.0

    def control(self, t: float) -> float:
        return 0.0

    def switch_times(self, t0: float, t1: float) -> Array:
        """The record's samples in (t0, t1): the knots of the interpolant."""
        t = self.t_s
        return t[(t > t0) & (t < t1)]

    def segment_values(self, cuts: Array) -> Array:
        return np.zeros(max(cuts.size - 1, 0))

    def input_pieces(self, cuts: Array, n: int) -> Array:
        """(A, B) of Q_in = D^T tau on each piece (module docstring); pieces of zero length
        get B = 0. Kept for the last few cut lines (a fit integrates one run many times)."""
        if self.n_joints != n:
            raise ValueError(f"the torque record has {self.n_joints} joints, the chain {n} links")
        key = (cuts.size, float(cuts[0]), float(cuts[-1])) if cuts.size else (0, 0.0, 0.0)
        hit = self._pieces.get(key)
        if hit is not None and hit[0].shape == cuts.shape and np.array_equal(hit[0], cuts):
            return hit[1]
        a, b = cuts[:-1], cuts[1:]
        tau_a = self.joint_torques(a).reshape(a.size, n)
        if self.interpolation == "linear":
            tau_b = self.joint_torques(b).reshape(b.size, n)
            h = b - a
            slope = np.divide(tau_b - tau_a, h[:, None], out=np.zeros_like(tau_a), where=h[:, None] > 0)
        else:
            slope = np.zeros_like(tau_a)
        out = np.ascontiguousarray(np.hstack([generalized_forces(tau_a), generalized_forces(slope)]))
        if len(self._pieces) >= 4:
            self._pieces.clear()
        self._pieces[key] = (cuts.copy(), out)
        return out
