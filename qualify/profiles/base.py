"""What a flight profile provides: the actuator command and the flight conditions.

A profile is evaluated at any times ``t`` [s] (arrays), so the simulation can
sample it on the control grid and, for a prescribed actuator, at every RK4
stage. Everything it returns is SI: angles in rad, speeds in m/s, altitude in m.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

Command = tuple[np.ndarray, np.ndarray, np.ndarray]  # angle [rad], rate [rad/s], accel [rad/s^2]


@dataclass(frozen=True)
class FlightConditions:
    """Flight conditions over time; either ``mach`` or ``airspeed_m_s`` is given.

    Arrays of the same length as the times asked for.
    """

    altitude_m: np.ndarray
    alpha_rad: np.ndarray
    mach: np.ndarray | None = None
    airspeed_m_s: np.ndarray | None = None


@runtime_checkable
class Profile(Protocol):
    """A flight profile: actuator command with its derivatives, and flight conditions."""

    @property
    def duration_s(self) -> float:
        """Length of the profile [s]."""
        ...

    def command(self, t: np.ndarray) -> Command:
        """Commanded fin angle and its first two time derivatives at times t.

        Jumps (steps) are not differentiated: the derivatives are those of the
        smooth pieces, so a step has zero rate and acceleration.
        """
        ...

    def conditions(self, t: np.ndarray) -> FlightConditions:
        """Flight conditions at times t."""
        ...
