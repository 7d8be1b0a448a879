"""Unit conversions used at the edges (YAML, reports, printouts). Inside, everything is SI."""

from __future__ import annotations

import math

DEG_PER_RAD = 180.0 / math.pi
RAD_PER_DEG = math.pi / 180.0
