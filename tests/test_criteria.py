"""Metrics and criteria on constructed signals whose answers are known in closed form."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from qualify.campaign.quantities import QuantityError, to_unit
from qualify.cli import main
from qualify.evaluate.criteria import evaluate, frequency_response
from qualify.evaluate.metrics import METRICS, RunContext

T = np.arange(0, 2.0, 1e-3)


def frame(**columns: np.ndarray) -> pd.DataFrame:
    base = {
        name: np.zeros_like(T)
        for name in (
            "torque_load_Nm",
            "torque_ref_Nm",
            "theta_a_rad",
            "theta_cmd_rad",
            "u_V",
            "u_applied_V",
            "v_q_V",
        )
    }
    return pd.DataFrame({"time_s": T, **base, **columns})


NO_CONTEXT = RunContext()


def value(
    metric: str, signals: pd.DataFrame, context: RunContext = NO_CONTEXT, reading: str = "true"
) -> float:
    return evaluate("X", metric, 1.0, 0.0, None, signals, context, reading).value


def test_criteria_judge_the_readings_unless_asked_for_the_true_values() -> None:
    """The flange reads 0.3 Nm high and the encoder 0.2 deg high: a measured criterion sees
    the readings, a true one the plant."""
    reference = 50 * np.sin(2 * np.pi * 2 * T)
    command = np.full_like(T, 0.1)
    signals = frame(
        torque_ref_Nm=reference,
        torque_load_Nm=reference,
        torque_meas_Nm=reference + 0.3,
        theta_cmd_rad=command,
        theta_a_rad=command,
        theta_a_meas_rad=command + math.radians(0.2),
    )
    assert value("torque_max_Nm", signals, reading="measured") == pytest.approx(0.3)
    assert value("torque_max_Nm", signals, reading="true") == 0.0
    assert value("position_max_deg", signals, reading="measured") == pytest.approx(0.2)
    assert value("position_rms_deg", signals, reading="true") == 0.0
    result = evaluate("X", "torque_max_Nm", 1.0, 0.0, None, signals, NO_CONTEXT)
    assert result.reading == "measured" and result.as_dict()["reading"] == "measured"


def test_tracking_metrics_of_a_sinusoidal_error() -> None:
    reference = 50 * np.sin(2 * np.pi * 2 * T)
    signals = frame(
        torque_ref_Nm=reference, torque_load_Nm=reference + 0.4 * np.sin(2 * np.pi * 5 * T)
    )
    assert value("torque_rms_Nm", signals) == pytest.approx(0.4 / math.sqrt(2), rel=1e-3)
    assert value("torque_max_Nm", signals) == pytest.approx(0.4, rel=1e-4)
    assert value("torque_rms_pct", signals) == pytest.approx(
        100 * 0.4 / math.sqrt(2) / 50, rel=1e-3
    )
    assert value("torque_max_pct", signals) == pytest.approx(100 * 0.4 / 50, rel=1e-3)
    signals = frame(
        theta_cmd_rad=np.full_like(T, 0.1), theta_a_rad=np.full_like(T, 0.1 + math.radians(0.3))
    )
    assert value("position_rms_deg", signals) == pytest.approx(0.3)
    assert value("position_max_deg", signals) == pytest.approx(0.3)


def test_step_overshoot_and_settling_of_a_second_order_response() -> None:
    zeta, wn = 0.5, 2 * np.pi * 5
    wd = wn * math.sqrt(1 - zeta**2)
    response = 1 - np.exp(-zeta * wn * T) * (
        np.cos(wd * T) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * T)
    )
    signals = frame(theta_cmd_rad=np.full_like(T, 0.05), theta_a_rad=0.05 * response)
    expected_overshoot = 100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))  # 16.3 %
    assert value("step_overshoot_pct", signals) == pytest.approx(expected_overshoot, rel=2e-3)
    settled = value("settling_time_s", signals)
    late = settled <= T
    assert np.all(np.abs(response[late] - 1) <= 0.02)  # inside the band from then on
    assert np.abs(response[settled > T][-1] - 1) > 0.02  # and outside it just before
    assert 0.9 * 4 / (zeta * wn) < settled < 1.1 * 4 / (zeta * wn)  # the 2 % rule of thumb


def test_double_ten_metrics_of_a_known_response() -> None:
    f = 10.0
    reference = 10 * np.sin(2 * np.pi * f * T)
    lagged = 9.5 * np.sin(2 * np.pi * f * T - math.radians(7.0))
    signals = frame(torque_ref_Nm=reference, torque_load_Nm=lagged)
    context = RunContext(reference_frequency_Hz=f)
    assert value("double_ten_gain_error_pct", signals, context) == pytest.approx(5.0, rel=1e-6)
    assert value("double_ten_phase_lag_deg", signals, context) == pytest.approx(7.0, rel=1e-6)


def test_a_runs_frequency_response_is_taken_over_its_double_ten_window() -> None:
    """Gain 0.95 and 7 deg of lag after 1 s, gain 0.5 before: the response stored with the
    run's results is the double-ten criterion's (its window and reading), the whole run as
    measured without one, and none without a sinusoidal torque reference."""
    f = 10.0
    reference = 10 * np.sin(2 * np.pi * f * T)
    settled = 9.5 * np.sin(2 * np.pi * f * T - math.radians(7.0))
    signals = frame(
        torque_ref_Nm=reference,
        torque_load_Nm=np.where(T >= 1.0, settled, 0.5 * reference),
        torque_meas_Nm=reference,
    )
    context = RunContext(reference_frequency_Hz=f)
    double_ten = {"metric": "double_ten_phase_lag_deg", "start_s": 1.0, "end_s": None}
    response = frequency_response(
        [{"metric": "torque_rms_pct"}, {**double_ten, "reading": "true"}], signals, context
    )
    assert response["frequency_Hz"] == f
    assert response["gain"] == pytest.approx(0.95, rel=1e-9)
    assert response["phase_deg"] == pytest.approx(-7.0, rel=1e-9)
    assert (response["window_s"], response["reading"]) == ([1.0, None], "true")
    measured = frequency_response([], signals, context)
    assert measured["gain"] == pytest.approx(1.0, rel=1e-9)
    assert (measured["window_s"], measured["reading"]) == ([0.0, None], "measured")
    assert frequency_response([], signals, NO_CONTEXT) is None
    silent = frame(torque_ref_Nm=np.zeros_like(T), torque_meas_Nm=reference)
    assert frequency_response([], silent, context) is None  # no reference to divide by


def test_suppression_effort_and_saturation() -> None:
    signals = frame(
        torque_load_Nm=0.2 * np.sin(2 * np.pi * T),
        u_V=np.where(T < 0.5, 30.0, 3.0),
        v_q_V=np.where(T < 0.5, 300.0, 30.0),
    )
    context = RunContext(baseline_surplus_peak_Nm=8.0, voltage_limit_V=300.0)
    assert value("surplus_peak_Nm", signals) == pytest.approx(0.2, rel=1e-4)
    assert value("surplus_suppression_pct", signals, context) == pytest.approx(
        100 * (1 - 0.2 / 8), rel=1e-4
    )
    assert value("saturation_time_pct", signals, context) == pytest.approx(25.0)
    assert value("control_effort_rms_V", signals) == pytest.approx(math.sqrt(0.25 * 900 + 0.75 * 9))


def test_margins_and_senses() -> None:
    signals = frame(torque_load_Nm=np.full_like(T, 0.3))
    upper = evaluate("A", "torque_max_Nm", 0.5, 0, None, signals, RunContext(), "true")
    assert upper.verdict == "pass" and upper.margin == pytest.approx(0.2)
    tight = evaluate("A", "torque_max_Nm", 0.25, 0, None, signals, RunContext(), "true")
    assert tight.verdict == "fail" and tight.margin == pytest.approx(-0.05)
    context = RunContext(baseline_surplus_peak_Nm=1.0)
    lower = evaluate("B", "surplus_suppression_pct", 95.0, 0, None, signals, context, "true")
    assert METRICS["surplus_suppression_pct"].sense == "min"
    assert lower.verdict == "fail" and lower.margin == pytest.approx(70.0 - 95.0)
    unusable = evaluate("C", "torque_rms_pct", 1.0, 0, None, frame(), RunContext(), "true")
    assert unusable.verdict == "error" and "zero" in unusable.message


def test_quantities_convert_between_units() -> None:
    assert to_unit(2.5, "Nm") == 2.5
    assert to_unit("250 mNm", "Nm") == pytest.approx(0.25)
    assert to_unit("0.01 rad", "deg") == pytest.approx(math.degrees(0.01))
    assert to_unit("5 mrad", "deg") == pytest.approx(math.degrees(0.005))
    assert to_unit("1.5e-1 %", "%") == pytest.approx(0.15)
    for bad in ("ten", "1 Nm", True, float("nan"), "2 parsecs"):
        with pytest.raises(QuantityError):
            to_unit(bad, "deg")


def test_a_diverging_run_is_an_error_and_the_others_go_on(tmp_path: Path, capsys) -> None:
    """A current loop too fast for one RK4 step per period: that run errors with its diagnosis."""
    campaign = tmp_path / "diverge.yaml"
    campaign.write_text(
        "campaign: {name: diverge}\n"
        "actuator: locked\n"
        "simulation: {duration_s: 0.2, substeps: 1}\n"
        "rig: {set: {loading_motor.current_loop: {enabled: true}}}\n"
        "controllers: {ol: {type: open_loop, amplitude_V: 1.0, frequency_Hz: 5.0}}\n"
        "criteria: [{id: C, metric: control_effort_rms_V, limit: 5}]\n"
        "matrix: {rig.loading_motor.current_loop.bandwidth_Hz: [1000, 20000]}\n"
    )
    status = main(["run", str(campaign), "--out", str(tmp_path / "out"), "--jobs", "1"])
    document = json.loads((tmp_path / "out" / "diverge" / "results.json").read_text())
    verdicts = {r["id"]: (r["verdict"], r["error"]) for r in document["runs"]}
    assert verdicts["bandwidth_Hz=1000"][0] == "pass"
    verdict, diagnosis = verdicts["bandwidth_Hz=20000"]
    assert verdict == "error" and "outside RK4's stability region" in diagnosis
    assert document["verdict"] == "error" and status == 1
    errored = next(r for r in document["runs"] if r["verdict"] == "error")
    assert [(c["id"], c["verdict"]) for c in errored["criteria"]] == [("C", "error")]
    assert document["statistics"][0]["verdict"] == "error"  # not fail: it was not judged
    page = (tmp_path / "out" / "diverge" / "index.html").read_text()
    assert "ERROR: 1 of 2 run(s) did not complete" in page
    deviations = page[page.index('id="deviations"') : page.index('id="configuration"')]
    assert "bandwidth_Hz=20000" in deviations and "stability region" in deviations


def test_drive_metrics_of_known_currents_and_limit_flags() -> None:
    """i_q = 10 sin: RMS 10/sqrt(2); i_d = 2: copper loss R (50 + 4); flags set on a fifth."""
    i_q = 10 * np.sin(2 * np.pi * 5 * T)
    flag = (T < 0.4).astype(float)
    rms = np.full_like(T, 6.0)
    rms[1500] = 9.0
    signals = frame(
        i_q_A=i_q,
        i_d_A=np.full_like(T, 2.0),
        current_limited=flag,
        voltage_limited=1.0 - flag,
        i2t_rms_A=rms,
    )
    context = RunContext(resistance_ohm=7.5, continuous_current_A=12.0)
    assert value("current_rms_A", signals) == pytest.approx(10 / math.sqrt(2), rel=1e-9)
    assert value("copper_loss_W", signals, context) == pytest.approx(7.5 * (50 + 4), rel=1e-9)
    assert value("current_limit_time_pct", signals) == pytest.approx(20.0)
    assert value("voltage_limit_time_pct", signals) == pytest.approx(80.0)
    use = evaluate("X", "thermal_use_pct", 100.0, 0.0, None, signals, context)
    assert use.value == pytest.approx(100 * (9 / 12) ** 2) and use.time_s == pytest.approx(1.5)
