"""Runs that record the tracking signals alone: the same numbers as a run recording every
signal, and only where nothing else is read (the metrics' declared columns)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from qualify.control import AdaptiveFuzzySlidingMode, OpenLoop, SlidingMode
from qualify.errors import ParameterError
from qualify.evaluate.metrics import METRICS, EvaluationError, Metric, RunContext
from qualify.profiles import SineProfile
from qualify.rig import Rig
from qualify.run.keep import Detail
from qualify.run.worker import _flight, records_tracking_only
from qualify.sim import Scenario, SimOptions, simulate
from qualify.sim.signals import SIGNAL_NAMES, TRACKING_SIGNALS
from qualify.sinks import envelopes
from qualify.studies.case_study import case_study_scenario

CASE = dataclasses.replace(case_study_scenario(), duration_s=2.0)  # the manoeuvre from 0.8 s
SINE = SineProfile(amplitude_deg=3.0, frequency_Hz=4.0)
CONFIGURATIONS = {
    "coupled AFSMC": (Rig(), AdaptiveFuzzySlidingMode(), CASE),
    "prescribed SMC": (Rig(), SlidingMode(), dataclasses.replace(CASE, actuator="prescribed")),
    "locked, open loop": (Rig(), OpenLoop(), Scenario(0.2, "locked", profile=SINE)),
}


@pytest.mark.parametrize("name", list(CONFIGURATIONS))
def test_a_run_recording_the_tracking_signals_gives_them_bit_for_bit(name: str) -> None:
    rig, controller, scenario = CONFIGURATIONS[name]
    every = simulate(rig, controller, scenario, SimOptions(seed=5))
    tracking = simulate(rig, controller, scenario, SimOptions(seed=5, signals="tracking"))
    assert list(tracking.signals.columns) == list(TRACKING_SIGNALS)
    assert list(every.signals.columns[: len(SIGNAL_NAMES)]) == list(SIGNAL_NAMES)
    for column in TRACKING_SIGNALS:
        assert np.array_equal(tracking.signals[column], every.signals[column]), column
    assert tracking.energy == every.energy and tracking.substeps == every.substeps
    assert np.array_equal(tracking.controller_state, every.controller_state)


def test_what_to_record_is_all_or_tracking() -> None:
    with pytest.raises(ParameterError, match=r"options\.signals: expected all or tracking"):
        simulate(Rig(), OpenLoop(), Scenario(0.01, "locked"), SimOptions(signals="some"))


@pytest.fixture(scope="module")
def table():
    """Every signal of a short coupled run with a sinusoidal command and torque."""
    return simulate(Rig(), AdaptiveFuzzySlidingMode(), CASE, SimOptions(seed=2)).signals


CONTEXT = RunContext(
    reference_frequency_Hz=2.0,
    baseline_surplus_peak_Nm=5.0,
    voltage_limit_V=20.0,
    continuous_current_A=3.0,
    resistance_ohm=0.5,
    open_loop_frequency_Hz=2.0,
    analytic_torque_per_volt=2.0 + 0.5j,
)


def _outcome(metric: Metric, signals, reading: str):
    try:
        return metric.compute(signals, dataclasses.replace(CONTEXT, reading=reading))
    except EvaluationError as exc:
        return f"EvaluationError: {exc}"


@pytest.mark.parametrize(
    "name", [name for name, metric in METRICS.items() if metric.columns is not None]
)
@pytest.mark.parametrize("reading", ["measured", "true"])
def test_a_metric_reads_only_the_columns_it_declares(table, name: str, reading: str) -> None:
    """On a table of its declared columns alone a metric gives what it gives on every signal
    (a column it reads but does not declare raises KeyError here)."""
    metric = METRICS[name]
    assert set(metric.columns) <= set(table.columns), metric.columns
    alone = table[list(metric.columns)]
    assert _outcome(metric, alone, reading) == _outcome(metric, table, reading)


def test_the_tracking_metrics_envelopes_and_flight_conditions_need_no_other_signal(
    table,
) -> None:
    tracked = set(TRACKING_SIGNALS)
    assert {
        name for name, m in METRICS.items() if m.columns is not None and set(m.columns) <= tracked
    } >= {
        "torque_rms_pct",
        "torque_max_pct",
        "torque_max_Nm",
        "position_max_deg",
        "position_rms_deg",
        "double_ten_gain_error_pct",
        "surplus_suppression_pct",
    }
    alone = table[list(TRACKING_SIGNALS)]
    bins = envelopes.contribution(alone, 50)
    assert np.array_equal(bins, envelopes.contribution(table, 50), equal_nan=True)
    flight, expected = _flight(CASE, alone), _flight(CASE, table)
    assert flight.keys() == expected.keys()
    assert all(np.array_equal(flight[k], expected[k], equal_nan=True) for k in flight)


def _data(*metrics: str, baseline: str | None = None) -> dict:
    criteria = [{"id": f"C{i}", "metric": m, "baseline": None} for i, m in enumerate(metrics)]
    if baseline:
        criteria[0]["baseline"] = baseline
    return {"criteria": criteria}


def test_a_run_records_the_tracking_signals_alone_only_when_nothing_else_is_read() -> None:
    summary = Detail(False, if_failed=True)
    assert records_tracking_only(_data("torque_rms_pct", "position_max_deg"), summary)
    assert records_tracking_only(_data(), summary)
    assert not records_tracking_only(_data("torque_rms_pct"), Detail(True))  # it keeps detail
    assert not records_tracking_only(_data("torque_rms_pct"), Detail(False, True, 10))  # stores
    assert not records_tracking_only(_data("torque_rms_pct", "current_rms_A"), summary)
    assert not records_tracking_only(_data("rig_gain_error_pct"), summary)  # u_applied_V
    assert not records_tracking_only(_data("baseline_excess_Nm"), summary)  # any signal
    assert not records_tracking_only(_data("torque_max_Nm", baseline="accepted"), summary)
