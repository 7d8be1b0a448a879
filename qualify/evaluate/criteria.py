"""Criteria: a metric over an evaluation window, against a limit, with a margin and a verdict.

Every metric has a unit and a sense: ``max`` metrics pass when value <= limit
(errors, peaks, times), ``min`` metrics when value >= limit (suppression).
The margin is how far inside the limit the value is (negative: outside), in
the metric's unit.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
import pandas as pd

from qualify.evaluate.metrics import TrackingError, phasor, tracking_error

PASS, FAIL, ERROR = "pass", "fail", "error"
MEASURED, TRUE = "measured", "true"
# the columns a criterion reads for the actual torque and actuator angle
READINGS: dict[str, dict[str, str]] = {
    MEASURED: {"torque": "torque_meas_Nm", "angle": "theta_a_meas_rad"},
    TRUE: {"torque": "torque_load_Nm", "angle": "theta_a_rad"},
}
_SEVERITY = {PASS: 0, FAIL: 1, ERROR: 2}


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
    """A named metric: unit, sense of its limit, meaning, computation."""

    name: str
    unit: str
    sense: Literal["max", "min"]
    description: str
    compute: Compute = field(repr=False)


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


def _torque_response(w: pd.DataFrame, ctx: RunContext) -> complex:
    if ctx.reference_frequency_Hz is None:
        raise EvaluationError("double-ten metrics need a sinusoidal torque_reference")
    t = w.time_s.to_numpy()
    f, reject = ctx.reference_frequency_Hz, ctx.reject_Hz
    return phasor(t, w[ctx.column("torque")].to_numpy(), f, reject) / phasor(
        t, w.torque_ref_Nm.to_numpy(), f, reject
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
    measured = phasor(t, torque, f) / phasor(t, w.u_applied_V.to_numpy(), f)
    expected = ctx.analytic_torque_per_volt
    if ctx.reading == MEASURED:
        expected *= ctx.sensor_response
    return measured / expected


def _step(w: pd.DataFrame, ctx: RunContext) -> tuple[np.ndarray, float, float]:
    angle = w[ctx.column("angle")].to_numpy()
    start, final = float(angle[0]), float(w.theta_cmd_rad.iloc[-1])
    if final == start:
        raise EvaluationError("no step in the window: the command ends where the angle starts")
    return angle, start, final


def _overshoot(w: pd.DataFrame, ctx: RunContext) -> MetricValue:
    angle, start, final = _step(w, ctx)
    direction = math.copysign(1.0, final - start)
    beyond = (angle - final) * direction
    i = int(np.argmax(beyond))
    return MetricValue(max(0.0, 100.0 * beyond[i] / abs(final - start)), float(w.time_s.iloc[i]))


def _settling(w: pd.DataFrame, ctx: RunContext) -> MetricValue:
    angle, start, final = _step(w, ctx)
    outside = np.flatnonzero(np.abs(angle - final) > 0.02 * abs(final - start))
    t = w.time_s.to_numpy()
    if outside.size == 0:
        return MetricValue(0.0, float(t[0]))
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
    return MetricValue(100.0 * float(np.mean(w[flag].to_numpy() > 0.5)))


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


METRICS: dict[str, Metric] = {
    m.name: m
    for m in [
        Metric(
            "torque_rms_Nm",
            "Nm",
            "max",
            "RMS of T_L - T_r",
            lambda w, c: MetricValue(_torque(w, c).rms),
        ),
        Metric(
            "torque_max_Nm",
            "Nm",
            "max",
            "largest |T_L - T_r|",
            _surplus_peak,
        ),
        Metric(
            "torque_rms_pct",
            "%",
            "max",
            "RMS of T_L - T_r in % of the peak |T_r|",
            _torque_rms_pct,
        ),
        Metric(
            "torque_max_pct",
            "%",
            "max",
            "largest |T_L - T_r| in % of the peak |T_r|",
            _torque_max_pct,
        ),
        Metric(
            "position_rms_deg",
            "deg",
            "max",
            "RMS of theta_a - theta_cmd",
            lambda w, c: MetricValue(math.degrees(_position(w, c).rms)),
        ),
        Metric(
            "position_max_deg",
            "deg",
            "max",
            "largest |theta_a - theta_cmd|",
            _position_max_deg,
        ),
        Metric(
            "double_ten_gain_error_pct",
            "%",
            "max",
            "| |T_L/T_r| - 1 | at the torque reference's frequency",
            lambda w, c: MetricValue(100.0 * abs(abs(_torque_response(w, c)) - 1.0)),
        ),
        Metric(
            "double_ten_phase_lag_deg",
            "deg",
            "max",
            "phase lag of T_L behind T_r at the reference's frequency",
            lambda w, c: MetricValue(-math.degrees(np.angle(_torque_response(w, c)))),
        ),
        Metric(
            "rig_gain_error_pct",
            "%",
            "max",
            "|T_L/u| against the analytic locked-rig transfer function, in %",
            lambda w, c: MetricValue(100.0 * abs(abs(_rig_response_ratio(w, c)) - 1.0)),
        ),
        Metric(
            "rig_phase_error_deg",
            "deg",
            "max",
            "phase of T_L/u against the analytic locked-rig transfer function",
            lambda w, c: MetricValue(abs(math.degrees(np.angle(_rig_response_ratio(w, c))))),
        ),
        Metric(
            "surplus_peak_Nm", "Nm", "max", "largest |T_L - T_r| (surplus torque)", _surplus_peak
        ),
        Metric(
            "surplus_suppression_pct",
            "%",
            "min",
            "1 - surplus peak / the uncompensated loading motor's, in %",
            _suppression,
        ),
        Metric(
            "step_overshoot_pct", "%", "max", "actuator overshoot of a step command", _overshoot
        ),
        Metric("settling_time_s", "s", "max", "time to stay within 2 % of the step", _settling),
        Metric(
            "control_effort_rms_V",
            "V",
            "max",
            "RMS of the controller output u",
            lambda w, c: MetricValue(_rms(w.u_V.to_numpy())),
        ),
        Metric(
            "saturation_time_pct",
            "%",
            "max",
            "share of the window with the drive's voltage at its limit",
            _saturation,
        ),
        Metric(
            "voltage_limit_time_pct",
            "%",
            "max",
            "share of the window in which the amplifier's voltage limit clips its command",
            _voltage_limit_time,
        ),
        Metric(
            "current_limit_time_pct",
            "%",
            "max",
            "share of the window in which the drive's current limit clips its command",
            _current_limit_time,
        ),
        Metric(
            "current_rms_A",
            "A",
            "max",
            "RMS of the loading motor's q-axis current",
            lambda w, c: MetricValue(_rms(w.i_q_A.to_numpy())),
        ),
        Metric(
            "copper_loss_W",
            "W",
            "max",
            "mean copper loss R (i_q^2 + i_d^2) of the loading motor",
            _copper_loss,
        ),
        Metric(
            "thermal_use_pct",
            "%",
            "max",
            "peak of the drive's I^2 t state in % of its continuous rating squared "
            "(100: the limit folds back to the continuous current)",
            _thermal_use,
        ),
    ]
}


@dataclass(frozen=True)
class CriterionResult:
    """One criterion evaluated on one run."""

    id: str
    metric: str
    unit: str
    limit: float
    value: float | None
    margin: float | None
    verdict: str
    time_s: float | None = None
    message: str = ""
    reading: str = MEASURED

    def as_dict(self) -> dict:
        """JSON-ready form."""
        return {
            "id": self.id,
            "metric": self.metric,
            "unit": self.unit,
            "limit": self.limit,
            "value": self.value,
            "margin": self.margin,
            "verdict": self.verdict,
            "time_s": self.time_s,
            "message": self.message,
            "reading": self.reading,
        }


def window(signals: pd.DataFrame, start_s: float, end_s: float | None) -> pd.DataFrame:
    """Rows with start_s <= t (< end_s): a view, as time increases along the table."""
    t = signals.time_s.to_numpy()
    first = int(np.searchsorted(t, start_s - 1e-12, side="left"))
    last = t.size if end_s is None else int(np.searchsorted(t, end_s - 1e-12, side="left"))
    selected = signals.iloc[first:last]
    if len(selected) < 2:
        end = "the end" if end_s is None else f"{end_s:g} s"
        raise EvaluationError(f"the window from {start_s:g} s to {end} holds fewer than 2 samples")
    return selected


def evaluate(
    criterion_id: str,
    metric_name: str,
    limit: float,
    start_s: float,
    end_s: float | None,
    signals: pd.DataFrame,
    context: RunContext,
    reading: str = MEASURED,
) -> CriterionResult:
    """Evaluate one criterion on the readings (``measured``) or the true values (``true``);
    a metric that cannot be computed gives an ``error`` verdict."""
    metric = METRICS[metric_name]
    context = replace(context, reading=reading)

    def without_value(verdict: str, message: str, time_s: float | None = None) -> CriterionResult:
        return CriterionResult(
            criterion_id,
            metric_name,
            metric.unit,
            limit,
            None,
            None,
            verdict,
            time_s,
            message,
            reading,
        )

    try:
        result = metric.compute(window(signals, start_s, end_s), context)
    except EvaluationError as exc:
        return without_value(ERROR, str(exc))
    value = result.value
    if not math.isfinite(value):  # stored as null with the reason: results are strict JSON
        beyond = (value > 0) == (metric.sense == "max")  # +inf of a max metric, -inf of a min
        verdict = FAIL if beyond and not math.isnan(value) else ERROR
        return without_value(verdict, result.note or f"the {metric_name} is {value}", result.time_s)
    margin, verdict = judge_value(metric_name, limit, value)
    return CriterionResult(
        criterion_id,
        metric_name,
        metric.unit,
        limit,
        value,
        margin,
        verdict,
        result.time_s,
        reading=reading,
    )


def judge_value(metric_name: str, limit: float, value: float) -> tuple[float, str]:
    """(margin, verdict) of a finite metric value against its limit: the margin is how far
    inside the limit the value is, in the metric's unit; pass when it is >= 0."""
    sense = METRICS[metric_name].sense
    margin = limit - value if sense == "max" else value - limit
    return margin, PASS if margin >= 0 else FAIL


def verdicts_hold(record: dict, criteria: list[dict]) -> bool:
    """Whether a stored run record's verdicts follow from its values under ``criteria``
    (the run's specification's): a verdict edited by hand, or a record of another shape,
    does not hold."""
    results = record.get("criteria")
    if not isinstance(results, list) or [
        r.get("id") if isinstance(r, dict) else None for r in results
    ] != [k["id"] for k in criteria]:
        return False
    for result, k in zip(results, criteria, strict=True):
        value, verdict = result.get("value"), result.get("verdict")
        if result.get("limit") != k["limit"] or result.get("metric") != k["metric"]:
            return False
        if isinstance(value, bool) or not isinstance(value, int | float):
            if value is not None or verdict not in (FAIL, ERROR):
                return False
        elif (result.get("margin"), verdict) != judge_value(k["metric"], k["limit"], value):
            return False
    verdicts = [r["verdict"] for r in results]
    return record.get("verdict") == (ERROR if record.get("error") else worst_verdict(verdicts))


def not_evaluated(criteria: list[dict], reason: str) -> list[dict]:
    """The results of criteria that could not be evaluated (the run did not complete):
    each ``error``, with the reason."""
    return [
        CriterionResult(
            k["id"],
            k["metric"],
            METRICS[k["metric"]].unit,
            k["limit"],
            None,
            None,
            ERROR,
            message=f"not evaluated: {reason}",
            reading=k.get("reading", MEASURED),
        ).as_dict()
        for k in criteria
    ]


def worst_verdict(verdicts: list[str]) -> str:
    """error > fail > pass; pass for an empty list."""
    return max(verdicts, key=_SEVERITY.__getitem__, default=PASS)
