"""Baseline criteria: a run's signal against the same run of an accepted baseline.

The band around the baseline's signal x_b is Simulink Test's: at each of the
baseline's samples the tolerance is ``max(abs_tol, rel_tol * |x_b|)``, and a
time tolerance widens it over +-``time_tol_s``: the upper edge at t is the
largest ``x_b + tolerance`` of the baseline's samples within t +- time_tol_s,
the lower edge the smallest ``x_b - tolerance``. The run is judged at the
baseline's samples in the criterion's window (its own signal interpolated
linearly there: exact where the two share a sample time). The value is the
worst excess, how far outside the band the run's signal goes (0 inside it), in
the signal's unit, at the time of the first sample where it is largest; the
criterion passes when it is 0 (a limit of 0, a ``max`` metric).

Which baseline and which run of it are :mod:`qualify.baselines`' business; this
module only draws the band and measures the excess.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from qualify.evaluate.metrics import BASELINE_UNITS, EvaluationError, MetricValue

TIME_EPS_S = 1e-9  # sample times closer than this are one time (far below any sample period)


def signal_unit(signal: str) -> str | None:
    """The unit a signal column's name ends in (``torque_meas_Nm``: Nm), among the units a
    baseline criterion compares; None for a name without one (a flag, the Mach number)."""
    return next((u for u in BASELINE_UNITS if signal.endswith(f"_{u}")), None)


def baseline_metric(unit: str) -> str:
    """The metric holding a baseline criterion's worst excess in ``unit``."""
    return f"baseline_excess_{unit}"


@dataclass(frozen=True)
class BaselineBand:
    """The band a baseline's signal allows, at the baseline's sample times."""

    signal: str
    time_s: np.ndarray
    baseline: np.ndarray  # x_b
    lower: np.ndarray
    upper: np.ndarray

    def cut(self, start_s: float, end_s: float | None) -> BaselineBand:
        """The band at the samples with start_s <= t (< end_s), as a criterion's window
        cuts a signal table (:func:`qualify.evaluate.criteria.window`)."""
        first = int(np.searchsorted(self.time_s, start_s - 1e-12))
        last = (
            self.time_s.size if end_s is None else int(np.searchsorted(self.time_s, end_s - 1e-12))
        )
        part = slice(first, last)
        return BaselineBand(
            self.signal, self.time_s[part], self.baseline[part], self.lower[part], self.upper[part]
        )

    def excess(self, run: pd.DataFrame) -> MetricValue:
        """The worst excess of ``run[signal]`` (the run's signal table cut to the window the
        band was cut to) beyond the band, at the band's samples."""
        t_run = run.time_s.to_numpy()
        t = self.time_s
        first, last = float(t_run[0]), float(t_run[-1])
        inside = (t >= first - TIME_EPS_S) & (t <= last + TIME_EPS_S)
        if np.count_nonzero(inside) < 2:
            raise EvaluationError(
                f"the baseline's {self.signal} has fewer than 2 samples in the window"
            )
        step = max(float(t[1] - t[0]), float(t_run[1] - t_run[0])) + TIME_EPS_S
        if abs(t[0] - first) > step or abs(t[-1] - last) > step:
            raise EvaluationError(
                f"the window holds the run's samples from {first:g} to {last:g} s and its "
                f"baseline's from {t[0]:g} to {t[-1]:g} s: the two differ in length"
            )
        x = np.interp(t[inside], t_run, run[self.signal].to_numpy())
        outside = np.maximum(np.maximum(x - self.upper[inside], self.lower[inside] - x), 0.0)
        if not np.isfinite(outside).all():
            raise EvaluationError(f"{self.signal} or its baseline is not a number in the window")
        worst = int(np.argmax(outside))
        value = float(outside[worst])
        return MetricValue(value, float(t[inside][worst]) if value > 0.0 else None)


def band(
    signal: str,
    time_s: np.ndarray,
    values: np.ndarray,
    abs_tol: float,
    rel_tol: float,
    time_tol_s: float,
) -> BaselineBand:
    """The band around a baseline's signal ``values`` sampled at ``time_s`` (increasing):
    ``max(abs_tol, rel_tol |x_b|)`` about each sample, widened over +-``time_tol_s``."""
    tolerance = np.maximum(abs_tol, rel_tol * np.abs(values))
    upper, lower = values + tolerance, values - tolerance
    if time_tol_s > 0.0:
        starts = np.searchsorted(time_s, time_s - time_tol_s - TIME_EPS_S)
        stops = np.searchsorted(time_s, time_s + time_tol_s + TIME_EPS_S)
        upper = _over_windows(np.maximum, upper, starts, stops)
        lower = _over_windows(np.minimum, lower, starts, stops)
    return BaselineBand(signal, time_s, values, lower, upper)


def _over_windows(
    reduce: np.ufunc, values: np.ndarray, starts: np.ndarray, stops: np.ndarray
) -> np.ndarray:
    """``reduce`` over ``values[starts[i]:stops[i]]`` for each i (every window holds at
    least its own sample): reduceat over the interleaved bounds, the odd ones discarded."""
    # a stop may be len(values), and reduceat takes indices below its array's length: one
    # more value, never in a window (a window that reached it would be nan)
    padded = np.append(values, np.nan)
    bounds = np.column_stack([starts, stops]).ravel()
    return reduce.reduceat(padded, bounds)[::2]
