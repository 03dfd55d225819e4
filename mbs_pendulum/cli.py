"""Command line: ``mbs-pendulum simulate|crosscheck|identify|close-loop|predict|virtual-rig|lyapunov|bifurcation``.

CONFIG is a YAML path or a bundled preset's name (a1, b1, c1). Errors in the input are
printed as one line naming the field, file or line, with exit code 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Sequence

from .errors import MbsPendulumError


def cmd_simulate(args: argparse.Namespace) -> int:
    from .config import load_config, parse_set
    from .plotting.runs import plot_angles, plot_phase
    from .simulation import simulate, write_run

    cfg = load_config(args.config, parse_set(args.set))
    result = simulate(cfg, args.backend)
    out = Path(args.out)
    csv = write_run(result, cfg, out)
    files = [csv]
    if result.events is not None:
        files.append(csv.with_name(f"{csv.stem}_events.csv"))
    if not args.no_plots:
        files.append(plot_angles(result, out / "angles.png"))
        files.append(plot_phase(result, out / "phase.png"))
    span = result.t[-1] - result.t[0]
    print(f"{cfg.name}: {cfg.n_links} links, {span:g} s simulated with {result.backend} in "
          f"{result.wall_s:.3f} s ({span / max(result.wall_s, 1e-12):.3g}x real time)")
    if result.events is not None:
        ev = result.events
        print(f"  limiters: {len(cfg.limiters)} contacts, {len(ev.impacts)} impacts, "
              f"{len(ev.of_kind('stick'))} permanent contacts, {len(ev.of_kind('detach'))} detachments")
    for f in files:
        print(f"  wrote {f}")
    return 0


def cmd_crosscheck(args: argparse.Namespace) -> int:
    from .agreement import crosscheck
    from .config import load_config, parse_set

    cfg = load_config(args.config, parse_set(args.set))
    res = crosscheck(cfg, n_states=args.states, seed=args.seed)
    if args.json:
        print(json.dumps(res.to_json(), indent=2))
    else:
        print(res.table())
    return 0


def _split_holdout(data, fraction: float):
    n = len(data.runs)
    k = int(round(fraction * n)) if fraction > 0 else 0
    if k >= n:
        raise MbsPendulumError(f"--holdout {fraction} leaves no run to fit ({n} runs)")
    fit = [r.name for r in data.runs[: n - k]]
    held = [r.name for r in data.runs[n - k:]]
    return fit, held


def cmd_identify(args: argparse.Namespace) -> int:
    from .api import data_folder, identify
    from .config import parse_set

    data, args.data_dir = data_folder(args.data_dir)
    fit_runs, held = _split_holdout(data, args.holdout)
    if args.starts < 1:
        raise MbsPendulumError(f"--starts {args.starts}: give at least 1")
    _check_positive("--horizon", args.horizon)
    res = identify(data, args.model, args.out, fit_runs, parse_set(args.set), optimizer=args.optimizer,
                   resume=args.resume, quiet=args.quiet, starts=args.starts, spread=args.spread, seed=args.seed,
                   workers=args.workers, scheduler=args.scheduler, horizon_s=args.horizon,
                   drive_timing=args.drive_timing)
    print(f"identified {res.model_name} on {len(fit_runs)} runs: F_cr {res.fcr:.4e} rad^2 "
          f"({res.fit.evaluations:.0f} evaluations, {res.fit.seconds:.1f} s); wrote {args.out}/report.md")
    if res.multistart:
        m = res.multistart
        print(f"  multistart: {m['starts']} starts, best from start {m['best_start']}, "
              f"{m['starts_within_1_percent']} within 1 % of the best; wrote {args.out}/multistart.jsonl")
    return 0


def _check_positive(option: str, value: float | None) -> None:
    if value is not None and not value > 0:
        raise MbsPendulumError(f"{option} {value}: give a positive number of seconds")


def cmd_close_loop(args: argparse.Namespace) -> int:
    from .api import close_loop, data_folder
    from .config import parse_set
    from .ident.closeloop import CloseLoopSettings

    data, args.data_dir = data_folder(args.data_dir)
    fit_runs, held = _split_holdout(data, args.holdout)
    _check_positive("--horizon", args.horizon)
    if not 0 <= args.validation < 1:
        raise MbsPendulumError(f"--validation {args.validation}: give a fraction in [0, 1)")
    settings = CloseLoopSettings(max_effects=args.max_effects, horizon_s=args.horizon, drive_timing=args.drive_timing,
                                 validation_fraction=args.validation, discover=args.discover)
    res = close_loop(data, args.model, args.out, settings, fit_runs, parse_set(args.set), args.quiet)
    print(f"close-loop: verdict {res.verdict}; effects {[t.label() for t in res.accepted] or 'none'}; "
          f"F_cr {res.base.fcr:.3e} -> {res.final.fcr:.3e} rad^2 (floor {res.noise_floor:.3e}); "
          f"wrote {args.out}/report.md")
    return 0


def cmd_predict(args: argparse.Namespace) -> int:
    from .api import data_folder, predict

    data, args.data_dir = data_folder(args.data_dir)
    res = predict(args.model, data, None, args.ic_window, args.horizon, args.drive_timing)
    if args.json:
        print(json.dumps(res, indent=2))
    else:
        print(f"{res.get('model', args.model)} on {args.data_dir}: RMS {res['rms_rad']:.4e} rad over "
              f"{len(res['runs'])} runs")
        for r in res["runs"]:
            print(f"  {r['name']:24s} {r['rms_rad']:.4e} rad  ({r['duration_s']:.1f} s)")
    return 0


def cmd_virtual_rig(args: argparse.Namespace) -> int:
    from .config import load_config, parse_set
    from .virtual_rig import RigDesign, write_virtual_rig

    cfg = load_config(args.config, parse_set(args.set))
    freqs = tuple(float(f) for f in args.frequencies.split(",")) if args.frequencies else RigDesign().periodic_hz
    d = RigDesign(periodic_hz=freqs, record_s=args.record_s, transient_s=args.transient_s,
                  sample_rate_hz=args.sample_rate_hz, noise_rad=args.noise_rad, seed=args.seed,
                  decaying_hz=None if args.no_decaying else 0.5, drive=args.drive)
    out = write_virtual_rig(cfg, args.out, d)
    print(f"wrote {out}/experiments.yaml" + (" (" + "; ".join(d.notes) + ")" if d.notes else ""))
    return 0


def _drive_timing_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--drive-timing", choices=["estimated", "zoh"], default="estimated",
                   help="drive switches inside the sample intervals that show them (estimated, default) "
                        "or held from each sample (zoh)")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="mbs-pendulum", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("simulate", help="simulate a chain and write CSV + plots")
    s.add_argument("config", help="YAML config path or preset name (a1, b1, c1; with limiters: piston, "
                                  "fig3_periodic, fig3_quasiperiodic, fig3_chaotic, fig3_quasiperiodic_impacts, c1_stop)")
    s.add_argument("--backend", choices=["analytic", "exudyn"], default=None,
                   help="engine (default: the config's simulation.backend)")
    s.add_argument("--out", default="out", help="output folder (default: ./out)")
    s.add_argument("--set", action="append", default=[], metavar="PATH=VALUE",
                   help="override a config field, e.g. --set forcing.frequency_hz=0.6")
    s.add_argument("--no-plots", action="store_true", help="write the CSV only")
    s.set_defaults(func=cmd_simulate)

    c = sub.add_parser("crosscheck", help="compare Exudyn, the closed form and Pinocchio")
    c.add_argument("config", help="YAML config path or preset name (a1, b1, c1)")
    c.add_argument("--json", action="store_true", help="print one JSON object")
    c.add_argument("--states", type=int, default=1000, help="random states for the Pinocchio check")
    c.add_argument("--seed", type=int, default=0)
    c.add_argument("--set", action="append", default=[], metavar="PATH=VALUE")
    c.set_defaults(func=cmd_crosscheck)

    for name, func, hlp in (("identify", cmd_identify, "identify parameters and initial conditions from data"),
                            ("close-loop", cmd_close_loop, "identify, find the missing effect, add it, report")):
        i = sub.add_parser(name, help=hlp)
        i.add_argument("data_dir", help="experiment folder (experiments.yaml + CSV runs), or the bundled "
                                        "example 'example-rig'")
        i.add_argument("--model", default=None, help="starting model CONFIG or a published_model.yaml (default: "
                                                     "an equation-error fit to the data alone)")
        i.add_argument("--out", required=True, help="output folder")
        i.add_argument("--set", action="append", default=[], metavar="PATH=VALUE")
        i.add_argument("--holdout", type=float, default=0.0,
                       help="fraction of the runs (the last ones) kept out of the fit")
        i.add_argument("--quiet", action="store_true", help="no progress lines")
        i.add_argument("--horizon", type=float, default=None, metavar="S",
                       help="multiple-shooting horizon [s] (default: chosen from the data)")
        _drive_timing_option(i)
        if name == "identify":
            i.add_argument("--optimizer", choices=["least_squares", "paper_simplex"], default=None)
            i.add_argument("--resume", action="store_true", help="continue from DIR/checkpoint.json "
                                                                 "(and the finished starts of a multistart)")
            i.add_argument("--starts", type=int, default=1,
                           help="multistart: fit from this many starting points (default 1)")
            i.add_argument("--spread", type=float, default=0.3,
                           help="log-normal scatter of the multistart starting parameters (default 0.3)")
            i.add_argument("--seed", type=int, default=0, help="random seed of the multistart starts")
            g = i.add_mutually_exclusive_group()
            g.add_argument("--workers", type=int, default=None, help="local processes for the starts")
            g.add_argument("--scheduler", default=None, help="Dask distributed scheduler address for the starts")
        else:
            i.add_argument("--max-effects", type=int, default=3, help="most effects to add (default 3)")
            i.add_argument("--validation", type=float, default=0.25, metavar="F",
                           help="later fraction of every run held out to accept effects (default 0.25)")
            i.add_argument("--no-discover", dest="discover", action="store_false",
                           help="do not search the dictionary of candidate terms when no library effect is kept")
        i.set_defaults(func=func)

    pr = sub.add_parser("predict", help="open-loop prediction of every run of a data folder")
    pr.add_argument("model", help="model YAML (e.g. an identified_model.yaml)")
    pr.add_argument("data_dir")
    pr.add_argument("--json", action="store_true")
    pr.add_argument("--ic-window", type=float, default=None, metavar="S",
                    help="fit each run's (window's) initial state to its first S seconds, not scored")
    pr.add_argument("--horizon", type=float, default=None, metavar="S",
                    help="cut runs into windows and score S seconds after each state estimate")
    _drive_timing_option(pr)
    pr.set_defaults(func=cmd_predict)

    v = sub.add_parser("virtual-rig", help="write a paper-style experiment folder from a (true) model")
    v.add_argument("config")
    v.add_argument("--out", required=True)
    v.add_argument("--set", action="append", default=[], metavar="PATH=VALUE")
    v.add_argument("--frequencies", default=None, help="comma-separated forcing frequencies [Hz]")
    v.add_argument("--record-s", type=float, default=20.0)
    v.add_argument("--transient-s", type=float, default=100.0)
    v.add_argument("--sample-rate-hz", type=float, default=100.0)
    v.add_argument("--noise-rad", type=float, default=5e-4)
    v.add_argument("--seed", type=int, default=0)
    v.add_argument("--no-decaying", action="store_true")
    v.add_argument("--drive", choices=["continuous", "clocked"], default="continuous",
                   help="square wave in continuous time with a random phase per run (default), or held on "
                        "the sample clock")
    v.set_defaults(func=cmd_virtual_rig)

    from .analysis.cli_commands import (
        add_bifurcation_parser,
        add_floquet_parser,
        add_lyapunov_parser,
    )

    add_lyapunov_parser(sub)
    add_floquet_parser(sub)
    add_bifurcation_parser(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except MbsPendulumError as exc:
        print(f"mbs-pendulum: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("mbs-pendulum: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
