"""A starting model from the data alone: inverse-dynamics (equation-error) regression.

The equations of motion (README, "The model") with everything on the left,

    sum_j K_ij [cos(psi_i - psi_j) psi''_j + sin(psi_i - psi_j) psi'_j^2] + M_i sin psi_i
        + M_Ri - M_R,i+1 = delta_i1 M_e(t)                                         [N m]

    M_Rj = T_j (2/pi) arctan(eps_j w_j) + c_j w_j,   w_j = psi'_j - psi'_{j-1}     (K_ii = B_i, K_ij = N_ij)

are linear in theta = (B_i, N_ij (i < j), M_i, T_j, c_j) for fixed eps: one row per sample
and link, Phi(psi, psi', psi''; eps) theta = e_1 M_e (``regressor``). The steps:

1. psi'' by a short quintic Savitzky-Golay filter (small truncation error), psi, psi' by a
   longer one; every column of Phi and the drive are low-passed along time by one row
   filter F: the equations hold sample by sample, hence after any linear filter, and F
   removes the noise left in psi'' (noise in a regressor biases least squares towards 0)
   without a long derivative filter's truncation error (``choose_filters``). Rows whose
   footprint straddles a drive jump (``residuals._jump_mask``) or a run end are dropped;
2. rows of link i weighted by 1/r_i, r_i its RMS equation error after an unweighted fit;
3. for a common eps on a log grid (1..1e4 s, 15 values) and a bounded refinement of log eps,
   bounded linear least squares (B_i, M_i, T_j, c_j >= 0); the best eps is kept;
4. projection onto a consistent set (a_i = M_i / g, l_i = argmin sum_{j>i} (N_ij - l_i a_j)^2,
   N_ij = l_i a_j) and its 3n - 1 identification numbers (``parameters.values_from_lumped``),
   polished with T, c (eps fixed) by ``scipy.optimize.least_squares`` on the same equation
   error (no simulation); the result must pass ``analytic.check_realisable``.

Scale: forced data (amplitude q known, M_e = q u) fix every torque; without forcing the
regression is homogeneous and one inertial parameter (the gauge, default M1) is held fixed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.ndimage import uniform_filter1d
from scipy.optimize import least_squares, lsq_linear, minimize_scalar
from scipy.signal import savgol_coeffs, savgol_filter

from analytic import (
    ChainModel,
    JointResistance,
    LumpedChain,
    RealisabilityError,
    check_realisable,
)
from analytic.joint_torque import generalized_forces

from ..data import ExperimentSet
from ..errors import MbsPendulumError
from ..residuals import equation_error, noise_floor_report, to_jsonable
from ..residuals.equation_error import _jump_mask
from ..residuals.signals import _sample_step
from .parameters import inertial_names, lumped_from_values, values_from_lumped

__all__ = ["DataStart", "DataStartError", "choose_filters", "regressor", "start_from_data", "theta_names"]

TWO_OVER_PI = 2.0 / math.pi
EPS_GRID_S = np.logspace(0.0, 4.0, 15)
SG_ORDER = 5


class DataStartError(MbsPendulumError, ValueError):
    """The data do not give a usable (physically consistent) starting model; one line."""

    def __init__(self, message: str) -> None:
        super().__init__(f"start from data: {message}")


@dataclass
class DataStart:
    """Result of ``start_from_data`` (SI): ``document`` for ``config.build_config``; ``values``
    by identification name (B1.., N12.., M.., T1.., c1.. or c, eps1.. or eps); ``eps_s`` [s]
    per joint; ``equation_error_rms_nm`` [N m] per link (``residuals.equation_error``, 0.05 s
    window, away from drive jumps); ``relative_residual`` ||W F(Phi theta - b)|| / ||W F b||
    (b: the drive, or minus the gauge term); ``eps_scan``: (eps [s], relative residual of the
    free fit); ``gauge``: how the scale was fixed; ``free_estimate``: the unconstrained fit
    (``theta_names``); ``filters``: per run, lengths [samples]; ``notes``: for a report."""

    document: dict[str, Any]
    values: dict[str, float]
    eps_s: list[float]
    equation_error_rms_nm: list[float]
    relative_residual: float
    eps_scan: list[tuple[float, float]]
    gauge: dict[str, Any]
    free_estimate: dict[str, float] = field(default_factory=dict)
    filters: dict[str, dict[str, Any]] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        """Every field as a JSON-serialisable dict (NaN and inf become None)."""
        return to_jsonable({k: getattr(self, k) for k in self.__dataclass_fields__})


def theta_names(n: int, convention: str = "per_joint") -> list[str]:
    """Regression unknowns in column order: B_i, N_ij (i < j), M_i, T_j, then c_j (per_joint) or c (paper)."""
    pairs = [f"N{i}{j}" for i in range(1, n + 1) for j in range(i + 1, n + 1)]
    c = [f"c{j}" for j in range(1, n + 1)] if convention == "per_joint" else ["c"]
    return ([f"B{i}" for i in range(1, n + 1)] + pairs + [f"M{i}" for i in range(1, n + 1)]
            + [f"T{j}" for j in range(1, n + 1)] + c)


def regressor(psi: np.ndarray, psi_dot: np.ndarray, psi_ddot: np.ndarray, eps_s: float | np.ndarray,
              convention: str = "per_joint") -> np.ndarray:
    """The regressor: (Phi theta)[k, i] is the left-hand side of link i at sample k [N m].

    Parameters
    ----------
    psi, psi_dot, psi_ddot : ndarray, shape (N, n)
        Angles [rad], angular velocities [rad/s] and accelerations [rad/s^2].
    eps_s : float or ndarray
        eps_j [s], scalar or per joint.
    convention : {'per_joint', 'paper'}
        One viscous column per joint, or one for all (joint 1 counted twice).

    Returns
    -------
    ndarray, shape (N, n, p)
        Columns in ``theta_names`` order. B_i: psi''_i in row i. N_ij: cos(psi_i - psi_j)
        psi''_j + sin(psi_i - psi_j) psi'_j^2 in row i, cos(.) psi''_i - sin(.) psi'_i^2 in
        row j. M_i: sin psi_i in row i. T_j: (2/pi) arctan(eps_j w_j) in row j and minus it
        in row j-1 (tau = D^T M_R). c_j: w_j likewise.
    """
    ps, pd, pdd = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (psi, psi_dot, psi_ddot))
    N, n = ps.shape
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    per_joint = convention == "per_joint"
    o = n + len(pairs)
    P = np.zeros((N, n, o + 2 * n + (n if per_joint else 1)))
    idx = np.arange(n)
    P[:, idx, idx] = pdd
    v2 = pd * pd
    for k, (i, j) in enumerate(pairs):
        cd, sd = np.cos(ps[:, i] - ps[:, j]), np.sin(ps[:, i] - ps[:, j])
        P[:, i, n + k] = cd * pdd[:, j] + sd * v2[:, j]
        P[:, j, n + k] = cd * pdd[:, i] - sd * v2[:, i]
    P[:, idx, o + idx] = np.sin(ps)
    w = np.diff(pd, axis=1, prepend=0.0)
    f = TWO_OVER_PI * np.arctan(np.broadcast_to(np.asarray(eps_s, dtype=float), (n,)) * w)
    Dt = np.eye(n) - np.eye(n, k=1)  # (D^T)_ij: joint j acts on links j (+) and j-1 (-)
    P[:, :, o + n:o + 2 * n] = f[:, None, :] * Dt
    vw = (w * np.where(per_joint or idx > 0, 1.0, 2.0))[:, None, :] * Dt
    P[:, :, o + 2 * n:] = vw if per_joint else vw.sum(axis=2, keepdims=True)
    return P


def _row_filter(x: np.ndarray, m: int) -> np.ndarray:
    """F: two passes of an m-sample moving average along axis 0 (triangle of 2m - 1 samples, unit gain)."""
    return uniform_filter1d(uniform_filter1d(x, m, axis=0, mode="nearest"), m, axis=0, mode="nearest")


def choose_filters(psi: np.ndarray, dt: float, noise_var: np.ndarray, sg_s: float = 0.04, sg1_s: float = 0.15,
                   target: float = 0.004, max_s: float = 0.5) -> dict[str, Any]:
    """Savitzky-Golay windows and row-filter length for one run.

    psi'': quintic Savitzky-Golay (``SG_ORDER``) of about sg_s, at least 7 samples, exact up
    to degree 5: truncation beta6 psi^(6), beta6 = sum_k c_k (k dt)^6 / 720 ~ -1e-9 s^4 at
    100 Hz, 1.4e-4 relative at 3 Hz (a 5-sample cubic: 0.9 % at 2.5 Hz, a -1 % bias of fast
    links). Its noise gain (||c|| ~ 9e3 s^-2 at 100 Hz) is left to F, the shortest triangle
    of 2m - 1 samples (at most max_s) with  max_i sigma_i ||F * c|| / rms(psi''_i) <= target
    (rms(psi''_i) from a 0.3 s quintic filter). Noise in the psi'' columns biases least
    squares towards zero: on C1 virtual-rig data (100 Hz, cubic) by -2 % at a ratio of 3 %,
    -0.4 % at 0.5 %, hence target = 0.4 % (F ~ 0.2-0.6 s at 100-200 Hz and 5e-4 rad, a few
    samples for 1 kHz encoder data). psi, psi': quintic of about sg1_s (1e-4 relative at
    3 Hz). Noise in w broadens the dry-friction law like an eps of ~ 1/rms(noise in w)
    (0.01-0.02 rad/s here): the data cannot tell larger eps (~50-100 s) from a sign law.

    Parameters
    ----------
    psi : ndarray, shape (N, n)
        Angles [rad], uniform step dt [s].
    noise_var : ndarray, shape (n,)
        Noise variance per link [rad^2] (``residuals.noise_floor_report``).
    sg_s, sg1_s, max_s : float
        Savitzky-Golay windows for psi'' and for psi, psi', longest row filter [s].
    target : float
        Noise left in the filtered psi'', relative to its RMS.

    Returns
    -------
    dict
        sg_samples (psi''), sg1_samples (psi, psi'), row_m, row_samples (2m - 1),
        noise_ratio (the left-hand side above), rms_psi_ddot [rad/s^2] per link.
    """
    P = np.atleast_2d(np.asarray(psi, dtype=float))
    n_s = P.shape[0]
    sig = np.sqrt(np.broadcast_to(np.asarray(noise_var, dtype=float), (P.shape[1],)))
    w = max(SG_ORDER + 2, int(round(sg_s / dt)) | 1)
    w1 = max(w, min(int(round(sg1_s / dt)) | 1, n_s // 4 * 2 - 1))
    W = max(7, min(2 * int(round(0.15 / dt)) + 1, n_s - 1 - n_s % 2))
    r2 = np.maximum(np.sqrt(np.mean(savgol_filter(P, W, 5, deriv=2, delta=dt, axis=0) ** 2, axis=0)), 1e-12)
    c = savgol_coeffs(w, SG_ORDER, deriv=2, delta=dt)
    for m in range(1, max(2, int(round(max_s / (2 * dt)))) + 1):
        box = np.full(m, 1.0 / m)
        if (ratio := float(np.max(sig * np.linalg.norm(np.convolve(np.convolve(box, box), c)) / r2))) <= target:
            break
    return {"sg_samples": w, "sg1_samples": w1, "row_m": m, "row_samples": 2 * m - 1, "noise_ratio": ratio,
            "rms_psi_ddot": r2}


def _prepare(data: ExperimentSet, names: list[str], forced: bool, notes: list[str]) -> list[dict[str, Any]]:
    """Per run: smoothed states, drive [N m], row-filter length and the mask of usable rows."""
    out = []
    for run in (r.uniform() for r in data.runs if r.name in names):  # the filters need equal steps
        try:
            dt = _sample_step(run.t)
        except ValueError as exc:
            raise DataStartError(f"run '{run.name}': {exc}") from None
        var = noise_floor_report(run.psi, dt)["variance"]
        fl = choose_filters(run.psi, dt, var)
        w, w1, m = fl["sg_samples"], fl["sg1_samples"], fl["row_m"]
        reach = w1 // 2 + m  # half footprint of Savitzky-Golay and F together [samples]
        if run.t.size < 4 * reach + 8:
            notes.append(f"run {run.name}: shorter than four filter footprints, left out")
            continue
        sm = [savgol_filter(run.psi, k, SG_ORDER, deriv=d, delta=dt, axis=0) for d, k in ((0, w1), (1, w1), (2, w))]
        if forced == "torque":  # the generalized forces D^T tau of the measured joint torques, every link
            drive = generalized_forces(run.tau) if run.tau is not None else np.zeros_like(run.psi)
            ok = np.ones(run.t.size, dtype=bool)
        else:
            u_drive = data.amplitude_nm * np.asarray(run.u, float) if forced and run.u is not None else 0 * run.t
            ok = ~_jump_mask(u_drive, reach)
            drive = np.zeros_like(run.psi)
            drive[:, 0] = u_drive
        ok[:reach] = ok[run.t.size - reach:] = False
        out.append({"name": run.name, "t": run.t, "psi": run.psi, "sm": sm, "drive": drive, "ok": ok,
                    "m": m, "filters": fl, "dt": dt, "sigma": np.sqrt(var)})
        notes.append(f"run {run.name}: Savitzky-Golay order {SG_ORDER}, {w1}/{w} samples (psi, psi'/psi''), filter "
                     f"{2 * m - 1} ({(2 * m - 1) * dt:.3g} s, psi'' noise left {100 * fl['noise_ratio']:.2g}%); noise "
                     f"{np.sqrt(var).round(6).tolist()} rad; {int((~ok).sum())} of {ok.size} rows dropped (ends/jumps)")
    if not out:
        raise DataStartError("no usable run (each must be longer than four filter footprints)")
    return out


def start_from_data(data: ExperimentSet, run_names: list[str] | None = None, gravity_mps2: float = 9.81,
                    gauge: str = "M1", gauge_value: float | None = None, convention: str = "per_joint",
                    reference: ChainModel | LumpedChain | None = None, max_samples: int = 20000) -> DataStart:
    """Starting model from measured runs alone (the method: module docstring).

    Parameters
    ----------
    data : ExperimentSet
        The runs (``data.read_experiments``): t [s], psi [rad], u [-] on forced rigs.
    run_names : list of str, optional
        The runs to use (default: all).
    gravity_mps2 : float
        g [m/s^2], for a_i = M_i / g.
    gauge, gauge_value : str and float, optional
        Without forcing: the identification inertial parameter held fixed (default M1) and
        its value [SI] (default: from ``reference``, else 1.0). Forced data: ignored.
    convention : {'per_joint', 'paper'}
        c_j per joint, or one c with 2c at joint 1 (the paper's).
    reference : ChainModel or LumpedChain, optional
        Used for the default gauge value only.
    max_samples : int
        Rows per link used in all (evenly subsampled).

    Returns
    -------
    DataStart

    Raises
    ------
    DataStartError
        One line: bad arguments, or no realisable start from these data.
    """
    if convention not in ("per_joint", "paper"):
        raise DataStartError(f"convention must be 'per_joint' or 'paper', got '{convention}'")
    n, g, notes = data.links, float(gravity_mps2), []
    known = [r.name for r in data.runs]
    names = known if run_names is None else list(run_names)
    if missing := [r for r in names if r not in known]:
        raise DataStartError(f"no run named {', '.join(missing)} (runs: {', '.join(known)})")
    if data.torque_driven:  # measured joint torques: every link's drive, the scale fixed
        forced: bool | str = "torque"
    else:
        forced = data.amplitude_nm is not None and any(
            r.u is not None and np.any(r.u != 0) for r in data.runs if r.name in names)
    runs = _prepare(data, names, forced, notes)
    stride = max(1, math.ceil(sum(int(r["ok"].sum()) for r in runs) / max_samples))
    rows = [np.nonzero(r["ok"])[0][::stride] for r in runs]
    tn = theta_names(n, convention)
    p, o_T = len(tn), 2 * n + n * (n - 1) // 2
    fixed = np.concatenate([_row_filter(regressor(*r["sm"], 1.0, convention), r["m"])[ix]
                            for r, ix in zip(runs, rows)])
    b = np.concatenate([_row_filter(r["drive"], r["m"])[ix] for r, ix in zip(runs, rows)])
    gauge_info: dict[str, Any] = {"applied": not forced, "name": None, "value": None}
    if forced == "torque":
        gauge_info["reason"] = (f"torque-driven data: the torque scale is fixed by the {data.input_description}")
    elif forced:
        gauge_info["reason"] = ("forced data: the torque scale is fixed by the drive amplitude "
                                f"q = {data.amplitude_nm:g} N m")
    else:
        if gauge not in inertial_names(n):
            raise DataStartError(f"gauge '{gauge}' is not one of {', '.join(inertial_names(n))}")
        ref = getattr(getattr(reference, "model", reference), "lumped", reference)
        src = "the caller" if gauge_value is not None else "the reference model" if ref is not None else "the default"
        if gauge_value is None:
            gauge_value = values_from_lumped(ref)[gauge] if ref is not None else 1.0
        gauge_info.update(name=gauge, value=float(gauge_value), reason=(
            f"unforced data fix the model only up to a common torque scale: {gauge} held at "
            f"{gauge_value:.6g} (SI, from {src}); every torque parameter scales with it"))
    notes.append(gauge_info["reason"])
    gcol = tn.index(gauge) if not forced else None
    lb = np.array([-np.inf if nm.startswith("N") else 0.0 for nm in tn])
    weights = np.ones(n)

    def system(eps: float) -> tuple[np.ndarray, np.ndarray]:
        """Weighted (rows, p) matrix and right-hand side of the filtered equations at eps."""
        f = np.concatenate([_row_filter(TWO_OVER_PI * np.arctan(eps * np.diff(r["sm"][1], axis=1, prepend=0.0)),
                                        r["m"])[ix] for r, ix in zip(runs, rows)])
        A = fixed.copy()
        A[:, :, o_T:o_T + n] = f[:, None, :] * (np.eye(n) - np.eye(n, k=1))
        return (A * weights[None, :, None]).reshape(-1, p), (b * weights).reshape(-1)

    def compress(A: np.ndarray, rhs: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """R, r, rho: ||A x - rhs||^2 = ||R x - r||^2 + rho^2 (Cholesky of the scaled Gram matrix of [A, rhs])."""
        Z = np.column_stack([A, rhs])
        cz = np.linalg.norm(Z, axis=0) + (np.linalg.norm(Z, axis=0) == 0)  # zero columns: scale 1
        R = np.linalg.cholesky((Z.T @ Z) / np.outer(cz, cz) + 1e-13 * np.eye(Z.shape[1])).T * cz
        return R[:-1, :-1], R[:-1, -1], float(abs(R[-1, -1]))

    def solve(eps: float) -> tuple[np.ndarray, float]:
        A, rhs = system(eps)
        keep = np.arange(p) != (-1 if gcol is None else gcol)
        if gcol is not None:
            rhs = rhs - gauge_value * A[:, gcol]
        cn = np.linalg.norm(A[:, keep], axis=0) + (np.linalg.norm(A[:, keep], axis=0) == 0)
        R, r, rho = compress(A[:, keep] / cn, rhs)
        res = lsq_linear(R, r, bounds=(lb[keep], np.inf), method="bvls")
        theta = np.full(p, float(gauge_value or 0.0))
        theta[keep] = res.x / cn
        return theta, math.hypot(float(np.linalg.norm(R @ res.x - r)), rho) / max(float(np.linalg.norm(rhs)), 1e-300)

    A0, r0 = system(100.0)  # first pass, unweighted: per-link weights 1 / RMS error
    rms0 = np.sqrt(np.mean((A0 @ solve(100.0)[0] - r0).reshape(-1, n) ** 2, axis=0))
    weights = rms0[0] / np.maximum(rms0, 1e-9 * float(rms0.max()) + 1e-300)
    scan = [(float(e), solve(float(e))[1]) for e in EPS_GRID_S]
    k = int(np.argmin([r for _, r in scan]))
    bounds = (math.log(EPS_GRID_S[max(k - 1, 0)]), math.log(EPS_GRID_S[min(k + 1, EPS_GRID_S.size - 1)]))
    opt = minimize_scalar(lambda z: solve(math.exp(z))[1], bounds=bounds, method="bounded", options={"xatol": 5e-3})
    eps = float(math.exp(opt.x)) if opt.fun <= scan[k][1] else scan[k][0]
    theta, rel_free = solve(eps)
    scan.append((eps, rel_free))
    rr = [r for _, r in scan]
    why = ("; not determined: the residual varies by < 0.1 % over 1..1e4 s" if max(rr) - min(rr) < 1e-3 * min(rr)
           else "; at the end of the scan (1..1e4 s)" if eps in (EPS_GRID_S[0], EPS_GRID_S[-1]) else "")
    notes.append(f"eps = {eps:.4g} s (common to all joints{why}); free fit: relative residual {rel_free:.4g}, "
                 f"{fixed.shape[0]} samples x {n} links (every {stride}. usable row)")
    free = dict(zip(tn, map(float, theta)))

    # projection onto a consistent set: a_i = M_i / g, N_ij = l_i a_j (l_i by least squares)
    a = np.array([free[f"M{i}"] for i in range(1, n + 1)]) / g
    if np.any(a <= 0):
        bad = ", ".join(f"M{i}" for i in range(1, n + 1) if a[i - 1] <= 0)
        raise DataStartError(f"{bad} estimated as 0 (the runs do not excite that gravity term): not realisable")
    K = np.diag([free[f"B{i}"] for i in range(1, n + 1)])
    for i in range(n - 1):
        Nrow = np.array([free[f"N{i + 1}{j + 1}"] for j in range(i + 1, n)])
        K[i, i + 1:] = K[i + 1:, i] = float(Nrow @ a[i + 1:] / (a[i + 1:] @ a[i + 1:])) * a[i + 1:]
    fric = tn[o_T:]
    v0 = {**values_from_lumped(LumpedChain(K, g * a, g)), **{nm: free[nm] for nm in fric}}
    free_names = [nm for nm in v0 if nm != gauge_info["name"]]
    low = np.array([1e-6 * v0[nm] if nm[0] in "BM" else 0.0 if nm[0] in "Tc" else -np.inf for nm in free_names])
    x0 = np.maximum([v0[nm] for nm in free_names], low)
    A, rhs = system(eps)
    Rf, rf, _ = compress(A, rhs)

    def theta_of(x: np.ndarray) -> np.ndarray:
        v = dict(v0, **dict(zip(free_names, x)))
        L = lumped_from_values(v, n, g)
        return np.concatenate([np.diag(L.K), L.K[np.triu_indices(n, 1)], L.M, [v[nm] for nm in fric]])

    with np.errstate(divide="ignore", invalid="ignore"):
        sol = least_squares(lambda x: Rf @ theta_of(x) - rf, x0, jac="3-point", bounds=(low, np.inf), method="trf",
                            x_scale="jac", ftol=1e-12, xtol=1e-12, gtol=1e-12, max_nfev=200)
    values = dict(v0, **dict(zip(free_names, map(float, sol.x))))
    L = lumped_from_values(values, n, g)
    try:
        check_realisable(L)
    except RealisabilityError as exc:
        raise DataStartError(f"the consistent set is not realisable ({exc})") from None
    den = np.linalg.norm(rhs) if forced else np.linalg.norm(gauge_value * A[:, gcol])
    rel = float(np.linalg.norm(A @ theta_of(sol.x) - rhs) / den)
    notes.append(f"consistent set ({3 * n - 1} inertial numbers + T, c) polished: relative residual "
                 f"{rel_free:.4g} (free) -> {rel:.4g} (consistent)")
    T = [values[f"T{j}"] for j in range(1, n + 1)]
    notes += [f"T{j} at its bound 0: no dry friction found at joint {j}" for j in range(1, n + 1)
              if T[j - 1] <= 1e-9 * max(max(T), 1e-300)]
    per_joint = convention == "per_joint"
    c = [values[f"c{j}"] for j in range(1, n + 1)] if per_joint else values["c"]
    values.update({f"eps{j}": eps for j in range(1, n + 1)} if per_joint else {"eps": eps})
    resistance = JointResistance(T, [eps] * n, c) if per_joint else JointResistance.paper(T, eps, c)
    doc = {"name": "data-start", "description": f"inverse-dynamics start from {len(runs)} run(s) of {data.folder}",
           "gravity_mps2": g, "forcing": {"type": "joint_torque" if forced == "torque" else "none"},
           "chain": {"lumped": {"units": "si", "B": [float(x) for x in np.diag(L.K)], "M": [float(x) for x in L.M],
                                "N": {f"{i + 1}{j + 1}": float(L.K[i, j]) for i in range(n) for j in range(i + 1, n)}}},
           "resistance": {"units": "si", "convention": convention, "dry_torque": T,
                          "eps_s": [eps] * n if per_joint else eps, "viscous": c}}
    model = ChainModel(L, resistance)
    ees = [equation_error(model, r["t"], r["psi"], r["drive"] if forced else None, noise_var=r["sigma"] ** 2)
           for r in runs]
    used = np.array([(~e["near_jump"]).sum() for e in ees])
    ee_rms = np.sqrt(np.mean(np.concatenate([e["tau_residual"][~e["near_jump"]] for e in ees]) ** 2, axis=0))
    noise = np.sqrt(sum(k * e["noise_rms_nm"] ** 2 for k, e in zip(used, ees)) / used.sum())
    notes.append("equation error of the start (residuals.equation_error, 0.05 s window) RMS "
                 f"{', '.join(f'{x:.3g}' for x in ee_rms)} N m per link; the angle noise alone gives "
                 f"{', '.join(f'{x:.3g}' for x in noise)} N m")
    return DataStart(
        document=doc, values={k: float(v) for k, v in values.items()}, eps_s=[eps] * n,
        equation_error_rms_nm=[float(x) for x in ee_rms], relative_residual=rel,
        eps_scan=sorted(scan), gauge=gauge_info, free_estimate=free, notes=notes,
        filters={r["name"]: {k: r["filters"][k] for k in ("sg1_samples", "sg_samples", "row_samples", "noise_ratio")}
                 for r in runs})
