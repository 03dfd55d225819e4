"""Models published with measured data (``published_model.yaml`` in an experiment folder).

The Multi-Arm pendulum sets (Kaheman et al. 2022) give, per link, m [kg], a (pivot->COM)
[m], L (joint->joint) [m], I (about the COM) [kg m^2], a viscous coefficient k [N m s] on
the relative joint velocity and g [m/s^2]; angles from the upward vertical (the CSVs here
already use psi = theta - pi). This maps them onto the chain config: a physical chain,
per-joint viscous damping, no dry friction, no forcing.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from .errors import DataError


def published_config(folder: str | Path, links: int, filename: str = "published_model.yaml") -> dict[str, Any]:
    """Config document (for ``config.build_config``) of a folder's published model."""
    path = Path(folder) / filename
    if not path.is_file():
        raise DataError(str(path), "no published model in this folder")
    doc = yaml.safe_load(path.read_text())
    par = (doc or {}).get("parameters")
    if not isinstance(par, dict):
        raise DataError(str(path), "expected a 'parameters' mapping")

    def get(key: str) -> float:
        if key not in par:
            raise DataError(str(path), f"missing parameter '{key}'")
        return float(par[key])

    link_list = []
    for i in range(1, links + 1):
        a = get(f"a{i}")
        L = float(par.get(f"L{i}", 2 * a))  # the last link's length does not enter the dynamics
        link_list.append({"mass_kg": get(f"m{i}"), "com_m": a, "inertia_com_kgm2": get(f"I{i}"), "length_m": L})
    return {
        "name": f"published-{Path(folder).name}",
        "description": str(doc.get("description", "published model"))[:200],
        "gravity_mps2": get("g"),
        "chain": {"links": link_list},
        "resistance": {"units": "si", "convention": "per_joint", "dry_torque": [0.0] * links,
                       "eps_s": [1000.0] * links, "viscous": [get(f"k{i}") for i in range(1, links + 1)]},
        "forcing": {"type": "none"},
    }
