"""The helper process's warm-up compiles exactly the kernels the loops then call: after
``analytic.warm`` / ``variational.warm_leaves``, a run of the loop adds no signature to any
kernel warmed (a mismatch would compile a second specialization and save nothing).
The helper's command line runs and stops as documented (``mbs_pendulum.precompile``)."""

from __future__ import annotations

import argparse
import subprocess
import sys

import numpy as np
import pytest

from analytic import _dop853_steps, dop853, event_location, integrate, warm
from analytic.dynamics import jacobian_with, kernel_work
from analytic.events import integrate_events
from analytic.integrate import full_state
from analytic.limiters import pack
from mbs_pendulum import precompile
from mbs_pendulum.analysis import variational
from mbs_pendulum.config import load_config
from mbs_pendulum.presets import preset_path

KERNELS = {
    "stage_sum": _dop853_steps.stage_sum, "copy_into": dop853.copy_into, "eval_dense_row": dop853.eval_dense_row,
    "dense_coefficients": _dop853_steps.dense_coefficients, "dense_sample": _dop853_steps.dense_sample,
    "step_factor": dop853.step_factor,
    "error_norm": _dop853_steps.error_norm, "start_step": dop853.start_step,
    "start_step_trial": dop853.start_step_trial, "_illinois": event_location._illinois,
    "_first_crossing": event_location._first_crossing, "jacobian_with": jacobian_with,
    "_rk4_stage": variational._rk4_stage,
}


def _signatures(names: list[str]) -> dict[str, list]:
    return {k: list(KERNELS[k].signatures) for k in names}


def _added(before: dict[str, list]) -> dict[str, list]:
    return {k: [s for s in KERNELS[k].signatures if s not in sigs] for k, sigs in before.items()
            if any(s not in sigs for s in KERNELS[k].signatures)}


def _x0(cfg) -> np.ndarray:
    return full_state(cfg.model, cfg.x0, float(cfg.t_eval[0]))


def test_free_leaves_are_the_free_loops_signatures() -> None:
    cfg = load_config("c1")
    names = warm.free_leaves(_x0(cfg))
    assert set(names) <= set(KERNELS) and len(names) == 9
    before = _signatures(names)
    assert all(before.values())
    integrate(cfg.model, cfg.x0, cfg.t_eval[:200])
    assert _added(before) == {}


def test_event_leaves_are_the_event_loops_signatures() -> None:
    cfg = load_config("fig3_periodic")
    p = cfg.model.packed(0.0)
    names = warm.event_leaves(p, kernel_work(p), pack(cfg.limiters, cfg.model.n_links), _x0(cfg))
    before = _signatures(names)
    _traj, log = integrate_events(cfg.model, cfg.limiters, cfg.x0, cfg.t_eval[:400])
    assert len(log.events) > 0  # the loop located events, so it called the warmed kernels
    assert _added(before) == {}


@pytest.mark.parametrize("phase", [True, False])
def test_flow_leaves_are_the_variational_flows_signatures(phase: bool) -> None:
    cfg = load_config("c1")
    names = variational.warm_leaves(cfg.model, phase)
    before = _signatures(names)
    prop = variational.Propagator(cfg.model, phase=phase)
    d = prop.d
    x = np.array([0.1, -0.2, 0.3, 0.0, 0.0, 0.0])
    prop.advance(x, np.eye(d), span=0.2)
    assert _added(before) == {}


def _args(command: str, config: str, **kw) -> argparse.Namespace:
    return argparse.Namespace(command=command, config=config, set=kw.pop("set", []), **kw)


def test_helper_is_wanted_only_where_it_helps(monkeypatch) -> None:
    monkeypatch.setattr(precompile, "_cached", lambda module, name: False)
    assert precompile.wanted(_args("simulate", "c1", backend=None, set=["forcing.frequency_hz=0.6"])) == [
        "simulate", "c1", "--set", "forcing.frequency_hz=0.6"]
    assert precompile.wanted(_args("lyapunov", "c1")) == ["lyapunov", "c1"]
    assert precompile.wanted(_args("simulate", "c1", backend="exudyn")) is None
    assert precompile.wanted(_args("identify", "c1")) is None
    monkeypatch.setenv(precompile.ENV, "0")
    assert precompile.wanted(_args("simulate", "c1", backend=None)) is None
    monkeypatch.delenv(precompile.ENV)
    monkeypatch.setattr(precompile, "_cached", lambda module, name: True)
    assert precompile.wanted(_args("simulate", "c1", backend=None)) is None


def test_helper_looks_only_at_the_configs_own_path(monkeypatch, tmp_path) -> None:
    """After a free chain's first run only the free loop's kernels are cached: a later run of
    it starts no helper, a chain with limiters still does (and the other way round)."""
    free_only = {("analytic.dop853", "start_step_trial")}
    monkeypatch.setattr(precompile, "_cached", lambda module, name: (module, name) in free_only)
    assert precompile.wanted(_args("simulate", "c1", backend=None)) is None
    assert precompile.wanted(_args("simulate", "fig3_periodic", backend=None)) == ["simulate", "fig3_periodic"]
    # a --set of the limiters is not read from the file: both paths count
    assert precompile.wanted(_args("simulate", "c1", backend=None, set=["limiters=[]"])) is not None
    assert precompile.wanted(_args("lyapunov", "fig3_periodic")) is None  # no warm-up through impacts
    assert precompile.wanted(_args("lyapunov", "c1")) == ["lyapunov", "c1"]
    exudyn = tmp_path / "c1_exudyn.yaml"
    exudyn.write_text(preset_path("c1").read_text().replace("backend: analytic", "backend: exudyn"))
    monkeypatch.setattr(precompile, "_cached", lambda module, name: False)
    assert precompile.wanted(_args("simulate", str(exudyn), backend=None)) is None
    assert precompile.wanted(_args("simulate", str(exudyn), backend="analytic")) == ["simulate", str(exudyn)]
    assert precompile.wanted(_args("simulate", str(tmp_path / "missing.yaml"), backend=None)) is None


def test_helper_command_compiles_and_exits() -> None:
    done = subprocess.run([sys.executable, "-m", "mbs_pendulum.precompile", "simulate", "fig3_periodic", "--verbose"],
                          capture_output=True, text=True, timeout=600, check=False)
    assert done.returncode == 0, done.stderr
    assert done.stderr.startswith("precompiled: _illinois, _first_crossing, copy_into")


def test_stop_terminates_a_running_helper() -> None:
    proc = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    precompile.stop(proc)
    assert proc.poll() is not None  # reaped: no process left behind
    precompile.stop(None)


def test_cache_marker_reads_numbas_index() -> None:
    warm.free_leaves(np.zeros(6))  # compiled, so cached in the index numba keeps beside the source
    assert precompile._cached("analytic.dop853", "start_step_trial")
    assert not precompile._cached("analytic.dop853", "no_such_kernel")
