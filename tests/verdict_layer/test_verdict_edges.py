"""Edges of the verdict layer that mutation testing found untested: which stored records a
resume may keep, step metrics at the window's edges and on values that are not numbers,
and judge of a decimated run whose criteria need the uncompensated baseline."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from qualify.cli import main
from qualify.evaluate.criteria import ERROR, FAIL, PASS, evaluate, judge_value, verdicts_hold
from qualify.evaluate.metrics import METRICS, Metric, MetricValue, RunContext

CRITERIA = [
    {"id": "TT-1", "metric": "torque_rms_Nm", "limit": 1.0},
    {"id": "SUP-1", "metric": "surplus_suppression_pct", "limit": 90.0},
]


def _result(criterion: str, metric: str, limit: float, value: float) -> dict:
    margin, verdict = judge_value(metric, limit, value)
    return {"id": criterion, "metric": metric, "limit": limit, "value": value} | {
        "margin": margin,
        "verdict": verdict,
    }


def holding_record() -> dict:
    """A completed run's record whose verdicts follow from its values: TT-1 passes with a
    margin of 0.75, SUP-1 (a min-sense metric) fails by 5."""
    return {
        "verdict": FAIL,
        "error": None,
        "criteria": [
            _result("TT-1", "torque_rms_Nm", 1.0, 0.25),
            _result("SUP-1", "surplus_suppression_pct", 90.0, 85.0),
        ],
    }


def test_judge_value_gives_the_margin_inside_the_limit_for_either_sense() -> None:
    assert judge_value("torque_rms_Nm", 1.0, 0.25) == (0.75, PASS)
    assert judge_value("torque_rms_Nm", 1.0, 1.0) == (0.0, PASS)
    assert judge_value("surplus_suppression_pct", 90.0, 85.0) == (-5.0, FAIL)
    assert judge_value("surplus_suppression_pct", 90.0, 95.0) == (5.0, PASS)


def test_a_record_whose_verdicts_follow_from_its_values_holds() -> None:
    assert verdicts_hold(holding_record(), CRITERIA)


def _edited(edit) -> dict:
    record = holding_record()
    edit(record)
    return record


@pytest.mark.parametrize(
    "edit",
    [
        lambda r: r.update(criteria=None),  # not a list of results
        lambda r: r.update(criteria="TT-1"),
        lambda r: r["criteria"].reverse(),  # another order
        lambda r: r["criteria"].pop(),  # a criterion missing
        lambda r: r["criteria"].__setitem__(1, "SUP-1"),  # an entry that is not a result
        lambda r: r["criteria"][0].update(limit=2.0),  # judged under another limit
        lambda r: r["criteria"][1].update(metric="surplus_peak_Nm"),  # another metric
        lambda r: r["criteria"][0].update(value=True),  # a value that is not a number
        lambda r: r["criteria"][0].update(value="0.25"),
        lambda r: r["criteria"][0].update(value=None),  # no value, yet a pass
        lambda r: r["criteria"][0].update(margin=0.5),  # a margin edited by hand
        lambda r: r["criteria"][1].update(verdict=PASS),  # a verdict edited by hand
        lambda r: r.update(verdict=PASS),  # a run verdict that is not its worst criterion's
        lambda r: r.update(verdict=ERROR),
    ],
)
def test_a_record_edited_or_of_another_shape_does_not_hold(edit) -> None:
    assert not verdicts_hold(_edited(edit), CRITERIA)


@pytest.mark.parametrize("verdict", [FAIL, ERROR])
def test_a_criterion_without_a_value_holds_only_as_a_fail_or_an_error(verdict) -> None:
    def no_value(record: dict) -> None:
        record["criteria"][0].update(value=None, margin=None, verdict=verdict)
        record["verdict"] = ERROR if verdict == ERROR else FAIL

    assert verdicts_hold(_edited(no_value), CRITERIA)


def test_a_run_that_did_not_complete_holds_only_as_an_error() -> None:
    """Its verdict is error whatever its criteria say (none here: a campaign of none)."""
    record = {"verdict": ERROR, "error": "diverged at 0.2 s", "criteria": []}
    assert verdicts_hold(record, [])
    assert not verdicts_hold({**record, "verdict": PASS}, [])
    assert verdicts_hold({**record, "error": None, "verdict": PASS}, [])


DT = 0.01
T = 1.0 + DT * np.arange(12)


def _step(angle: np.ndarray, command: np.ndarray, metric: str):
    signals = pd.DataFrame({"time_s": T, "theta_a_rad": angle, "theta_cmd_rad": command})
    return evaluate("S", metric, 100.0, 0.0, None, signals, RunContext(), "true")


def test_the_final_value_of_a_step_is_the_command_at_the_end_of_the_window() -> None:
    """A command stepped to 2.0, then to 4.0 on the window's last sample: the step is judged
    to 4.0, which the angle never passes (no overshoot), and it never settles there."""
    command = np.array([0.0] + [2.0] * 10 + [4.0])
    angle = np.array([0.0, 1.0, 2.5] + [2.0] * 9)  # 0.5 past 2.0: 25 % of a step to 2.0
    overshoot = _step(angle, command, "step_overshoot_pct")
    assert (overshoot.value, overshoot.verdict) == (0.0, PASS)
    settling = _step(angle, command, "settling_time_s")
    assert (settling.value, settling.verdict, settling.time_s) == (None, FAIL, T[-1])
    held = _step(angle, np.array([0.0] + [2.0] * 11), "step_overshoot_pct")
    assert held.value == pytest.approx(25.0, rel=1e-12) and held.time_s == T[2]


def test_a_step_down_overshoots_below_its_final_value() -> None:
    """From 3.0 down to 1.0 (a step of 2, not 1, so that a ratio and a product differ):
    0.3 below 1.0 is 15 %."""
    command = np.array([3.0] + [1.0] * 11)
    angle = np.array([3.0, 2.0, 0.7, 0.9] + [1.0] * 8)
    overshoot = _step(angle, command, "step_overshoot_pct")
    assert overshoot.value == pytest.approx(15.0, rel=1e-12) and overshoot.time_s == T[2]
    settling = _step(angle, command, "settling_time_s")
    assert settling.value == pytest.approx(T[4] - T[0], rel=1e-12)


@pytest.mark.parametrize("metric", ["step_overshoot_pct", "settling_time_s"])
@pytest.mark.parametrize("where", [0, 5])
def test_a_step_with_an_angle_that_is_not_a_number_is_an_error(metric, where) -> None:
    angle = np.array([0.0, 1.0, 2.5] + [2.0] * 9)
    angle[where] = np.nan
    result = _step(angle, np.array([0.0] + [2.0] * 11), metric)
    assert (result.value, result.verdict) == (None, ERROR)
    assert result.message == "the angle or its command is not a number in the window"


@pytest.mark.parametrize(
    ("value", "verdict", "spelled"),
    [
        (float("nan"), ERROR, "not a number"),
        (float("inf"), FAIL, "+∞"),
        (-float("inf"), ERROR, "-∞"),
    ],
)
def test_a_metric_that_is_not_finite_says_so_in_words(monkeypatch, value, verdict, spelled) -> None:
    """Without a note of its own, a value that is not finite is named as an engineer writes it
    (the message reaches the report pages): never nan or inf."""
    metric = Metric(
        "odd_Nm", "Nm", "max", "a metric of a plug-in", lambda w, ctx: MetricValue(value)
    )
    monkeypatch.setitem(METRICS, "odd_Nm", metric)
    signals = pd.DataFrame({"time_s": T})
    result = evaluate("O-1", "odd_Nm", 1.0, 0.0, None, signals, RunContext(), "true")
    assert (result.value, result.verdict) == (None, verdict)
    assert result.message == f"the odd_Nm is {spelled}"


def test_limit_time_counts_every_sample_flagged() -> None:
    """A flag is 1.0 where the drive's limit clipped the command and 0.0 elsewhere."""
    flags = np.zeros(T.size)
    flags[[2, 3, 7]] = 1.0
    signals = pd.DataFrame({"time_s": T, "voltage_limited": flags, "current_limited": 1 - flags})
    for metric, share in (("voltage_limit_time_pct", 25.0), ("current_limit_time_pct", 75.0)):
        result = evaluate("L", metric, 100.0, 0.0, None, signals, RunContext(), "true")
        assert result.value == pytest.approx(share, rel=1e-12)


# stored at 2 kHz of a 20 kHz loop (judge simulates again), with noise from the seed, and a
# suppression criterion whose baseline judge must simulate again with the same options
DECIMATED = """\
campaign: {name: decimated}
seed: 5
actuator: locked
simulation: {duration_s: 0.15, control_rate_Hz: 20000, storage_rate_Hz: 2000}
torque_reference: {type: sine, amplitude_Nm: 5, frequency_Hz: 20}
controllers: {afsmc: {type: afsmc}}
criteria:
  - {id: SUP-1, metric: surplus_suppression_pct, limit: 50, window: {start_s: 0.05}}
  - {id: TT-1, metric: torque_rms_Nm, limit: 1 Nm, window: {start_s: 0.05}}
"""


def test_judge_simulates_a_decimated_run_and_its_baseline_again_as_run_did(
    tmp_path: Path, capsys
) -> None:
    campaign = tmp_path / "decimated.yaml"
    campaign.write_text(DECIMATED)
    out = tmp_path / "out"
    assert main(["run", str(campaign), "--out", str(out), "--jobs", "1", "--no-rerun"]) == 0
    folder = out / "decimated"
    before = json.loads((folder / "results.json").read_text())
    suppression = before["runs"][0]["criteria"][0]
    assert suppression["verdict"] == PASS and 50 < suppression["value"] < 100
    capsys.readouterr()
    assert main(["judge", str(folder), "--jobs", "1"]) == 0
    assert "1 run(s) simulated again" in capsys.readouterr().out
    after = json.loads((folder / "results.json").read_text())
    assert after["runs"][0]["criteria"] == before["runs"][0]["criteria"]
    assert after["provenance"]["judgements"][0]["resimulated_runs"] == 1
