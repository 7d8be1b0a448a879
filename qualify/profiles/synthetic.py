"""Synthetic flight profiles with analytic derivatives.

Parameters are in the units their names say (degrees, Hz, seconds at the
edge); :meth:`command` returns SI. Every profile carries constant flight
conditions (:class:`ConstantFlight`) for the aerodynamic load calculator.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from typing import Annotated, Literal

import numpy as np
from pydantic import ConfigDict, Field, model_validator

from qualify.fields import (
    NUMBER_IN_JSON,
    Finite,
    NonNegative,
    Positive,
    StrictModel,
    only_one_in_json,
)
from qualify.jit import jit
from qualify.profiles.base import Command, FlightConditions
from qualify.units import RAD_PER_DEG

DEFAULT_MACH = 0.8
DEFAULT_ALTITUDE_M = 3000.0
DEFAULT_ALPHA_DEG = 0.0


ONE_SPEED = only_one_in_json("mach", "airspeed_m_s", NUMBER_IN_JSON)


class ConstantFlight(StrictModel):
    """Constant flight conditions: Mach number or air speed, altitude, angle of attack."""

    model_config = ConfigDict(json_schema_extra=ONE_SPEED)  # as `_one_speed` checks

    mach: Positive | None = Field(
        None, description=f"Mach number (default {DEFAULT_MACH} unless airspeed_m_s is given)."
    )
    airspeed_m_s: Positive | None = Field(None, description="True air speed [m/s].")
    altitude_m: Annotated[float, Field(ge=-500.0, le=32_000.0)] = Field(
        DEFAULT_ALTITUDE_M, description="Geopotential altitude [m], ISA 1976 valid to 32 km."
    )
    alpha_deg: Finite = Field(
        DEFAULT_ALPHA_DEG, description="Angle of attack of the vehicle [deg]."
    )

    @model_validator(mode="before")
    @classmethod
    def _default_speed(cls, data: object) -> object:
        if isinstance(data, dict) and data.get("mach") is None and data.get("airspeed_m_s") is None:
            return {**data, "mach": DEFAULT_MACH}
        return data

    @model_validator(mode="after")
    def _one_speed(self) -> ConstantFlight:
        if self.mach is not None and self.airspeed_m_s is not None:
            raise ValueError("give only one of mach and airspeed_m_s")
        return self

    def at(self, t: np.ndarray) -> FlightConditions:
        """These conditions at times t."""
        ones = np.ones_like(t, dtype=float)
        return FlightConditions(
            altitude_m=self.altitude_m * ones,
            alpha_rad=self.alpha_deg * RAD_PER_DEG * ones,
            mach=None if self.mach is None else self.mach * ones,
            airspeed_m_s=None if self.airspeed_m_s is None else self.airspeed_m_s * ones,
        )


class _Synthetic(StrictModel):
    duration_s: Positive = Field(10.0, description="Profile length [s].")
    flight: ConstantFlight = Field(
        default_factory=ConstantFlight,
        description="Constant flight conditions (Mach or air speed, altitude, angle of attack) "
        "a hinge-moment load reads.",
    )

    def conditions(self, t: np.ndarray) -> FlightConditions:
        """Flight conditions at times t."""
        return self.flight.at(t)

    def command_on_grid(self, n_steps: int, dt: float) -> Command:
        """The command at t_k = k dt for k < n_steps, read-only. A function of the profile's
        kind and fields alone, so it is computed once a process for the runs that share it
        (a Monte Carlo campaign's); the last :data:`GRID_COMMANDS_KEPT` are kept."""
        key = (type(self), self.model_dump_json(), n_steps, dt)
        command = _GRID_COMMANDS.pop(key, None)
        if command is None:
            command = self.command(np.arange(n_steps) * dt)
            for table in command:
                table.setflags(write=False)  # shared by the runs: none may change it
        _GRID_COMMANDS[key] = command  # the most recent last
        while len(_GRID_COMMANDS) > GRID_COMMANDS_KEPT:
            del _GRID_COMMANDS[next(iter(_GRID_COMMANDS))]
        return command


GRID_COMMANDS_KEPT = 4  # 2.4 MB each for 10 s at 10 kHz
_GRID_COMMANDS: dict[tuple, Command] = {}


class SineComponent(StrictModel):
    """One sinusoid: amplitude [deg], frequency [Hz], phase at t = 0 [deg]."""

    amplitude_deg: Finite = Field(description="Amplitude [deg].")
    frequency_Hz: Positive = Field(description="Frequency [Hz].")
    phase_deg: Finite = Field(0.0, description="Phase at t = 0 [deg].")


def _sines(t: np.ndarray, components: list[SineComponent], offset_rad: float) -> Command:
    angle = np.full_like(t, offset_rad, dtype=float)
    rate = np.zeros_like(angle)
    accel = np.zeros_like(angle)
    for c in components:
        w = 2 * math.pi * c.frequency_Hz
        a = c.amplitude_deg * RAD_PER_DEG
        phase = w * t + c.phase_deg * RAD_PER_DEG
        s, co = np.sin(phase), np.cos(phase)
        angle += a * s
        rate += a * w * co
        accel -= a * w * w * s
    return angle, rate, accel


class SineProfile(_Synthetic):
    """theta = offset + amplitude sin(2 pi f t + phase)."""

    type: Literal["sine"] = Field("sine", description="`sine`: selects this profile kind.")
    amplitude_deg: Finite = Field(5.0, description="Amplitude of the command [deg].")
    frequency_Hz: Positive = Field(2.0, description="Frequency [Hz].")
    phase_deg: Finite = Field(0.0, description="Phase at t = 0 [deg].")
    offset_deg: Finite = Field(0.0, description="Constant added to the command [deg].")

    def command(self, t: np.ndarray) -> Command:
        """Angle, rate, acceleration (SI)."""
        component = SineComponent(
            amplitude_deg=self.amplitude_deg,
            frequency_Hz=self.frequency_Hz,
            phase_deg=self.phase_deg,
        )
        return _sines(t, [component], self.offset_deg * RAD_PER_DEG)


class MultiSineProfile(_Synthetic):
    """A sum of sinusoids plus an offset."""

    type: Literal["multisine"] = Field(
        "multisine", description="`multisine`: selects this profile kind."
    )
    components: list[SineComponent] = Field(
        min_length=1, description="The sinusoids summed (at least one)."
    )
    offset_deg: Finite = Field(0.0, description="Constant added to the command [deg].")

    def command(self, t: np.ndarray) -> Command:
        """Angle, rate, acceleration (SI)."""
        return _sines(t, self.components, self.offset_deg * RAD_PER_DEG)


class ChirpProfile(_Synthetic):
    """A swept sine from start to end frequency over the duration, linear or logarithmic."""

    type: Literal["chirp"] = Field("chirp", description="`chirp`: selects this profile kind.")
    amplitude_deg: Finite = Field(2.0, description="Amplitude of the command [deg].")
    start_frequency_Hz: Positive = Field(0.5, description="Frequency at t = 0 [Hz].")
    end_frequency_Hz: Positive = Field(20.0, description="Frequency at t = duration_s [Hz].")
    sweep: Literal["linear", "log"] = Field(
        "linear",
        description="linear: frequency rising linearly in time; log: exponentially (equal "
        "time per octave).",
    )

    def command(self, t: np.ndarray) -> Command:
        """Angle, rate, acceleration (SI); phase phi(t) with phi' = 2 pi f(t)."""
        f0, f1, T = self.start_frequency_Hz, self.end_frequency_Hz, self.duration_s
        if self.sweep == "linear":
            k = (f1 - f0) / T
            phase = 2 * math.pi * (f0 * t + 0.5 * k * t * t)
            dphase = 2 * math.pi * (f0 + k * t)
            ddphase = np.full_like(t, 2 * math.pi * k, dtype=float)
        else:
            r = math.log(f1 / f0) / T  # f(t) = f0 exp(r t)
            growth = np.exp(r * t)
            phase = 2 * math.pi * f0 * (growth - 1) / r if r != 0 else 2 * math.pi * f0 * t
            dphase = 2 * math.pi * f0 * growth
            ddphase = 2 * math.pi * f0 * r * growth
        a = self.amplitude_deg * RAD_PER_DEG
        s, c = np.sin(phase), np.cos(phase)
        return a * s, a * c * dphase, a * (c * ddphase - s * dphase * dphase)


class StepProfile(_Synthetic):
    """A step from initial to initial + amplitude at step_time_s."""

    type: Literal["step"] = Field("step", description="`step`: selects this profile kind.")
    amplitude_deg: Finite = Field(2.0, description="Size of the step [deg].")
    step_time_s: NonNegative = Field(0.1, description="Time of the step [s].")
    initial_deg: Finite = Field(0.0, description="Command before the step [deg].")

    def command(self, t: np.ndarray) -> Command:
        """Angle (SI); rate and acceleration are zero (the jump is not differentiated)."""
        angle = (self.initial_deg + self.amplitude_deg * (t >= self.step_time_s)) * RAD_PER_DEG
        return angle, np.zeros_like(angle), np.zeros_like(angle)


class StepSequenceProfile(_Synthetic):
    """Levels held for dwell_s each, in order, the last held to the end."""

    type: Literal["steps"] = Field("steps", description="`steps`: selects this profile kind.")
    levels_deg: list[Finite] = Field(
        min_length=1, description="Command levels in order [deg] (at least one)."
    )
    dwell_s: Positive = Field(1.0, description="Time each level is held [s].")

    def command(self, t: np.ndarray) -> Command:
        """Angle (SI); rate and acceleration zero."""
        index = np.minimum((t // self.dwell_s).astype(int), len(self.levels_deg) - 1)
        angle = np.asarray(self.levels_deg)[np.maximum(index, 0)] * RAD_PER_DEG
        return angle, np.zeros_like(angle), np.zeros_like(angle)


class TrapezoidProfile(_Synthetic):
    """Ramp up at start_s over ramp_s, hold for hold_s, ramp back over ramp_s, then zero."""

    type: Literal["trapezoid"] = Field(
        "trapezoid", description="`trapezoid`: selects this profile kind."
    )
    amplitude_deg: Finite = Field(5.0, description="Command on the plateau [deg].")
    start_s: NonNegative = Field(0.5, description="Start of the first ramp [s].")
    ramp_s: Positive = Field(0.5, description="Duration of each ramp [s].")
    hold_s: NonNegative = Field(2.0, description="Duration of the plateau [s].")

    def command(self, t: np.ndarray) -> Command:
        """Angle and rate (SI); acceleration zero (corners not differentiated)."""
        a = self.amplitude_deg * RAD_PER_DEG
        t1 = self.start_s
        t2, t3 = t1 + self.ramp_s, t1 + self.ramp_s + self.hold_s
        t4 = t3 + self.ramp_s
        breakpoints, levels = [t1, t2, t3, t4], [0.0, a, a, 0.0]
        angle = np.interp(t, breakpoints, levels)
        slope = a / self.ramp_s
        rate = np.where((t >= t1) & (t < t2), slope, 0.0) - np.where(
            (t >= t3) & (t < t4), slope, 0.0
        )
        return angle, rate, np.zeros_like(angle)


class Waypoint(StrictModel):
    """The command reaches angle_deg at time_s."""

    time_s: NonNegative = Field(description="Time of the waypoint [s].")
    angle_deg: Finite = Field(description="Command angle reached [deg], before `scale`.")


DEFAULT_MANOEUVRE = (
    (0.0, 0.0),
    (0.8, 0.0),
    (1.8, 6.0),
    (2.6, 6.5),
    (3.6, -4.0),
    (4.4, -5.0),
    (5.2, 2.0),
    (6.2, 8.0),
    (7.0, 7.0),
    (8.0, -6.0),
    (9.0, -2.0),
    (10.0, 0.0),
)


class ManoeuvreProfile(_Synthetic):
    """A flight-like manoeuvre: smooth (C2) moves between waypoints, with reversals.

    Stands in for the seed's unpublished recorded command (its Figure 2):
    between consecutive waypoints the angle follows a quintic smoothstep, so
    rate and acceleration are continuous and zero at each waypoint. The
    default is 10 s of deflections up to 8 deg with four reversals.
    """

    type: Literal["manoeuvre"] = Field(
        "manoeuvre", description="`manoeuvre`: selects this profile kind."
    )
    waypoints: list[Waypoint] = Field(
        default_factory=lambda: [Waypoint(time_s=t, angle_deg=a) for t, a in DEFAULT_MANOEUVRE],
        min_length=2,
        description="At least two, times strictly increasing; default: 10 s of deflections up "
        "to 8 deg with four reversals.",
    )
    scale: Finite = Field(1.0, description="Multiplies every waypoint angle.")

    @model_validator(mode="after")
    def _increasing_times(self) -> ManoeuvreProfile:
        times = [w.time_s for w in self.waypoints]
        if any(b <= a for a, b in itertools.pairwise(times)):
            raise ValueError("waypoints: time_s must increase strictly")
        return self

    def command(self, t: np.ndarray) -> Command:
        """Angle, rate, acceleration (SI); held at the last waypoint after it."""
        times = np.array([w.time_s for w in self.waypoints])
        angles = np.array([w.angle_deg for w in self.waypoints]) * RAD_PER_DEG * self.scale
        t = np.asarray(t, dtype=float)
        angle, rate, accel = np.empty_like(t), np.empty_like(t), np.empty_like(t)
        _smooth_moves(times, angles, t.ravel(), angle.ravel(), rate.ravel(), accel.ravel())
        return angle, rate, accel


@jit
def _smooth_moves(
    times: np.ndarray,
    angles: np.ndarray,
    t: np.ndarray,
    angle: np.ndarray,
    rate: np.ndarray,
    accel: np.ndarray,
) -> None:
    """Quintic smoothstep between waypoints: x^3 (10 - 15 x + 6 x^2) of the segment's rise.

    Sample n lies in segment i, the last waypoint at or before t[n] (the
    first before the first, the last but one after the last); found by
    walking from the previous sample's segment, one step for a time grid.
    """
    last = times.size - 2
    i = 0
    for n in range(t.size):
        while i < last and times[i + 1] <= t[n]:
            i += 1
        while i > 0 and times[i] > t[n]:
            i -= 1
        per_s = 1.0 / (times[i + 1] - times[i])  # one division a sample, not three
        x = min(max((t[n] - times[i]) * per_s, 0.0), 1.0)
        rise = angles[i + 1] - angles[i]
        inside = times[0] <= t[n] <= times[-1]
        angle[n] = angles[i] + rise * (x * x * x * (10.0 - 15.0 * x + 6.0 * x * x))
        rate[n] = rise * (30.0 * x * x * (1.0 - x) * (1.0 - x)) * per_s if inside else 0.0
        accel[n] = (
            rise * (60.0 * x * (1.0 - x) * (1.0 - 2.0 * x)) * per_s * per_s if inside else 0.0
        )


class FunctionProfile:
    """A profile from a Python function of time (for scripts and tests, not for YAML).

    ``command(t)`` returns (angle [rad], rate [rad/s], acceleration [rad/s^2]).
    """

    def __init__(
        self,
        command: Callable[[np.ndarray], Command],
        duration_s: float,
        flight: ConstantFlight | None = None,
    ) -> None:
        self._command = command
        self.duration_s = duration_s
        self.flight = flight or ConstantFlight()

    def command(self, t: np.ndarray) -> Command:
        """The function's angle, rate and acceleration at t."""
        angle, rate, accel = self._command(t)
        shape = np.shape(t)
        return (
            np.broadcast_to(angle, shape),
            np.broadcast_to(rate, shape),
            np.broadcast_to(accel, shape),
        )

    def conditions(self, t: np.ndarray) -> FlightConditions:
        """The constant flight conditions at t."""
        return self.flight.at(t)
