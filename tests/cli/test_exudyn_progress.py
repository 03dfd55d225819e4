"""Progress inside an Exudyn run: simulated time / end time with an ETA on a terminal, nothing
off a terminal or with --quiet, and the same samples as a run without it."""

from __future__ import annotations

import os
import pty
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mbs_pendulum.config import load_config
from mbs_pendulum.engines.exudyn import CONTACT_ATOL, ExudynChain, ExudynContactChain

from .conftest import ROOT


def _contact_chain(cfg):
    cm = cfg.contact_model
    return ExudynContactChain(cfg.model, cfg.physical, cfg.limiters, stiffness=cm.stiffness,
                              angle_stiffness=cm.angle_stiffness, rtol=max(cfg.rtol, CONTACT_ATOL))


@pytest.mark.parametrize("preset", ["c1", "fig3_periodic"])
def test_the_step_hook_leaves_the_samples_bit_identical(preset: str) -> None:
    cfg = load_config(preset)
    t_eval = cfg.t_eval[cfg.t_eval <= cfg.t_eval[0] + 4.0]
    chain = _contact_chain(cfg) if cfg.limiters else ExudynChain(cfg.model, cfg.physical, rtol=cfg.rtol)
    plain = chain.simulate(cfg.x0, t_eval)
    seen: list[float] = []
    steps = chain.n_steps
    hooked = chain.simulate(cfg.x0, t_eval, progress=seen.append)
    np.testing.assert_array_equal(hooked.x, plain.x)
    assert hooked.n_fev == plain.n_fev
    assert len(seen) == chain.n_steps - steps > 100  # once per step tried (rejected ones too)
    assert seen[0] < t_eval[0] + 0.01 and max(seen) == pytest.approx(t_eval[-1], abs=1e-9)
    assert np.mean(np.diff(seen) > 0) > 0.8  # onwards, back a little after a rejected step
    again = chain.simulate(cfg.x0, t_eval)  # the hook is removed after its run
    np.testing.assert_array_equal(again.x, plain.x)


def test_an_interrupt_inside_the_run_surfaces_as_itself() -> None:
    cfg = load_config("fig3_periodic")
    chain = _contact_chain(cfg)
    calls = []

    def ctrl_c_at_1s(t: float) -> None:
        calls.append(t)
        if t > 1.0:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        chain.simulate(cfg.x0, cfg.t_eval, progress=ctrl_c_at_1s)
    assert 1.0 < calls[-1] < 1.1  # stopped at the next step, not at the end of the run


def _simulate(out: Path, *extra: str, tty: bool) -> tuple[int, str]:
    """Run ``simulate fig3_periodic --backend exudyn`` with stderr on a pseudo-terminal (tty)
    or a pipe; (exit code, what it wrote on stderr)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""),
           "COLUMNS": "120"}
    argv = [sys.executable, "-m", "mbs_pendulum", "simulate", "fig3_periodic", "--backend", "exudyn",
            "--no-plots", "--set", "simulation.t_end_s=60", "--out", str(out), *extra]
    if not tty:
        p = subprocess.run(argv, env=env, cwd=str(ROOT), capture_output=True, text=True, timeout=300)
        return p.returncode, p.stderr
    master, slave = pty.openpty()
    p = subprocess.Popen(argv, env=env, cwd=str(ROOT), stdout=subprocess.DEVNULL, stderr=slave)
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 4096)
        except OSError:  # EIO: the child closed the terminal
            break
        if not data:
            break
        chunks.append(data)
    os.close(master)
    return p.wait(timeout=300), b"".join(chunks).decode(errors="replace")


def test_simulate_with_exudyn_shows_simulated_time_on_a_terminal(tmp_path: Path) -> None:
    rc, err = _simulate(tmp_path / "tty", tty=True)
    assert rc == 0, err
    shown = [float(m) for m in re.findall(r"([0-9.]+)/60 s simulated", err)]
    assert len(set(shown)) >= 3, err  # it moves while the run goes (60 s simulated in ~5 s)
    assert shown == sorted(shown) and 0 < max(shown) <= 60
    assert re.search(r"s simulated \[\d\d:\d\d<\d\d:\d\d\]", err), err  # elapsed < remaining (ETA)
    rc, quiet = _simulate(tmp_path / "quiet", "--quiet", tty=True)
    assert rc == 0 and "simulated [" not in quiet, quiet
    rc, piped = _simulate(tmp_path / "pipe", tty=False)
    assert rc == 0 and "simulated [" not in piped, piped
    csv = "fig3_periodic.csv"
    assert (tmp_path / "tty" / csv).read_bytes() == (tmp_path / "pipe" / csv).read_bytes()
    assert (tmp_path / "quiet" / csv).read_bytes() == (tmp_path / "pipe" / csv).read_bytes()
