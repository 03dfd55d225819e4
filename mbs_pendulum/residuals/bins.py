"""The residual of every link against relative joint velocities, angles and the forcing phase."""

from __future__ import annotations

from typing import Any

import numpy as np

from analytic.resistance import relative_velocity

from .compare import binned
from .signals import Array, _as_2d


def _wrap(a: Array) -> Array:
    """Angle into [-pi, pi)."""
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def state_bins(run_t: np.ndarray, psi: np.ndarray, omega: np.ndarray, u: np.ndarray | None,
               e: np.ndarray, forcing_period: float | None, n_bins: int = 20,
               e_unit: str = "rad") -> dict:
    """Residual of every link binned against the state, to point at a missing effect.

    Variables (n links):

    * ``w1..wn``: relative joint velocities w_j [rad/s], w_1 = omega_1,
      w_j = omega_j - omega_{j-1} (the arguments of the joint laws): structure at w = 0
      or odd in w means a joint friction law (dry T_j, eps_j, viscous c_j) is off;
      bins over the 0.5..99.5 percentile range;
    * ``psi1..psin``: absolute angles wrapped to [-pi, pi) [rad]: gravity / mass / offset
      terms (M_i, a sensor zero);
    * ``phase``: forcing phase (t mod T)/T in [0, 1) when forcing_period T [s] is given
      (forcing law referenced to t = 0): amplitude, duty ratio or a delay of the drive;
    * ``u``: the recorded control level (-1, 0, 1; bins of width 1) when u varies.

    The variables of one run are correlated (w_2 = omega_2 - omega_1 moves against w_1 in
    the first mode), so a term in w_1 also scores on w_2: compare the scores and look at
    the curves (a step at w = 0 of the right joint), not only at the top one. The torque
    residual of ``equation_error`` localises better than the angle residual, which the
    dynamics integrate and mix over links.

    e: (n_samples, n_links) residual (unit e_unit: "rad" for psi residuals, "N m" for
    ``equation_error``); run_t [s], psi [rad], omega [rad/s] of the same samples.
    Returns {"variables": {name: {"label", "unit"}}, "bins": {"link<i>": {name: binned()}},
    "structure": {"link<i>": {name: eta^2}}, "dominant": {"link<i>": {"variable", "structure"}},
    "e_unit": ...}; eta^2 is ``binned``'s between-bin share of the residual variance.
    """
    t = np.asarray(run_t, dtype=float).reshape(-1)
    P = _as_2d(psi, "psi")
    W = _as_2d(omega, "omega")
    E = _as_2d(e, "e")
    n = P.shape[1]
    if not (P.shape[0] == W.shape[0] == E.shape[0] == t.size):
        raise ValueError("t, psi, omega and e must have the same number of samples")
    if W.shape[1] != n or E.shape[1] != n:
        raise ValueError("psi, omega and e must have one column per link")
    rel = relative_velocity(W)
    variables: dict[str, dict[str, Any]] = {}
    xs: dict[str, tuple[Array, tuple | None, int]] = {}
    for j in range(n):
        name = f"w{j + 1}"
        x = rel[:, j]
        lo, hi = np.nanpercentile(x, [0.5, 99.5]) if np.isfinite(x).any() else (0.0, 1.0)
        variables[name] = {"label": f"w_{j + 1}" + (" = omega_1" if j == 0 else f" = omega_{j + 1} - omega_{j}"),
                           "unit": "rad/s"}
        xs[name] = (x, (float(lo), float(hi)), n_bins)
    for j in range(n):
        name = f"psi{j + 1}"
        variables[name] = {"label": f"psi_{j + 1} (wrapped)", "unit": "rad"}
        xs[name] = (_wrap(P[:, j]), None, n_bins)
    if forcing_period is not None and forcing_period > 0:
        variables["phase"] = {"label": f"forcing phase (t mod {forcing_period:g} s) / period", "unit": "-"}
        xs["phase"] = (np.mod(t, forcing_period) / forcing_period, (0.0, 1.0), n_bins)
    if u is not None:
        uu = np.asarray(u, dtype=float).reshape(-1)
        if uu.size != t.size:
            raise ValueError("u must have one value per sample")
        if np.ptp(uu) > 0:
            variables["u"] = {"label": "control u", "unit": "-"}
            xs["u"] = (uu, (-1.5, 1.5), 3)
    bins: dict[str, dict[str, dict]] = {}
    structure: dict[str, dict[str, float]] = {}
    dominant: dict[str, dict[str, Any]] = {}
    for i in range(n):
        key = f"link{i + 1}"
        bins[key] = {name: binned(E[:, i], x, nb, rng) for name, (x, rng, nb) in xs.items()}
        structure[key] = {name: b["structure"] for name, b in bins[key].items()}
        finite = {k: v for k, v in structure[key].items() if np.isfinite(v)}
        best = max(finite, key=finite.get) if finite else None
        dominant[key] = {"variable": best, "structure": finite.get(best, float("nan")) if best else float("nan")}
    return {"variables": variables, "bins": bins, "structure": structure, "dominant": dominant,
            "e_unit": e_unit}
