"""Fitting a model structure to prepared runs: the structure from a config, the fit and its result.

``build_structure`` reads a config's parametrised structure (base chain, resistance
convention, the effect terms it declares, the gauge of unforced data); ``fit_structure``
runs one optimizer over an ``IdentificationProblem`` and returns an
``IdentificationResult`` with the parameters' standard errors (dense, or per segment
block under multiple shooting). ``identify`` (the command's orchestration) and
``closeloop``, ``multistart`` and ``shooting`` build on these.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable

import numpy as np

from ..config import ChainConfig
from ..data import ExperimentSet
from ..effects import REGISTRY
from ..errors import ConfigError
from . import fit_store
from . import jacobian as jacobians
from .optimizers import CONTINUATION_STALL, OPTIMIZERS, Checkpoint, FitResult
from .parameters import EffectTerm, ModelStructure
from .problem import IdentificationProblem, RunData
from .uncertainty import block_uncertainty, parameter_uncertainty

DEFAULT_GAUGE = "M1"


def terms_from_config(cfg: ChainConfig) -> tuple[list[EffectTerm], dict[str, float]]:
    """Effect terms already in a model config, with their values (each effect of the
    registry reads its own; ``Effect.declared``)."""
    terms: list[EffectTerm] = []
    vals: dict[str, float] = {}
    for name, effect in REGISTRY.items():
        for index, values in effect.declared(cfg):
            terms.append(EffectTerm(name, index))
            vals.update(values)
    return terms, vals


def build_structure(cfg: ChainConfig, data: ExperimentSet) -> tuple[ModelStructure, list[str]]:
    """The model structure of a config for this data, with the config's fixed/free/bounds and
    the scale gauge for unforced data. Returns (structure, notes for the report)."""
    if cfg.n_links != data.links:
        raise ConfigError("chain", f"the model has {cfg.n_links} links, the data {data.links}", cfg.source)
    notes: list[str] = []
    ident = cfg.spec.identification
    terms, vals = terms_from_config(cfg)
    s = ModelStructure.from_model(cfg.model, cfg.spec.resistance.convention == "paper", data.amplitude_nm)
    drive = "torque" if data.torque_driven else "square" if data.amplitude_nm is not None else "none"
    interpolation = cfg.torque_drive.interpolation if cfg.torque_drive is not None else "linear"
    s = replace(s, drive=drive, torque_joints=data.torque_joints, interpolation=interpolation, records=data.records)
    for t in terms:
        s = s.with_term(t)
    # a config's record zeros are named by record: the structure names them by the data's labels
    vals = {(f"{k.split('@', 1)[0]}@{data.records[k.split('@', 1)[1]]}" if k.startswith("zero") and "@" in k
             and k.split("@", 1)[1] in data.records else k): v for k, v in vals.items()}
    s = s.with_values(vals)
    names = s.names
    for k, name in enumerate(ident.fixed):
        if name not in names:
            raise ConfigError(f"identification.fixed[{k}]", f"no parameter '{name}' (known: {', '.join(names)})",
                              cfg.source)
        s.parameter(name).free = False
    if ident.free is not None:
        for k, name in enumerate(ident.free):
            if name not in names:
                raise ConfigError(f"identification.free[{k}]", f"no parameter '{name}'", cfg.source)
        for p in s.parameters:
            p.free = p.name in ident.free
    for name, (lo, hi) in ident.bounds.items():
        if name not in names:
            raise ConfigError(f"identification.bounds.{name}", "no such parameter", cfg.source)
        if not lo < hi:
            raise ConfigError(f"identification.bounds.{name}", "lower must be below upper", cfg.source)
        p = s.parameter(name)
        p.lower, p.upper = float(lo), float(hi)
        p.value = float(np.clip(p.value, lo, hi))
    if drive == "torque":
        notes.append(f"The measured joint torques ({data.input_description}) drive the model and fix the torque "
                     f"scale; between samples they are interpolated ({interpolation}).")
    elif data.amplitude_nm is None:
        gauge = ident.gauge or DEFAULT_GAUGE
        if gauge not in names:
            raise ConfigError("identification.gauge", f"no parameter '{gauge}'", cfg.source)
        s.parameter(gauge).free = False
        s.gauge = gauge
        notes.append(f"Unforced data determine the model only up to a common scale of all torques "
                     f"(inertia, gravity, friction); the gauge {gauge} is held at {s.parameter(gauge).value:.6g} "
                     f"{s.parameter(gauge).unit}, the other parameters are relative to it.")
        for p in s.parameters:
            if p.name == "dq" or p.name == "T_lag":
                p.free = False
    else:
        notes.append(f"Forcing amplitude q = {data.amplitude_nm} N m is taken as known; it fixes the torque scale.")
    return s, notes


@dataclass
class IdentificationResult:
    structure: ModelStructure
    problem: IdentificationProblem
    fit: FitResult
    values: dict[str, float]
    x0s: list[np.ndarray]
    uncertainty: dict
    notes: list[str]
    jacobian: np.ndarray | None = None
    #: ``multistart.summary`` of a multistart run (report.json "multistart"), else None
    multistart: dict | None = None
    #: how the runs were cut (``shooting.HorizonPlan``), set by ``identify``
    plan: object | None = None
    #: the equation-error start's report, when the start came from the data
    data_start: dict | None = None
    #: the starting config's name (``ChainConfig.name``), set by ``identify``
    model_name: str | None = None

    @property
    def fcr(self) -> float:
        return self.fit.fcr


def print_progress(prefix: str = "") -> Callable[[dict], None]:
    def show(rec: dict) -> None:
        print(f"{prefix}iteration {rec['iteration']:4d}  F_cr {rec['fcr']:.6e} rad^2  "
              f"evaluations {rec['evaluations']:8.1f}  {rec['seconds']:7.1f} s", file=sys.stderr, flush=True)
    return show


def fit_structure(structure: ModelStructure, runs: list[RunData], optimizer: str = "least_squares",
                  max_iterations: int = 60, estimate_ic: bool = True, checkpoint: Path | None = None,
                  resume: bool = False, progress: Callable[[dict], None] | None = None,
                  z0: np.ndarray | None = None, x0s: list[np.ndarray] | None = None,
                  uncertainty: bool = True, jacobian: str = "auto", continuation: bool = False,
                  **kw) -> IdentificationResult:
    """Fit ``structure`` to ``runs`` with ``optimizer`` from z0 (default: the structure's
    values and the runs' initial-state estimates, or x0s).

    ``continuation``: an intermediate stage of ``shooting.plan_stages`` (another fit starts
    from this one's result): least squares may stop at the looser ``CONTINUATION_STALL``
    test, its ``fit.provisional`` then True; other optimizers ignore it. ``uncertainty``: the
    parameters' standard errors (False: skipped, ``uncertainty`` empty). Other keywords go to
    the optimizer (``optimizers.OPTIMIZERS``; least squares' ``prior_fcr`` continues a
    provisional fit)."""
    if continuation and optimizer == "least_squares":
        kw = {**kw, "continuation": CONTINUATION_STALL}
    problem = IdentificationProblem(structure, runs, estimate_initial_conditions=estimate_ic, jacobian_kind=jacobian)
    z0 = problem.pack(x0s=x0s) if z0 is None else z0
    fn = OPTIMIZERS[optimizer]
    budget = {"max_iterations": max_iterations} if optimizer == "least_squares" else {
        "max_evaluations": kw.pop("max_evaluations", 2000.0)}
    key = None
    if checkpoint is None and fit_store.active() is not None:  # identify, close-loop: replayed on resume
        try:
            key = fit_store.fit_key(structure=structure, runs=runs, optimizer=optimizer, budget=budget, kw=kw,
                                    estimate_ic=estimate_ic, z0=np.asarray(z0, float), jacobian=jacobian)
        except TypeError:  # an input the digest does not know: fitted, not stored (never a wrong replay)
            key = None
    fit = fit_store.load(key) if key else None
    if fit is not None:
        problem.evaluations = fit.evaluations
    else:
        fit = fn(problem, z0, progress=progress, checkpoint=Checkpoint(checkpoint), resume=resume, **budget, **kw)
        if key:
            fit_store.save(key, fit)
    values, x0s_fit = problem.unpack(fit.z)
    fitted = structure.with_values(values)
    if not uncertainty:
        return IdentificationResult(fitted, problem, fit, values, x0s_fit, {}, [], None)
    sparse = problem.estimate_initial_conditions and fit.z.size > problem.SPARSE_ABOVE
    J = jacobians.jacobian(problem, fit.z, sparse=sparse)
    ic_names = [f"psi{i}_0" for i in range(1, problem.n + 1)] + [f"omega{i}_0" for i in range(1, problem.n + 1)]
    ic_names += ["drive_shift_s", "drive_on_off_shift_s"][: problem.n_shift] + ["tau_m_0"] * structure.n_extra_states
    names = problem.free_names + [f"{r.name}:{s}" for r in runs for s in ic_names][: problem.n_unknowns - problem.n_model]
    if sparse:  # multiple shooting: per-segment blocks (uncertainty.block_uncertainty)
        offsets = np.cumsum([0] + [r.n_samples * problem.n for r in runs])
        unc = block_uncertainty(J, problem.residuals(fit.z), names, problem.z_scale(), problem.n_model,
                                offsets, problem.n_ic)
        return IdentificationResult(fitted, problem, fit, values, x0s_fit, unc, [], None)
    unc = parameter_uncertainty(J, problem.residuals(fit.z), names, problem.z_scale())
    return IdentificationResult(fitted, problem, fit, values, x0s_fit, unc, [], J)


def initial_fcr(structure: ModelStructure, runs: list[RunData]) -> float:
    """F_cr of the starting model (initial states from the data)."""
    p = IdentificationProblem(structure, runs)
    return p.fcr(p.pack())
