"""Open-loop amplifier input: u(t) = offset + amplitude sin(2 pi f t + phase).

Used to characterise the rig itself (frequency responses, surplus torque of
an uncompensated loading motor with amplitude 0).
"""

from __future__ import annotations

import math
from typing import ClassVar, Literal, NamedTuple

import numpy as np
from pydantic import Field

from qualify.control.interface import M_TIME, TorqueController
from qualify.fields import Finite, NonNegative
from qualify.jit import jit
from qualify.kinds import make_record

OPEN_LOOP_KIND = 0


class OpenLoopRecord(NamedTuple):
    """What the compiled open loop reads."""

    amplitude: float  # [V]
    omega: float  # [rad/s]
    phase: float  # [rad]
    offset: float  # [V]


class OpenLoop(TorqueController):
    """Amplifier input taken from a sine signal; all zero gives an uncompensated motor."""

    type: Literal["open_loop"] = Field(
        "open_loop", description="`open_loop`: selects this controller."
    )
    amplitude_V: Finite = Field(0.0, description="Sine amplitude [V].")
    frequency_Hz: NonNegative = Field(0.0, description="Sine frequency [Hz].")
    phase_rad: Finite = Field(0.0, description="Phase at t = 0 [rad].")
    offset_V: Finite = Field(0.0, description="Constant part [V].")

    kind: ClassVar[int] = OPEN_LOOP_KIND
    record: ClassVar[type] = OpenLoopRecord

    def parameters(self, control_period_s: float) -> OpenLoopRecord:
        """Amplitude, angular frequency, phase, offset."""
        omega = 2.0 * math.pi * self.frequency_Hz
        return make_record(OpenLoopRecord, self.amplitude_V, omega, self.phase_rad, self.offset_V)


@jit
def open_loop_step(
    p: OpenLoopRecord, state: np.ndarray, measurement: np.ndarray, diagnostics: np.ndarray
) -> float:
    """u [V] at the sample time in ``measurement``."""
    t = measurement[M_TIME]
    return p.offset + p.amplitude * math.sin(p.omega * t + p.phase)
