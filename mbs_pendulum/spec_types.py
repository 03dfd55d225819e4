"""Field types shared by the config schema and the effects' YAML blocks (pydantic, SI)."""

from __future__ import annotations

from typing import Annotated, Union

from pydantic import BaseModel, ConfigDict, Field

PosFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegFloat = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Finite = Annotated[float, Field(allow_inf_nan=False)]
#: one value for every joint/link, or a list with one per joint/link
PerJoint = Union[Finite, list[Finite]]
PerJointNonNeg = Union[NonNegFloat, list[NonNegFloat]]


class Strict(BaseModel):
    """A YAML block: unknown keys are errors, values are frozen after validation."""

    model_config = ConfigDict(extra="forbid", frozen=True)
