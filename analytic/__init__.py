"""Closed-form equations of the planar N-link physical pendulum (no engine imports).

Modules: ``chain`` (parameters, mass matrix, velocity terms, gravity, energy),
``resistance`` (eq. 3 joint laws), ``forcing`` (eq. 4 and others), ``dynamics``
(right-hand side and analytic Jacobian) and ``integrate`` (compiled DOP853 reference).
"""

from .cache_guard import clear_stale as _clear_stale

_clear_stale()  # before anything compiled is loaded from numba's cache (cache_guard)

from .chain import (  # noqa: E402
    LumpedChain,
    PhysicalChain,
    RealisabilityError,
    check_realisable,
    coriolis_matrix,
    energy,
    gravity_torque,
    kinetic_energy,
    lumped_from_physical,
    mass_matrix,
    physical_from_lumped,
    potential_energy,
    velocity_matrix,
)
from .dynamics import ChainModel, chain_jacobian, chain_rhs  # noqa: E402
from .forcing import Forcing, NoForcing, RecordedForcing, SineForcing, SquareWave, SwitchedForcing  # noqa: E402
from .integrate import IntegrationError, Trajectory, integrate  # noqa: E402
from .resistance import JointResistance, dissipated_power, resistance_torque  # noqa: E402

__all__ = [
    "ChainModel", "Forcing", "IntegrationError", "JointResistance", "LumpedChain", "NoForcing",
    "PhysicalChain", "RealisabilityError", "RecordedForcing", "SineForcing", "SquareWave",
    "SwitchedForcing", "Trajectory", "chain_jacobian", "chain_rhs", "check_realisable", "coriolis_matrix",
    "dissipated_power", "energy", "gravity_torque", "integrate", "kinetic_energy",
    "lumped_from_physical", "mass_matrix", "physical_from_lumped", "potential_energy",
    "resistance_torque", "velocity_matrix",
]
