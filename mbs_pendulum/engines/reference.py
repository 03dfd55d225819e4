"""The reference engine: the compiled closed form of ``analytic``.

Free flight: ``analytic.integrate`` (DOP853 with dense output, restarted at the forcing's
switching instants). With limiters: ``analytic.events.integrate_events`` (event location on
the gaps, Newton impacts by an LCP, permanent contact, detachment), which also returns the
event log.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Callable

from analytic import integrate

from . import EngineRun

if TYPE_CHECKING:
    from ..config import ChainConfig


def run(config: "ChainConfig", progress: "Callable[[float], None] | None" = None) -> EngineRun:
    """Integrate the config over its time grid at its tolerances (rtol, atol); ``progress`` is
    not called (the compiled integrators run far faster than real time)."""
    if config.limiters:
        from analytic.events import integrate_events

        traj, log = integrate_events(config.model, config.limiters, config.x0, config.t_eval,
                                     rtol=config.rtol, atol=config.atol)
        return EngineRun(traj, log, log.active_mask(traj.t))
    return EngineRun(integrate(config.model, config.x0, config.t_eval, rtol=config.rtol, atol=config.atol))
