"""Chain configuration from YAML: one documented, validated schema (see README).

- ``schema``: the pydantic models of every block (limiters included), in the file's units;
- ``messages``: validation errors as one ``ConfigError`` naming the dotted field path;
- ``build``: the document into the SI model (``ChainConfig``), paper units converted;
- ``limiters``: the ``limiters:`` list into ``analytic.limiters`` contacts;
- ``loads``: the ``loads:`` block (the cylinder gas load, ``analytic.gas_load``);
- ``io``: YAML files and presets, ``--set`` overrides, ``load_config``.

Everything is SI after ``build_config``; a defect raises ``ConfigError`` naming the field.
"""

from ..presets import preset_path, resolve
from .build import ChainConfig, build_config
from .io import (
                     LIMITER_PRESETS,
                     PRESETS,
                     apply_overrides,
                     load_config,
                     load_yaml,
                     parse_set,
)
from .limiters import build_limiters, parse_limiters
from .schema import (
                     PAPER_DAMPING,
                     PAPER_INERTIA,
                     PAPER_MOMENT,
                     PAPER_TORQUE,
                     ConfigSpec,
                     ContactModelSpec,
                     EffectsSpec,
                     LimiterSpec,
)

__all__ = ["ChainConfig", "build_config", "LIMITER_PRESETS", "PRESETS", "apply_overrides", "load_config", "load_yaml",
           "parse_set", "preset_path", "resolve", "build_limiters", "parse_limiters", "ConfigSpec",
           "ContactModelSpec", "EffectsSpec", "LimiterSpec", "PAPER_DAMPING", "PAPER_INERTIA", "PAPER_MOMENT",
           "PAPER_TORQUE"]
