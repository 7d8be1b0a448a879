"""Runs that record the tracking signals alone: the same numbers as a run recording every
signal, and only where nothing else is read (the metrics' declared columns)."""

from __future__ import annotations

import dataclasses
import importlib
import json
from pathlib import Path

import numpy as np
import pytest

from qualify.cli import main
from qualify.control import AdaptiveFuzzySlidingMode, OpenLoop, SlidingMode
from qualify.errors import ParameterError
from qualify.evaluate.metrics import METRICS, EvaluationError, Metric, MetricValue, RunContext
from qualify.profiles import SineProfile
from qualify.rig import Rig
from qualify.run import worker
from qualify.run.keep import Detail
from qualify.run.worker import _flight, records_tracking_only
from qualify.sim import Scenario, SimOptions, simulate
from qualify.sim.signals import SIGNAL_NAMES, TRACKING_SIGNALS
from qualify.sinks import envelopes
from qualify.studies.case_study import case_study_scenario
from tests.campaign_files import kept_campaign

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


LEAN_POLICY = "{all_up_to: 0, worst: 2, sample: 2}"


def _campaign(
    tmp_path: Path, monkeypatch, extra: str = "position_max_deg", limit: str = "1 deg"
) -> tuple[dict, list]:
    """The campaign run in this process (one job), and (controller, signals) of each
    simulation the workers asked for."""
    tmp_path.mkdir(exist_ok=True)
    calls: list[tuple[str, str]] = []
    real = worker.simulate

    def spy(rig, controller, scenario, options=None):
        calls.append((type(controller).__name__, (options or SimOptions()).signals))
        return real(rig, controller, scenario, options)

    monkeypatch.setattr(worker, "simulate", spy)
    path = tmp_path / "lean.yaml"
    path.write_text(kept_campaign("lean", LEAN_POLICY, "X-1", extra, limit))
    main(["run", str(path), "--out", str(tmp_path / "out"), "--jobs", "1", "--no-rerun"])
    return json.loads((tmp_path / "out" / "lean" / "results.json").read_text()), calls


def test_runs_that_keep_no_detail_record_the_tracking_signals_alone(
    tmp_path: Path, monkeypatch
) -> None:
    """Every run not planned to keep its detail records the tracking signals; each run that
    keeps it (failing, worst or sampled) is simulated once with every signal."""
    monkeypatch.setattr(worker.LeanRuns, "runs", 0)
    monkeypatch.setattr(worker.LeanRuns, "again", 0)
    document, calls = _campaign(tmp_path, monkeypatch)
    kept = document["kept"]["runs"]
    sampled = [i for i, why in kept.items() if "sample" in why]
    failed = [
        r["id"] for r in document["runs"] if r["verdict"] != "pass" and r["id"] not in sampled
    ]
    assert failed and len(kept) > len(failed) + len(sampled)  # passing worst runs too
    assert calls.count(("AdaptiveFuzzySlidingMode", "tracking")) == 16 - len(sampled)
    assert calls.count(("AdaptiveFuzzySlidingMode", "all")) == len(kept)
    assert (worker.LeanRuns.runs, worker.LeanRuns.again) == (16 - len(sampled), len(failed))
    for run in document["runs"]:  # each record says how its run was simulated
        timing = run["timing"]
        if run["id"] in failed:  # it failed: run again with every signal for its detail
            assert (timing["signals_recorded"], timing["simulations"]) == ("tracking", 2)
        elif run["id"] in kept:  # sampled (planned), or a passing worst one executed again
            assert (timing["signals_recorded"], timing["simulations"]) == ("all", 1)
        else:
            assert (timing["signals_recorded"], timing["simulations"]) == ("tracking", 1)


def test_a_process_whose_runs_fail_often_records_every_signal(tmp_path: Path, monkeypatch) -> None:
    """A run again costs a whole run, the lean loop saves a tenth: past one in ten, stop."""

    def pays(runs: int, again: int) -> bool:
        monkeypatch.setattr(worker.LeanRuns, "runs", runs)
        monkeypatch.setattr(worker.LeanRuns, "again", again)
        return worker.LeanRuns.pay()

    assert pays(0, 0) and pays(19, 19)  # too few runs to tell
    assert pays(20, 2) and pays(100, 10)
    assert not pays(20, 3) and not pays(100, 11)
    _, calls = _campaign(tmp_path, monkeypatch)  # in a process past one in ten
    assert calls and all(signals == "all" for _, signals in calls)
    assert worker.LeanRuns.runs == 100  # no run recorded the tracking signals alone


def test_a_lean_run_that_errs_after_its_simulation_keeps_every_signal(
    tmp_path: Path, monkeypatch
) -> None:
    """An unexpected error after the simulation (here in the frequency response): the run
    is kept with every signal, simulated once more, never a third time; its page renders."""
    monkeypatch.setattr(worker.LeanRuns, "runs", 0)
    monkeypatch.setattr(worker.LeanRuns, "again", 0)

    def broken(*args):
        raise RuntimeError("a bug")

    monkeypatch.setattr(worker, "frequency_response", broken)
    document, calls = _campaign(tmp_path, monkeypatch)
    sampled = [i for i, why in document["kept"]["runs"].items() if "sample" in why]
    assert calls.count(("AdaptiveFuzzySlidingMode", "tracking")) == 16 - len(sampled)
    assert calls.count(("AdaptiveFuzzySlidingMode", "all")) == 16
    for run in document["runs"]:
        assert "RuntimeError: a bug" in run["error"] and run["detail"] == "full"
        assert "report_error" not in run and run["timing"]["simulate_s"] > 0


def _peak_current_by_attribute(window, context):
    return MetricValue(float(window.i_q_A.abs().max()))


def _peak_current_if_there(window, context):
    if "i_q_A" not in window:
        raise EvaluationError("no current in this table")
    return MetricValue(float(window["i_q_A"].abs().max()))


@pytest.mark.parametrize("peak_current", [_peak_current_by_attribute, _peak_current_if_there])
def test_a_plugin_metric_reading_an_undeclared_column_is_judged_on_every_signal(
    tmp_path: Path, monkeypatch, peak_current
) -> None:
    """A metric that says it reads the torque but reads the current too (failing without it,
    or saying it cannot be computed): the runs that recorded the tracking signals alone run
    again with every signal, and every verdict, of the run and of `qualify judge`, is that
    of the campaign whose runs recorded every signal."""

    undeclared = Metric(
        "peak_current_A", "A", "max", "peak |i_q|", peak_current, columns=("torque_ref_Nm",)
    )
    monkeypatch.setitem(METRICS, undeclared.name, undeclared)
    monkeypatch.setattr(worker.LeanRuns, "runs", 0)
    monkeypatch.setattr(worker.LeanRuns, "again", 0)
    document, calls = _campaign(tmp_path / "lean", monkeypatch, "peak_current_A", "1000 A")
    assert ("AdaptiveFuzzySlidingMode", "tracking") in calls
    # judge simulates the runs that kept no signals again: the tracking signals, then every one
    folder = tmp_path / "lean" / "out" / "lean"
    assert main(["judge", str(folder), "--jobs", "1"]) in (0, 1)
    judged = json.loads((folder / "results.json").read_text())
    assert judged["provenance"]["judgements"][-1]["resimulated_runs"] > 0
    monkeypatch.setitem(METRICS, undeclared.name, dataclasses.replace(undeclared, columns=None))
    everything, calls = _campaign(tmp_path / "all", monkeypatch, "peak_current_A", "1000 A")
    assert ("AdaptiveFuzzySlidingMode", "tracking") not in calls
    assert [r["criteria"] for r in document["runs"]] == [r["criteria"] for r in everything["runs"]]
    assert all(r["error"] is None for r in document["runs"])
    assert [r["criteria"] for r in judged["runs"]] == [r["criteria"] for r in everything["runs"]]


@pytest.mark.parametrize(
    ("metric", "limit", "recorded"),
    [("position_max_deg", "1 deg", "tracking"), ("current_rms_A", "100 A", "all")],
)
def test_judge_simulates_the_runs_without_signals_recording_what_its_criteria_read(
    tmp_path: Path, monkeypatch, metric: str, limit: str, recorded: str
) -> None:
    """`qualify judge` simulates again the runs that stored no signals, recording the
    tracking signals alone where its criteria read no other, and judges them as the
    campaign did."""
    document, _ = _campaign(tmp_path, monkeypatch, metric, limit)
    rejudging = importlib.import_module("qualify.run.judge")
    calls: list[str] = []
    real = rejudging.simulate

    def spy(rig, controller, scenario, options=None):
        calls.append((options or SimOptions()).signals)
        return real(rig, controller, scenario, options)

    monkeypatch.setattr(rejudging, "simulate", spy)
    folder = tmp_path / "out" / "lean"
    assert main(["judge", str(folder), "--jobs", "1"]) in (0, 1)
    summary = [r for r in document["runs"] if r["detail"] == "summary"]
    assert summary and calls == [recorded] * len(summary)
    judged = json.loads((folder / "results.json").read_text())
    assert [r["criteria"] for r in judged["runs"]] == [r["criteria"] for r in document["runs"]]


def test_judge_of_stored_signals_keeps_a_criterion_that_cannot_be_computed_an_error(
    tmp_path: Path, monkeypatch
) -> None:
    """Runs judged on their stored signals (every run keeps them here) under a criterion
    that cannot be computed: an error saying why, judged on those signals, none simulated."""

    def never(window, context):
        raise EvaluationError("not on this rig")

    metric = Metric("never_deg", "deg", "max", "never computable", never, ("time_s",))
    monkeypatch.setitem(METRICS, metric.name, metric)
    path = tmp_path / "lean.yaml"
    path.write_text(kept_campaign("lean", "{}", "X-1", "never_deg", "1 deg"))
    argv = ["run", str(path), "--out", str(tmp_path / "out"), "--jobs", "1", "--no-rerun"]
    main(argv)
    folder = tmp_path / "out" / "lean"
    assert main(["judge", str(folder), "--jobs", "1"]) == 1
    judged = json.loads((folder / "results.json").read_text())
    assert judged["provenance"]["judgements"][-1]["resimulated_runs"] == 0
    for run in judged["runs"]:
        assert run["verdict"] == "error" and run["criteria"][1]["message"] == "not on this rig"
