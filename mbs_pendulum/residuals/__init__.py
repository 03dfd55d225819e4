"""Residual analysis after identification: MATLAB-style ``compare`` / ``resid`` plus
pendulum-specific diagnostics that point at a missing physical effect.

Conventions (all functions):

* signals are arrays of shape (n_samples,) or (n_samples, n_channels); channels are
  columns (one per link); samples are uniformly spaced in time;
* the output residual is e = psi_meas - psi_model [rad];
* the torque-space ("equation error") residual is
  tau_res = M(psi) psi_ddot + S(psi) psi_dot^2 + tau_R(psi_dot) + G(psi) - e_1 M_e  [N m],
  the left-hand side of the equations of motion (see README, "The model") evaluated on
  the measured motion; it is zero for a perfect model and noise-free data;
* correlation bands are 99 % bands, 2.576 / sqrt(N), valid when the residual is white;
* everything is vectorised over samples (numpy / scipy only); 10^5 samples take
  milliseconds per function.

Functions
---------
fit_percent        NRMSE fit per channel [%] (MATLAB ``compare``)
fcr                mean squared residual F_cr [rad^2]
autocorrelation    normalised autocorrelation, lags 0..L, with band
cross_correlation  normalised residual-input cross-correlation, lags -L..L, with band
whiteness          band count and Ljung-Box portmanteau test
binned             residual against a state variable (mean, std, count per bin, structure)
noise_floor        measurement-noise variance per sample from the data alone [rad^2]
state_bins         residual of every link against relative joint velocities, angles, forcing phase
equation_error     torque-space residual from the measured motion [N m]
run_diagnostics    all of the above for one run, as a JSON-serialisable dict

and helpers: noise_floor_report (per-channel details), chain_lhs (vectorised left-hand
side of the equations of motion, with the model's optional effects), lagged_drive
(motor-lag filter of a sampled drive torque), to_jsonable.
"""

from .bins import state_bins
from .compare import (
    autocorrelation,
    binned,
    cross_correlation,
    fcr,
    fit_percent,
    whiteness,
)
from .diagnostics import run_diagnostics
from .equation_error import chain_lhs, equation_error, lagged_drive
from .noise import noise_floor, noise_floor_report
from .signals import Z99, to_jsonable

__all__ = [
    "Z99", "autocorrelation", "binned", "chain_lhs", "cross_correlation", "equation_error", "fcr",
    "fit_percent", "lagged_drive", "noise_floor", "noise_floor_report", "run_diagnostics", "state_bins",
    "to_jsonable", "whiteness",
]
