"""First runs on two cores: a helper process compiles a command's leaf kernels meanwhile.

Numba compiles one function at a time per process, depth first from the stepping loop
(``analytic.warm`` explains the split). For ``simulate`` with the closed form and for
``lyapunov`` of a chain without limiters, while the kernel cache is cold, the command
starts ``python -m mbs_pendulum.precompile COMMAND CONFIG [--set ...]``. The helper
loads the same config and compiles the kernels the loop reaches last, in reverse order.
Each one lands in numba's on-disk cache, and the command loads it from there when it
gets to it.

The helper changes no result: a kernel is the same whichever process compiled it. It
writes only numba's cache, whose files numba replaces atomically. It stops with the
command: it is terminated when the command ends or is interrupted, and it ends itself
if the command dies (Linux: ``PR_SET_PDEATHSIG``).

``MBS_PENDULUM_PRECOMPILE=0`` turns it off. It is also off on one core, and where the
path's kernels are already cached: the path (free chain, limiters) is read from the
config's file (``_from_file``), which is cheaper than loading the config.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

#: environment switch: "0" turns the helper off
ENV = "MBS_PENDULUM_PRECOMPILE"
#: the kernels whose cache index says a path is compiled: the last ones the helper compiles
_MARKERS = {
    "free": [("analytic.dop853", "start_step_trial")],
    "events": [("analytic.dop853", "start_step_trial"), ("analytic.event_location", "_first_crossing")],
    "flow": [("mbs_pendulum.analysis.variational", "_rk4_stage")],
}


def _cached(module: str, name: str) -> bool:
    """Whether numba's cache index of module.name exists and is newer than its source.

    Read from the files (no import of numba: the helper's head start) unless
    NUMBA_CACHE_DIR moves the cache; then from numba's own locator.
    """
    import importlib
    import importlib.util

    if not os.environ.get("NUMBA_CACHE_DIR"):
        package, _, stem = module.rpartition(".")
        spec = importlib.util.find_spec(package)
        if spec is None or not spec.submodule_search_locations:
            return False
        source = Path(list(spec.submodule_search_locations)[0]) / f"{stem}.py"
        index = list((source.parent / "__pycache__").glob(f"{stem}.{name}-*.nbi"))
        return bool(index) and source.is_file() and max(p.stat().st_mtime for p in index) >= source.stat().st_mtime
    try:
        disp = getattr(importlib.import_module(module), name)
        index = Path(disp._cache._cache_file._index_path)  # numba's locator (NUMBA_CACHE_DIR included)
        source = Path(disp.py_func.__code__.co_filename)
        return index.is_file() and index.stat().st_mtime >= source.stat().st_mtime
    except (AttributeError, ImportError, OSError):
        return False


def _from_file(config: str, sets: Sequence[str]) -> tuple[bool | None, bool] | None:
    """What the YAML that ``config`` names says of the path: (whether it lists limiters, None
    where a ``--set`` of limiters decides; whether it asks for the Exudyn backend). None for a
    file that cannot be read or parsed: the command itself reports it, no helper is needed."""
    import yaml

    from . import strict_yaml
    from .presets import resolve

    keys = [s.split("=", 1)[0].strip() for s in sets]
    try:
        doc = strict_yaml.load(resolve(config).read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        return None
    if not isinstance(doc, dict):
        return None
    simulation = doc.get("simulation") if isinstance(doc.get("simulation"), dict) else {}
    exudyn = simulation.get("backend") == "exudyn" and "simulation.backend" not in keys
    if any(k.startswith("limiters") for k in keys):
        return None, exudyn
    return bool(doc.get("limiters")), exudyn


def wanted(args: argparse.Namespace) -> list[str] | None:
    """The helper's command line for parsed CLI ``args``, or None where it would not help:
    switched off, one core, a command, backend or path it does not serve, or the path's
    kernels cached (a free chain: the free loop's; with limiters: the event loop's)."""
    if os.environ.get(ENV, "1") == "0" or (os.cpu_count() or 1) < 2:
        return None
    command = getattr(args, "command", None)
    if command not in ("simulate", "lyapunov") or getattr(args, "backend", None) not in (None, "analytic"):
        return None
    sets = list(getattr(args, "set", []) or [])
    seen = _from_file(str(args.config), sets)
    if seen is None:
        return None
    listed, exudyn = seen
    if command == "simulate":
        if exudyn and getattr(args, "backend", None) is None:
            return None
        kinds = {True: ("events",), False: ("free",)}.get(listed, ("free", "events"))
    elif listed:
        return None  # the helper has no warm-up for the flow through impacts
    else:
        kinds = ("flow",)
    if all(_cached(m, f) for k in kinds for m, f in _MARKERS[k]):
        return None
    return [command, str(args.config), *(a for s in sets for a in ("--set", s))]


def start(args: argparse.Namespace) -> subprocess.Popen | None:
    """Start the helper for ``args`` (see ``wanted``); None where none is started."""
    argv = wanted(args)
    if argv is None:
        return None
    roots = {str(Path(__file__).resolve().parents[1])}  # mbs_pendulum's and analytic's parent
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([*roots, *filter(None, [env.get("PYTHONPATH")])])
    try:
        return subprocess.Popen([sys.executable, "-m", "mbs_pendulum.precompile", *argv], env=env,
                                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    except OSError:
        return None  # no second process: the command compiles everything itself, as without it


def stop(proc: subprocess.Popen | None) -> None:
    """Terminate the helper if it still runs, and reap it (no process is left behind)."""
    if proc is None:
        return
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def compile_leaves(command: str, config: str, sets: Sequence[str]) -> list[str]:
    """Compile the leaf kernels of ``command`` on ``config`` in this process; their names.

    simulate: the event location's and DOP853's leaves (``analytic.warm``), or only
    DOP853's without limiters; lyapunov of a chain without limiters: the variational flow's
    (``mbs_pendulum.analysis.variational.warm_leaves``).
    """
    from analytic.integrate import full_state

    from .config import load_config, parse_set

    cfg = load_config(config, parse_set(list(sets)))
    model = cfg.model
    x0 = full_state(model, cfg.x0, float(cfg.t_eval[0]))
    if command == "lyapunov":
        if cfg.limiters:
            return []
        from .analysis.variational import warm_leaves

        return warm_leaves(model)
    from analytic import warm

    if not cfg.limiters:
        return warm.free_leaves(x0)
    from analytic.dynamics import kernel_work
    from analytic.limiters import pack

    p = model.packed(0.0)
    return warm.event_leaves(p, kernel_work(p), pack(cfg.limiters, model.n_links), x0)


def main(argv: Sequence[str] | None = None) -> int:
    """The helper: ``python -m mbs_pendulum.precompile COMMAND CONFIG [--set PATH=VALUE ...]``."""
    from .interrupts import die_with_parent

    die_with_parent()
    ap = argparse.ArgumentParser(prog="mbs_pendulum.precompile", description=__doc__.splitlines()[0])
    ap.add_argument("command", choices=["simulate", "lyapunov"])
    ap.add_argument("config")
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--verbose", action="store_true", help="print the kernels compiled")
    args = ap.parse_args(argv)
    try:
        done = compile_leaves(args.command, args.config, args.set)
    except Exception as exc:  # noqa: BLE001 - only an optimisation: the command compiles whatever is missing
        if args.verbose:
            print(f"precompile: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    if args.verbose:
        print("precompiled: " + ", ".join(done), file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
