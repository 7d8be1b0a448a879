"""Metrics computed from a run's signal table (SI in, SI or percent out).

Every metric has a unit and a sense: ``max`` metrics pass when value <= limit
(errors, peaks, times), ``min`` metrics when value >= limit (suppression).
``METRICS`` names them all; ``qualify.evaluate.criteria`` judges their values.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

import numpy as np
import pandas as pd

from qualify.units import UNITS

if TYPE_CHECKING:
    from qualify.evaluate.baseline import BaselineBand

MEASURED, TRUE = "measured", "true"
# the columns a criterion reads for the actual torque and actuator angle
READINGS: dict[str, dict[str, str]] = {
    MEASURED: {"torque": "torque_meas_Nm", "angle": "theta_a_meas_rad"},
    TRUE: {"torque": "torque_load_Nm", "angle": "theta_a_rad"},
}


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
    return int(np.searchsorted(signals.time_s.to_numpy(), after_s))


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
    coefficients, *_ = np.linalg.lstsq(np.column_stack(columns), y)
    return complex(coefficients[1], coefficients[2])


def response_ratio(
    t: np.ndarray,
    output: np.ndarray,
    reference: np.ndarray,
    frequency_Hz: float,
    reject_Hz: tuple[float, ...] = (),
) -> complex:
    """The complex ratio output / reference at ``frequency_Hz`` (their phasors' ratio)."""
    return phasor(t, output, frequency_Hz, reject_Hz) / phasor(
        t, reference, frequency_Hz, reject_Hz
    )


def meets_double_ten(response: complex) -> bool:
    """Amplitude within 10 % and phase within 10 deg of the reference."""
    return abs(abs(response) - 1.0) <= 0.10 and abs(math.degrees(np.angle(response))) <= 10.0


class EvaluationError(ValueError):
    """A metric cannot be computed on this run (e.g. a zero reference)."""


@dataclass(frozen=True)
class RunContext:
    """What some metrics need beyond the signals."""

    reference_frequency_Hz: float | None = None  # the sinusoidal torque reference's
    reject_Hz: tuple[float, ...] = ()  # disturbance frequencies kept out of phasor fits
    baseline_surplus_peak_Nm: float | None = None  # uncompensated loading motor, same window
    voltage_limit_V: float = math.inf  # the drive's, for saturation time
    continuous_current_A: float = math.inf  # the drive's continuous rating (I^2 t foldback)
    resistance_ohm: float = 0.0  # the loading motor's winding, for its copper loss
    open_loop_frequency_Hz: float | None = None  # of a sinusoidal open-loop amplifier input
    analytic_torque_per_volt: complex | None = None  # the rig's T_L/u there, by analysis
    sensor_response: complex = 1.0  # the torque read-out's gain there (measured over true)
    reading: str = MEASURED  # judge what the rig measures, or the plant's true values
    band: BaselineBand | None = None  # a baseline criterion's, cut to its window

    def column(self, quantity: str) -> str:
        """The signal column holding ``quantity`` (torque or angle) as this criterion reads it."""
        return READINGS[self.reading][quantity]


@dataclass(frozen=True)
class MetricValue:
    """A metric's value, where it has one the time of the worst sample, and a note that
    explains a value that is not a number (an infinite settling time)."""

    value: float
    time_s: float | None = None
    note: str = ""


Compute = Callable[[pd.DataFrame, RunContext], MetricValue]


@dataclass(frozen=True)
class Metric:
    """A named metric: unit, sense of its limit, meaning, computation, and the signal columns
    it reads (``columns``: those of both readings where it depends on the reading; None: it
    may read any, so a run judged by it records every signal)."""

    name: str
    unit: str
    sense: Literal["max", "min"]
    description: str
    compute: Compute = field(repr=False)
    columns: tuple[str, ...] | None = None


def _torque(w: pd.DataFrame, ctx: RunContext) -> TrackingError:
    return tracking_error(w, ctx.column("torque"), "torque_ref_Nm")  # the window is already cut


def _percent_of_peak(value: float, tracking: TrackingError) -> float:
    if tracking.peak_reference == 0.0:
        raise EvaluationError("the torque reference is zero in the window: no % of peak")
    return 100.0 * value / tracking.peak_reference


def _position(w: pd.DataFrame, ctx: RunContext) -> TrackingError:
    return tracking_error(w, ctx.column("angle"), "theta_cmd_rad")


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def torque_response(w: pd.DataFrame, ctx: RunContext) -> complex:
    """T_L/T_r at the sinusoidal torque reference's frequency over the window ``w``,
    the actuator's own motion (``reject_Hz``) kept out of the fit."""
    if ctx.reference_frequency_Hz is None:
        raise EvaluationError("double-ten metrics need a sinusoidal torque_reference")
    return response_ratio(
        w.time_s.to_numpy(),
        w[ctx.column("torque")].to_numpy(),
        w.torque_ref_Nm.to_numpy(),
        ctx.reference_frequency_Hz,
        ctx.reject_Hz,
    )


def _rig_response_ratio(w: pd.DataFrame, ctx: RunContext) -> complex:
    """T_L/u (u as it reaches the drive) over the analytic value, at the open-loop input's
    frequency; a measured torque is compared with the analytic value through the read-out."""
    if ctx.open_loop_frequency_Hz is None or ctx.analytic_torque_per_volt is None:
        raise EvaluationError(
            "rig metrics need an open_loop sine controller with the actuator locked"
        )
    t, f = w.time_s.to_numpy(), ctx.open_loop_frequency_Hz
    torque = w[ctx.column("torque")].to_numpy()
    measured = response_ratio(t, torque, w.u_applied_V.to_numpy(), f)
    expected = ctx.analytic_torque_per_volt
    if ctx.reading == MEASURED:
        expected *= ctx.sensor_response
    return measured / expected


def _step(w: pd.DataFrame, ctx: RunContext) -> tuple[np.ndarray, float, float]:
    angle = w[ctx.column("angle")].to_numpy()
    start, final = float(angle[0]), float(w.theta_cmd_rad.iloc[-1])
    if not (np.all(np.isfinite(angle)) and math.isfinite(final)):
        raise EvaluationError("the angle or its command is not a number in the window")
    if final == start:
        raise EvaluationError("no step in the window: the command ends where the angle starts")
    return angle, start, final


def _overshoot(w: pd.DataFrame, ctx: RunContext) -> MetricValue:
    angle, start, final = _step(w, ctx)
    beyond = (angle - final) / (final - start)  # past the final value, in steps, either way
    i = int(np.argmax(beyond))
    return MetricValue(max(0.0, 100.0 * beyond[i]), float(w.time_s.iloc[i]))


def _settling(w: pd.DataFrame, ctx: RunContext) -> MetricValue:
    angle, start, final = _step(w, ctx)
    # never empty: the first sample, the step's start, is outside the band
    outside = np.flatnonzero(np.abs(angle - final) > 0.02 * abs(final - start))
    t = w.time_s.to_numpy()
    last = outside[-1]
    if last == len(t) - 1:
        return MetricValue(math.inf, float(t[-1]), "never settled within the window")
    return MetricValue(float(t[last + 1] - t[0]), float(t[last + 1]))


def _torque_rms_pct(w: pd.DataFrame, ctx: RunContext) -> MetricValue:
    tracking = _torque(w, ctx)
    return MetricValue(_percent_of_peak(tracking.rms, tracking))


def _position_max_deg(w: pd.DataFrame, ctx: RunContext) -> MetricValue:
    tracking = _position(w, ctx)
    return MetricValue(math.degrees(tracking.max), tracking.time_of_max_s)


def _torque_max_pct(w: pd.DataFrame, ctx: RunContext) -> MetricValue:
    tracking = _torque(w, ctx)
    return MetricValue(_percent_of_peak(tracking.max, tracking), tracking.time_of_max_s)


def surplus_peak_Nm(w: pd.DataFrame, ctx: RunContext) -> float:
    """Largest |T_L - T_r| over the window ``w`` (the surplus torque's peak)."""
    return _torque(w, ctx).max


def _surplus_peak(w: pd.DataFrame, ctx: RunContext) -> MetricValue:
    tracking = _torque(w, ctx)
    return MetricValue(tracking.max, tracking.time_of_max_s)


def _suppression(w: pd.DataFrame, ctx: RunContext) -> MetricValue:
    if not ctx.baseline_surplus_peak_Nm:
        raise EvaluationError("no uncompensated baseline for the suppression ratio")
    tracking = _torque(w, ctx)
    suppression = 100.0 * (1.0 - tracking.max / ctx.baseline_surplus_peak_Nm)
    return MetricValue(suppression, tracking.time_of_max_s)


def _saturation(w: pd.DataFrame, ctx: RunContext) -> MetricValue:
    saturated = w.v_q_V.abs().to_numpy() >= ctx.voltage_limit_V * (1.0 - 1e-9)
    return MetricValue(100.0 * float(np.mean(saturated)))


def _share_of_time(w: pd.DataFrame, flag: str) -> MetricValue:
    return MetricValue(100.0 * float(np.mean(w[flag].to_numpy() != 0.0)))


def _voltage_limit_time(w: pd.DataFrame, ctx: RunContext) -> MetricValue:
    return _share_of_time(w, "voltage_limited")


def _current_limit_time(w: pd.DataFrame, ctx: RunContext) -> MetricValue:
    return _share_of_time(w, "current_limited")


def _copper_loss(w: pd.DataFrame, ctx: RunContext) -> MetricValue:
    i_q, i_d = w.i_q_A.to_numpy(), w.i_d_A.to_numpy()
    return MetricValue(ctx.resistance_ohm * float(np.mean(i_q * i_q + i_d * i_d)))


def _thermal_use(w: pd.DataFrame, ctx: RunContext) -> MetricValue:
    rms = w.i2t_rms_A.to_numpy()
    worst = int(np.argmax(rms))
    value = 100.0 * (rms[worst] / ctx.continuous_current_A) ** 2
    return MetricValue(value, float(w.time_s.iloc[worst]))


def _baseline_excess(w: pd.DataFrame, ctx: RunContext) -> MetricValue:
    if ctx.band is None:
        raise EvaluationError("a baseline criterion is judged against its baseline's band")
    return ctx.band.excess(w)


# the columns the metrics read (the window's time always): torque and angle in both readings
_TORQUE = ("time_s", "torque_ref_Nm", *(r["torque"] for r in READINGS.values()))
_ANGLE = ("time_s", "theta_cmd_rad", *(r["angle"] for r in READINGS.values()))

# the units of the signals a baseline criterion compares (a signal's name ends in its unit)
BASELINE_UNITS = ("Nm", "rad", "rad_s", "rad_s2", "A", "V")

METRICS: dict[str, Metric] = {
    m.name: m
    for m in [
        Metric(
            "torque_rms_Nm",
            "Nm",
            "max",
            "RMS of T_L - T_r",
            lambda w, c: MetricValue(_torque(w, c).rms),
            columns=_TORQUE,
        ),
        Metric(
            "torque_max_Nm",
            "Nm",
            "max",
            "largest |T_L - T_r|",
            _surplus_peak,
            columns=_TORQUE,
        ),
        Metric(
            "torque_rms_pct",
            "%",
            "max",
            "RMS of T_L - T_r in % of the peak |T_r|",
            _torque_rms_pct,
            columns=_TORQUE,
        ),
        Metric(
            "torque_max_pct",
            "%",
            "max",
            "largest |T_L - T_r| in % of the peak |T_r|",
            _torque_max_pct,
            columns=_TORQUE,
        ),
        Metric(
            "position_rms_deg",
            "deg",
            "max",
            "RMS of theta_a - theta_cmd",
            lambda w, c: MetricValue(math.degrees(_position(w, c).rms)),
            columns=_ANGLE,
        ),
        Metric(
            "position_max_deg",
            "deg",
            "max",
            "largest |theta_a - theta_cmd|",
            _position_max_deg,
            columns=_ANGLE,
        ),
        Metric(
            "double_ten_gain_error_pct",
            "%",
            "max",
            "| |T_L/T_r| - 1 | at the torque reference's frequency",
            lambda w, c: MetricValue(100.0 * abs(abs(torque_response(w, c)) - 1.0)),
            columns=_TORQUE,
        ),
        Metric(
            "double_ten_phase_lag_deg",
            "deg",
            "max",
            "phase of T_L against T_r at the reference's frequency, lag or lead (its size: "
            "double-ten bounds both)",
            lambda w, c: MetricValue(abs(math.degrees(np.angle(torque_response(w, c))))),
            columns=_TORQUE,
        ),
        Metric(
            "rig_gain_error_pct",
            "%",
            "max",
            "|T_L/u| against the analytic locked-rig transfer function, in %",
            lambda w, c: MetricValue(100.0 * abs(abs(_rig_response_ratio(w, c)) - 1.0)),
            columns=(*_TORQUE, "u_applied_V"),
        ),
        Metric(
            "rig_phase_error_deg",
            "deg",
            "max",
            "phase of T_L/u against the analytic locked-rig transfer function",
            lambda w, c: MetricValue(abs(math.degrees(np.angle(_rig_response_ratio(w, c))))),
            columns=(*_TORQUE, "u_applied_V"),
        ),
        Metric(
            "surplus_peak_Nm",
            "Nm",
            "max",
            "largest |T_L - T_r| (surplus torque): torque_max_Nm's value, named for "
            "surplus-torque campaigns",
            _surplus_peak,
            columns=_TORQUE,
        ),
        Metric(
            "surplus_suppression_pct",
            "%",
            "min",
            "1 - surplus peak / the uncompensated loading motor's, in %",
            _suppression,
            columns=_TORQUE,
        ),
        Metric(
            "step_overshoot_pct",
            "%",
            "max",
            "actuator overshoot of a step command",
            _overshoot,
            columns=_ANGLE,
        ),
        Metric(
            "settling_time_s",
            "s",
            "max",
            "time to stay within 2 % of the step",
            _settling,
            columns=_ANGLE,
        ),
        Metric(
            "control_effort_rms_V",
            "V",
            "max",
            "RMS of the controller output u",
            lambda w, c: MetricValue(_rms(w.u_V.to_numpy())),
            columns=("time_s", "u_V"),
        ),
        Metric(
            "saturation_time_pct",
            "%",
            "max",
            "share of the window with the drive's voltage at its limit",
            _saturation,
            columns=("time_s", "v_q_V"),
        ),
        Metric(
            "voltage_limit_time_pct",
            "%",
            "max",
            "share of the window in which the amplifier's voltage limit clips its command",
            _voltage_limit_time,
            columns=("time_s", "voltage_limited"),
        ),
        Metric(
            "current_limit_time_pct",
            "%",
            "max",
            "share of the window in which the drive's current limit clips its command",
            _current_limit_time,
            columns=("time_s", "current_limited"),
        ),
        Metric(
            "current_rms_A",
            "A",
            "max",
            "RMS of the loading motor's q-axis current",
            lambda w, c: MetricValue(_rms(w.i_q_A.to_numpy())),
            columns=("time_s", "i_q_A"),
        ),
        Metric(
            "copper_loss_W",
            "W",
            "max",
            "mean copper loss R (i_q^2 + i_d^2) of the loading motor",
            _copper_loss,
            columns=("time_s", "i_q_A", "i_d_A"),
        ),
        Metric(
            "thermal_use_pct",
            "%",
            "max",
            "peak of the drive's I^2 t state in % of its continuous rating squared "
            "(100: the limit folds back to the continuous current)",
            _thermal_use,
            columns=("time_s", "i2t_rms_A"),
        ),
    ]
    + [
        Metric(
            f"baseline_excess_{unit}",
            unit,
            "max",
            f"a baseline criterion's value (written as `baseline:`, never as a metric): how "
            f"far a signal in {unit} goes outside its baseline's band, at worst",
            _baseline_excess,
        )
        for unit in BASELINE_UNITS
    ]
}


class MetricError(ValueError):
    """A metric registered inconsistently (a name taken, a sense or unit not known)."""


def register_metric(metric: Metric) -> Metric:
    """Add ``metric`` (a plug-in's) to :data:`METRICS`, so campaigns can name it: its name
    new and an identifier (unit last, like ``torque_bias_Nm``), its sense ``max`` or
    ``min``, its unit one a campaign's limit can be written in (``qualify.units.UNITS``),
    its ``columns`` None or a tuple of signal names."""
    where = f"metric {metric.name!r}"
    if not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", metric.name):
        raise MetricError(f"{where}: a name is letters, digits and _, from a letter")
    if metric.name in METRICS:
        raise MetricError(f"{where}: the name is taken")
    if metric.sense not in ("max", "min"):
        raise MetricError(f"{where}: sense {metric.sense!r}, expected 'max' or 'min'")
    if metric.unit not in UNITS:
        raise MetricError(f"{where}: unit {metric.unit!r}, expected one of {sorted(UNITS)}")
    if not callable(metric.compute):
        raise MetricError(f"{where}: compute is not a function of (window, context)")
    if metric.columns is not None and not (
        isinstance(metric.columns, tuple) and all(isinstance(c, str) for c in metric.columns)
    ):
        raise MetricError(f"{where}: columns {metric.columns!r}, expected a tuple of names or None")
    METRICS[metric.name] = metric
    return metric
