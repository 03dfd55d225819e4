"""The Python API: what the command line does, as functions over configs and data folders.

Every function takes a config (``ChainConfig``, or a YAML path or preset name) and, where
it reads measurements, a data folder (``ExperimentSet``, or the folder's path, or the
bundled example's name ``example-rig``). Quantities are SI: angles [rad], angular
velocities [rad/s], torques [N m], times [s]. The command line (``mbs_pendulum.cli``) is a
thin layer over these functions: it parses options, calls them and prints.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the heavy modules load on first use (``import mbs_pendulum`` stays fast)
    from .agreement import CrossCheck
    from .analysis.lyapunov import LyapunovResult
    from .config import ChainConfig
    from .data import ExperimentSet
    from .ident.closeloop import CloseLoopResult, CloseLoopSettings
    from .ident.fitting import IdentificationResult
    from .simulation import RunResult

EXAMPLES = ("example-rig",)
#: identify's and close-loop's store of finished fits inside the output folder
#: (``ident.fit_store.FOLDER``)
FITS = "fits"


def as_config(config: "ChainConfig | str | Path", overrides: dict[str, Any] | None = None) -> "ChainConfig":
    """A ``ChainConfig`` from itself, a YAML path or a preset name (``overrides``: dotted
    paths to values, in the file's units, as ``--set``)."""
    from .config import ChainConfig, load_config

    if isinstance(config, ChainConfig):
        if overrides:
            raise ValueError("overrides apply to a YAML path or preset name, not to a built ChainConfig")
        return config
    return load_config(str(config), overrides)


def data_folder(data: "ExperimentSet | str | Path") -> "tuple[ExperimentSet, Path]":
    """(the experiment set, its folder) from an ``ExperimentSet``, a folder or ``example-rig``."""
    from .data import ExperimentSet, read_experiments

    if isinstance(data, ExperimentSet):
        return data, Path(data.folder)
    folder = Path(data)
    if not folder.exists() and str(data) in EXAMPLES:
        from importlib import resources

        folder = Path(str(resources.files("mbs_pendulum.examples") / str(data).replace("-", "_")))
    return read_experiments(folder), folder


def simulate(config: "ChainConfig | str | Path", backend: str | None = None) -> "RunResult":
    """Simulate a chain over its config's time grid.

    Parameters
    ----------
    config : ChainConfig, str or Path
        The chain (YAML path or preset name, e.g. ``"c1"``).
    backend : {"analytic", "exudyn"}, optional
        The engine; default the config's ``simulation.backend``. With limiters the analytic
        backend is event-driven (Newton impacts, permanent contact).

    Returns
    -------
    RunResult
        t [s], psi [rad], omega [rad/s], control u [-] and drive torque [N m] per sample.
    """
    from .simulation import simulate as run

    return run(as_config(config), backend)


def crosscheck(config: "ChainConfig | str | Path", n_states: int = 1000, seed: int = 0) -> "CrossCheck":
    """The three views compared: Pinocchio's M(q), Coriolis and gravity against the closed
    form at ``n_states`` random states (relative error), and the Exudyn run against the
    closed form's [rad]. See ``mbs_pendulum.agreement``."""
    from .agreement import crosscheck as check

    return check(as_config(config), n_states=n_states, seed=seed)


def _start(folder: Path, data: "ExperimentSet", model: "ChainConfig | str | Path | None",
           fit_runs: list[str] | None, overrides: dict[str, Any] | None) -> "tuple[ChainConfig, dict | None]":
    from .config import ChainConfig
    from .ident.start_model import start_config

    if isinstance(model, ChainConfig):
        return as_config(model, overrides), None
    return start_config(folder, data, None if model is None else str(model), overrides, fit_runs)


def identify(data: "ExperimentSet | str | Path", model: "ChainConfig | str | Path | None" = None,
             out: str | Path | None = None, fit_runs: list[str] | None = None,
             overrides: dict[str, Any] | None = None, **options: Any) -> "IdentificationResult":
    """Identify the model's parameters and every run's initial state from measured runs.

    Parameters
    ----------
    data : ExperimentSet, str or Path
        The experiment folder (``experiments.yaml`` + CSV runs) or ``"example-rig"``.
    model : ChainConfig, str or Path, optional
        The starting model and its structure; default the equation-error start from the
        data alone (``ident.data_start``).
    out : str or Path, optional
        Folder for ``identified_model.yaml``, ``report.json``, ``report.md``, figures and
        ``fits/``, every finished fit (``ident.fit_store``): a run interrupted and started
        again with ``resume=True`` replays them, redoes the cut fit from its start and
        reaches the uninterrupted answer; default a temporary folder, removed afterwards.
    fit_runs : list of str, optional
        The runs fitted (default all).
    overrides : dict, optional
        Dotted paths to values applied to the starting model (as ``--set``).
    **options
        Passed to ``ident.identify.identify``: ``optimizer``, ``starts``, ``spread``,
        ``seed``, ``workers``, ``scheduler``, ``horizon_s`` [s], ``drive_timing``, ``quiet``,
        ``resume``.

    Returns
    -------
    IdentificationResult
        Values, standard errors, F_cr [rad^2], per-run initial states.
    """
    from .ident.identify import identify as fit

    exp, folder = data_folder(data)
    cfg, start = _start(folder, exp, model, fit_runs, overrides)
    options.setdefault("quiet", True)
    if out is None:
        with tempfile.TemporaryDirectory() as tmp:
            return fit(cfg, exp, tmp, run_names=fit_runs, data_start=start, **options)
    return fit(cfg, exp, out, run_names=fit_runs, data_start=start, **options)


def close_loop(data: "ExperimentSet | str | Path", model: "ChainConfig | str | Path | None" = None,
               out: str | Path | None = None, settings: "CloseLoopSettings | None" = None,
               fit_runs: list[str] | None = None, overrides: dict[str, Any] | None = None,
               quiet: bool = True) -> "CloseLoopResult":
    """Identify, read the residual, add the library effect that explains it (or a term of
    the dictionary found by sparse regression on the weak-form residual, ``ident.discovery``),
    repeat, report.

    Parameters
    ----------
    data : ExperimentSet, str or Path
        The experiment folder or ``"example-rig"``.
    model : ChainConfig, str or Path, optional
        The starting model (default: the equation-error start from the data).
    out : str or Path, optional
        Folder for ``report.json``, ``report.md``, ``base_model.yaml``, ``final_model.yaml``
        and the figures (and ``holdout.json`` when ``fit_runs`` leaves runs out); default:
        nothing written. Every finished fit is kept in ``out/fits`` (``ident.fit_store``):
        a run interrupted and started again on the same folder replays them and reaches
        the uninterrupted answer.
    settings : CloseLoopSettings, optional
        Floor factor, acceptance thresholds, horizon [s], drive timing, validation fraction,
        ``discover`` (default True) and ``discovery`` (``DiscoverySettings``).
    fit_runs : list of str, optional
        The runs used (default all); the others are predicted in ``holdout.json``.
    overrides : dict, optional
        Dotted paths to values applied to the starting model (as ``--set``).
    quiet : bool
        No progress lines.

    Returns
    -------
    CloseLoopResult
        ``verdict`` (``none`` / ``effect_found`` / ``unexplained``), the effects accepted,
        base and final fits, noise floor [rad^2], held-out RMS before and after [rad].
    """
    from .ident.closeloop import CloseLoopSettings
    from .ident.closeloop import close_loop as loop
    from .ident.closeloop_report import write_closeloop_outputs, write_holdout

    exp, folder = data_folder(data)
    settings = settings or CloseLoopSettings()
    cfg, start = _start(folder, exp, model, fit_runs, overrides)
    from .ident import fit_store

    with fit_store.using(None if out is None else Path(out) / FITS):
        res = loop(cfg, exp, settings, quiet, fit_runs)
    if out is not None:
        held = [r.name for r in exp.runs if fit_runs is not None and r.name not in fit_runs]
        extra = {"fit_runs": fit_runs or [r.name for r in exp.runs], "holdout_runs": held,
                 "start": start or {"model": getattr(model, "name", None if model is None else str(model))}}
        write_closeloop_outputs(res, cfg, exp, Path(out), extra)
        if held:
            write_holdout(Path(out), exp, held, settings.drive_timing)
    return res


def predict(model: "ChainConfig | str | Path", data: "ExperimentSet | str | Path",
            runs: list[str] | None = None, ic_window_s: float | None = None, horizon_s: float | None = None,
            drive_timing: str = "estimated") -> dict:
    """Open-loop prediction of measured runs by a model.

    Parameters
    ----------
    model : ChainConfig, str or Path
        A config, YAML, preset, or a data folder's ``published_model.yaml``.
    data : ExperimentSet, str or Path
        The experiment folder.
    runs : list of str, optional
        The runs predicted (default all).
    ic_window_s : float, optional
        Estimate each run's initial state from its first ``ic_window_s`` [s] of angles and
        do not score those samples (default: the state from the first samples' fit).
    horizon_s : float, optional
        Score only the first ``horizon_s`` [s] after the window.
    drive_timing : {"estimated", "zoh"}
        Drive switches inside the sample intervals, or held from each sample.

    Returns
    -------
    dict
        ``rms_rad`` over all runs, ``runs``: one record per run (``name``, ``rms_rad``,
        ``duration_s``, ...), ``protocol`` and ``model`` (the model's name).
    """
    from .config import ChainConfig
    from .prediction import load_model
    from .prediction import predict as run

    exp, _ = data_folder(data)
    cfg = model if isinstance(model, ChainConfig) else load_model(model, exp.links)
    if cfg.n_links != exp.links:
        from .errors import ConfigError

        raise ConfigError("chain", f"the model has {cfg.n_links} links, the data folder {exp.folder} "
                                   f"{exp.links}", cfg.source)
    return {**run(cfg, exp, runs, ic_window_s, horizon_s, drive_timing), "model": cfg.name}


def lyapunov_spectrum(config: "ChainConfig | str | Path", periods: int = 200, transient_periods: int = 20,
                      **options: Any) -> "LyapunovResult":
    """The Lyapunov spectrum of a forced chain (state and forcing phase), through impacts.

    Parameters
    ----------
    config : ChainConfig, str or Path
        A chain with periodic forcing (period T [s]), with or without limiters.
    periods, transient_periods : int
        Forcing periods averaged, after ``transient_periods`` skipped.
    **options
        Passed to ``analysis.lyapunov.lyapunov_spectrum``: ``h_max`` [s], ``phase``,
        ``progress``, ``checkpoint``, ``resume``, ``identity`` (default: the config's
        document, so a checkpoint is resumed only by the same config).

    Returns
    -------
    LyapunovResult
        ``exponents`` [1/s] (descending), running estimates, event counts with limiters.
    """
    from .analysis.lyapunov import lyapunov_spectrum as spectrum

    from .run_folder import config_document

    cfg = as_config(config)
    cfg.forcing_period_s()  # a periodic forcing, else one ConfigError line
    options.setdefault("identity", {"config": config_document(cfg)})
    options.setdefault("rtol", cfg.rtol)
    options.setdefault("atol", cfg.atol)
    return spectrum(cfg.model, cfg.x0, periods=periods, transient_periods=transient_periods,
                    contacts=cfg.limiters or None, **options)


def floquet(config: "ChainConfig | str | Path", period: int | None = None, transient_periods: int = 100,
            max_period: int = 12, tol: float = 1e-10):
    """The periodic orbit the chain settles on and its Floquet multipliers
    (``analysis.floquet.floquet``; returns a ``PeriodicOrbit``)."""
    from .analysis.floquet import floquet as orbit

    return orbit(as_config(config), period, transient_periods, max_period, tol)


def sweep(config, param, start: float, stop: float, steps: int, out_dir: str | Path, **options: Any) -> dict:
    """A bifurcation sweep with continuation (``analysis.bifurcation.sweep``): ``param`` a
    dotted config path or a plain function ``build(value) -> ChainConfig``."""
    from .analysis.bifurcation import sweep as run

    return run(config, param, start, stop, steps, out_dir, **options)
