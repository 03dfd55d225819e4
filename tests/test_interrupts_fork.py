"""SIGTERM in a child forked from the command line's process, before the child's own
initializer ran: it ends the child as the default action does. The parent's handler raises
``Terminated`` only in the parent (a worker stopped while being forked had run the parent's
clean-up, copied stack and all: its "terminated" line and an atexit traceback)."""

from __future__ import annotations

import os
import signal
import sys
import time

import pytest

from mbs_pendulum.interrupts import Terminated, install_handlers, restore_handlers


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs fork")
def test_a_forked_child_ends_on_sigterm_as_by_default() -> None:
    previous = install_handlers()
    try:
        pid = os.fork()
        if pid == 0:  # the child: SIGTERM before anything resets the inherited handler
            code = 0
            try:
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(0.5)
            except Terminated:
                code = 3  # the parent's handler raised in the child
            except BaseException:  # noqa: BLE001 - anything else: a distinct status
                code = 4
            finally:
                sys.stdout.flush()
                os._exit(code)
        _, status = os.waitpid(pid, 0)
        assert os.WIFSIGNALED(status) and os.WTERMSIG(status) == signal.SIGTERM, status
        with pytest.raises(Terminated):  # and in this process it still raises
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.2)
    finally:
        restore_handlers(previous)
