"""Identification of chain parameters and initial conditions from measured runs.

``parameters`` (named parameters <-> model), ``problem`` (runs, residuals, F_cr),
``optimizers`` (least squares with finite-difference sensitivities; the paper's simplex
with random-search restarts), ``uncertainty`` (covariance, correlations, undetermined
directions), ``report`` (YAML, report.json, report.md, figures).
"""
