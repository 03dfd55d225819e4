"""`predict`: a model's open-loop prediction of every run of an experiment folder.

Each run is simulated from its first sample — the angles, and the ``omega`` columns when
the data have them, otherwise the state from a quadratic fit through the first 20 samples
— over the whole run, with the recorded control (amplitude from the manifest, the model's
asymmetry) and the model's sensor offsets; the RMS angle error [rad] is reported per run
and over all runs (all samples and links).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from analytic import ChainModel, IntegrationError, NoForcing, RecordedForcing, integrate

from .config import ChainConfig
from .data import ExperimentSet, Run
from .ident.problem import initial_state_from_data


@dataclass
class Prediction:
    name: str
    t: np.ndarray
    psi_meas: np.ndarray
    psi_model: np.ndarray
    diverged_at_s: float | None = None

    @property
    def rms_rad(self) -> float:
        return float(np.sqrt(np.mean((self.psi_model - self.psi_meas) ** 2)))


def model_for_run(cfg: ChainConfig, run: Run, amplitude_nm: float | None) -> ChainModel:
    m = cfg.model
    if run.u is None or amplitude_nm is None:
        forcing = NoForcing()
    else:
        forcing = RecordedForcing(run.t, run.u, amplitude_nm, getattr(m.forcing, "asymmetry_nm", 0.0))
    return ChainModel(m.lumped, m.resistance, forcing, m.effects)


def predict_run(cfg: ChainConfig, run: Run, amplitude_nm: float | None) -> Prediction:
    model = model_for_run(cfg, run, amplitude_nm)
    offset = np.zeros(run.n_links) if cfg.sensor_offset_rad is None else cfg.sensor_offset_rad
    x0 = initial_state_from_data(run)
    x0[: run.n_links] -= offset  # the sensors read psi + offset
    sim = np.full_like(run.psi, np.nan)
    diverged = None
    try:
        sim[:] = integrate(model, x0, run.t, rtol=cfg.rtol, atol=cfg.atol).psi
    except IntegrationError as exc:
        part = exc.partial  # type: ignore[attr-defined]
        sim[: part.t.size] = part.psi
        diverged = float(run.t[part.t.size]) if part.t.size < run.t.size else None
        sim[part.t.size:] = sim[part.t.size - 1] if part.t.size else 0.0
    return Prediction(run.name, run.t, run.psi, sim + offset, diverged)


def predict(cfg: ChainConfig, data: ExperimentSet, run_names: list[str] | None = None) -> dict:
    """{"rms_rad": overall RMS [rad], "runs": [{"name", "rms_rad", "samples", ...}]}."""
    preds = [predict_run(cfg, r, data.amplitude_nm) for r in data.runs if run_names is None or r.name in run_names]
    if not preds:
        return {"rms_rad": None, "runs": [], "model": cfg.name}
    sq = sum(float(np.sum((p.psi_model - p.psi_meas) ** 2)) for p in preds)
    count = sum(p.psi_meas.size for p in preds)
    return {
        "model": cfg.name,
        "rms_rad": float(np.sqrt(sq / count)),
        "runs": [{"name": p.name, "rms_rad": p.rms_rad, "samples": int(p.t.size),
                  "duration_s": float(p.t[-1] - p.t[0]), "diverged_at_s": p.diverged_at_s} for p in preds],
    }
