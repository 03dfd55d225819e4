"""The sensors' zero of each record: an angle offset per record and channel (a measurement model).

    y_k = psi_k + z_{k,r}      z_{k,r} [rad], r the record the run was cut from

Rigs whose encoders are the motors' own are zeroed where the pendulum rests when the drivers
start, and dry friction holds a pendulum at rest up to asin(T / M_i) off the vertical (on the
DFKI double pendulum ~0.1 rad): every record then has its own zero. The offsets of a record
are shared by all runs cut from it (the manifest's ``record``, default the run's own file),
so a later part of a record is predicted with that record's zero; a record the model has not
seen gets none. It is offered on data driven by measured joint torques, and not beside the
global ``sensor_offset`` (their sum is one offset: the pair is not determined).
Identified as ``zero<k>@<label>``, the label the name of the record's first run; written into
the model YAML by record.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..spec_types import Finite, Strict
from .base import BuildContext, Coefficient, Effect


class RecordZeroSpec(Strict):
    """Angle offsets per record: ``offset_rad`` {record: [z_1, ..., z_n]} [rad]."""

    offset_rad: dict[str, list[Finite]]


class RecordZero(Effect):
    name = "record_zero"
    offer_order = 52
    key = "channel"
    global_term = True
    equation = "y_k = psi_k + z_{k,record}"
    spec = RecordZeroSpec
    drives = ("torque",)
    #: the global offset and this term together are not determined
    excludes = ("sensor_offset",)
    per_record = True
    coefficients = (Coefficient("zero", "rad", "offset_rad", None, lower=-0.5, upper=0.5, scale=1e-2,
                                group="sensor"),)

    def indices(self, n: int) -> list[int]:
        """One term for every channel and record (index 0: ``EffectTerm.label`` is the name)."""
        return [0]

    @staticmethod
    def parameter_names(n: int, records: dict[str, str]) -> dict[str, tuple[int, str]]:
        """name -> (channel k, record) of every offset: ``zero<k>@<label>``."""
        return {f"zero{k}@{label}": (k, rec) for rec, label in records.items() for k in range(1, n + 1)}

    def record_parameters(self, n: int, records: dict[str, str]) -> list:
        """The parameters of the term for the records (record -> label), all at 0."""
        from ..ident.parameter import Parameter

        c = self.coefficients[0]
        return [Parameter(name, 0.0, c.lower, c.upper, scale=c.scale, group=c.group, unit_name=c.unit)
                for name in self.parameter_names(n, records)]

    def offsets(self, values: dict[str, float], n: int, records: dict[str, str]) -> dict[str, np.ndarray]:
        """record -> (n,) offsets [rad] at identified ``values``."""
        out = {rec: np.zeros(n) for rec in records}
        for name, (k, rec) in self.parameter_names(n, records).items():
            out[rec][k - 1] = values.get(name, 0.0)
        return out

    def build(self, block: Any, ctx: BuildContext) -> None:
        for rec, z in block.offset_rad.items():
            if len(z) != ctx.n:
                from ..errors import ConfigError

                raise ConfigError(f"effects.record_zero.offset_rad.{rec}", f"expected {ctx.n} entries (one per link)",
                                  ctx.source)
        ctx.record_offsets = {str(rec): np.array(z, dtype=float) for rec, z in block.offset_rad.items()}

    def declared(self, cfg: Any) -> list[tuple[int, dict[str, float]]]:
        """The term with the config's offsets by record (``ident.fitting.build_structure`` names
        them after the data's records)."""
        offsets = getattr(cfg, "record_offsets", None)
        if getattr(cfg.spec.effects, self.name, None) is None or not offsets:
            return []
        return [(0, {f"zero{k}@{rec}": float(z[k - 1]) for rec, z in offsets.items() for k in range(1, cfg.n_links + 1)})]

    def kernel_fields(self, values: dict[str, float], indices: list[int], n: int) -> dict[str, Any]:
        return {}

    def yaml_block(self, values: dict[str, float], indices: list[int], n: int,
                   records: dict[str, str] | None = None) -> dict[str, Any] | None:
        if not records:
            return None
        return {"offset_rad": {rec: [float(x) for x in z] for rec, z in self.offsets(values, n, records).items()}}
