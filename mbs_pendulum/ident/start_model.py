"""The starting model of `identify` and `close-loop`: the user's, or one from the data alone.

Policy: ``--model CONFIG`` when given (a YAML, a preset, or a folder's
``published_model.yaml``); otherwise the equation-error start of ``data_start`` — an
inverse-dynamics regression of the lumped set (B, N, M) and the joint friction (T, c, eps)
on smoothed angles, for any number of links. For unforced data the torque scale is a gauge
(``M1``): its value is taken from the folder's published model when there is one (so that
the numbers compare), else 1 N m — the motion does not depend on it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..config import ChainConfig, apply_overrides, build_config
from ..data import ExperimentSet


def start_config(data_dir: str | Path, data: ExperimentSet, model: str | None,
                 overrides: dict[str, Any] | None = None,
                 run_names: list[str] | None = None) -> tuple[ChainConfig, dict | None]:
    """(starting config, the data start's report or None when ``model`` was given)."""
    if model:
        if overrides:  # --set applies to a model YAML or preset (not to a published_model.yaml)
            from ..config import load_config

            return load_config(model, overrides), None
        from ..prediction import load_model

        return load_model(model, data.links), None
    from .data_start import start_from_data

    gauge_value = None
    published = Path(data_dir) / "published_model.yaml"
    if data.amplitude_nm is None and published.is_file():
        from ..published import published_config

        ref = build_config(published_config(data_dir, data.links))
        gauge_value = float(ref.model.lumped.M[0])
    start = start_from_data(data, run_names=run_names, gauge_value=gauge_value)
    doc = dict(start.document)
    if overrides:
        doc = apply_overrides(doc, overrides, "--set")
    cfg = build_config(doc, source=f"equation-error start from {data_dir}")
    return cfg, start.to_json()
