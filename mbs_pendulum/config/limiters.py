"""The ``limiters:`` list of a chain YAML file, built into contacts: rigid limiters of motion (see analytic.limiters).

Each entry has a ``type`` and a Newton restitution coefficient ``restitution`` e in [0, 1]:

```yaml
limiters:
  - type: angle_stop          # on an absolute angle (link: i) or a relative joint angle (joint: j)
    link: 1                   # or joint: 2  (phi_2 = psi_2 - psi_1)
    side: max                 # max: angle <= angle_rad; min: angle >= angle_rad
    angle_rad: 0.5            # or angle_deg
    restitution: 0.8
  - type: line                # a point of a link against a straight obstacle n . P >= offset_m
    link: 3
    point_m: 0.2365           # distance along the link from its joint [m] (negative: behind it)
    normal: [0.0, 1.0]        # into the free side (normalised on load); world x right, y up
    offset_m: -0.6            # the horizontal barrier y = -0.6 m below joint 1
    restitution: 0.0
  - type: slot                # a point within two parallel lines (clearance each side)
    link: 3
    point_m: 0.0
    direction: [0.0, 1.0]     # the slot's axis (the cylinder axis)
    center_m: 0.0             # the axis offset along direction rotated by +90 deg
    half_width_m: 5.0e-5      # clearance each side [m]
    restitution: 0.5
```

Optional per entry: ``name`` (default ``limiters[i]``; a slot gives ``name:lo`` / ``name:hi``).
The ``contact_model`` block (optional) sets the Exudyn penalty contact: ``stiffness`` [N/m for
point contacts, N m/rad for angle stops] and ``damping`` (``restitution``: the damper that gives
e, see mbs_pendulum.engines.exudyn.contact).

``build_limiters`` turns the entries into ``analytic.limiters.Contact`` objects for a physical
chain and checks that the initial state is not inside an obstacle; every defect is a
``ConfigError`` naming the field (``limiters[1].restitution``, ``limiters[0].offset_m``, ...).
"""

from __future__ import annotations

import numpy as np
from pydantic import Field, ValidationError

from analytic import PhysicalChain
from analytic.limiters import Contact, LimiterError, angle_stop, point_line, slot

from ..errors import ConfigError
from .messages import _from_validation
from .schema import AngleStopSpec, LimiterSpec, LineSpec, SlotSpec, _Strict

#: gaps below -INSIDE_TOL [rad or m] at the initial state are an error
INSIDE_TOL = 1e-12


class _LimiterList(_Strict):
    limiters: list[LimiterSpec] = Field(default_factory=list)


def parse_limiters(raw: object, source: str | None = None) -> list[AngleStopSpec | LineSpec | SlotSpec]:
    """Validate a raw ``limiters:`` list (as read from YAML) without the rest of a config."""
    try:
        return list(_LimiterList.model_validate({"limiters": raw if raw is not None else []}).limiters)
    except ValidationError as exc:
        raise _from_validation(exc, source) from None  # the union's tag is left out of the path (messages._loc)


def build_limiters(spec_list: list, physical: PhysicalChain, x0: np.ndarray | None = None,
                   source: str | None = None, prefix: str = "limiters") -> list[Contact]:
    """Contacts of the limiter entries for a physical chain (lengths l_i [m]); with x0, check
    that no contact starts inside its obstacle (gap < -1e-12). Errors name ``limiters[i].field``."""
    n = physical.n_links
    ell = np.nan_to_num(np.asarray(physical.length_m, float))
    out: list[Contact] = []
    for i, s in enumerate(spec_list):
        if isinstance(s, dict):
            s = parse_limiters([s], source)[0]
        where = f"{prefix}[{i}]"
        name = s.name or where
        try:
            if isinstance(s, AngleStopSpec):
                key = "link" if s.link is not None else "joint"
                idx = s.link if s.link is not None else s.joint
                if idx > n:
                    raise ConfigError(f"{where}.{key}", f"{idx} is not in 1..{n}", source)
                made = [angle_stop(n, s.side, s.angle, s.restitution, link=s.link, joint=s.joint, name=name)]
            else:
                if s.link > n:
                    raise ConfigError(f"{where}.link", f"{s.link} is not in 1..{n}", source)
                if isinstance(s, LineSpec):
                    made = [point_line(ell, s.link, s.point_m, s.normal, s.offset_m, s.restitution, name)]
                else:
                    made = slot(ell, s.link, s.point_m, s.direction, s.center_m, s.half_width_m, s.restitution, name)
        except LimiterError as exc:
            raise ConfigError(where, str(exc), source) from None
        if x0 is not None:
            psi = np.asarray(x0, float)[:n]
            for c in made:
                g = c.gap(psi)
                if g < -INSIDE_TOL:
                    field = {"angle_stop": "angle_rad" if getattr(s, "angle_rad", None) is not None else "angle_deg",
                             "line": "offset_m", "slot": "half_width_m"}[s.type]
                    unit = "rad" if s.type == "angle_stop" else "m"
                    raise ConfigError(f"{where}.{field}", f"the initial state is inside the obstacle "
                                      f"({c.name}: gap {g:.4g} {unit}; initial.psi must satisfy it)", source)
        out.extend(made)
    return out
