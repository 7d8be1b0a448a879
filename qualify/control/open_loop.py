"""Open-loop amplifier input: u(t) = offset + amplitude sin(2 pi f t + phase).

Used to characterise the rig itself (frequency responses, surplus torque of
an uncompensated loading motor with amplitude 0).
"""

from __future__ import annotations

import math
from typing import ClassVar, Literal

import numpy as np
from pydantic import Field

from qualify.control.interface import M_TIME, TorqueController
from qualify.fields import Finite, NonNegative
from qualify.jit import jit

OPEN_LOOP_KIND = 0
_P_AMPLITUDE, _P_OMEGA, _P_PHASE, _P_OFFSET = range(4)


class OpenLoop(TorqueController):
    """Amplifier input taken from a sine signal; all zero gives an uncompensated motor."""

    type: Literal["open_loop"] = "open_loop"
    amplitude_V: Finite = Field(0.0, description="Sine amplitude [V].")
    frequency_Hz: NonNegative = Field(0.0, description="Sine frequency [Hz].")
    phase_rad: Finite = Field(0.0, description="Phase at t = 0 [rad].")
    offset_V: Finite = Field(0.0, description="Constant part [V].")

    kind: ClassVar[int] = OPEN_LOOP_KIND

    def parameters(self, control_period_s: float) -> np.ndarray:
        """[amplitude, angular frequency, phase, offset]."""
        omega = 2.0 * math.pi * self.frequency_Hz
        return np.array([self.amplitude_V, omega, self.phase_rad, self.offset_V])


@jit
def open_loop_step(
    params: np.ndarray, state: np.ndarray, measurement: np.ndarray, diagnostics: np.ndarray
) -> float:
    """u [V] at the sample time in ``measurement``."""
    t = measurement[M_TIME]
    return params[_P_OFFSET] + params[_P_AMPLITUDE] * math.sin(
        params[_P_OMEGA] * t + params[_P_PHASE]
    )
