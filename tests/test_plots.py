"""Figures stay readable: many runs in a grid, many impacts as ticks, visible sweep markers."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image


def _series(n_runs: int) -> list[dict]:
    t = np.linspace(0, 10, 200)
    rng = np.random.default_rng(0)
    return [{"name": f"run{k}", "t": t, "psi_meas": rng.normal(size=(t.size, 2)),
             "psi_model": rng.normal(size=(t.size, 2)), "residual": rng.normal(size=(t.size, 2)) * 1e-3,
             "fcr": 1e-4} for k in range(n_runs)]


def test_many_runs_are_a_grid_not_a_column(tmp_path: Path) -> None:
    from mbs_pendulum.plotting.identification import plot_residual_series, plot_runs

    for fn in (plot_residual_series, plot_runs):
        png = fn(_series(26), tmp_path / f"{fn.__name__}.png", "26 runs")
        w, h = Image.open(png).size
        assert h < 1.5 * w, (fn.__name__, w, h)  # the old stack was 1100 x 5720 px
    w, h = Image.open(plot_runs(_series(3), tmp_path / "three.png", "3 runs")).size
    assert h < 1.2 * w


def test_many_impacts_are_ticks_and_a_long_run_gets_a_zoom(tmp_path: Path) -> None:
    import matplotlib.pyplot as plt

    from mbs_pendulum import load_config, simulate
    from mbs_pendulum.plotting.runs import FULL_LINES_UP_TO, _mark_contacts, plot_angles

    run = simulate(load_config("fig3_periodic", {"simulation.t_end_s": 45.0}))
    assert len(run.events.impacts) > FULL_LINES_UP_TO
    fig, ax = plt.subplots()
    ax.plot(run.t, run.psi[:, 0])
    ylim = ax.get_ylim()
    _mark_contacts(ax, run)
    tops = [seg[:, 1].max() for coll in ax.collections if "impact" in str(coll.get_label())
            for seg in coll.get_segments()]
    assert tops and max(tops) <= 0.05  # ticks at the bottom (axes fraction), not lines across the data
    # the permanent-contact spans: one artist over the samples in contact, the panel's full height
    sliding = [c for c in ax.collections if "sliding" in str(c.get_label())]
    on = np.any(run.in_contact, axis=1)
    assert on.any() and len(sliding) == 1 and not ax.patches
    xy = np.concatenate([p.vertices for p in sliding[0].get_paths()])
    assert xy[:, 0].min() == run.t[on][0] and xy[:, 0].max() == run.t[on][-1]
    assert set(np.round(xy[:, 1], 12)) == {0.0, 1.0} and ax.get_ylim() == ylim
    plt.close(fig)
    short = simulate(load_config("fig3_periodic", {"simulation.t_end_s": 10.0}))
    h_long = Image.open(plot_angles(run, tmp_path / "long.png")).size[1]
    h_short = Image.open(plot_angles(short, tmp_path / "short.png")).size[1]
    assert h_long > 1.3 * h_short  # the zoom panel of the last seconds


def test_bifurcation_markers_are_visible(tmp_path: Path, monkeypatch) -> None:
    from matplotlib.axes import Axes

    from mbs_pendulum.plotting.analysis import plot_diagram

    sizes: list[float] = []
    scatter = Axes.scatter

    def spy(self, *a, **kw):
        sizes.append(float(np.min(kw.get("s", 20.0))))
        return scatter(self, *a, **kw)

    monkeypatch.setattr(Axes, "scatter", spy)
    for n in (20, 4000):  # a short sweep and a long one (200 steps x 10 samples x 2 branches)
        recs = [{"value": 0.13 + k * 1e-5, "samples": [[0.1, 0.0, 0.0]]} for k in range(n)]
        plot_diagram({"up": recs}, tmp_path / f"b{n}.png", coords=(0,))
    assert min(sizes) >= 1.5  # [pt^2]; the old markers were 0.5 pt^2, one pixel
