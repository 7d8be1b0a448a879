"""The verdict layer against closed forms: yields and their confidence bounds, campaign
verdicts, statistics, criteria on values that are not numbers."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
from scipy.stats import binom

from qualify.evaluate.criteria import ERROR, FAIL, PASS, evaluate, not_evaluated
from qualify.evaluate.metrics import (
    RunContext,
    meets_double_ten,
    peak_abs,
    position_tracking,
    torque_tracking,
    tracking_error,
)
from qualify.evaluate.statistics import (
    LOWER_BOUND,
    OBSERVED,
    campaign_verdict,
    criterion_statistics,
    verdict_reasons,
    yield_lower_bound,
)


def criterion(**fields) -> dict:
    return {"id": "TT-1", "metric": "torque_rms_Nm", "limit": 1.0, **fields}


def runs_with(values: list[float], limit: float = 1.0, metric: str = "torque_rms_Nm") -> list:
    """One run record per value, each judged against ``limit`` for a max-sense metric."""
    return [
        {
            "id": f"r{i:03d}",
            "verdict": PASS if v <= limit else FAIL,
            "criteria": [
                {
                    "id": "TT-1",
                    "value": v,
                    "verdict": PASS if v <= limit else FAIL,
                    "metric": metric,
                }
            ],
        }
        for i, v in enumerate(values)
    ]


@pytest.mark.parametrize("n", [1, 5, 40, 300])
@pytest.mark.parametrize("confidence", [0.9, 0.95, 0.99])
def test_every_run_passing_bounds_the_yield_at_alpha_to_the_one_over_n(n, confidence) -> None:
    assert yield_lower_bound(n, n, confidence) == pytest.approx((1 - confidence) ** (1 / n))


@pytest.mark.parametrize(("passed", "n"), [(1, 10), (39, 40), (30, 40), (95, 120), (7, 7)])
def test_the_bound_is_the_yield_whose_chance_of_that_many_passes_is_one_minus_confidence(
    passed, n
) -> None:
    bound = yield_lower_bound(passed, n, 0.95)
    assert binom.sf(passed - 1, n, bound) == pytest.approx(0.05, rel=1e-6)  # P(X >= k | p)
    assert bound < passed / n


def test_one_failure_in_forty_runs_bounds_the_yield_well_below_the_observed() -> None:
    bound = yield_lower_bound(39, 40, 0.95)
    assert 39 / 40 == 0.975
    assert bound == pytest.approx(0.8868, abs=1e-4)  # docs/campaigns.md and docs/reports.md
    assert yield_lower_bound(0, 40, 0.95) == 0.0
    with pytest.raises(ValueError):
        yield_lower_bound(41, 40, 0.95)


def test_min_yield_is_judged_on_the_observed_yield_or_on_its_bound() -> None:
    values = [0.5] * 39 + [2.0]  # 39 of 40 pass: 97.5 %, bound 88.7 % at 95 %
    observed = criterion_statistics(criterion(min_yield_pct=95.0), runs_with(values))
    assert (observed["yield_pct"], observed["verdict"], observed["judged_on"]) == (
        97.5,
        PASS,
        OBSERVED,
    )
    bounded = criterion_statistics(
        criterion(min_yield_pct=95.0, yield_confidence=0.95), runs_with(values)
    )
    assert (bounded["verdict"], bounded["judged_on"]) == (FAIL, LOWER_BOUND)
    assert bounded["yield_lower_bound_pct"] == pytest.approx(88.68, abs=0.01)
    relaxed = criterion_statistics(
        criterion(min_yield_pct=88.0, yield_confidence=0.95), runs_with(values)
    )
    assert relaxed["verdict"] == PASS


@pytest.mark.parametrize(("minimum", "verdict"), [(50.0, PASS), (70.0, PASS), (70.1, FAIL)])
def test_a_yield_passes_at_or_above_its_minimum_only(minimum, verdict) -> None:
    values = [0.5] * 7 + [2.0] * 3  # 70 %
    stats = criterion_statistics(criterion(min_yield_pct=minimum), runs_with(values))
    assert stats["yield_pct"] == pytest.approx(70.0)
    assert stats["passed"] == 7
    assert stats["verdict"] == verdict


def test_without_a_minimum_yield_one_failing_run_fails_the_criterion() -> None:
    assert criterion_statistics(criterion(), runs_with([0.1, 0.2, 0.3]))["verdict"] == PASS
    assert criterion_statistics(criterion(), runs_with([0.1, 1.2, 0.3]))["verdict"] == FAIL
    assert criterion_statistics(criterion(), runs_with([1.0]))["verdict"] == PASS  # on the limit


def test_statistics_of_known_values() -> None:
    values = [float(v) for v in np.random.default_rng(3).permutation(101)]  # 0 .. 100
    stats = criterion_statistics(criterion(limit=200.0), runs_with(values, limit=200.0))
    assert (stats["p05"], stats["p50"], stats["p95"]) == (5.0, 50.0, 95.0)
    assert stats["mean"] == 50.0
    assert stats["std"] == pytest.approx(math.sqrt(101 * 102 / 12))  # sample std of 0..100
    assert stats["worst"] == 100.0
    assert stats["worst_run"] == f"r{values.index(100.0):03d}"


def test_the_worst_of_a_lower_limit_is_the_smallest_value() -> None:
    values = [97.0, 99.5, 95.5, 98.0]
    records = runs_with(values, metric="surplus_suppression_pct")
    stats = criterion_statistics(criterion(metric="surplus_suppression_pct", limit=95.0), records)
    assert (stats["worst"], stats["worst_run"]) == (95.5, "r002")


def test_an_errored_criterion_makes_the_criterion_and_the_campaign_error() -> None:
    records = runs_with([0.1, 0.2])
    records[1]["criteria"] = not_evaluated([criterion()], "the run did not complete")
    records[1]["verdict"] = ERROR
    stats = criterion_statistics(criterion(min_yield_pct=10.0), records)
    assert (stats["verdict"], stats["errored"], stats["errored_runs"]) == (ERROR, 1, ["r001"])
    assert records[1]["criteria"][0]["message"] == "not evaluated: the run did not complete"
    assert campaign_verdict([stats], records) == ERROR


def test_the_campaign_verdict_is_the_worst_criterion_verdict() -> None:
    records = runs_with([0.1])
    assert campaign_verdict([{"verdict": PASS}, {"verdict": PASS}], records) == PASS
    assert campaign_verdict([{"verdict": PASS}, {"verdict": FAIL}], records) == FAIL
    assert campaign_verdict([{"verdict": ERROR}, {"verdict": FAIL}], records) == ERROR
    records.append({"id": "x", "verdict": ERROR, "criteria": []})
    assert campaign_verdict([{"verdict": PASS}], records) == ERROR


def test_a_step_that_never_settles_is_a_failure_stored_as_null_with_its_reason() -> None:
    t = np.arange(0.0, 1.0, 1e-3)
    signals = pd.DataFrame(
        {"time_s": t, "theta_cmd_rad": np.full_like(t, 0.1), "theta_a_rad": 0.05 * t}
    )
    result = evaluate("ST-1", "settling_time_s", 0.5, 0.0, None, signals, RunContext(), "true")
    assert (result.value, result.margin, result.verdict) == (None, None, FAIL)
    assert result.message == "never settled within the window"
    json.dumps(result.as_dict(), allow_nan=False)  # strict JSON: no Infinity


# --- every metric's value, the time it was worst at, and why it cannot be computed ---

DT = 0.01
STEP_T = 1.0 + DT * np.arange(21)  # a window that does not start at t = 0
# a step of 50 commanded at the third sample; the angle moves, overshoots by 5 (10 %) at the
# fifth, sits exactly on the 2 % band (|angle - final| = 1) at the seventh and inside it after
STEP_ANGLE = np.array([0, 5, 20, 45, 55, 52, 51, 50.5] + [50.0] * 13)
STEP_COMMAND = np.array([0.0, 0.0] + [50.0] * 19)


def step_frame(start: float, sign: float) -> pd.DataFrame:
    """The step from ``start`` upwards (sign 1) or downwards (sign -1)."""
    return pd.DataFrame(
        {
            "time_s": STEP_T,
            "theta_a_rad": start + sign * STEP_ANGLE,
            "theta_cmd_rad": start + sign * STEP_COMMAND,
        }
    )


def judged(metric: str, signals: pd.DataFrame, context: RunContext | None = None, limit=1.0):
    return evaluate("X", metric, limit, 0.0, None, signals, context or RunContext(), "true")


@pytest.mark.parametrize(("start", "sign"), [(100.0, 1.0), (100.0, -1.0), (0.0, 1.0)])
def test_overshoot_and_settling_of_a_sampled_step(start, sign) -> None:
    signals = step_frame(start, sign)
    overshoot = judged("step_overshoot_pct", signals, limit=20.0)
    assert overshoot.value == pytest.approx(10.0, rel=1e-12)  # 5 beyond a step of 50
    assert overshoot.time_s == STEP_T[4] and overshoot.margin == pytest.approx(10.0)
    settling = judged("settling_time_s", signals)
    # on the band's edge is inside it: the angle stays within 2 % from the seventh sample
    assert settling.value == pytest.approx(STEP_T[6] - STEP_T[0], rel=1e-12)
    assert settling.time_s == STEP_T[6]


def test_a_step_without_overshoot_has_none() -> None:
    signals = step_frame(0.0, 1.0)
    signals["theta_a_rad"] = np.minimum(STEP_ANGLE, 50.0)
    result = judged("step_overshoot_pct", signals)
    assert (result.value, result.verdict) == (0.0, PASS)


def test_a_window_without_a_step_cannot_be_judged_for_one() -> None:
    flat = pd.DataFrame({"time_s": STEP_T, "theta_a_rad": 0.0, "theta_cmd_rad": 0.0})
    for metric in ("step_overshoot_pct", "settling_time_s"):
        result = judged(metric, flat)
        assert (result.value, result.margin, result.verdict) == (None, None, ERROR)
        assert result.message == "no step in the window: the command ends where the angle starts"


def test_a_step_that_never_settles_is_worst_at_the_end_of_the_window() -> None:
    signals = step_frame(0.0, 1.0)
    signals["theta_a_rad"] = 0.5 * STEP_ANGLE  # half way
    result = judged("settling_time_s", signals)
    assert (result.value, result.verdict, result.time_s) == (None, FAIL, STEP_T[-1])


T2 = np.arange(0.0, 2.0, 1e-3)
BUMP = 1234  # the sample where a torque error peaks


def torque_frame(**extra: np.ndarray) -> pd.DataFrame:
    reference = 50 * np.sin(2 * np.pi * 2 * T2)
    error = 0.2 * np.sin(2 * np.pi * 5 * T2)
    error[BUMP] = 0.6
    return pd.DataFrame(
        {"time_s": T2, "torque_ref_Nm": reference, "torque_load_Nm": reference + error, **extra}
    )


@pytest.mark.parametrize(
    ("metric", "expected"),
    [
        ("torque_max_Nm", 0.6),
        ("surplus_peak_Nm", 0.6),
        ("torque_max_pct", 100 * 0.6 / 50),
        ("surplus_suppression_pct", 100 * (1 - 0.6 / 4.0)),
    ],
)
def test_torque_peaks_are_worst_where_the_error_peaks(metric, expected) -> None:
    context = RunContext(baseline_surplus_peak_Nm=4.0)
    result = judged(metric, torque_frame(), context, limit=100.0)
    assert result.value == pytest.approx(expected, rel=1e-6)
    assert result.time_s == T2[BUMP]


def test_metrics_that_cannot_be_computed_say_why() -> None:
    signals = torque_frame(u_applied_V=np.sin(T2))
    reasons = {
        "surplus_suppression_pct": "no uncompensated baseline for the suppression ratio",
        "double_ten_gain_error_pct": "double-ten metrics need a sinusoidal torque_reference",
        "double_ten_phase_lag_deg": "double-ten metrics need a sinusoidal torque_reference",
        "rig_gain_error_pct": "rig metrics need an open_loop sine controller with the actuator "
        "locked",
    }
    for metric, reason in reasons.items():
        result = judged(metric, signals)
        assert (result.verdict, result.value, result.message) == (ERROR, None, reason), metric
    half = RunContext(open_loop_frequency_Hz=5.0)  # no analytic value
    assert judged("rig_phase_error_deg", signals, half).verdict == ERROR
    other_half = RunContext(analytic_torque_per_volt=2.0 + 0j)  # no frequency
    assert judged("rig_phase_error_deg", signals, other_half).verdict == ERROR
    zero = judged("torque_rms_pct", torque_frame().assign(torque_ref_Nm=0.0))
    assert zero.message == "the torque reference is zero in the window: no % of peak"


def test_double_ten_keeps_rejected_disturbances_out_of_both_phasors() -> None:
    """T_r and T_L both carry a 13.3 Hz disturbance (not whole periods in the window): with
    it rejected the response is exactly 0.95 at -7 deg."""
    f, d = 10.0, 13.3
    disturbance = np.sin(2 * np.pi * d * T2 + 0.4)
    reference = 10 * np.sin(2 * np.pi * f * T2) + 1.5 * disturbance
    load = 9.5 * np.sin(2 * np.pi * f * T2 - math.radians(7.0)) + 3.0 * disturbance
    signals = pd.DataFrame({"time_s": T2, "torque_ref_Nm": reference, "torque_load_Nm": load})
    context = RunContext(reference_frequency_Hz=f, reject_Hz=(d,))
    gain = judged("double_ten_gain_error_pct", signals, context)
    phase = judged("double_ten_phase_lag_deg", signals, context)
    assert gain.value == pytest.approx(5.0, rel=1e-9)
    assert phase.value == pytest.approx(7.0, rel=1e-9)


@pytest.mark.parametrize("reading", ["true", "measured"])
def test_rig_response_against_the_analytic_transfer_function(reading) -> None:
    """T_L = G u with G 4 % above and 3 deg ahead of the analytic value; the flange reads
    S T_L, and a measured criterion compares with the analytic value through S."""
    f, analytic = 40.0, 2.5 * np.exp(-1j * math.radians(30))
    G = analytic * 1.04 * np.exp(1j * math.radians(3))
    S = 0.9 * np.exp(-1j * math.radians(20))
    w = 2 * np.pi * f
    u = 3.0 * np.sin(w * T2)

    def response(H: complex) -> np.ndarray:
        return 3.0 * abs(H) * np.sin(w * T2 + np.angle(H))

    signals = pd.DataFrame(
        {
            "time_s": T2,
            "u_applied_V": u,
            "torque_load_Nm": response(G),
            "torque_meas_Nm": response(G * S),
        }
    )
    context = RunContext(
        open_loop_frequency_Hz=f, analytic_torque_per_volt=analytic, sensor_response=S
    )
    gain = evaluate("R", "rig_gain_error_pct", 1.0, 0.0, None, signals, context, reading)
    phase = evaluate("R", "rig_phase_error_deg", 1.0, 0.0, None, signals, context, reading)
    assert gain.value == pytest.approx(4.0, rel=1e-9)
    assert phase.value == pytest.approx(3.0, rel=1e-9)


def test_saturation_counts_samples_at_the_limit_less_its_tolerance() -> None:
    edge = 300.0 * (1.0 - 1e-9)  # the drive's limit as the metric accepts it
    v_q = np.where(T2 < 0.5, edge, 299.0)
    signals = pd.DataFrame({"time_s": T2, "v_q_V": v_q})
    result = judged("saturation_time_pct", signals, RunContext(voltage_limit_V=300.0))
    assert result.value == pytest.approx(25.0)


def test_tracking_errors_after_the_transient() -> None:
    """A 3 Nm (3 rad) transient before 1 s, then 0.2 sin(2 pi 5 t) with its peak at
    t = 1.05 s: from 1 s on, RMS 0.2 / sqrt(2), max 0.2 there; from 0, the transient."""
    reference = np.round(40 * np.cos(2 * np.pi * T2) * 1024) / 1024  # exact sums with 3
    error = np.where(T2 < 1.0, 3.0, 0.2 * np.sin(2 * np.pi * 5 * T2))
    signals = pd.DataFrame(
        {
            "time_s": T2,
            "torque_ref_Nm": reference,
            "torque_load_Nm": reference + error,
            "theta_cmd_rad": reference,
            "theta_a_rad": reference + error,
        }
    )
    for tracking in (torque_tracking, position_tracking):
        late = tracking(signals, after_s=1.0)
        assert late.rms == pytest.approx(0.2 / math.sqrt(2), rel=1e-6)
        assert late.max == pytest.approx(0.2, rel=1e-9) and late.time_of_max_s == 1.05
        assert late.peak_reference == 40.0
        assert late.rms_pct == pytest.approx(100 * 0.2 / math.sqrt(2) / 40, rel=1e-6)
        assert late.max_pct == pytest.approx(100 * 0.2 / 40, rel=1e-9)
        whole = tracking(signals)  # from t = 0: the transient, first at t = 0
        assert (whole.max, whole.time_of_max_s) == (3.0, 0.0)
    late = tracking_error(signals, "torque_load_Nm", "torque_ref_Nm", after_s=1.0)
    assert late.time_of_max_s == 1.05
    assert peak_abs(signals, "torque_load_Nm") == pytest.approx(43.0)  # 40 + 3 at t = 0
    assert peak_abs(signals, "torque_load_Nm", after_s=1.0) == pytest.approx(40.0, abs=0.2)
    shifted = signals.assign(time_s=T2 + 0.5)  # a sample exactly at after_s is included
    assert tracking_error(shifted, "theta_a_rad", "theta_cmd_rad", 1.0).max == 3.0


# the response whose phase is exactly 10 deg as the double-ten check computes it
TEN_DEG = complex(0.984807753012208, 0.17364817766693033)


@pytest.mark.parametrize(
    ("response", "meets"),
    [
        (1.0 + 0j, True),
        (1.09 * np.exp(1j * math.radians(9.9)), True),
        (0.91 * np.exp(-1j * math.radians(9.9)), True),
        (TEN_DEG, True),  # on the phase band's edge
        (np.conj(TEN_DEG), True),
        (1.11 + 0j, False),
        (0.89 + 0j, False),
        (1.5 + 0j, False),
        (np.exp(1j * math.radians(10.5)), False),
        (np.exp(-1j * math.radians(10.5)), False),
        (1.2 * np.exp(1j * math.radians(20)), False),
    ],
)
def test_the_double_ten_band(response, meets) -> None:
    assert math.degrees(np.angle(TEN_DEG)) == 10.0
    assert bool(meets_double_ten(response)) == meets


def test_each_criterion_that_does_not_pass_says_why_in_one_line() -> None:
    def named(name: str, stats: dict) -> dict:
        return {**stats, "id": name}

    passing = criterion_statistics(criterion(), runs_with([0.1, 0.2]))
    every_one = criterion_statistics(  # 40 of 40 pass: the bound is 0.05^(1/40) = 92.78 %
        criterion(min_yield_pct=95.0, yield_confidence=0.95), runs_with([0.5] * 40)
    )
    observed = criterion_statistics(criterion(min_yield_pct=98.0), runs_with([0.5] * 39 + [2.0]))
    failing = criterion_statistics(criterion(), runs_with([0.1, 1.2, 0.3]))
    records = runs_with([0.1, 0.2])
    records[1]["criteria"] = not_evaluated([criterion()], "the run did not complete")
    errored = criterion_statistics(criterion(), records)
    for record in records:  # the errored criterion's records, under its name
        record["criteria"] = [{**c, "id": "E-1"} for c in record["criteria"]]
    reasons = verdict_reasons(
        [
            passing,
            named("Y-1", every_one),
            named("Y-2", observed),
            named("F-1", failing),
            named("E-1", errored),
        ],
        records,
    )
    assert reasons == [
        "Y-1: yield 100 % (40 of 40 runs pass), minimum 95 %, lower bound "
        f"{100 * 0.05 ** (1 / 40):.4g} % at 95 % confidence, judged on the lower bound; "
        "worst 0.5 Nm (r000)",
        "Y-2: yield 97.5 % (39 of 40 runs pass), minimum 98 %, lower bound 88.68 % at 95 % "
        "confidence, judged on observed; worst 2 Nm (r039)",
        "F-1: 1 of 3 runs fail it; worst 1.2 Nm (r001)",
        "E-1: could not be judged on 1 of 2 runs; r001: not evaluated: the run did not complete",
    ]
