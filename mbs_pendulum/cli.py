"""Command line: ``mbs-pendulum simulate|crosscheck CONFIG``.

CONFIG is a YAML path or a bundled preset's name (a1, b1, c1). Errors in the input are
printed as one line naming the field, file or line, with exit code 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, Sequence

from .errors import MbsPendulumError


def _parse_set(items: Sequence[str]) -> dict[str, Any]:
    import yaml

    out: dict[str, Any] = {}
    for item in items:
        if "=" not in item:
            raise MbsPendulumError(f"--set: '{item}' is not of the form path.to.field=value")
        k, v = item.split("=", 1)
        out[k.strip()] = yaml.safe_load(v)
    return out


def cmd_simulate(args: argparse.Namespace) -> int:
    from .config import load_config
    from .plots import plot_angles, plot_phase
    from .simulate import simulate, write_run

    cfg = load_config(args.config, _parse_set(args.set))
    result = simulate(cfg, args.backend)
    out = Path(args.out)
    csv = write_run(result, cfg, out)
    files = [csv]
    if not args.no_plots:
        files.append(plot_angles(result, out / "angles.png"))
        files.append(plot_phase(result, out / "phase.png"))
    span = result.t[-1] - result.t[0]
    print(f"{cfg.name}: {cfg.n_links} links, {span:g} s simulated with {result.backend} in "
          f"{result.wall_s:.3f} s ({span / max(result.wall_s, 1e-12):.0f}x real time)")
    for f in files:
        print(f"  wrote {f}")
    return 0


def cmd_crosscheck(args: argparse.Namespace) -> int:
    from .config import load_config
    from .crosscheck import crosscheck

    cfg = load_config(args.config, _parse_set(args.set))
    res = crosscheck(cfg, n_states=args.states, seed=args.seed)
    if args.json:
        print(json.dumps(res.to_json(), indent=2))
    else:
        print(res.table())
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="mbs-pendulum", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("simulate", help="simulate a chain and write CSV + plots")
    s.add_argument("config", help="YAML config path or preset name (a1, b1, c1)")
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
