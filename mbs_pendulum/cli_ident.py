"""The ``identify`` and ``close-loop`` commands (registered by ``mbs_pendulum.cli``)."""

from __future__ import annotations

import argparse
from pathlib import Path

from .cli_options import (
    add_out,
    add_quiet,
    add_set,
    fraction,
    model_fingerprint,
    nonneg_float,
    nonneg_int,
    positive_float,
    positive_int,
    prepare_out,
)
from .errors import MbsPendulumError


def split_holdout(data, share: float) -> tuple[list[str], list[str]]:
    """(runs fitted, runs held out): the last round(share * n) runs are held out."""
    n = len(data.runs)
    k = int(round(share * n)) if share > 0 else 0
    if k >= n:
        raise MbsPendulumError(f"--holdout {share}: leaves no run to fit ({n} runs)")
    return [r.name for r in data.runs[: n - k]], [r.name for r in data.runs[n - k:]]


def _inputs(args: argparse.Namespace, folder: Path) -> dict:
    from .run_folder import data_fingerprint

    return {"data": data_fingerprint(folder), "model": model_fingerprint(args.model)}


def _say_holdout(held: list[str]) -> None:
    if held:
        print(f"  held out {len(held)} runs: {', '.join(held)}")


def cmd_identify(args: argparse.Namespace) -> int:
    from .api import data_folder, identify
    from .config import parse_set

    data, folder = data_folder(args.data_dir)
    fit_runs, held = split_holdout(data, args.holdout)
    overrides = parse_set(args.set)
    prepare_out(args, data_dir=str(args.data_dir), **_inputs(args, folder))
    res = identify(data, args.model, args.out, fit_runs, overrides, optimizer=args.optimizer,
                   resume=args.resume, quiet=args.quiet, starts=args.starts, spread=args.spread, seed=args.seed,
                   workers=args.workers, scheduler=args.scheduler, horizon_s=args.horizon,
                   drive_timing=args.drive_timing)
    print(f"identified {res.model_name} on {len(fit_runs)} runs: F_cr {res.fcr:.4e} rad^2 "
          f"({res.fit.evaluations:.0f} evaluations, {res.fit.seconds:.1f} s); wrote {args.out}/report.md")
    _say_holdout(held)
    if held:
        from .api import predict

        pred = predict(Path(args.out) / "identified_model.yaml", data, held, drive_timing=args.drive_timing)
        for r in pred["runs"]:
            print(f"    {r['name']:24s} open-loop RMS {r['rms_rad']:.4e} rad ({r['duration_s']:.1f} s)")
    if res.multistart:
        m = res.multistart
        print(f"  multistart: {m['starts']} starts, best from start {m['best_start']}, "
              f"{m['starts_within_1_percent']} within 1 % of the best; wrote {args.out}/multistart.jsonl")
    return 0


def cmd_close_loop(args: argparse.Namespace) -> int:
    from .api import close_loop, data_folder
    from .config import parse_set
    from .ident.closeloop import CloseLoopSettings

    data, folder = data_folder(args.data_dir)
    fit_runs, held = split_holdout(data, args.holdout)
    overrides = parse_set(args.set)
    prepare_out(args, data_dir=str(args.data_dir), **_inputs(args, folder))
    settings = CloseLoopSettings(max_effects=args.max_effects, horizon_s=args.horizon, drive_timing=args.drive_timing,
                                 validation_fraction=args.validation, discover=args.discover)
    res = close_loop(data, args.model, args.out, settings, fit_runs, overrides, args.quiet)
    print(f"close-loop: verdict {res.verdict}; effects {res.effects_summary()}; "
          f"F_cr {res.base.fcr:.3e} -> {res.final.fcr:.3e} rad^2 (floor {res.noise_floor:.3e}); "
          f"wrote {args.out}/report.md")
    _say_holdout(held)
    if held:
        print(f"    predictions of the held-out runs: {args.out}/holdout.json")
    return 0


def drive_timing_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--drive-timing", choices=["estimated", "zoh"], default="estimated",
                   help="drive switches inside the sample intervals that show them (estimated, default) "
                        "or held from each sample (zoh)")


def add_ident_parsers(sub) -> None:
    """Register ``identify`` and ``close-loop``."""
    for name, func, hlp in (("identify", cmd_identify, "identify parameters and initial conditions from data"),
                            ("close-loop", cmd_close_loop, "identify, find the missing effect, add it, report")):
        i = sub.add_parser(name, help=hlp, description=hlp)
        i.add_argument("data_dir", metavar="DATA_DIR",
                       help="experiment folder (experiments.yaml + CSV runs), or the bundled example 'example-rig'")
        i.add_argument("--model", default=None, help="starting model CONFIG or a published_model.yaml (default: "
                                                     "an equation-error fit to the data alone)")
        add_out(i, resumable=True)
        add_set(i)
        i.add_argument("--holdout", type=fraction, default=0.0, metavar="F",
                       help="fraction of the runs (the last ones) kept out of the fit and predicted (default 0)")
        add_quiet(i)
        i.add_argument("--horizon", type=positive_float, default=None, metavar="S",
                       help="multiple-shooting horizon [s] (default: chosen from the data)")
        drive_timing_option(i)
        if name == "identify":
            i.add_argument("--optimizer", choices=["least_squares", "paper_simplex"], default=None,
                           help="default: the model's identification.optimizer (least_squares)")
            i.add_argument("--starts", type=positive_int, default=1,
                           help="multistart: fit from this many starting points (default 1)")
            i.add_argument("--spread", type=nonneg_float, default=0.3,
                           help="log-normal scatter of the multistart starting parameters (default 0.3)")
            i.add_argument("--seed", type=int, default=0, help="random seed of the multistart starts (default 0)")
            g = i.add_mutually_exclusive_group()
            g.add_argument("--workers", type=positive_int, default=None,
                           help="local processes for the starts (default: the CPU count)")
            g.add_argument("--scheduler", default=None, metavar="ADDRESS",
                           help="Dask distributed scheduler address for the starts (default: none)")
        else:
            i.add_argument("--max-effects", type=nonneg_int, default=3, help="most effects to add (default 3)")
            i.add_argument("--validation", type=fraction, default=0.25, metavar="F",
                           help="later fraction of every run held out to accept effects (default 0.25)")
            i.add_argument("--no-discover", dest="discover", action="store_false",
                           help="do not search the dictionary of candidate terms when no library effect is kept")
        i.set_defaults(func=func)
