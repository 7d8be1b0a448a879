"""Shared building blocks of the validated parameter models: number types and the base model."""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

Finite = Annotated[float, Field(allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]


class StrictModel(BaseModel):
    """Frozen, rejects unknown keys, validates defaults: the base of every parameter model."""

    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)
