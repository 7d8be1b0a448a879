"""Criteria: a metric over an evaluation window, against a limit, with a margin and a verdict.

The metrics themselves (what each computes, its unit and sense) are in
``qualify.evaluate.metrics``; this module cuts the window, judges the value
against the limit and combines verdicts. The margin is how far inside the
limit the value is (negative: outside), in the metric's unit.
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from qualify.evaluate.metrics import (
    MEASURED,
    METRICS,
    EvaluationError,
    RunContext,
    torque_response,
)

PASS, FAIL, ERROR = "pass", "fail", "error"
_SEVERITY = {PASS: 0, FAIL: 1, ERROR: 2}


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
    first = int(np.searchsorted(t, start_s - 1e-12))  # the first sample at or after start_s
    last = t.size if end_s is None else int(np.searchsorted(t, end_s - 1e-12))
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
        # +inf of a max metric (-inf of a min one) is beyond any limit; nan is no value
        beyond = value == (math.inf if metric.sense == "max" else -math.inf)
        verdict = FAIL if beyond else ERROR
        spelled = {math.inf: "+∞", -math.inf: "-∞"}.get(value, "not a number")
        return without_value(
            verdict, result.note or f"the {metric_name} is {spelled}", result.time_s
        )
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


def frequency_response(
    criteria: list[dict], signals: pd.DataFrame, context: RunContext
) -> dict | None:
    """A run's T_L/T_r at its sinusoidal torque reference's frequency, as gain and phase,
    over the window and reading of its first double-ten criterion (the whole run, measured,
    without one); None for a run without a sinusoidal torque reference, or where the ratio
    cannot be computed."""
    if context.reference_frequency_Hz is None:
        return None
    double_ten = [k for k in criteria if k["metric"].startswith("double_ten")]
    start_s, end_s, reading = (
        (double_ten[0]["start_s"], double_ten[0]["end_s"], double_ten[0]["reading"])
        if double_ten
        else (0.0, None, MEASURED)
    )
    try:
        ratio = torque_response(window(signals, start_s, end_s), replace(context, reading=reading))
    except (EvaluationError, ZeroDivisionError):
        return None
    if not cmath.isfinite(ratio):
        return None
    return {
        "frequency_Hz": context.reference_frequency_Hz,
        "gain": abs(ratio),
        "phase_deg": math.degrees(math.atan2(ratio.imag, ratio.real)),
        "window_s": [start_s, end_s],
        "reading": reading,
    }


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
