"""Numbers with units, as campaign files write them: ``2.5``, ``"2.5 Nm"``, ``"0.5 deg"``.

A bare number is taken in the unit the field expects; a string must be a
number followed by a unit of the same kind, which is converted.
"""

from __future__ import annotations

import math
import re

from qualify.units import DEG_PER_RAD

# unit -> (kind, factor to the kind's reference unit)
UNITS: dict[str, tuple[str, float]] = {
    "Nm": ("torque", 1.0),
    "mNm": ("torque", 1e-3),
    "kNm": ("torque", 1e3),
    "deg": ("angle", 1.0),
    "rad": ("angle", DEG_PER_RAD),
    "mrad": ("angle", 1e-3 * DEG_PER_RAD),
    "%": ("ratio", 1.0),
    "pct": ("ratio", 1.0),
    "s": ("time", 1.0),
    "ms": ("time", 1e-3),
    "V": ("voltage", 1.0),
    "mV": ("voltage", 1e-3),
    "Hz": ("frequency", 1.0),
    "A": ("current", 1.0),
    "mA": ("current", 1e-3),
    "W": ("power", 1.0),
    "kW": ("power", 1e3),
}
_QUANTITY = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([A-Za-z%]+)\s*$")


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
            known = ", ".join(u for u, (k, _) in UNITS.items() if k == UNITS[unit][0])
            raise QuantityError(f"unknown unit {given!r} in {value!r}, expected one of: {known}")
        kind, factor = UNITS[given]
        target_kind, target_factor = UNITS[unit]
        if kind != target_kind:
            article = "an" if target_kind[0] in "aeiou" else "a"
            raise QuantityError(
                f"expected {article} {target_kind} in {unit}, got {value!r} (a {kind})"
            )
        return number * factor / target_factor
    raise QuantityError(f"expected a number with unit {unit}, got {value!r}")
