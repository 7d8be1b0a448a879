"""Unit conversions used at the edges (YAML, reports, printouts). Inside, everything is SI."""

from __future__ import annotations

import math

DEG_PER_RAD = 180.0 / math.pi
RAD_PER_DEG = math.pi / 180.0

# The units a campaign can write a quantity in (a limit, a parameter):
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
