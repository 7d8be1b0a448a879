"""Metrics computed from a run's signal table (SI in, SI or percent out)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd


@dataclass(frozen=True)
class TrackingError:
    """RMS and maximum of an error after a transient, absolute and in % of the peak reference."""

    rms: float
    max: float
    peak_reference: float
    time_of_max_s: float

    @property
    def rms_pct(self) -> float:
        """RMS error in % of the peak |reference|."""
        return 100.0 * self.rms / self.peak_reference

    @property
    def max_pct(self) -> float:
        """Maximum |error| in % of the peak |reference|."""
        return 100.0 * self.max / self.peak_reference


def tracking_error(
    signals: pd.DataFrame, actual: str, reference: str, after_s: float = 0.0
) -> TrackingError:
    """Error actual - reference from ``after_s`` on (the initial transient excluded)."""
    first = _first_at(signals, after_s)
    wanted = signals[reference].to_numpy()[first:]
    error = signals[actual].to_numpy()[first:] - wanted
    worst = int(np.argmax(np.abs(error)))
    return TrackingError(
        rms=float(np.sqrt(np.mean(error**2))),
        max=float(np.abs(error[worst])),
        peak_reference=float(np.max(np.abs(wanted))),
        time_of_max_s=float(signals.time_s.to_numpy()[first + worst]),
    )


def _first_at(signals: pd.DataFrame, after_s: float) -> int:
    """Index of the first sample with t >= after_s (time increases along the table)."""
    return int(np.searchsorted(signals.time_s.to_numpy(), after_s, side="left"))


def torque_tracking(signals: pd.DataFrame, after_s: float = 0.0) -> TrackingError:
    """Shaft torque against its reference [Nm]."""
    return tracking_error(signals, "torque_load_Nm", "torque_ref_Nm", after_s)


def position_tracking(signals: pd.DataFrame, after_s: float = 0.0) -> TrackingError:
    """Actuator angle against its command [rad]."""
    return tracking_error(signals, "theta_a_rad", "theta_cmd_rad", after_s)


def peak_abs(signals: pd.DataFrame, column: str, after_s: float = 0.0) -> float:
    """Largest |value| of a column from ``after_s`` on."""
    return float(np.max(np.abs(signals[column].to_numpy()[_first_at(signals, after_s) :])))


def phasor(
    t: np.ndarray, y: np.ndarray, frequency_Hz: float, reject_Hz: tuple[float, ...] = ()
) -> complex:
    """Complex amplitude A e^{j phi} of the component A sin(2 pi f t + phi) of y.

    Least squares on sin, cos at f, a constant, and sin, cos at each frequency
    in ``reject_Hz`` (disturbances to keep out of the estimate).
    """
    columns = [np.ones_like(t)]
    for f in (frequency_Hz, *reject_Hz):
        w = 2.0 * math.pi * f
        columns += [np.sin(w * t), np.cos(w * t)]
    coefficients, *_ = np.linalg.lstsq(np.column_stack(columns), y, rcond=None)
    return complex(coefficients[1], coefficients[2])


def meets_double_ten(response: complex) -> bool:
    """Amplitude within 10 % and phase within 10 deg of the reference."""
    return abs(abs(response) - 1.0) <= 0.10 and abs(math.degrees(np.angle(response))) <= 10.0
