"""Where a baseline criterion's band meets the run: which band samples are judged, how far
the run's and the band's ends may differ, and what the messages say (found untested by a
mutation run over qualify/evaluate/baseline.py; docs/verification.md).

The rules (``BaselineBand.excess``): the band's samples within the run's first and last
sample are judged (two at least); the run's ends may differ from the band's by at most
one sample period, the larger of the two signals'; beyond that the two differ in length.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from qualify.evaluate.baseline import band
from qualify.evaluate.metrics import EvaluationError

DT = 0.001


def _run(t: np.ndarray, x: np.ndarray) -> pd.DataFrame:
    return pd.DataFrame({"time_s": t, "s_Nm": x})


def test_two_band_samples_are_enough_one_is_not() -> None:
    t = np.array([0.0, DT])
    b = band("s_Nm", t, np.zeros(2), 0.1, 0.0, 0.0)
    judged = b.excess(_run(t, np.array([0.0, 0.4])))
    assert judged.value == pytest.approx(0.3) and judged.time_s == DT
    one = band("s_Nm", np.array([0.0]), np.zeros(1), 0.1, 0.0, 0.0)
    with pytest.raises(EvaluationError, match="the baseline's s_Nm has fewer than 2 samples"):
        one.excess(_run(t, np.zeros(2)))


def test_band_samples_beyond_the_runs_ends_are_not_judged() -> None:
    """Band at 0, 1, ..., 10 ms; run at 0.5, 1, ..., 9.5 ms (within a sample of both ends)
    far outside the band at its first and last samples, which fall between band samples:
    the band's 0 and 10 ms lie outside the run and are not judged (np.interp would hold
    the run's end values there)."""
    t_band = np.arange(11) * DT
    b = band("s_Nm", t_band, np.zeros(11), 0.1, 0.0, 0.0)
    t_run = np.arange(1, 20) * DT / 2
    x = np.zeros(t_run.size)
    x[0] = x[-1] = 5.0
    judged = b.excess(_run(t_run, x))
    assert judged.value == 0.0 and judged.time_s is None


@pytest.mark.parametrize(
    ("band_dt", "run_dt"), [(2 * DT, DT), (DT, 2 * DT)], ids=["band-coarser", "run-coarser"]
)
def test_the_ends_may_differ_by_one_period_of_the_coarser_signal(
    band_dt: float, run_dt: float
) -> None:
    """Away from t = 0 (at 1 s): a run starting and ending one coarse period beyond its
    band is judged; the band sits inside it."""
    coarse = max(band_dt, run_dt)
    t_band = 1.0 + np.arange(11) * band_dt
    b = band("s_Nm", t_band, np.zeros(t_band.size), 0.1, 0.0, 0.0)
    t_run = np.arange(t_band[0] - coarse, t_band[-1] + coarse + run_dt / 2, run_dt)
    assert t_run[-1] == pytest.approx(t_band[-1] + coarse)
    x = np.zeros(t_run.size)
    x[t_run.size // 2] = 0.3  # at a band sample in both cases
    judged = b.excess(_run(t_run, x))
    assert judged.value == pytest.approx(0.2)


def test_ends_further_apart_differ_in_length_and_the_message_gives_both_spans() -> None:
    t_band = 1.0 + np.arange(11) * DT
    b = band("s_Nm", t_band, np.zeros(11), 0.1, 0.0, 0.0)
    early = 1.0 + np.arange(-3, 11) * DT  # starts three periods before its band
    with pytest.raises(EvaluationError) as error:
        b.excess(_run(early, np.zeros(early.size)))
    assert str(error.value) == (
        "the window holds the run's samples from 0.997 to 1.01 s and its baseline's from "
        "1 to 1.01 s: the two differ in length"
    )
    late = 1.0 + np.arange(0, 14) * DT  # ends three periods after it
    with pytest.raises(EvaluationError, match=r"from 1 to 1\.013 s and its baseline.s from 1"):
        b.excess(_run(late, np.zeros(late.size)))


def test_a_time_tolerance_band_is_numbers_and_its_cut_keeps_the_signal() -> None:
    t = np.arange(20) * DT
    b = band("s_Nm", t, np.sin(t * 300.0), 0.01, 0.0, 2 * DT)
    assert b.upper.dtype == np.float64 and b.lower.dtype == np.float64
    part = b.cut(5 * DT, 15 * DT)
    assert part.signal == "s_Nm" and part.time_s.size == 10
    x = np.sin(t * 300.0)
    x[9] += 1.0
    judged = part.excess(_run(t[5:15], x[5:15]))
    assert judged.time_s == pytest.approx(9 * DT)
    assert judged.value == pytest.approx(x[9] - part.upper[4])
