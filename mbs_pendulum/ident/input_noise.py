"""The share of the noise floor that a noisy recorded input adds: errors in the variables.

On a rig driven by measured joint torques the model is driven by the record, noise included:
even the true model, fed the recorded torque tau_rec = tau + n (n white, variance sigma_j^2
per joint), moves off the measured angles by the response to n. The F_cr a perfect model
reaches is then the angles' floor (``residuals.noise_floor``) plus

    E = mean over the scored samples of |(I - P_x) Delta psi|^2,

Delta psi the angles' response to one independent draw of noise of the record's own level
(sigma_j from the torque columns by the same divided differences), and P_x the projection
onto the segment's initial-state directions (its state is fitted and absorbs the part of the
response that a different start explains): the first-order, linear-response value of what
the input's noise leaves in the residual, each segment simulated twice and once with its
state sensitivities (``analytic.sensitivity``). Its statistical error is about
1 / sqrt(number of segments x links x 2); ``DRAWS`` draws are averaged.
"""

from __future__ import annotations

import numpy as np

from analytic import IntegrationError, integrate
from analytic.joint_torque import JointTorqueInput
from analytic.sensitivity import integrate_sensitivity

from ..residuals.noise import noise_floor_report
from .parameters import ModelStructure
from .problem import RunData

DRAWS = 2


def torque_noise_sigma(runs: list[RunData]) -> np.ndarray:
    """sigma_j [N m] of the recorded torques' noise per joint (0 without a record), the
    sample-weighted mean of each whole run's estimate (one record per parent run)."""
    seen: dict[str, RunData] = {}
    for r in runs:
        if r.tau is not None:
            seen.setdefault(r.parent, r)
    if not seen:
        return np.zeros(0)
    var, weight = 0.0, 0
    for r in seen.values():
        dt = float(np.median(np.diff(r.tau_t)))
        rep = noise_floor_report(r.tau, dt, t=r.tau_t)
        driven = np.any(r.tau != 0.0, axis=0)
        var = var + r.tau_t.size * np.where(driven, rep["variance"], 0.0)
        weight += r.tau_t.size
    return np.sqrt(var / weight)


def input_noise_floor(structure: ModelStructure, values: dict[str, float], runs: list[RunData],
                      x0s: list[np.ndarray], seed: int = 0) -> tuple[float, np.ndarray]:
    """(E [rad^2] of the module docstring, sigma_j [N m]); (0, ...) without torque records."""
    sigma = torque_noise_sigma(runs)
    if not sigma.size or not np.any(sigma > 0):
        return 0.0, sigma
    rng = np.random.default_rng(seed)
    parts = structure.chain_parts(values)
    drive = structure.torque_drive(values)
    n = structure.n
    sq, count = 0.0, 0
    for run, x0 in zip(runs, x0s):
        if run.tau is None:
            continue
        model = structure.model_for(values, run, parts)
        x0 = np.asarray(x0, float)[:2 * n]
        inside = (run.tau_t >= run.t[0] - 1e-12) & (run.tau_t <= run.t[-1] + 1e-12)
        try:
            _, S = integrate_sensitivity(model, x0, np.eye(2 * n), run.t, rtol=1e-9, atol=1e-11)
            base = integrate(model, x0, run.t, rtol=1e-9, atol=1e-11).psi
        except IntegrationError:
            continue
        Sx = S[:, :n, :].reshape(-1, 2 * n)
        for _ in range(DRAWS):
            noisy = run.tau.copy()
            noisy[inside] += rng.normal(size=(int(inside.sum()), n)) * sigma
            pert = model.__class__(model.lumped, model.resistance, JointTorqueInput.from_record(run.tau_t, noisy, drive),
                                   model.effects, model.loads, model.coupling_kgm2)
            try:
                delta = (integrate(pert, x0, run.t, rtol=1e-9, atol=1e-11).psi - base).reshape(-1)
            except IntegrationError:
                continue
            coef, *_ = np.linalg.lstsq(Sx, delta, rcond=None)
            left = delta - Sx @ coef
            sq += float(left @ left)
            count += left.size
    return (sq / count if count else 0.0), sigma
