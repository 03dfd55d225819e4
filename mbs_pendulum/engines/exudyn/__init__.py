"""The Exudyn view of a chain: the kinematic tree (``kinematics``), its generalized forces
(``forces``: their parameters; the user functions ``python_forces`` and ``symbolic_forces``),
the solver and output (``chain``), limiters as penalty contacts (``contact``)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Callable

from .. import EngineRun
from .chain import ExudynChain
from .contact import (
    CONTACT_ATOL,
    ExudynContactChain,
    damping_ratio,
    penetration_mask,
    post_impact_ratio,
    restitution_of_damping,
)
from .kinematics import absolute_from_relative, quintic_hermite, relative_from_absolute

if TYPE_CHECKING:
    from ...config import ChainConfig

__all__ = ["ExudynChain", "ExudynContactChain", "damping_ratio", "penetration_mask", "post_impact_ratio",
           "restitution_of_damping", "absolute_from_relative", "quintic_hermite", "relative_from_absolute", "run"]


def run(config: "ChainConfig", progress: "Callable[[float], None] | None" = None) -> EngineRun:
    """Simulate the config in Exudyn (relative tolerance ``config.rtol``); with limiters the
    penalty contact of ``config.contact_model`` at tolerance max(rtol, ``CONTACT_ATOL``) (a
    tighter one costs time, not accuracy: the penalty model's error is far larger), and the
    penetration mask as ``in_contact``. ``progress(t)``: called before every solver step with
    the simulated time [s] (``step_hook``; the result does not depend on it)."""
    if config.limiters:
        cm = config.contact_model
        traj = ExudynContactChain(config.model, config.physical, config.limiters, stiffness=cm.stiffness,
                                  angle_stiffness=cm.angle_stiffness,
                                  rtol=max(config.rtol, CONTACT_ATOL)).simulate(config.x0, config.t_eval, progress)
        return EngineRun(traj, None, penetration_mask(config.limiters, traj))
    chain = ExudynChain(config.model, config.physical, rtol=config.rtol)
    return EngineRun(chain.simulate(config.x0, config.t_eval, progress))
