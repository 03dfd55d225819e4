"""What the commands share: a parser whose errors are one line, checked option types,
the ``--out``/``--resume``/``--overwrite`` options and the identity of a run.

Every bad option value is one line ``mbs-pendulum CMD: error: argument --X: ...`` with
exit code 2 (argparse's usage block is left to ``--help``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any, Callable, NoReturn

#: options that do not change a run's result (left out of its identity)
VOLATILE = frozenset({"func", "out", "resume", "overwrite", "quiet", "json", "workers", "scheduler", "no_plots",
                      "command",
                      "compiled", "prepared_out"})


class OneLineParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` that reports a usage error as one line on stderr (exit 2)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _number(kind: type, test: Callable[[float], bool], what: str) -> Callable[[str], Any]:
    def parse(text: str) -> Any:
        try:
            value = kind(text)
        except (TypeError, ValueError):
            raise argparse.ArgumentTypeError(f"'{text}' is not {'an integer' if kind is int else 'a number'}") from None
        if kind is float and value != value:  # NaN
            raise argparse.ArgumentTypeError(f"'{text}' is not a number")
        if not test(value):
            raise argparse.ArgumentTypeError(f"{text}: give {what}")
        return value

    parse.__name__ = what
    return parse


positive_int = _number(int, lambda v: v >= 1, "a positive integer")
nonneg_int = _number(int, lambda v: v >= 0, "an integer >= 0")
positive_float = _number(float, lambda v: 0 < v < float("inf"), "a positive number")
nonneg_float = _number(float, lambda v: 0 <= v < float("inf"), "a number >= 0")
finite_float = _number(float, lambda v: abs(v) < float("inf"), "a finite number")
fraction = _number(float, lambda v: 0 <= v < 1, "a fraction in [0, 1)")


def frequency_list(text: str) -> tuple[float, ...]:
    """'0.2,0.35' -> (0.2, 0.35); every entry a positive number [Hz]."""
    items = [s.strip() for s in text.split(",")]
    if not items or any(not s for s in items):
        raise argparse.ArgumentTypeError(f"'{text}': give comma-separated frequencies, e.g. 0.2,0.35")
    return tuple(positive_float(s) for s in items)


def joint_list(text: str) -> tuple[int, ...]:
    """'1,2' -> (1, 2): distinct 1-based joint numbers."""
    items = [s.strip() for s in text.split(",")]
    try:
        joints = tuple(int(s) for s in items)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}': give comma-separated joint numbers, e.g. 1,2") from None
    if not joints or any(j < 1 for j in joints) or len(set(joints)) != len(joints):
        raise argparse.ArgumentTypeError(f"'{text}': give distinct joint numbers 1, 2, ..., e.g. 1,2")
    return joints


def fraction(text: str) -> float:
    """A number in [0, 1)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if not 0.0 <= v < 1.0:
        raise argparse.ArgumentTypeError(f"{text}: give a fraction in [0, 1)")
    return v


def add_out(p: argparse.ArgumentParser, resumable: bool, required: bool = True, default: str | None = None,
            what: str = "output folder") -> None:
    """``--out`` plus ``--overwrite`` (and ``--resume`` when the command can resume)."""
    extra = "" if default is None else f" (default: {default})"
    p.add_argument("--out", required=required, default=default, metavar="DIR",
                   help=f"{what}{extra}; must be new or empty unless --overwrite"
                        + (" or --resume" if resumable else ""))
    p.add_argument("--overwrite", action="store_true",
                   help="empty DIR first (only a folder written by mbs-pendulum, with its run.json)")
    if resumable:
        p.add_argument("--resume", action="store_true",
                       help="continue the interrupted run in DIR (same inputs and options, else refused)")


def add_set(p: argparse.ArgumentParser) -> None:
    p.add_argument("--set", action="append", default=[], metavar="PATH=VALUE",
                   help="override a config field (repeatable), e.g. --set forcing.frequency_hz=0.6; "
                        "list entries as limiters[0].restitution=0.5")


def add_quiet(p: argparse.ArgumentParser) -> None:
    p.add_argument("--quiet", action="store_true", help="no progress on stderr (also off when stderr is not a "
                                                        "terminal)")


def identity(args: argparse.Namespace, **inputs: Any) -> dict[str, Any]:
    """The identity of a run: its command, result-changing options and input fingerprints."""
    opts = {k: v for k, v in sorted(vars(args).items()) if k not in VOLATILE}
    return {"command": args.command, "options": opts, **inputs}


def prepare_out(args: argparse.Namespace, resumable: bool = True, **inputs: Any) -> Path:
    """``run_folder.prepare`` for ``args.out`` with the run's identity (``run.json``, marked
    unfinished until ``cli`` calls ``run_folder.finish`` on a command's success)."""
    from .run_folder import prepare

    out = prepare(args.out, identity(args, **inputs), getattr(args, "resume", False),
                  getattr(args, "overwrite", False), resumable)
    args.prepared_out = out  # marked finished by the command line when the command returns 0
    return out


def model_fingerprint(model: str | None) -> Any:
    """A ``--model`` argument's identity: the file's digest when it is a file, else the name."""
    from .config import resolve
    from .run_folder import file_digest

    if model is None:
        return None
    p = resolve(model)
    return {"name": model, "digest": file_digest(p)} if p.is_file() else model


def quiet(args: argparse.Namespace) -> bool:
    """Progress off: ``--quiet``, or stderr is not a terminal."""
    return bool(getattr(args, "quiet", False)) or not sys.stderr.isatty()
