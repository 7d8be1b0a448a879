"""The verdict layer against closed forms: yields and their confidence bounds, campaign
verdicts, statistics, criteria on values that are not numbers."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
from scipy.stats import binom

from qualify.evaluate.criteria import ERROR, FAIL, PASS, RunContext, evaluate, not_evaluated
from qualify.evaluate.statistics import (
    LOWER_BOUND,
    OBSERVED,
    campaign_verdict,
    criterion_statistics,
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
