"""The ``limiters:`` list of a chain YAML file: rigid limiters of motion (see analytic.limiters).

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
e, see mbs_pendulum.exudyn_contact).

``build_limiters`` turns the entries into ``analytic.limiters.Contact`` objects for a physical
chain and checks that the initial state is not inside an obstacle; every defect is a
``ConfigError`` naming the field (``limiters[1].restitution``, ``limiters[0].offset_m``, ...).
"""

from __future__ import annotations

import math
from typing import Annotated, Literal, Union

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from analytic import PhysicalChain
from analytic.limiters import Contact, LimiterError, angle_stop, point_line, slot

from .errors import ConfigError

Finite = Annotated[float, Field(allow_inf_nan=False)]
PosFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]
Restitution = Annotated[float, Field(ge=0, le=1, allow_inf_nan=False,
                                     description="Newton's restitution coefficient e in [0, 1]")]
Index = Annotated[int, Field(ge=1)]
Vec2 = Annotated[list[Finite], Field(min_length=2, max_length=2)]

#: gaps below -INSIDE_TOL [rad or m] at the initial state are an error
INSIDE_TOL = 1e-12


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class AngleStopSpec(_Strict):
    type: Literal["angle_stop"]
    name: str | None = None
    link: Index | None = Field(None, description="absolute angle psi_link")
    joint: Index | None = Field(None, description="relative angle psi_j - psi_{j-1}")
    side: Literal["min", "max"]
    angle_rad: Finite | None = None
    angle_deg: Finite | None = None
    restitution: Restitution

    @model_validator(mode="after")
    def _one(self) -> "AngleStopSpec":
        if (self.link is None) == (self.joint is None):
            raise ValueError("link: give exactly one of 'link' (absolute angle) or 'joint' (relative angle)")
        if (self.angle_rad is None) == (self.angle_deg is None):
            raise ValueError("angle_rad: give exactly one of 'angle_rad' or 'angle_deg'")
        return self

    @property
    def angle(self) -> float:
        return float(self.angle_rad) if self.angle_rad is not None else math.radians(float(self.angle_deg))


def _nonzero(v: list[float], field: str) -> None:
    if math.hypot(*v) == 0.0:
        raise ValueError(f"{field}: must be a non-zero vector")


class LineSpec(_Strict):
    type: Literal["line"]
    name: str | None = None
    link: Index
    point_m: Finite = Field(description="distance along the link from its joint [m]")
    normal: Vec2 = Field(description="normal into the free side [x, y]")
    offset_m: Finite = Field(description="the line is n . x = offset_m [m]")
    restitution: Restitution

    @model_validator(mode="after")
    def _n(self) -> "LineSpec":
        _nonzero(self.normal, "normal")
        return self


class SlotSpec(_Strict):
    type: Literal["slot"]
    name: str | None = None
    link: Index
    point_m: Finite = Field(description="distance along the link from its joint [m]")
    direction: Vec2 = Field(default_factory=lambda: [0.0, 1.0], description="slot axis [x, y]")
    center_m: Finite = 0.0
    half_width_m: PosFloat = Field(description="clearance each side of the axis [m]")
    restitution: Restitution

    @model_validator(mode="after")
    def _d(self) -> "SlotSpec":
        _nonzero(self.direction, "direction")
        return self


LimiterSpec = Annotated[Union[AngleStopSpec, LineSpec, SlotSpec], Field(discriminator="type")]


class ContactModelSpec(_Strict):
    """The engine's penalty contact for the limiters (the event-driven reference needs none)."""

    stiffness: PosFloat = Field(1.0e6, description="N/m (points) or N m/rad (angle stops)")
    angle_stiffness: PosFloat | None = Field(None, description="N m/rad for angle stops (default: stiffness)")
    damping: Literal["restitution"] = "restitution"


class _LimiterList(_Strict):
    limiters: list[LimiterSpec] = Field(default_factory=list)


def parse_limiters(raw: object, source: str | None = None) -> list[AngleStopSpec | LineSpec | SlotSpec]:
    """Validate a raw ``limiters:`` list (as read from YAML) without the rest of a config."""
    from .config import _from_validation

    try:
        return list(_LimiterList.model_validate({"limiters": raw if raw is not None else []}).limiters)
    except ValidationError as exc:
        raise _from_validation(_TagFree(exc), source) from None


TAGS = ("angle_stop", "line", "slot")


class _TagFree:
    """A ValidationError whose locations omit the discriminated union's tag (limiters[0].line.x -> limiters[0].x)."""

    def __init__(self, exc: ValidationError) -> None:
        self._exc = exc

    def errors(self) -> list[dict]:
        out = []
        for e in self._exc.errors():
            loc = list(e["loc"])
            loc = [p for k, p in enumerate(loc) if not (p in TAGS and k > 0 and isinstance(loc[k - 1], int))]
            out.append({**e, "loc": tuple(loc)})
        return out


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


def preset_or_path(name: str):
    """A bundled preset (any ``mbs_pendulum/presets/<name>.yaml``) or a path."""
    from pathlib import Path

    from .config import preset_path

    p = Path(name)
    if p.exists():
        return p
    q = preset_path(name)
    return q if q.is_file() else p


def load_limited_config(path_or_preset, overrides: dict | None = None):
    """(ChainConfig, contacts, ContactModelSpec) of a YAML file with a ``limiters:`` list.

    Works whether or not ``ConfigSpec`` has the ``limiters`` / ``contact_model`` fields yet:
    when it has (``cfg.limiters``), they come from the config; otherwise they are taken out
    of the document, the rest is built by ``build_config`` and the limiters here.
    """
    from analytic import physical_from_lumped

    from .config import ConfigSpec, apply_overrides, build_config, load_yaml

    doc, source, base = load_yaml(preset_or_path(str(path_or_preset)))
    if overrides:
        doc = apply_overrides(doc, overrides, source)
    if not isinstance(doc, dict):
        raise ConfigError("(top level)", "expected a mapping of fields", source)
    if "limiters" in ConfigSpec.model_fields:
        cfg = build_config(doc, source, base)
        cm = getattr(cfg.spec, "contact_model", None) or ContactModelSpec()
        return cfg, list(getattr(cfg, "limiters", [])), cm
    doc = dict(doc)
    raw = doc.pop("limiters", [])
    cm_raw = doc.pop("contact_model", None)
    cfg = build_config(doc, source, base)
    specs = parse_limiters(raw, source)
    try:
        cm = ContactModelSpec.model_validate(cm_raw or {})
    except ValidationError as exc:
        from .config import _from_validation

        err = _from_validation(exc, source)
        raise ConfigError("contact_model." + err.field, err.message, source) from None
    physical = cfg.physical or physical_from_lumped(cfg.model.lumped)
    if cfg.physical is None:
        cfg.physical = physical
    return cfg, build_limiters(specs, physical, cfg.x0, source), cm
