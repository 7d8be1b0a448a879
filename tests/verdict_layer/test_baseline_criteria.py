"""The band and the excess of baseline criteria (qualify/evaluate/baseline.py), against
numbers worked out by hand and a brute-force band sample by sample.

Every tolerance is checked at its boundary (a sample exactly on the band's edge passes;
one a hair outside fails by that hair), the time tolerance at exactly one sample more and
less, and the window's ends by one sample.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from qualify.evaluate.baseline import BaselineBand, band, baseline_metric, signal_unit
from qualify.evaluate.criteria import ERROR, FAIL, PASS, evaluate
from qualify.evaluate.metrics import BASELINE_UNITS, METRICS, EvaluationError, RunContext
from qualify.run.judge import definition

DT = 0.001


def _grid(n: int = 11) -> np.ndarray:
    return np.arange(n) * DT


def _run(t: np.ndarray, x: np.ndarray, signal: str = "torque_meas_Nm") -> pd.DataFrame:
    return pd.DataFrame({"time_s": t, signal: x})


def test_the_tolerance_is_the_larger_of_absolute_and_relative() -> None:
    x_b = np.array([-10.0, -1.0, 0.0, 2.0, 10.0])
    b = band("s_Nm", np.arange(5) * DT, x_b, abs_tol=0.5, rel_tol=0.1, time_tol_s=0.0)
    assert np.array_equal(b.upper - x_b, [1.0, 0.5, 0.5, 0.5, 1.0])
    assert np.array_equal(x_b - b.lower, [1.0, 0.5, 0.5, 0.5, 1.0])
    assert np.array_equal(b.baseline, x_b) and b.signal == "s_Nm"


def test_the_time_tolerance_takes_the_extremes_over_the_window_and_no_further() -> None:
    t = _grid(7)
    x_b = np.array([0.0, 0.0, 0.0, 5.0, 0.0, 0.0, -3.0])
    one = band("s_Nm", t, x_b, 0.0, 0.0, DT)  # +-1 sample
    assert np.array_equal(one.upper, [0, 0, 5, 5, 5, 0, 0])
    assert np.array_equal(one.lower, [0, 0, 0, 0, 0, -3, -3])
    two = band("s_Nm", t, x_b, 0.0, 0.0, 2 * DT)  # +-2 samples
    assert np.array_equal(two.upper, [0, 5, 5, 5, 5, 5, 0])
    assert np.array_equal(two.lower, [0, 0, 0, 0, -3, -3, -3])
    just_below = band("s_Nm", t, x_b, 0.0, 0.0, DT * 0.999)  # no neighbour within it
    assert np.array_equal(just_below.upper, x_b) and np.array_equal(just_below.lower, x_b)


@pytest.mark.parametrize("seed", range(5))
def test_the_band_matches_a_brute_force_band_on_an_uneven_grid(seed: int) -> None:
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.5e-3, 2e-3, 300))
    x_b = rng.normal(0, 3, t.size)
    abs_tol, rel_tol, time_tol = 0.2, 0.05, 3.7e-3
    b = band("s_Nm", t, x_b, abs_tol, rel_tol, time_tol)
    tolerance = np.maximum(abs_tol, rel_tol * np.abs(x_b))
    for i in range(t.size):
        near = np.abs(t - t[i]) <= time_tol
        assert b.upper[i] == np.max(x_b[near] + tolerance[near])
        assert b.lower[i] == np.min(x_b[near] - tolerance[near])


def test_the_excess_is_how_far_outside_and_when_worst() -> None:
    t = _grid()
    b = band("torque_meas_Nm", t, np.zeros(t.size), 1.0, 0.0, 0.0)
    x = np.zeros(t.size)
    x[3], x[7], x[8] = 1.25, -3.5, 3.5  # above, below, as far above later
    value = b.excess(_run(t, x))
    assert (value.value, value.time_s) == (2.5, t[7])  # the first of the worst
    x[7] = -1.0  # on the lower edge: inside
    assert b.excess(_run(t, x)).time_s == t[8]
    x[8] = 1.0  # on the upper edge: inside
    assert b.excess(_run(t, x)).value == 0.25  # what x[3] exceeds
    x[3] = 1.0
    inside = b.excess(_run(t, x))
    assert (inside.value, inside.time_s) == (0.0, None)
    for first_or_last in (0, t.size - 1):  # the window's ends are judged too
        x[first_or_last] = 1.5
        assert b.excess(_run(t, x)).value == 0.5
        x[first_or_last] = 0.0


def test_the_run_is_interpolated_at_the_baselines_samples() -> None:
    t_b = _grid(6)  # a baseline at 1 kHz, the run at 4 kHz
    b = band("torque_meas_Nm", t_b, np.zeros(6), 0.0, 0.0, 0.0)
    t_run = np.arange(21) * DT / 4
    x = np.where(np.arange(21) % 4 == 2, 9.0, 0.0)  # between the baseline's samples
    assert b.excess(_run(t_run, x)).value == 0.0
    x[8] = 0.5  # at t = 2 ms, one of the baseline's samples
    assert (b.excess(_run(t_run, x)).value, b.excess(_run(t_run, x)).time_s) == (0.5, t_b[2])
    coarse = _run(t_b[::2], np.array([0.0, 1.0, 0.0]))  # t = 0, 2, 4 ms; 1 at 2 ms
    shown = band("torque_meas_Nm", t_b[:5], np.zeros(5), 0.0, 0.0, 0.0).excess(coarse)
    assert (shown.value, shown.time_s) == (1.0, t_b[2])  # 0.5 at 1 and 3 ms


def test_cut_keeps_the_windows_samples_like_a_criterion_window() -> None:
    t = _grid()
    b = band("s_Nm", t, t * 10, 0.0, 0.0, 2 * DT)
    part = b.cut(0.003, 0.007)
    assert np.array_equal(part.time_s, t[3:7])
    assert np.array_equal(part.upper, b.upper[3:7]) and np.array_equal(part.lower, b.lower[3:7])
    assert np.array_equal(part.baseline, b.baseline[3:7])
    assert np.array_equal(b.cut(0.003, None).time_s, t[3:])
    # the band was widened before the cut: its edges see the samples outside the window
    assert part.upper[-1] == b.upper[6] == 8 * DT * 10


def test_a_run_and_a_baseline_of_other_lengths_cannot_be_judged() -> None:
    t = _grid()
    b = band("torque_meas_Nm", t, np.zeros(t.size), 1.0, 0.0, 0.0)
    within_a_sample = _run(t[:-1] + DT * 0.999, np.zeros(t.size - 1))
    assert b.excess(within_a_sample).value == 0.0
    for run in (_run(t[:-2], np.zeros(t.size - 2)), _run(t[2:], np.zeros(t.size - 2))):
        with pytest.raises(EvaluationError, match="the two differ in length"):
            b.excess(run)
    longer = _run(np.arange(13) * DT, np.zeros(13))
    with pytest.raises(EvaluationError, match=r"run's samples from 0 to 0.012 s and its"):
        b.excess(longer)
    few = BaselineBand("torque_meas_Nm", t[:1], np.zeros(1), np.zeros(1), np.zeros(1))
    with pytest.raises(EvaluationError, match="fewer than 2 samples in the window"):
        few.excess(_run(t[:2], np.zeros(2)))
    with_nan = _run(t, np.where(t > 0.004, np.nan, 0.0))
    with pytest.raises(EvaluationError, match="not a number"):
        b.excess(with_nan)


def test_signal_units_and_metric_names() -> None:
    assert signal_unit("torque_meas_Nm") == "Nm"
    assert signal_unit("omega_a_rad_s") == "rad_s"
    assert signal_unit("accel_a_est_rad_s2") == "rad_s2"
    assert signal_unit("theta_a_meas_rad") == "rad"
    assert signal_unit("i_q_meas_A") == "A"
    assert signal_unit("mach") is None and signal_unit("time_s") is None
    assert signal_unit("torqueNm") is None  # the unit is a name's last part, after a _
    for unit in BASELINE_UNITS:
        metric = METRICS[baseline_metric(unit)]
        assert (metric.name, metric.unit, metric.sense) == (f"baseline_excess_{unit}", unit, "max")


def test_a_baseline_criterion_passes_at_zero_excess_and_fails_beyond() -> None:
    t = _grid()
    b = band("torque_meas_Nm", t, np.zeros(t.size), 0.5, 0.0, 0.0)
    metric = baseline_metric("Nm")
    x = np.zeros(t.size)
    x[4] = 0.5
    judged = evaluate("BL", metric, 0.0, 0.0, None, _run(t, x), RunContext(band=b))
    assert (judged.value, judged.margin, judged.verdict, judged.time_s) == (0.0, 0.0, PASS, None)
    assert judged.unit == "Nm"
    x[4] = 0.75
    judged = evaluate("BL", metric, 0.0, 0.0, None, _run(t, x), RunContext(band=b))
    assert (judged.value, judged.margin, judged.verdict, judged.time_s) == (
        0.25,
        -0.25,
        FAIL,
        t[4],
    )
    judged = evaluate("BL", metric, 0.0, 0.0, None, _run(t, x), RunContext())
    assert (judged.verdict, judged.value) == (ERROR, None)
    assert judged.message == "a baseline criterion is judged against its baseline's band"


def test_judge_does_not_count_a_baseline_as_what_defines_the_runs() -> None:
    """A baseline is judged against, not simulated from: adding, changing or dropping one
    leaves the definition `qualify judge` compares unchanged; any other input file does not."""
    document = {
        "campaign": {"name": "c", "unit_under_test": {}},
        "configuration": {"rig": {}},
        "provenance": {"seed": 1},
        "inputs": [
            {"role": "campaign", "path": "/c.yaml", "sha256": "1"},
            {"role": "rig", "path": "/rig.yaml", "sha256": "2"},
        ],
    }
    judged = {
        **document,
        "inputs": [
            *document["inputs"],
            {"role": "baseline", "path": "/bl/results.json", "sha256": "3"},
        ],
    }
    assert definition(judged) == definition(document)
    assert definition(document)["input files"] == {"/rig.yaml": "2"}
    profile = {"role": "profile", "path": "/log.csv", "sha256": "4"}
    assert definition({**document, "inputs": [*document["inputs"], profile]}) != definition(
        document
    )
