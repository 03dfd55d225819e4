"""`predict`: a model's open-loop prediction of every run of an experiment folder.

Protocols (the RMS angle error [rad] is reported per run and over all scored samples):

* default: each run is simulated from its first sample — the angles, and the ``omega``
  columns when the data have them, otherwise a cubic fit through the first samples — over
  the whole run, every sample scored;
* ``ic_window_s`` = S: the initial state is fitted to the first S seconds of angles
  (``ident.ic_window``, as MATLAB's ``compare`` with an estimated initial condition) and
  those samples are not scored;
* ``horizon_s`` = H: each run is cut into consecutive windows of S + H seconds; in each,
  the state is estimated (from its first S seconds with ``ic_window_s``, else from its
  first samples) and the H seconds after are scored — the k-step-ahead error of a model
  on a chaotic rig, where one open-loop run over the record measures the Lyapunov time
  more than the model.

The drive is the run's measured joint torques where it has them (interpolated between its
samples through the model's motor model: ``torque_model``), else the recorded control with
its switches placed inside the sample intervals that show them (``ident.drive_timing``,
default) or held from each sample ("zoh"), times the manifest's amplitude, plus the model's
asymmetry; the model's sensor offsets apply.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from analytic import ChainModel, IntegrationError, NoForcing, integrate
from analytic.joint_torque import JointTorqueInput

from .config import ChainConfig, build_config, load_config
from .data import ExperimentSet, Run
from .ident.drive_timing import drive_switches
from .ident.ic_window import fit_initial_state, window_samples
from .ident.problem import initial_state_from_data, segment_run


@dataclass
class Prediction:
    name: str
    t: np.ndarray
    psi_meas: np.ndarray
    psi_model: np.ndarray
    diverged_at_s: float | None = None
    scored: np.ndarray | None = None  # bool per sample; None: all

    @property
    def error(self) -> np.ndarray:
        e = self.psi_model - self.psi_meas
        return e if self.scored is None else e[self.scored]

    @property
    def rms_rad(self) -> float:
        e = self.error
        return float(np.sqrt(np.mean(e**2))) if e.size else float("nan")


def load_model(path: str | Path, links: int | None = None) -> ChainConfig:
    """A model YAML, or an experiment folder's ``published_model.yaml`` (its own format,
    ``published.published_config``), recognised by its ``parameters`` block."""
    p = Path(path)
    if p.is_file() and links is not None:
        import yaml

        try:
            doc = yaml.safe_load(p.read_text())
        except yaml.YAMLError:
            doc = None
        if isinstance(doc, dict) and "parameters" in doc and "chain" not in doc:
            from .published import published_config

            return build_config(published_config(p.parent, links, p.name), source=str(p))
    return load_config(path)


def torque_model(cfg: ChainConfig, t_s: np.ndarray, tau_nm: np.ndarray) -> ChainModel:
    """cfg's model driven by a record of joint torques tau_nm (samples, n) [N m] at t_s [s],
    through the config's motor model (``ChainConfig.torque_drive``). A model written without
    one (forcing ``none``: a published or data-start model) takes gain 1, no offset, and its
    motor lag, if any, as the record's filter (``effects.motor_lag``), not as a drive state."""
    from analytic.joint_torque import TorqueDrive

    m = cfg.model
    drive, effects = cfg.torque_drive, m.effects
    if drive is None:
        lag = float(getattr(effects, "motor_lag_s", 0.0) or 0.0)
        drive = TorqueDrive(lag_s=lag)
        if lag > 0.0:
            effects = effects.replaced(motor_lag_s=None)
    forcing = JointTorqueInput.from_record(t_s, tau_nm, drive)
    return ChainModel(m.lumped, m.resistance, forcing, effects, m.loads, m.coupling_kgm2)


def model_for_run(cfg: ChainConfig, run: Run, amplitude_nm: float | None, drive_timing: str = "estimated") -> ChainModel:
    """cfg's model driven by run's record: its joint torques where it has them
    (``torque_model``), else its control u x amplitude_nm (switches placed by ``drive_timing``),
    else none."""
    m = cfg.model
    if run.tau is not None:
        return torque_model(cfg, run.t, run.tau)
    if run.u is None or amplitude_nm is None:
        forcing = NoForcing()
    else:
        from analytic.forcing import SwitchedForcing

        switch_s, levels = drive_switches(run.t, run.u, run.frequency_hz if run.kind != "free" else None,
                                          drive_timing)
        forcing = SwitchedForcing(switch_s, levels, amplitude_nm, getattr(m.forcing, "asymmetry_nm", 0.0))
    return ChainModel(m.lumped, m.resistance, forcing, m.effects, coupling_kgm2=m.coupling_kgm2)


def predict_run(cfg: ChainConfig, run: Run, amplitude_nm: float | None, ic_window_s: float | None = None,
                model: ChainModel | None = None) -> Prediction:
    """Open-loop prediction of one run (or window) from its start; see the module docstring."""
    if run.n_links != cfg.n_links:
        from .errors import MbsPendulumError

        raise MbsPendulumError(f"the model {cfg.name} has {cfg.n_links} links, run {run.name} has {run.n_links}")
    model = model or model_for_run(cfg, run, amplitude_nm)
    offset = cfg.measurement_offset(run.record)
    x0 = initial_state_from_data(run)
    x0[: run.n_links] -= offset  # the sensors read psi + offset
    scored = None
    if ic_window_s:
        x0 = fit_initial_state(model, run.t, run.psi, x0, offset, ic_window_s, cfg.rtol, cfg.atol)
        scored = np.arange(run.t.size) >= window_samples(run.t, ic_window_s, run.n_links)
    sim = np.full_like(run.psi, np.nan)
    diverged = None
    try:
        sim[:] = integrate(model, x0, run.t, rtol=cfg.rtol, atol=cfg.atol).psi
    except IntegrationError as exc:
        part = exc.partial
        sim[: part.t.size] = part.psi
        diverged = float(run.t[part.t.size]) if part.t.size < run.t.size else None
        sim[part.t.size:] = sim[part.t.size - 1] if part.t.size else 0.0
    return Prediction(run.name, run.t, run.psi, sim + offset, diverged, scored)


def predict(cfg: ChainConfig, data: ExperimentSet, run_names: list[str] | None = None,
            ic_window_s: float | None = None, horizon_s: float | None = None,
            drive_timing: str = "estimated") -> dict:
    """{"rms_rad": overall RMS [rad], "runs": [{"name", "rms_rad", "samples", ...}], "protocol"}."""
    from .errors import MbsPendulumError

    for name, v in (("--ic-window", ic_window_s), ("--horizon", horizon_s)):
        if v is not None and not v > 0:
            raise MbsPendulumError(f"{name} {v}: give a positive number of seconds")
    runs = [r for r in data.runs if run_names is None or r.name in run_names]
    rows, sq, count = [], 0.0, 0
    for run in runs:
        model = model_for_run(cfg, run, data.amplitude_nm, drive_timing)
        windows = [run] if horizon_s is None else segment_run(run, (ic_window_s or 0.0) + horizon_s)
        preds = []
        for w in windows:
            p = predict_run(cfg, w, data.amplitude_nm, ic_window_s, model)
            if horizon_s is not None:  # score H seconds after the window's state estimate
                t_ic = w.t[window_samples(w.t, ic_window_s, w.n_links) - 1] if ic_window_s else w.t[0]
                keep = (w.t > t_ic) if ic_window_s else np.ones(w.t.size, bool)
                p.scored = keep & (w.t <= t_ic + horizon_s + 1e-12)
            preds.append(p)
        e = np.concatenate([p.error.ravel() for p in preds])
        sq += float(e @ e)
        count += e.size
        diverged = next((p.diverged_at_s for p in preds if p.diverged_at_s is not None), None)
        rows.append({"name": run.name, "rms_rad": float(np.sqrt(e @ e / e.size)) if e.size else None,
                     "samples": int(e.size // run.n_links), "duration_s": float(run.t[-1] - run.t[0]),
                     "windows": len(preds), "diverged_at_s": diverged})
    return {"model": cfg.name, "rms_rad": float(np.sqrt(sq / count)) if count else None, "runs": rows,
            "protocol": {"ic_window_s": ic_window_s, "horizon_s": horizon_s, "drive_timing": drive_timing}}
