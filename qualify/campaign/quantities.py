"""Numbers with units, as campaign files write them: ``2.5``, ``"2.5 Nm"``, ``"0.5 deg"``.

A bare number is taken in the unit the field expects; a string must be a
number followed by a unit of the same kind, which is converted.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable

from qualify.units import UNITS

# ASCII digits only, as a JSON Schema pattern (ECMA-262) reads \d
NUMBER = r"[-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?"
_QUANTITY = re.compile(rf"^\s*({NUMBER})\s*([A-Za-z%]+)\s*$")


def quantity_pattern(units: Iterable[str]) -> str:
    """The JSON Schema ``pattern`` of a string quantity in one of ``units`` ("0.5 deg")."""
    names = "|".join(re.escape(unit) for unit in sorted(units, key=lambda u: (-len(u), u)))
    return rf"^\s*{NUMBER}\s*(?:{names})\s*$"


def units_of_kind(unit: str) -> list[str]:
    """Every unit of the same kind as ``unit`` (what :func:`to_unit` converts from)."""
    return [u for u, (kind, _) in UNITS.items() if kind == UNITS[unit][0]]


class QuantityError(ValueError):
    """A value is not a number in the expected unit."""


def to_unit(value: object, unit: str) -> float:
    """``value`` (a number, or a string "number unit") expressed in ``unit``."""
    if isinstance(value, bool):
        raise QuantityError(f"expected a number with unit {unit}, got {value!r}")
    if isinstance(value, int | float):
        if not math.isfinite(value):
            raise QuantityError(f"expected a finite number with unit {unit}, got {value!r}")
        return float(value)
    if isinstance(value, str):
        match = _QUANTITY.match(value)
        if match is None:
            raise QuantityError(f"expected a number with unit {unit}, got {value!r}")
        number, given = float(match.group(1)), match.group(2)
        if given not in UNITS:
            known = ", ".join(units_of_kind(unit))
            raise QuantityError(f"unknown unit {given!r} in {value!r}, expected one of: {known}")
        kind, factor = UNITS[given]
        target_kind, target_factor = UNITS[unit]
        if kind != target_kind:
            expected, got = (f"{_article(k)} {k}" for k in (target_kind, kind))
            raise QuantityError(f"expected {expected} in {unit}, got {value!r} ({got})")
        return number * factor / target_factor
    raise QuantityError(f"expected a number with unit {unit}, got {value!r}")


def _article(noun: str) -> str:
    return "an" if noun[0] in "aeiou" else "a"
