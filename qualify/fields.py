"""Shared building blocks of the validated parameter models: number types and the base model."""

from __future__ import annotations

import typing
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, model_validator

Finite = Annotated[float, Field(allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]


def given_in_json(key: str, schema: dict[str, Any], **more: dict[str, Any]) -> dict[str, Any]:
    """JSON Schema (for a model's ``json_schema_extra`` rules): a mapping in which ``key``,
    and each of ``more``, is present and holds its schema, which says what counts as given
    (for most keys a null is as good as absent)."""
    keys = {key: schema, **more}
    return {"type": "object", "required": list(keys), "properties": keys}


def only_one_in_json(first: str, second: str, given: dict[str, Any]) -> dict[str, Any]:
    """JSON Schema: ``second`` is absent or null when ``first`` is given (``given`` says what
    counts), reported at ``second``."""
    return {"if": given_in_json(first, given), "then": {"properties": {second: {"type": "null"}}}}


NUMBER_IN_JSON = {"type": "number"}


def _admits_numbers_only(annotation: Any) -> bool:
    """Whether a field's type takes numbers but not booleans (``float``, ``int | None``)."""
    kinds = set()
    stack = [annotation]
    while stack:
        kind = stack.pop()
        arguments = typing.get_args(kind)
        if arguments and typing.get_origin(kind) is not typing.Literal:
            stack.extend(arguments)
        else:
            kinds.add(kind)
    return bool(kinds & {float, int}) and bool not in kinds


class StrictModel(BaseModel):
    """Frozen, rejects unknown keys, validates defaults, takes no boolean for a number (YAML's
    ``true`` is not 1.0): the base of every parameter model."""

    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)

    @model_validator(mode="before")
    @classmethod
    def _no_boolean_for_a_number(cls, data: Any) -> Any:
        if isinstance(data, dict):
            for name, value in data.items():
                field = cls.model_fields.get(name) if isinstance(value, bool) else None
                if field is not None and _admits_numbers_only(field.annotation):
                    raise ValueError(f"{name}: expected a number, got {str(value).lower()}")
        return data
