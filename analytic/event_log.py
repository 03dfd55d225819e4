"""The event log of an event-driven run.

Event log
---------
``Event(t, contact, name, kind, vn_before, vn_after, impulse, grazing, t_accumulation, reaction)``:
kind 'impact' (impulse [N s or N m s] = Lambda_k), 'stick' (start of permanent contact,
reaction lambda_k at that instant, t_accumulation the estimated accumulation point),
'detach' (lambda_k reached 0); grazing = |vn_before| <= ``graze_v``. A crossing that the
step's samples cannot resolve (a flight shorter than the sample spacing, found as an unarmed
gap below -pen_tol) is treated as an impact at the step start; after it the integrator
restarts with a ``restart_step_s`` step. ``EventLog.write_csv`` writes the log.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .chain import Array


@dataclass
class Event:
    """One entry of the event log (see the module docstring); velocities along +J [unit/s]."""

    t: float
    contact: int
    name: str
    kind: str
    vn_before: float
    vn_after: float
    impulse: float = 0.0
    grazing: bool = False
    t_accumulation: float = float("nan")
    reaction: float = float("nan")


@dataclass
class EventLog:
    events: list[Event] = field(default_factory=list)
    contact_names: list[str] = field(default_factory=list)

    def of_kind(self, kind: str) -> list[Event]:
        return [e for e in self.events if e.kind == kind]

    @property
    def impacts(self) -> list[Event]:
        return self.of_kind("impact")

    def sliding_intervals(self, t_end: float) -> list[tuple[int, float, float]]:
        """(contact, t_stick, t_detach or t_end) for every stretch of permanent contact."""
        open_: dict[int, float] = {}
        out = []
        for e in self.events:
            if e.kind == "stick":
                open_.setdefault(e.contact, e.t)
            elif e.kind == "detach" and e.contact in open_:
                out.append((e.contact, open_.pop(e.contact), e.t))
        out += [(k, t0, t_end) for k, t0 in open_.items()]
        return sorted(out, key=lambda r: r[1])

    def active_mask(self, t: Array, t_end: float | None = None) -> Array:
        """(len(t), n_contacts) bool: contact in permanent contact at the sample times."""
        t = np.asarray(t, float)
        mask = np.zeros((t.size, len(self.contact_names)), bool)
        for k, a, b in self.sliding_intervals(float(t[-1]) if t_end is None else t_end):
            mask[(t >= a) & (t <= b), k] = True
        return mask

    FIELDS = ("t_s", "contact", "name", "kind", "vn_before", "vn_after", "impulse", "grazing",
              "t_accumulation_s", "reaction")

    def write_csv(self, path: str | Path) -> Path:
        path = Path(path)
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(self.FIELDS)
            for e in self.events:
                w.writerow([repr(e.t), e.contact, e.name, e.kind, repr(e.vn_before), repr(e.vn_after),
                            repr(e.impulse), int(e.grazing), repr(e.t_accumulation), repr(e.reaction)])
        return path


@dataclass
class EventRecord:
    """The states around one event (``integrate_events(..., record=[...])``): what a
    tangent-space (saltation) computation needs. kind 'start' (the initial settle),
    'impact', 'unresolved' (an impact at a step start after an unresolvable short flight)
    or 'detach'; trigger: the contact whose gap (or reaction) crossed zero; support: the
    contacts that took a positive impulse; torque_nm: the piecewise-constant link-1 torque
    of the forcing segment (0 for a sine forcing, which the packed vector carries)."""

    t: float
    kind: str
    trigger: int
    y_minus: Array
    y_plus: Array
    active_minus: tuple[int, ...]
    active_plus: tuple[int, ...]
    support: tuple[int, ...]
    torque_nm: float
