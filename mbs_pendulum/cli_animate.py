"""The ``animate`` command: ``mbs-pendulum animate RUN_DIR|CONFIG --out FILE.gif|.mp4``.

RUN_DIR is a folder written by ``simulate`` (its CSV and ``run.json``, which holds the
config) or any experiment folder with ``--model CONFIG`` for the geometry; a CONFIG is
simulated first (``--set`` applies).
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

from .cli_options import add_quiet, add_set, positive_float, positive_int
from .errors import MbsPendulumError


def _from_folder(folder: Path, model: str | None, run_name: str | None):
    import json

    from .config import build_config, load_config
    from .data import read_experiments
    from .run_folder import unfinished

    if unfinished(folder):
        raise MbsPendulumError(f"{folder}: its run did not finish (interrupted or failed; run.json says so); "
                               "run it again with --overwrite")
    data = read_experiments(folder)
    names = [r.name for r in data.runs]
    if run_name is not None and run_name not in names:
        raise MbsPendulumError(f"--run {run_name}: not in {folder}/experiments.yaml (runs: {', '.join(names)})")
    run = next(r for r in data.runs if run_name in (None, r.name))
    if model is not None:
        cfg = load_config(model)
    else:
        marker = folder / "run.json"
        doc = json.loads(marker.read_text()).get("config_document") if marker.is_file() else None
        if doc is None:
            raise MbsPendulumError(f"{folder}: no run.json with the config (not written by simulate); "
                                   "give --model CONFIG for the chain's geometry")
        cfg = build_config({k: v for k, v in doc.items() if v is not None}, str(marker), folder)
    if cfg.n_links != run.psi.shape[1]:
        raise MbsPendulumError(f"--model: {cfg.n_links} links, the run {run.name} has {run.psi.shape[1]}")
    return cfg, run.t, run.psi


def cmd_animate(args: argparse.Namespace) -> int:
    from .progress import bar

    out = Path(args.out)
    if out.suffix.lower() not in (".gif", ".mp4"):
        raise MbsPendulumError(f"--out {out}: give a .gif or .mp4 file")
    if out.suffix.lower() == ".mp4" and shutil.which("ffmpeg") is None:
        raise MbsPendulumError(f"--out {out}: writing .mp4 needs ffmpeg on PATH; write a .gif instead")
    if out.is_dir():
        raise MbsPendulumError(f"--out {out}: is a folder; give a file name")
    if out.exists() and not args.overwrite:
        raise MbsPendulumError(f"--out {out}: exists; give --overwrite to replace it")
    if not out.parent.is_dir():
        raise MbsPendulumError(f"--out {out}: the folder {out.parent} does not exist")
    src = Path(args.source)
    if src.is_dir():
        if args.set:
            raise MbsPendulumError("--set applies to a CONFIG, not to a run folder")
        cfg, t, psi = _from_folder(src, args.model, args.run)
    else:
        from .config import load_config, parse_set
        from .simulation import simulate

        cfg = load_config(args.source, parse_set(args.set))
        res = simulate(cfg)
        t, psi = res.t, res.psi
    from .plotting.animation import animate

    bars: list = []

    def step(i: int, n: int) -> None:
        if not bars:
            bars.append(bar(n, "frames", not args.quiet, initial=i - 1))
        bars[0].update(1)

    try:
        animate(cfg, t, psi, out, fps=args.fps, trace_s=args.trace, speed=args.speed, frame_png=args.frame,
                progress=step)
    except OSError as exc:
        raise MbsPendulumError(f"--out {out}: cannot write ({exc.strerror or exc})") from None
    finally:
        for b in bars:
            b.close()
    print(f"wrote {out}" + (f" and {args.frame}" if args.frame else ""), file=sys.stdout)
    return 0


def add_animate_parser(sub) -> argparse.ArgumentParser:
    hlp = "animation of the chain (links, limiters, trace of the last link) as GIF or MP4"
    p = sub.add_parser("animate", help=hlp, description=hlp + ". " + __doc__.split("\n\n", 1)[1].strip())
    p.add_argument("source", metavar="RUN_DIR|CONFIG", help="a simulate output folder, or a config to simulate")
    p.add_argument("--out", required=True, metavar="FILE", help="FILE.gif (Pillow) or FILE.mp4 (ffmpeg)")
    p.add_argument("--overwrite", action="store_true", help="replace FILE if it exists")
    p.add_argument("--model", default=None, metavar="CONFIG",
                   help="the chain's geometry for a folder without run.json (default: the folder's run.json)")
    p.add_argument("--run", default=None, metavar="NAME", help="the run of RUN_DIR to show (default: the first)")
    p.add_argument("--fps", type=positive_int, default=20, help="frames per second (default 20)")
    p.add_argument("--speed", type=positive_float, default=1.0, help="playback speed x real time (default 1)")
    p.add_argument("--trace", type=positive_float, default=2.0, metavar="S",
                   help="seconds of the last link's end drawn behind it (default 2)")
    p.add_argument("--frame", default=None, metavar="PNG", help="also save the last frame as a PNG")
    add_set(p)
    add_quiet(p)
    p.set_defaults(func=cmd_animate)
    return p
