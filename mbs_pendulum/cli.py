"""Command line of mbs-pendulum (the ``mbs-pendulum`` script, or ``python -m mbs_pendulum``).

Subcommands: simulate, crosscheck, identify, close-loop, predict, virtual-rig, lyapunov,
floquet, bifurcation, animate. CONFIG is a YAML path or a bundled preset's name (a1, b1,
c1, ...). Errors in the input are printed as one line naming the field, file, line or
option, with exit code 2; Ctrl-C exits with 130 and SIGTERM with 143, workers stopped.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from typing import Sequence

from .cli_options import (
    OneLineParser,
    add_out,
    add_quiet,
    add_set,
    fraction,
    frequency_list,
    joint_list,
    nonneg_float,
    positive_float,
    positive_int,
    prepare_out,
)
from .errors import MbsPendulumError
from .run_folder import config_document

DESCRIPTION = """Physical pendulum chains with dry friction and impacts: simulate them, check the
engines against each other, identify models from measured runs, and analyse the non-smooth
dynamics (Lyapunov spectra, Floquet multipliers, bifurcation diagrams).

CONFIG is a YAML file or a bundled preset: a1, b1, c1, piston, fig3_periodic,
fig3_quasiperiodic, fig3_chaotic, fig3_quasiperiodic_impacts, c1_stop. DATA_DIR is an
experiment folder (experiments.yaml + CSV runs) or the bundled 'example-rig'.

Output folders (--out DIR) must be new or empty; --overwrite empties a folder an earlier
run wrote, --resume continues an interrupted run with the same inputs and options.
Run 'mbs-pendulum COMMAND --help' for a command's options."""


def cmd_simulate(args: argparse.Namespace) -> int:
    from .config import load_config, parse_set
    from .simulation import simulate, write_run

    cfg = load_config(args.config, parse_set(args.set))
    out = prepare_out(args, resumable=False, config_document=config_document(cfg))
    if (args.backend or cfg.backend) == "exudyn" and sys.stderr.isatty() and not args.quiet:
        print(f"simulating {float(cfg.t_eval[-1] - cfg.t_eval[0]):g} s with Exudyn (slower than the closed form: "
              "~10x real time with limiters)...", file=sys.stderr, flush=True)
    result = simulate(cfg, args.backend, progress=True)  # a bar of the simulated time (Exudyn, a terminal)
    csv = write_run(result, cfg, out)
    files = [csv]
    if result.events is not None:
        files.append(csv.with_name(f"{csv.stem}_events.csv"))
    if not args.no_plots:
        # matplotlib costs ~0.5 s to import: only where plots are drawn
        from .plotting.runs import plot_angles, plot_phase

        files.append(plot_angles(result, out / "angles.png"))
        files.append(plot_phase(result, out / "phase.png"))
    span = result.t[-1] - result.t[0]
    compile_note = " (includes compiling the numba kernels, cached afterwards)" if args.compiled() else ""
    print(f"{cfg.name}: {cfg.n_links} links, {span:g} s simulated with {result.backend} in "
          f"{result.wall_s:.3f} s ({span / max(result.wall_s, 1e-12):.3g}x real time){compile_note}")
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
    from .virtual_rig import RigDesign, write_truth, write_virtual_rig

    overrides = parse_set(args.set)
    cfg = load_config(args.config, overrides)
    if args.drive == "torque":
        from .virtual_torque_rig import TorqueRigDesign, write_torque_rig

        joints = args.joints or tuple(range(1, cfg.n_links + 1))
        if bad := [j for j in joints if j > cfg.n_links]:
            raise MbsPendulumError(f"--joints: the chain {cfg.name} has joints 1..{cfg.n_links}, not {bad[0]}")
        d = TorqueRigDesign(joints=joints, signal=args.signal, record_s=args.record_s or 7.0,
                            sample_rate_hz=args.sample_rate_hz or 500.0, noise_rad=args.noise_rad,
                            torque_noise_nm=args.torque_noise_nm, jitter_s=args.jitter_s,
                            drop_fraction=args.drop_fraction, seed=args.seed, runs=args.runs,
                            zero_spread_rad=args.zero_spread_rad,
                            frequencies_hz=args.frequencies or TorqueRigDesign().frequencies_hz)
        prepare_out(args, resumable=False, config_document=config_document(cfg))
        out = write_torque_rig(cfg, args.out, d)
        write_truth(out, args.config, overrides, d)
        print(f"wrote {out}/experiments.yaml")
        return 0
    freqs = args.frequencies or RigDesign().periodic_hz
    d = RigDesign(periodic_hz=freqs, record_s=args.record_s or 20.0, transient_s=args.transient_s,
                  sample_rate_hz=args.sample_rate_hz or 100.0, noise_rad=args.noise_rad, seed=args.seed,
                  decaying_hz=None if args.no_decaying else 0.5, drive=args.drive)
    prepare_out(args, resumable=False, config_document=config_document(cfg))
    out = write_virtual_rig(cfg, args.out, d)
    write_truth(out, args.config, overrides, d)
    print(f"wrote {out}/experiments.yaml" + (" (" + "; ".join(d.notes) + ")" if d.notes else ""))
    return 0


def build_parser() -> argparse.ArgumentParser:
    from . import __version__

    p = OneLineParser(prog="mbs-pendulum", description=DESCRIPTION,
                      formatter_class=lambda prog: argparse.RawDescriptionHelpFormatter(prog, max_help_position=16))
    p.add_argument("--version", action="version", version=f"mbs-pendulum {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    presets = ("YAML config path or preset name (a1, b1, c1; with limiters: piston, fig3_periodic, "
               "fig3_quasiperiodic, fig3_chaotic, fig3_quasiperiodic_impacts, c1_stop)")

    s = sub.add_parser("simulate", help="simulate a chain and write CSV + plots",
                       description="Simulate a chain over its config's time grid; write the run as CSV "
                                   "(the measured-data format), experiments.yaml and plots.")
    s.add_argument("config", metavar="CONFIG", help=presets)
    s.add_argument("--backend", choices=["analytic", "exudyn"], default=None,
                   help="engine (default: the config's simulation.backend)")
    add_out(s, resumable=False, required=False, default="out")
    add_set(s)
    s.add_argument("--no-plots", action="store_true", help="write the CSV only")
    add_quiet(s)
    s.set_defaults(func=cmd_simulate)

    c = sub.add_parser("crosscheck", help="compare Exudyn, the closed form and Pinocchio",
                       description="Compare Exudyn, the closed form and Pinocchio on one config.")
    c.add_argument("config", metavar="CONFIG", help=presets)
    c.add_argument("--json", action="store_true", help="print one JSON object")
    c.add_argument("--states", type=positive_int, default=1000,
                   help="random states for the Pinocchio check (default 1000)")
    c.add_argument("--seed", type=int, default=0, help="random seed of the states (default 0)")
    add_set(c)
    c.set_defaults(func=cmd_crosscheck)

    from .cli_ident import add_ident_parsers, drive_timing_option

    add_ident_parsers(sub)

    pr = sub.add_parser("predict", help="open-loop prediction of every run of a data folder",
                        description="Open-loop prediction of every run of a data folder by a model.")
    pr.add_argument("model", metavar="MODEL", help="model CONFIG (e.g. an identified_model.yaml) or a data "
                                                   "folder's published_model.yaml")
    pr.add_argument("data_dir", metavar="DATA_DIR", help="experiment folder, or 'example-rig'")
    pr.add_argument("--json", action="store_true", help="print one JSON object")
    pr.add_argument("--ic-window", type=float, default=None, metavar="S",
                    help="fit each run's (window's) initial state to its first S seconds, not scored "
                         "(default: the state from the first samples)")
    pr.add_argument("--horizon", type=float, default=None, metavar="S",
                    help="cut runs into windows and score S seconds after each state estimate (default: whole runs)")
    drive_timing_option(pr)
    pr.set_defaults(func=cmd_predict)

    v = sub.add_parser("virtual-rig", help="write an experiment folder from a (true) model",
                       description="Write an experiment folder from a (true) model, with the true model "
                                   "(true_model.yaml) and the rig's settings (rig.json): the paper's square-wave "
                                   "design, or (--drive torque) a rig whose motors record their joint torques.")
    v.add_argument("config", metavar="CONFIG", help=presets)
    add_out(v, resumable=False)
    add_set(v)
    v.add_argument("--frequencies", type=frequency_list, default=None, metavar="F1,F2,...",
                   help="comma-separated forcing frequencies [Hz] (default: the paper's five, 0.2,0.35,0.6,0.85,"
                        "1.1; torque rig: 0.5,0.8,1.6, one per run and joint in turn)")
    v.add_argument("--record-s", type=positive_float, default=None,
                   help="recorded time per run [s] (default 20; torque rig 7)")
    v.add_argument("--transient-s", type=nonneg_float, default=100.0,
                   help="time before recording [s] (default 100; the torque rig starts at rest)")
    v.add_argument("--sample-rate-hz", type=positive_float, default=None,
                   help="sample rate [Hz] (default 100; torque rig 500)")
    v.add_argument("--noise-rad", type=nonneg_float, default=5e-4,
                   help="standard deviation of the angle noise [rad] (default 5e-4)")
    v.add_argument("--seed", type=int, default=0, help="random seed of noise and phases (default 0)")
    v.add_argument("--no-decaying", action="store_true", help="no decaying run (default: one at 0.5 Hz)")
    v.add_argument("--drive", choices=["continuous", "clocked", "torque"], default="continuous",
                   help="square wave in continuous time with a random phase per run (default), held on the "
                        "sample clock, or motors on --joints that record their torques (tau columns)")
    t = v.add_argument_group("torque rig (--drive torque)")
    t.add_argument("--joints", type=joint_list, default=None, metavar="J1,J2,...",
                   help="the joints with a motor (default: every joint)")
    t.add_argument("--signal", choices=["sine", "chirp", "multisine"], default="sine",
                   help="the motors' torque signal (default sine)")
    t.add_argument("--runs", type=positive_int, default=4, help="number of runs (default 4)")
    t.add_argument("--torque-noise-nm", type=nonneg_float, default=0.01,
                   help="standard deviation of the recorded torques' noise [N m] (default 0.01)")
    t.add_argument("--jitter-s", type=nonneg_float, default=1.5e-3,
                   help="each sample late by up to this [s] (default 1.5e-3)")
    t.add_argument("--drop-fraction", type=fraction, default=0.01,
                   help="share of samples lost (default 0.01)")
    t.add_argument("--zero-spread-rad", type=nonneg_float, default=0.0,
                   help="each run's encoders zeroed off the rest position by a normal offset of this spread "
                        "[rad] (default 0)")
    v.set_defaults(func=cmd_virtual_rig)

    from .analysis.cli_commands import (
        add_bifurcation_parser,
        add_floquet_parser,
        add_lyapunov_parser,
    )
    from .cli_animate import add_animate_parser

    add_lyapunov_parser(sub)
    add_floquet_parser(sub)
    add_bifurcation_parser(sub)
    add_animate_parser(sub)
    return p


def _quiet_broken_pipe() -> int:
    """stdout closed by the reader (``| head``): no traceback, no second error at exit."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code (2: bad input, 130: Ctrl-C, 143: SIGTERM)."""
    from .interrupts import install_handlers, restore_handlers

    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    bare = next((a for a in argv if a.startswith("--") and a.endswith("=--")), None)
    if bare:  # argparse would pass the value on unconverted
        print(f"mbs-pendulum: error: argument {bare[:-3]}: expected a value, got '--'", file=sys.stderr)
        return 2
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, usage errors (one line, exit 2)
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    previous = install_handlers()
    try:
        return _run(args)
    finally:
        restore_handlers(previous)


def _run(args: argparse.Namespace) -> int:
    """Run the parsed command; errors and interruptions as exit codes (see ``main``)."""
    from . import precompile
    from .interrupts import Terminated, interrupt_behind
    from .progress import compile_notice, enable_bars

    enable_bars(not getattr(args, "quiet", False))
    helper = precompile.start(args)  # a first run: the leaf kernels compile in a second process
    try:
        try:
            from .threads import thread_count

            thread_count()  # a bad MBS_PENDULUM_THREADS is named before any work starts
            # after the helper's start: the listener imports numba (~0.3 s), the helper not yet
            with compile_notice(not getattr(args, "quiet", False)) as args.compiled:
                rc = int(args.func(args))
            if rc == 0 and getattr(args, "prepared_out", None) is not None:
                from .run_folder import finish

                finish(args.prepared_out)  # every output written: run.json says so
            sys.stdout.flush()
            return rc
        except Exception as exc:  # a signal inside compiled code arrives wrapped
            cause = interrupt_behind(exc)
            if cause is None:
                raise
            raise cause from None
    except BrokenPipeError:
        return _quiet_broken_pipe()
    except MbsPendulumError as exc:
        print(f"mbs-pendulum: error: {exc}", file=sys.stderr)
        return 2
    except Terminated:
        print("mbs-pendulum: terminated (SIGTERM); checkpoints written so far are kept", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print("mbs-pendulum: interrupted; checkpoints written so far are kept", file=sys.stderr)
        return 130
    finally:
        precompile.stop(helper)


if __name__ == "__main__":
    sys.exit(main())
