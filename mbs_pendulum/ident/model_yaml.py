"""Write an identified model as a chain YAML that `simulate`, `predict` and `identify` accept."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ..config import ChainConfig
from ..effects import REGISTRY
from .parameters import ModelStructure


def _per(vals: np.ndarray) -> list[float]:
    return [float(x) for x in vals]


def model_document(structure: ModelStructure, values: dict[str, float], base: ChainConfig, name: str,
                   x0: np.ndarray | None = None, description: str = "") -> dict[str, Any]:
    n = structure.n
    L = structure.lumped(values)
    r = structure.resistance(values)
    doc: dict[str, Any] = {
        "name": name,
        "description": description or f"identified from data, structure of {base.name}",
        "gravity_mps2": float(structure.gravity_mps2),
        "chain": {"lumped": {
            "units": "si",
            "B": _per(L.B),
            "N": {f"{i + 1}{j + 1}": float(L.K[i, j]) for i in range(n) for j in range(i + 1, n)},
            "M": _per(L.M),
        }},
        "resistance": {"units": "si", "convention": "per_joint", "dry_torque": _per(r.dry_torque_nm),
                       "eps_s": _per(r.eps_s), "viscous": _per(r.viscous_nms)},
    }
    if base.spec.chain.lumped is not None and base.spec.chain.lumped.masses_kg is not None:
        doc["chain"]["lumped"]["masses_kg"] = list(base.spec.chain.lumped.masses_kg)
    effects: dict[str, Any] = {}
    for name in dict.fromkeys(t.name for t in structure.terms):
        effect = REGISTRY[name]
        block = (effect.yaml_block(values, structure.indices_of(name), n, records=structure.records)
                 if effect.per_record else effect.yaml_block(values, structure.indices_of(name), n))
        if block is not None:
            effects[name] = block
    if effects:
        doc["effects"] = effects
    forcing = base.spec.forcing.model_dump(exclude_none=True)
    if forcing.get("type") in ("square", "recorded") and "dq" in values:
        forcing["asymmetry_nm"] = float(values["dq"])
    if forcing.get("type") == "recorded":
        forcing = {"type": "square", "amplitude_nm": forcing["amplitude_nm"], "frequency_hz": 0.5,
                   "asymmetry_nm": forcing.get("asymmetry_nm", 0.0)}
    doc["forcing"] = forcing
    if x0 is not None:
        doc["initial"] = {"psi_rad": _per(x0[:n]), "omega_rad_s": _per(x0[n:2 * n])}
    doc["simulation"] = base.spec.simulation.model_dump()
    return doc


def write_model_yaml(path: str | Path, doc: dict[str, Any]) -> Path:
    path = Path(path)
    path.write_text("# identified by mbs-pendulum (SI units)\n" + yaml.safe_dump(doc, sort_keys=False))
    return path
