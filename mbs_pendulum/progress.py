"""Progress of long work on stderr (tqdm): bars with steps and ETA, only on a terminal.

* ``bar(total, desc, enabled)``: a tqdm bar, or a do-nothing stand-in when disabled, when
  ``enable_bars(False)`` was called (``--quiet``) or when stderr is not a terminal;
* ``watch_lines(paths, total, desc, enabled)``: a bar fed by a thread that counts the
  lines of files other processes append to (sweep branches streamed by workers);
* ``time_bar(t0, t_end, desc, enabled)``: a bar of the simulated time out of the run's
  span with an ETA, fed by a callback ``report(t)`` that the engine calls as it goes
  (Exudyn's pre-step user function; redrawn at most every ``every_s``);
* ``compile_notice()``: one line on stderr when numba starts compiling (its compile
  events: a kernel loaded from the cache raises none).
"""

from __future__ import annotations

import os
import sys
import threading
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterator, Sequence


#: bars shown at all (the command line sets it from --quiet)
_ENABLED = {"bars": True}


def enable_bars(on: bool) -> None:
    """Turn progress bars on or off for this process (``--quiet``: off)."""
    _ENABLED["bars"] = bool(on)


class _NoBar:
    def update(self, n: int = 1) -> None:
        pass

    def set_postfix_str(self, s: str) -> None:
        pass

    def close(self) -> None:
        pass


def _bars_on(enabled: bool) -> bool:
    return bool(enabled) and _ENABLED["bars"] and sys.stderr.isatty()


def bar(total: int | None, desc: str, enabled: bool = True, initial: int = 0):
    """A tqdm bar on stderr (``update(n)``, ``close()``), or a stand-in that does nothing."""
    if not _bars_on(enabled):
        return _NoBar()
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, initial=initial, file=sys.stderr, leave=False, **_width())


def _width() -> dict:
    """tqdm's size options: follow the terminal, or 80 x 24 on a terminal that reports no
    size (a pseudo-terminal under ``script``, in a container: tqdm hides every bar below
    the terminal's 0 lines)."""
    try:
        size = os.get_terminal_size(sys.stderr.fileno())
    except (OSError, ValueError, AttributeError):
        return {"ncols": 80, "nrows": 24}
    return {"dynamic_ncols": True} if size.columns > 0 and size.lines > 0 else {"ncols": 80, "nrows": 24}


def _count_lines(path: Path) -> int:
    try:
        with path.open("rb") as fh:
            return sum(chunk.count(b"\n") for chunk in iter(lambda: fh.read(1 << 16), b""))
    except OSError:
        return 0


@contextmanager
def watch_lines(paths: Sequence[Path], total: int, desc: str, enabled: bool = True,
                every_s: float = 0.5) -> Iterator[None]:
    """Show a bar of the lines written to ``paths`` (out of ``total``) while the block runs."""
    b = bar(total, desc, enabled, initial=sum(_count_lines(p) for p in paths))
    if isinstance(b, _NoBar):
        yield
        return
    stop = threading.Event()

    def poll() -> None:
        seen = b.n
        while not stop.wait(every_s):
            now = sum(_count_lines(p) for p in paths)
            if now > seen:
                b.update(now - seen)
                seen = now

    th = threading.Thread(target=poll, daemon=True)
    th.start()
    try:
        yield
    finally:
        stop.set()
        th.join()
        b.close()


@contextmanager
def time_bar(t0: float, t_end: float, desc: str, enabled: bool = True,
             every_s: float = 0.2) -> Iterator[Callable[[float], None] | None]:
    """While the block runs, a bar of the simulated time ``t - t0`` out of ``t_end - t0`` [s]
    with its ETA; yields ``report(t)`` for the engine to call, or None when bars are off
    (``bar``'s rules: ``--quiet``, stderr not a terminal), so that no hook is installed."""
    span = float(t_end) - float(t0)
    if not _bars_on(enabled) or not span > 0:
        yield None
        return
    from tqdm import tqdm

    b = tqdm(total=span, desc=desc, file=sys.stderr, leave=False, **_width(),
             bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.4g}/{total:.4g} s simulated "
                        "[{elapsed}<{remaining}]")
    last = {"wall": 0.0, "t": 0.0}

    def report(t: float) -> None:
        now = time.monotonic()
        if now - last["wall"] >= every_s:
            done = min(max(float(t) - t0, last["t"]), span)  # onwards only (a rejected step goes back)
            b.update(done - last["t"])
            last.update(wall=now, t=done)

    try:
        yield report
    finally:
        b.close()


#: the notice, printed at the first compile inside a ``compile_notice`` block (one per command)
COMPILE_NOTICE = "mbs-pendulum: compiling the numba kernels this command uses (4-15 s on 2 cores, once: cached afterwards)..."


@contextmanager
def compile_notice(enabled: bool = True) -> Iterator[Callable[[], bool]]:
    """Listen to numba's compile events inside the block: at the start of the block's first
    compilation print one line on stderr (a terminal, ``enabled``). A kernel loaded from
    numba's cache raises no event, so the line appears exactly when the command compiles: on
    a first run, and on the first run of a path (limiters, the variational flow,
    sensitivities) whose kernels another command's run did not compile. Yields a function
    telling whether anything has compiled since (``simulate`` says its time includes the
    compilation); the listener is removed at the block's end (a process running commands
    one after another, as the tests do, gets one line per command)."""
    from numba.core import event

    state = {"compiled": False}

    class _FirstCompile(event.Listener):
        def on_start(self, ev: event.Event) -> None:
            if not state["compiled"]:
                state["compiled"] = True
                if enabled and sys.stderr.isatty():
                    from tqdm import tqdm

                    tqdm.write(COMPILE_NOTICE, file=sys.stderr)  # above a bar already drawn

        def on_end(self, ev: event.Event) -> None:
            pass

    listener = _FirstCompile()
    event.register("numba:compile", listener)
    try:
        yield lambda: state["compiled"]
    finally:
        event.unregister("numba:compile", listener)
