"""Interruptions: SIGTERM handled like Ctrl-C, worker processes that never outlive their parent.

* ``install_handlers()`` (the command line): SIGTERM raises ``Terminated`` (a
  ``KeyboardInterrupt``) in the main thread, so the same clean-up runs for ``kill PID``
  as for Ctrl-C: worker pools are stopped, checkpoints already written stay.
* ``worker_init()`` (every local worker process): ignores SIGINT (the parent decides),
  restores the default SIGTERM and asks Linux to send SIGTERM when the parent dies, so no
  worker is left running re-parented to PID 1 even after a ``kill -9`` of the parent.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import signal
import threading
from types import FrameType

PR_SET_PDEATHSIG = 1


class Terminated(KeyboardInterrupt):
    """SIGTERM received (exit status 143)."""


#: the process that installed ``_on_sigterm`` (a forked child inherits the handler)
_HANDLER_PID: int | None = None


def _on_sigterm(signum: int, frame: FrameType | None) -> None:
    """``Terminated`` in the process that installed the handler. In a child forked from it
    before the child's own initializer ran (``worker_init``), SIGTERM ends the child as the
    default action does: raised there, ``Terminated`` would run the parent's clean-up in
    the child, copied stack and all (seen: a pool worker that its parent stopped while it
    was being forked printed the CLI's "terminated" line and an atexit traceback)."""
    if os.getpid() != _HANDLER_PID:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        os.kill(os.getpid(), signal.SIGTERM)
        os._exit(128 + int(signal.SIGTERM))  # pragma: no cover - the signal ends it first
    raise Terminated()


def install_handlers():
    """SIGTERM -> ``Terminated`` in this process (from the main thread only); returns the
    previous handler for ``restore_handlers`` (None when nothing was changed)."""
    global _HANDLER_PID
    if threading.current_thread() is not threading.main_thread():
        return None
    _HANDLER_PID = os.getpid()
    return signal.signal(signal.SIGTERM, _on_sigterm)


def restore_handlers(previous) -> None:
    """Put back the SIGTERM handler ``install_handlers`` replaced."""
    if previous is not None and threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, previous)


def die_with_parent() -> None:
    """Ask Linux to send SIGTERM to this process when its parent ends (elsewhere: nothing)."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
    except (OSError, AttributeError):  # pragma: no cover - not Linux
        pass


def worker_init(parent_pid: int | None = None) -> None:
    """Initializer of local worker processes (see the module docstring)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    die_with_parent()
    if parent_pid is not None and os.getppid() != parent_pid:  # the parent died before prctl
        os._exit(1)


def interrupt_behind(exc: BaseException) -> KeyboardInterrupt | None:
    """The Ctrl-C/SIGTERM behind an error, if any: a signal that arrives while compiled
    code calls back into Python surfaces as a ``SystemError`` caused by it."""
    seen = set()
    e: BaseException | None = exc
    while e is not None and id(e) not in seen:
        if isinstance(e, KeyboardInterrupt):
            return e
        seen.add(id(e))
        e = e.__cause__ or e.__context__
    return None
