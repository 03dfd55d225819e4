"""Engines: interchangeable views of one ``ChainConfig``.

- ``analytic`` (``engines.reference``): the compiled closed form of ``analytic`` — DOP853
  with dense output in free flight, event-driven with Newton impacts and permanent
  contact when the config has limiters (``analytic.events``);
- ``exudyn`` (``engines.exudyn``): the Exudyn kinematic tree run by its DOPRI5 solver, the
  limiters as penalty contacts;
- ``engines.pinocchio``: Pinocchio's mass matrix, Coriolis and gravity terms, a check of
  the closed form (not a time integrator).

A time-integrating engine is a function ``run(config, progress=None) -> EngineRun``
(``progress(t)``: told the simulated time [s] as the run goes, if the engine can); ``ENGINES`` names
them (``simulation.simulate`` picks one by ``backend``). Each is imported on first use.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import import_module
from typing import TYPE_CHECKING, Callable

import numpy as np

if TYPE_CHECKING:
    from analytic import Trajectory
    from analytic.events import EventLog

    from ..config import ChainConfig


@dataclass
class EngineRun:
    """What an engine returns: the trajectory at the config's samples, and for a config with
    limiters the event log (event-driven engines) and the contact mask (samples x contacts,
    True where a contact is closed or penetrated)."""

    trajectory: "Trajectory"
    events: "EventLog | None" = None
    in_contact: np.ndarray | None = None


#: backend name -> "module:function" of its run(config) -> EngineRun
ENGINES: dict[str, str] = {"analytic": ".reference:run", "exudyn": ".exudyn:run"}


def engine(name: str) -> Callable[["ChainConfig"], EngineRun]:
    """The run function of a backend (ValueError naming the known ones)."""
    if name not in ENGINES:
        raise ValueError(f"backend: '{name}' is not one of {', '.join(ENGINES)}")
    module, func = ENGINES[name].split(":")
    return getattr(import_module(module, __name__), func)
