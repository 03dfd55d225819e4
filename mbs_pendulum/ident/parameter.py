"""One named identification parameter: value, bounds, typical size, unit (SI)."""

from __future__ import annotations

import math
from dataclasses import dataclass

#: units of the base parameters by name prefix (an effect's coefficients declare their own)
UNITS = {"B": "kg m^2", "N": "kg m^2", "M": "N m", "T": "N m", "c": "N m s", "eps": "s"}


@dataclass
class Parameter:
    """One named parameter [SI]; ``scale`` is its typical size (finite-difference step, optimiser scaling)."""

    name: str
    value: float
    lower: float = 0.0
    upper: float = math.inf
    free: bool = True
    scale: float = 1.0
    group: str = "model"
    fd_step: float | None = None  # absolute finite-difference step [SI]; None: relative rule
    #: the unit, when the owner declares it (an effect's coefficient); else from the name's prefix
    unit_name: str | None = None

    @property
    def unit(self) -> str:
        if self.unit_name is not None:
            return self.unit_name
        for prefix in sorted(UNITS, key=len, reverse=True):
            if self.name.startswith(prefix):
                return UNITS[prefix]
        return ""
