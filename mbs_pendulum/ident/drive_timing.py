"""Switch instants of the square-wave drive (eq. 4) from its sampled control record.

A record's u_k in {-1, 0, 1} is the drive's state at sample t_k: a switch that shows first
at sample k happened in (t_{k-1}, t_k] (data format), so holding u from each sample (zero-
order hold) places every switch up to one sample late. Eq. 4,
M_e = q if (omega t + phi0) mod 2 pi <= 2 pi alpha, else -q, puts the rising edges (to
u = +1) at m T + t_r and the falling ones (to -1) at m T + t_r + d, with T = 2 pi / omega,
t_r = -phi0 / omega, d = alpha T [s]. With the cycle index m_j of every transition j
known, its interval (a_j, b_j], h_j = b_j - a_j, gives two linear constraints on
(T, t_r, d). ``estimate_square_wave`` solves the linear program (``scipy.optimize.linprog``)

    max s   s.t.   a_j + s h_j <= e_j = m_j T + t_r + c_j d <= b_j - s h_j   for all j

(c_j = 0 rising, 1 falling; a Chebyshev centre in edge time, in sample fractions). s* > 0:
the record is consistent with one square wave, and the estimate is the analytic centre

    min  -sum_j [ log((e_j - a_j) / h_j) + log((b_j - e_j) / h_j) ]

by Newton's method from the LP point, a stand-in for the centroid (the mean under a uniform
prior) better than the LP vertex (100 random phases, 0.93 Hz at 100 Hz for 20 s, T free:
RMS switch error 0.023 against 0.034 samples, worst 0.042 against 0.074). The nominal
period T_0 = 1 / f_0 is tried first (a drive set to f_0 and the sampler differ by clock
ppm, while a short record pins T only to about h / (number of cycles)); T is freed when the
record rules T_0 out. With many transitions at differing sub-sample phases (T / h not an
integer) the feasible set is a few hundredths of a sample wide. If T / h is an integer
(0.2 Hz at 100 Hz), every edge has the same sub-sample phase, which the record cannot show:
the centre puts every edge at its interval midpoint, off by up to half a sample (RMS 0.29
over phases, 0.58 for the zero-order hold); only the response (the angles) could tell
more. With an empty feasible set (timing jitter, a drive that restarts its phase) the
estimate is least squares on the interval midpoints, reported inconsistent.

``drive_forcing`` / ``drive_switches`` build one run's drive from that estimate (method
"square_wave"), from interval midpoints ("midpoint": no frequency, no consistent estimate,
and every switch to or from u = 0), or hold u ("zoh").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog

from analytic import RecordedForcing, SquareWave, SwitchedForcing
from analytic.forcing import Forcing

Array = np.ndarray
TIMINGS = ("estimated", "zoh")


@dataclass(frozen=True)
class SquareWaveEstimate:
    """Eq. 4 fitted to a record's transitions (times in the record's t [s]).

    ``phase_rad`` follows ``analytic.forcing.SquareWave``: for a consistent estimate
    ``SquareWave(q, 2 pi frequency_hz, phase_rad, duty).control(t_k)`` equals u_k at every
    sample with u_k != 0. ``rms_residual_samples``: RMS of (edge_j - (a_j + b_j) / 2) / h_j,
    the estimated switches' offsets from their interval midpoints [samples] (about 0.29 for
    edges spread over their intervals, 0 when all sit at midpoints). ``margin_samples``: the
    smallest distance of an edge to its interval's ends [samples], negative when an edge
    lies outside its interval. ``method``: "nominal_period", "free_period" (analytic centre,
    T = 1 / f_0 or free), "least_squares". ``edge_s`` [s]: the switch of each transition,
    first shown at sample ``sample_index``.
    """

    frequency_hz: float
    phase_rad: float
    duty: float
    rms_residual_samples: float
    n_transitions: int
    consistent: bool
    margin_samples: float
    method: str
    edge_s: Array
    sample_index: Array

    @property
    def omega_rad_s(self) -> float:
        return 2.0 * math.pi * self.frequency_hz

    def square_wave(self, amplitude_nm: float = 1.0, asymmetry_nm: float = 0.0) -> SquareWave:
        """The estimated drive as eq. 4 (amplitude q and asymmetry dq [N m])."""
        return SquareWave(amplitude_nm, self.omega_rad_s, self.phase_rad, self.duty, asymmetry_nm)


def _cycle_indices(mid: Array, period_s: float) -> Array:
    """Cycle index of each edge of one kind (sorted midpoints [s]) from the first, the period
    estimate following the edges (a nominal frequency off by a few per cent counts right)."""
    m = np.zeros(mid.size, dtype=int)
    T = period_s
    for j in range(1, mid.size):
        m[j] = m[j - 1] + max(1, int(round((mid[j] - mid[j - 1]) / T)))
        T = (mid[j] - mid[0]) / m[j]
    return m


def _analytic_centre(A: Array, a: Array, b: Array, h: Array, z: Array, max_iter: int = 50) -> Array:
    """Minimiser of -sum_j [log((e_j - a_j) / h_j) + log((b_j - e_j) / h_j)], e = A z
    (damped Newton from the strictly feasible z)."""
    Ah = A / h[:, None]

    def slacks(z: Array) -> tuple[Array, Array]:
        return (A @ z - a) / h, (b - A @ z) / h

    def barrier(z: Array) -> float:
        lo, hi = slacks(z)
        return float(-np.log(lo).sum() - np.log(hi).sum()) if min(lo.min(), hi.min()) > 0 else math.inf

    f = barrier(z)
    for _ in range(max_iter):
        lo, hi = slacks(z)
        g = Ah.T @ (1.0 / hi - 1.0 / lo)
        dz = -np.linalg.solve(Ah.T @ (Ah * (lo**-2 + hi**-2)[:, None]), g)
        decrement, step = float(-g @ dz), 1.0
        while decrement > 1e-14 and step > 1e-10 and barrier(z + step * dz) > f - 0.25 * step * decrement:
            step *= 0.5
        if decrement <= 1e-14 or step <= 1e-10:
            break
        z = z + step * dz
        f = barrier(z)
    return z


def _centre(A: Array, a: Array, b: Array, h: Array, bounds: list) -> Array | None:
    """Analytic centre of {z : a < A z <= b} from the LP's Chebyshev centre (module
    docstring); None when the set has no interior point."""
    A_ub, b_ub = np.vstack([np.column_stack([-A, h]), np.column_stack([A, h])]), np.concatenate([-a, b])
    lp = linprog(np.r_[np.zeros(A.shape[1]), -1.0], A_ub=A_ub, b_ub=b_ub, bounds=bounds + [(None, 0.5)], method="highs")
    if lp.status != 0 or not lp.x[-1] > 0:
        return None
    return _analytic_centre(A, a, b, h, lp.x[:-1])


def _control(t: Array, omega: float, phase: float, duty: float) -> Array:
    th = np.mod(omega * t + phase, 2.0 * math.pi)
    return np.where(th <= 2.0 * math.pi * duty, 1.0, -1.0)


def estimate_square_wave(t: Array, u: Array, frequency_hz_nominal: float,
                         prefer_nominal: bool = True, duty_nominal: float | None = None) -> SquareWaveEstimate:
    """Frequency [Hz], phase phi0 [rad] and duty alpha of eq. 4 from a sampled control record.

    Uses the transitions between u = +1 and u = -1 only (k with u_k != u_{k-1}, both
    non-zero), so a run whose drive is off for part of the record (u = 0) is estimated from
    the part where it runs. Cycle indices come from the nominal frequency f_0; (T, t_r, d)
    is the analytic centre of the feasible set (module docstring): with ``prefer_nominal``
    first for T = 1 / f_0 and d = alpha_0 T exactly when ``duty_nominal`` alpha_0 is given
    (method "nominal", only t_r free: a short record pins three unknowns poorly), then for
    T = 1 / f_0 ("nominal_period"), and, if the record rules these out, with T free ("free_period"); least squares on midpoints when the set is empty
    ("least_squares"). ``consistent``: every edge inside its interval and the fitted wave
    reproduces u at every sample with u != 0.

    Raises
    ------
    ValueError
        With fewer than three transitions, or without both a rising and a falling one.
    """
    t, u = np.asarray(t, dtype=float), np.asarray(u, dtype=float)
    k = np.nonzero((u[1:] != u[:-1]) & (u[1:] != 0) & (u[:-1] != 0))[0] + 1
    rising = u[k] > 0
    if k.size < 3 or rising.all() or not rising.any():
        raise ValueError(f"{k.size} transitions between u = +1 and -1: need three, rising and falling")
    t_ref = float(t[k[0] - 1])  # conditioning: times from the first transition
    a, b = t[k - 1] - t_ref, t[k] - t_ref
    h, mid = b - a, 0.5 * (a + b)
    T0 = 1.0 / frequency_hz_nominal
    m = np.zeros(k.size, dtype=int)
    m[rising] = _cycle_indices(mid[rising], T0)
    m[~rising] = _cycle_indices(mid[~rising], T0)
    # the period from the kind spanning more cycles, then the falling edges' cycle offset
    span, sel = max(((np.ptp(m[s]), s) for s in (rising, ~rising)), key=lambda p: p[0])
    T = float(np.polyfit(m[sel], mid[sel], 1)[0]) if span > 0 else T0
    t_r = float(np.mean(mid[rising] - m[rising] * T))
    t_f = float(np.mean(mid[~rising] - m[~rising] * T))
    m[~rising] += int(math.floor((t_f - t_r) / T))
    A = np.column_stack([m.astype(float), np.ones(k.size), (~rising).astype(float)])
    z = None
    if prefer_nominal and duty_nominal is not None:  # T = T0 and d = alpha_0 T0 exactly
        d0 = duty_nominal * T0
        z1 = _centre(A[:, 1:2], a - m * T0 - (~rising) * d0, b - m * T0 - (~rising) * d0, h, [(None, None)])
        if z1 is not None:
            z, method = np.array([T0, z1[0], d0]), "nominal"
    if prefer_nominal and z is None:  # T = T0 exactly, when the record allows it
        z2 = _centre(A[:, 1:], a - m * T0, b - m * T0, h, [(None, None), (0.0, 2.0 * T0)])
        if z2 is not None:
            z, method = np.concatenate([[T0], z2]), "nominal_period"
    if z is None:
        z, method = _centre(A, a, b, h, [(0.5 * T, 2.0 * T), (None, None), (0.0, 2.0 * T)]), "free_period"
    if z is None:
        z, method = np.linalg.lstsq(A, mid, rcond=None)[0], "least_squares"
    T, t_r, d = (float(v) for v in z)
    edge = A @ z
    margin = float(np.min(np.minimum(edge - a, b - edge) / h))
    omega = 2.0 * math.pi / T
    phase = float(np.mod(-omega * (t_r + t_ref), 2.0 * math.pi))
    duty = d / T
    reproduces = bool(np.array_equal(_control(t[u != 0], omega, phase, duty), u[u != 0]))
    return SquareWaveEstimate(
        frequency_hz=frequency_hz_nominal if method in ("nominal", "nominal_period") else 1.0 / T, phase_rad=phase, duty=duty,
        rms_residual_samples=float(np.sqrt(np.mean(((edge - mid) / h) ** 2))),
        n_transitions=int(k.size), consistent=bool(margin > 0 and reproduces and 0 < duty < 1),
        margin_samples=margin, method=method, edge_s=edge + t_ref, sample_index=k,
    )


def _square_wave_schedule(t: Array, u: Array, k: Array, est: SquareWaveEstimate) -> tuple[Array, Array]:
    """Switches of the estimated wave while the drive is on, on/off switches at midpoints."""
    onoff = k[(u[k] == 0) | (u[k - 1] == 0)]
    onoff_s = 0.5 * (t[onoff - 1] + t[onoff])
    on_after = np.concatenate([[u[0] != 0], u[onoff] != 0])
    bounds = np.concatenate([[t[0]], onoff_s, [t[-1]]])
    wave = est.square_wave()
    edges = [wave.switch_times(lo, hi) for lo, hi, on in zip(bounds[:-1], bounds[1:], on_after) if on]
    switch_s = np.unique(np.concatenate([onoff_s, *edges]))
    rep = 0.5 * (np.concatenate([[t[0]], switch_s]) + np.concatenate([switch_s, [t[-1]]]))
    on = on_after[np.searchsorted(onoff_s, rep, side="right")]
    levels = np.where(on, _control(rep, est.omega_rad_s, est.phase_rad, est.duty), 0.0)
    return switch_s, levels


def _schedule(t: Array, u: Array, frequency_hz: float | None, timing: str,
              duty: float | None = None) -> tuple[Array, Array, dict]:
    if timing not in TIMINGS:
        raise ValueError(f"timing must be one of {TIMINGS}, got {timing!r}")
    t, u = np.asarray(t, dtype=float), np.asarray(u, dtype=float)
    k = np.nonzero(np.diff(u) != 0)[0] + 1
    zoh_s = t[k]
    report: dict = {"method": "zoh", "n_switches": int(k.size), "frequency_hz": None, "phase_rad": None,
                    "duty": None, "n_transitions": None, "consistent": None, "max_shift_samples": 0.0}
    if timing == "zoh" or k.size == 0:
        if k.size == 0:
            report["reason"] = "no switches in the record"
        return zoh_s, np.concatenate([u[:1], u[k]]), report
    est = None
    if frequency_hz is not None:
        try:
            est = estimate_square_wave(t, u, frequency_hz, duty_nominal=duty)
            report.update(frequency_hz=est.frequency_hz, phase_rad=est.phase_rad, duty=est.duty, estimator=est.method,
                          n_transitions=est.n_transitions, consistent=est.consistent,
                          margin_samples=est.margin_samples, rms_residual_samples=est.rms_residual_samples)
        except ValueError as exc:
            report["reason"] = str(exc)
    else:
        report["reason"] = "no drive frequency given"
    if est is not None and est.consistent:
        switch_s, levels = _square_wave_schedule(t, u, k, est)
        report["method"] = "square_wave"
    else:
        if est is not None:
            report["reason"] = "transitions not consistent with one square wave"
        switch_s = 0.5 * (t[k - 1] + t[k])
        levels = np.concatenate([u[:1], u[k]])
        report["method"] = "midpoint"
    dt = float(np.median(np.diff(t)))
    j = np.searchsorted(zoh_s, switch_s)
    near = np.minimum(np.abs(switch_s - zoh_s[np.clip(j - 1, 0, k.size - 1)]),
                      np.abs(switch_s - zoh_s[np.clip(j, 0, k.size - 1)]))
    report["n_switches"] = int(switch_s.size)
    report["max_shift_samples"] = float(np.max(near) / dt) if near.size else 0.0
    # group 1: switches to or from u = 0 (the drive switched on or off), placed on their own
    report["group"] = ((levels[:-1] == 0) | (levels[1:] == 0)).astype(int)
    return switch_s, levels, report


def drive_switches(t: Array, u: Array, frequency_hz: float | None = None,
                   timing: str = "estimated", duty: float | None = None) -> tuple[Array, Array]:
    """Switch instants [s] and control levels (len + 1) of one run's drive.

    ``timing`` "estimated": as ``drive_forcing``; "zoh": the switches at the samples that
    show them (``SwitchedForcing`` of these equals ``RecordedForcing(t, u, ...)``).
    ``duty``: the nominal duty alpha_0 (the manifest's ``alpha``), tried first.
    """
    switch_s, levels, _ = _schedule(t, u, frequency_hz, timing, duty)
    return switch_s, levels


def drive_schedule(t: Array, u: Array, frequency_hz: float | None = None, timing: str = "estimated",
                   duty: float | None = None) -> tuple[Array, Array, Array, dict]:
    """(switch instants [s], levels, group per switch, report) of one run's drive.

    group 0: the square wave's own switches (or every switch of a drive without a consistent
    estimate), group 1: the switches to or from u = 0 (drive switched on or off). Each group's
    instants carry one common timing uncertainty, fitted by identification as a shift.
    """
    switch_s, levels, report = _schedule(t, u, frequency_hz, timing, duty)
    group = report.pop("group", np.zeros(switch_s.size, dtype=int))
    return switch_s, levels, np.asarray(group, dtype=int), report


def drive_forcing(t: Array, u: Array, amplitude_nm: float, asymmetry_nm: float = 0.0,
                  frequency_hz: float | None = None, timing: str = "estimated") -> tuple[Forcing, dict]:
    """The drive M_e = q u + dq |u| [N m] of one run and a JSON-able report.

    Parameters
    ----------
    t, u : arrays, shape (n_samples,)
        Sample times [s] and recorded control in {-1, 0, 1}.
    amplitude_nm, asymmetry_nm : float
        q and dq [N m].
    frequency_hz : float, optional
        Nominal drive frequency; None for an unknown (or not square-wave) drive.
    timing : {"estimated", "zoh"}
        "zoh": ``RecordedForcing(t, u, q, dq)``, u held from each sample. "estimated": with
        a frequency and a consistent ``estimate_square_wave``, the estimated wave's switches
        while the drive is on (method "square_wave"); every other switch (to or from u = 0,
        or all without a consistent estimate: method "midpoint") at the midpoint of the
        interval that shows it. A ``SwitchedForcing``; a record without switches gives the
        constant ``RecordedForcing``.

    Returns
    -------
    forcing : Forcing
    report : dict
        method, n_switches, frequency_hz, phase_rad, duty, n_transitions, consistent (None if
        not estimated), max_shift_samples (max |switch - nearest ZOH switch| [samples]); with
        an estimate margin_samples, rms_residual_samples, estimator; reason for a fallback.
    """
    switch_s, levels, report = _schedule(t, u, frequency_hz, timing)
    report.pop("group", None)
    if report["method"] == "zoh":
        return RecordedForcing(t, u, amplitude_nm, asymmetry_nm), report
    return SwitchedForcing(switch_s, levels, amplitude_nm, asymmetry_nm), report
