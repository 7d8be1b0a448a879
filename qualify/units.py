"""Unit conversions used at the edges (YAML, reports, printouts). Inside, everything is SI."""

from __future__ import annotations

import math

DEG_PER_RAD = 180.0 / math.pi
RAD_PER_DEG = math.pi / 180.0
RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)


def deg_to_rad(value_deg: float) -> float:
    """Degrees to radians."""
    return value_deg * RAD_PER_DEG


def rad_to_deg(value_rad: float) -> float:
    """Radians to degrees."""
    return value_rad * DEG_PER_RAD


def hz_to_rad_s(value_hz: float) -> float:
    """Frequency in hertz to angular frequency in rad/s."""
    return 2.0 * math.pi * value_hz
