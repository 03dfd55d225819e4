"""Forcing laws for the torque M_e(t) on link 1 [N m].

* ``NoForcing``: M_e = 0.
* ``SquareWave`` (eq. 4): M_e = q if (omega t + phi0) mod 2 pi <= 2 pi alpha, else -q.
  With an amplitude asymmetry dq [N m] the two levels are q + dq and -(q - dq), i.e.
  M_e = q u + dq |u| (the drive pushes harder one way: q+ != q-).
* ``SineForcing``: M_e = q sin(omega t + phi0) (harmonic forcing, Fig. 3 of the paper).
* ``RecordedForcing``: M_e = q u(t) + dq |u(t)| with u a recorded control signal in
  {-1, 0, 1}, held constant from each sample to the next (zero-order hold).
* ``SwitchedForcing``: M_e = q u(t) + dq |u(t)| with u piecewise constant between explicit
  switch instants t_1 < t_2 < ... [s] (a recorded drive whose switches fall between samples).
* ``joint_torque.JointTorqueInput``: measured motor torques tau_j(t) on any joints, interpolated
  between the record's samples; their generalized forces act on every link (``input_pieces``).

Piecewise-constant laws report their switching instants so that integrators restart
exactly there and the discontinuity costs no accuracy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .chain import Array


class Forcing:
    """Base: a torque law on link 1. ``value(t)`` [N m]; ``switch_times(t0, t1)`` [s]."""

    #: 0 = piecewise constant between switches, 1 = sine (see analytic.dynamics)
    kind: int = 0

    def value(self, t: float) -> float:
        raise NotImplementedError

    def control(self, t: float) -> float:
        """The control signal u(t) in {-1, 0, 1} that a rig would record."""
        return float(np.sign(self.value(t)))

    def switch_times(self, t0: float, t1: float) -> Array:
        """Instants in the open interval (t0, t1) where the law jumps."""
        return np.empty(0)

    def segment_value(self, t0: float, t1: float) -> float:
        """The constant value on a segment without switches (midpoint evaluation)."""
        return self.value(0.5 * (t0 + t1))

    def segment_values(self, cuts: Array) -> Array:
        """``segment_value`` on each piece [cuts_k, cuts_k+1] [s] of a cut time line [N m]."""
        return np.array([self.segment_value(a, b) for a, b in zip(cuts[:-1], cuts[1:])])

    def segments(self, t0: float, t1: float) -> tuple[Array, Array]:
        """(cuts, taus): [t0, the switches in (t0, t1), t1] [s] and ``segment_value`` on each
        piece [N m], the smooth pieces an integrator restarts on."""
        cuts = np.concatenate([[t0], self.switch_times(t0, t1), [t1]])
        return cuts, self.segment_values(cuts)

    def sine_parameters(self) -> tuple[float, float, float]:
        """(q, omega, phi0) of an added sine term; zeros for piecewise-constant laws."""
        return (0.0, 0.0, 0.0)

    def input_pieces(self, cuts: Array, n: int) -> Array:
        """The joint-torque input on each piece [cuts_k, cuts_k+1] of a cut time line: (pieces,
        2n) rows (A [N m], B [N m/s]), Q_in(t) = A + B (t - cuts_k) on the absolute angles of
        an n-link chain (``analytic.layout``); (pieces, 0) for a law without one (this base)."""
        return np.zeros((max(cuts.size - 1, 0), 0))


@dataclass(frozen=True)
class NoForcing(Forcing):
    def value(self, t: float) -> float:
        return 0.0

    def control(self, t: float) -> float:
        return 0.0


@dataclass(frozen=True)
class PeriodicForcing(Forcing):
    """A law of the phase omega t + phi0: amplitude_nm q [N m], omega_rad_s [rad/s], phase_rad phi0 [rad]."""

    amplitude_nm: float
    omega_rad_s: float
    phase_rad: float = 0.0

    @property
    def period_s(self) -> float:
        """2 pi / omega [s]."""
        return 2.0 * math.pi / self.omega_rad_s


@dataclass(frozen=True)
class SquareWave(PeriodicForcing):
    """Eq. 4: amplitude_nm q [N m], omega_rad_s [rad/s], phase_rad phi0 [rad], duty alpha in (0, 1)."""

    duty: float = 0.5
    asymmetry_nm: float = 0.0

    def control(self, t: float) -> float:
        th = (self.omega_rad_s * t + self.phase_rad) % (2.0 * math.pi)
        return 1.0 if th <= 2.0 * math.pi * self.duty else -1.0

    def value(self, t: float) -> float:
        return self.amplitude_nm * self.control(t) + self.asymmetry_nm

    def switch_times(self, t0: float, t1: float) -> Array:
        # jumps where omega t + phi0 = 2 pi (k + alpha) (to -q) and 2 pi k (to +q)
        w, p = self.omega_rad_s, self.phase_rad
        out = []
        for offset in (self.duty, 0.0):
            k0 = math.floor((w * t0 + p) / (2 * math.pi) - offset)
            k = k0
            while True:
                ts = (2 * math.pi * (k + offset) - p) / w
                if ts >= t1:
                    break
                if ts > t0:
                    out.append(ts)
                k += 1
        return np.array(sorted(out))

    def segment_values(self, cuts: Array) -> Array:
        """``value`` at each piece's midpoint [N m], all pieces at once (every integrator call
        takes them: 8 us for the 25 pieces of 20 s at 0.6 Hz, 20 us piece by piece)."""
        mid = 0.5 * (cuts[:-1] + cuts[1:])
        th = np.remainder(self.omega_rad_s * mid + self.phase_rad, 2.0 * math.pi)
        return self.amplitude_nm * np.where(th <= 2.0 * math.pi * self.duty, 1.0, -1.0) + self.asymmetry_nm


@dataclass(frozen=True)
class SineForcing(PeriodicForcing):
    """M_e = amplitude_nm sin(omega_rad_s t + phase_rad) [N m]."""

    kind: int = 1

    def value(self, t: float) -> float:
        return self.amplitude_nm * math.sin(self.omega_rad_s * t + self.phase_rad)

    def segment_value(self, t0: float, t1: float) -> float:
        return 0.0

    def sine_parameters(self) -> tuple[float, float, float]:
        return (self.amplitude_nm, self.omega_rad_s, self.phase_rad)


@dataclass(frozen=True)
class RecordedForcing(Forcing):
    """M_e = amplitude_nm * u_k on [t_k, t_{k+1}) (zero-order hold of a recorded signal)."""

    t_s: Array
    u: Array
    amplitude_nm: float
    asymmetry_nm: float = 0.0

    def _index(self, t: float) -> int:
        return int(np.clip(np.searchsorted(self.t_s, t, side="right") - 1, 0, self.t_s.size - 1))

    def control(self, t: float) -> float:
        return float(self.u[self._index(t)])

    def value(self, t: float) -> float:
        u = self.control(t)
        return self.amplitude_nm * u + self.asymmetry_nm * abs(u)

    def switch_times(self, t0: float, t1: float) -> Array:
        jumps = self.t_s[1:][np.diff(self.u) != 0]
        return jumps[(jumps > t0) & (jumps < t1)]


@dataclass(frozen=True)
class SwitchedForcing(Forcing):
    """M_e = q u(t) + dq |u(t)| [N m] with u piecewise constant between explicit switch instants.

    u(t) = levels[0] for t < switch_s[0], levels[i] for switch_s[i-1] <= t < switch_s[i],
    levels[-1] for t >= switch_s[-1]: the control in {-1, 0, 1} before the first switch,
    between consecutive ones, after the last.

    Parameters
    ----------
    switch_s : array, shape (n_switch,)
        Switch instants t_i [s], strictly increasing (any real instants, not tied to samples).
    levels : array, shape (n_switch + 1,)
        Control values u on the n_switch + 1 segments.
    amplitude_nm : float
        q [N m].
    asymmetry_nm : float
        dq [N m]: the levels are q + dq (u = 1) and -(q - dq) (u = -1).
    """

    switch_s: Array
    levels: Array
    amplitude_nm: float
    asymmetry_nm: float = 0.0

    def __post_init__(self) -> None:
        s = np.atleast_1d(np.asarray(self.switch_s, dtype=float))
        lv = np.atleast_1d(np.asarray(self.levels, dtype=float))
        if s.ndim != 1 or lv.shape != (s.size + 1,):
            raise ValueError(f"levels needs len(switch_s) + 1 = {s.size + 1} entries, got shape {lv.shape}")
        if np.any(np.diff(s) <= 0) or not np.all(np.isfinite(s)):
            raise ValueError("switch_s must be finite and strictly increasing")
        object.__setattr__(self, "switch_s", s)
        object.__setattr__(self, "levels", lv)

    def control(self, t: float) -> float:
        return float(self.levels[int(np.searchsorted(self.switch_s, t, side="right"))])

    def value(self, t: float) -> float:
        u = self.control(t)
        return self.amplitude_nm * u + self.asymmetry_nm * abs(u)

    def switch_times(self, t0: float, t1: float) -> Array:
        s = self.switch_s
        return s[(s > t0) & (s < t1)]
