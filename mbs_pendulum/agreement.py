"""The three views of one model, compared: Pinocchio vs closed form, Exudyn vs analytic."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from analytic import Trajectory, integrate, physical_from_lumped

from .config import ChainConfig


@dataclass
class CrossCheck:
    """Result of ``crosscheck``: relative errors of Pinocchio's terms, trajectory difference [rad]."""

    name: str
    n_links: int
    pinocchio_max_rel_error: dict[str, float]
    n_states: int
    exudyn_vs_analytic_max_abs_rad: float
    exudyn_vs_analytic_max_abs_rad_s: float
    horizon_s: float
    seconds: dict[str, float] = field(default_factory=dict)
    #: configs with limiters: the Exudyn penalty contact against the event-driven reference
    contact: dict[str, Any] | None = None
    analytic: Trajectory | None = field(default=None, repr=False)
    exudyn: Trajectory | None = field(default=None, repr=False)

    def to_json(self) -> dict[str, Any]:
        return {
            "config": self.name,
            "n_links": self.n_links,
            "pinocchio_max_rel_error": self.pinocchio_max_rel_error,
            "pinocchio_n_states": self.n_states,
            "exudyn_vs_analytic_max_abs_rad": self.exudyn_vs_analytic_max_abs_rad,
            "exudyn_vs_analytic_max_abs_rad_s": self.exudyn_vs_analytic_max_abs_rad_s,
            "horizon_s": self.horizon_s,
            "seconds": self.seconds,
            **({"contact": self.contact} if self.contact is not None else {}),
        }

    def table(self) -> str:
        p = self.pinocchio_max_rel_error
        rows = [
            ("view pair", "quantity", "max error"),
            ("Pinocchio vs closed form", f"mass matrix ({self.n_states} states)", f"{p['mass_matrix']:.3e} (rel)"),
            ("Pinocchio vs closed form", "Coriolis matrix", f"{p['coriolis']:.3e} (rel)"),
            ("Pinocchio vs closed form", "gravity vector", f"{p['gravity']:.3e} (rel)"),
            ("Exudyn vs analytic", f"angles over {self.horizon_s:g} s", f"{self.exudyn_vs_analytic_max_abs_rad:.3e} rad"),
            ("Exudyn vs analytic", "angular velocities", f"{self.exudyn_vs_analytic_max_abs_rad_s:.3e} rad/s"),
        ]
        if self.contact is not None:
            c = self.contact
            rows[4] = ("Exudyn penalty vs event-driven", f"angles over {self.horizon_s:g} s (k = {c['stiffness']:.3g})",
                       f"{self.exudyn_vs_analytic_max_abs_rad:.3e} rad")
            rows[5] = ("Exudyn penalty vs event-driven", "angular velocities (jumps at shifted impacts)",
                       f"{self.exudyn_vs_analytic_max_abs_rad_s:.3e} rad/s")
            rows.append(("event-driven reference", "impacts / sticks / detachments",
                         f"{c['impacts']} / {c['sticks']} / {c['detachments']}"))
        w = [max(len(r[i]) for r in rows) for i in range(3)]
        lines = [f"crosscheck: {self.name} ({self.n_links} links)"]
        for k, r in enumerate(rows):
            lines.append("  ".join(c.ljust(w[i]) for i, c in enumerate(r)))
            if k == 0:
                lines.append("  ".join("-" * w[i] for i in range(3)))
        return "\n".join(lines)


def crosscheck(config: ChainConfig, n_states: int = 1000, seed: int = 0,
               reference_rtol: float = 1e-12, reference_atol: float = 1e-14) -> CrossCheck:
    """Run all three views on one config.

    Pinocchio's mass, Coriolis and gravity terms (mapped to absolute angles) are compared
    with the closed form at ``n_states`` random states; the Exudyn run over the config's time
    span is compared with the analytic integrator at a tight tolerance.
    """
    from .engines.exudyn import ExudynChain
    from .engines.pinocchio import compare_with_closed_form

    physical = config.physical or physical_from_lumped(config.model.lumped)
    seconds: dict[str, float] = {}
    t0 = time.perf_counter()
    pin_err = compare_with_closed_form(physical, n_states=n_states, seed=seed)
    seconds["pinocchio"] = time.perf_counter() - t0
    contacts = getattr(config, "limiters", None) or []
    contact = None
    t0 = time.perf_counter()
    if contacts:
        from analytic.events import integrate_events

        ref, log = integrate_events(config.model, contacts, config.x0, config.t_eval, rtol=reference_rtol,
                                    atol=reference_atol)
    else:
        ref = integrate(config.model, config.x0, config.t_eval, rtol=reference_rtol, atol=reference_atol)
    seconds["analytic"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    if contacts:
        from .engines.exudyn import ExudynContactChain

        cm = config.spec.contact_model
        ex = ExudynContactChain(config.model, physical, contacts, stiffness=cm.stiffness,
                                angle_stiffness=cm.angle_stiffness, rtol=config.rtol).simulate(config.x0, config.t_eval)
        contact = {"stiffness": cm.stiffness, "angle_stiffness": cm.angle_stiffness or cm.stiffness,
                   "contacts": [c.name for c in contacts], "restitution": [c.restitution for c in contacts],
                   "impacts": len(log.impacts), "sticks": len(log.of_kind("stick")),
                   "detachments": len(log.of_kind("detach")),
                   "note": "penalty contact error ~ k^-1/2 (comparisons/contact_convergence.py)"}
    else:
        ex = ExudynChain(config.model, physical, rtol=config.rtol).simulate(config.x0, config.t_eval)
    seconds["exudyn"] = time.perf_counter() - t0
    return CrossCheck(
        name=config.name,
        n_links=config.n_links,
        pinocchio_max_rel_error={k: float(pin_err[k]) for k in ("mass_matrix", "coriolis", "gravity")},
        n_states=int(pin_err.get("n_states", n_states)),
        exudyn_vs_analytic_max_abs_rad=float(np.max(np.abs(ex.psi - ref.psi))),
        exudyn_vs_analytic_max_abs_rad_s=float(np.max(np.abs(ex.omega - ref.omega))),
        horizon_s=float(config.t_eval[-1] - config.t_eval[0]),
        seconds=seconds,
        contact=contact,
        analytic=ref,
        exudyn=ex,
    )
