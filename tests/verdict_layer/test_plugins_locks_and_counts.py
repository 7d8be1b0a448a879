"""What the second mutation run left alive: a plug-in metric's registration checks, the
plug-ins named in provenance and in each judgement, judge's hold on the folder, junit.xml's
counts and texts of several errors and failures, and the reading a criterion reports."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from qualify import plugins
from qualify.cli import main
from qualify.errors import OutputError
from qualify.evaluate import metrics
from qualify.evaluate.criteria import ERROR, FAIL, PASS, evaluate, not_evaluated
from qualify.evaluate.metrics import (
    METRICS,
    Metric,
    MetricError,
    MetricValue,
    RunContext,
    register_metric,
)
from qualify.run.judge import judge_folder
from qualify.run.lock import folder_lock
from qualify.sinks.junit import write_junit
from qualify.units import UNITS
from tests.campaign_files import write_small


def _metric(**changes) -> Metric:
    fields = {
        "name": "plug_Nm",
        "unit": "Nm",
        "sense": "max",
        "description": "a plug-in's",
        "compute": lambda w, c: MetricValue(0.0),
    }
    return Metric(**{**fields, **changes})


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"name": "2nd_Nm"}, "metric '2nd_Nm': a name is letters, digits and _, from a letter"),
        ({"name": "torque_rms_Nm"}, "metric 'torque_rms_Nm': the name is taken"),
        ({"sense": "lower"}, "metric 'plug_Nm': sense 'lower', expected 'max' or 'min'"),
        ({"unit": "furlong"}, f"metric 'plug_Nm': unit 'furlong', expected one of {sorted(UNITS)}"),
        ({"compute": 3.0}, "metric 'plug_Nm': compute is not a function of (window, context)"),
        (
            {"columns": ["torque_ref_Nm"]},
            "metric 'plug_Nm': columns ['torque_ref_Nm'], expected a tuple of names or None",
        ),
        (
            {"columns": ("time_s", 3)},
            "metric 'plug_Nm': columns ('time_s', 3), expected a tuple of names or None",
        ),
    ],
)
def test_a_metric_registered_badly_is_refused_saying_why(changes, message) -> None:
    with pytest.raises(MetricError) as caught:
        register_metric(_metric(**changes))
    assert str(caught.value) == message
    assert "plug_Nm" not in METRICS


@pytest.mark.parametrize("columns", [None, (), ("time_s", "torque_ref_Nm")])
def test_a_metric_declaring_its_columns_or_none_is_registered(columns, monkeypatch) -> None:
    monkeypatch.setattr(metrics, "METRICS", dict(METRICS))
    assert register_metric(_metric(columns=columns)).columns == columns
    assert metrics.METRICS["plug_Nm"].columns == columns


def test_a_criterion_reports_the_reading_it_judged() -> None:
    t = np.arange(10) * 0.1
    signals = pd.DataFrame({"time_s": t, "u_V": np.ones(10)})
    for reading in ("true", "measured"):
        result = evaluate(
            "E", "control_effort_rms_V", 2.0, 0.0, None, signals, RunContext(), reading
        )
        assert (result.value, result.verdict, result.reading) == (1.0, PASS, reading)


@pytest.fixture
def small_folder(tmp_path: Path) -> tuple[Path, Path]:
    campaign = write_small(tmp_path, runs=1, duration=0.3)
    out = tmp_path / "out"
    assert main(["run", str(campaign), "--out", str(out), "--no-rerun", "--jobs", "1"]) in (0, 1)
    return campaign, out / "small"


def test_judge_names_the_plugins_it_judged_with(small_folder, tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(plugins, "_LOADED", {})  # this test's plug-ins only
    module = tmp_path / "nothing_plugin.py"
    module.write_text('"""A plug-in that adds nothing."""\n')
    entry = plugins.load_plugin(str(module))
    _, folder = small_folder
    judge_folder(folder)
    document = json.loads((folder / "results.json").read_text())
    assert document["provenance"]["plugins"] == [entry]
    assert document["provenance"]["judgements"][-1]["plugins"] == [entry]


def test_judge_holds_the_folder_while_it_writes(small_folder, tmp_path) -> None:
    """A metric computed during judge tries to take the folder: judge holds it, and says
    so; while another command holds it, judge is refused."""
    campaign, folder = small_folder
    seen: list[str] = []

    def peek(window, context):
        try:
            with folder_lock(folder, "report"):
                seen.append("free")
        except OutputError as exc:
            seen.append(str(exc))
        return MetricValue(0.0)

    register_metric(_metric(name="peek_Nm", compute=peek))
    try:
        edited = tmp_path / "peek.yaml"
        edited.write_text(
            campaign.read_text().replace(
                "criteria:\n", "criteria:\n  - {id: PK, metric: peek_Nm, limit: 1 Nm}\n"
            )
        )
        judge_folder(folder, edited)
    finally:
        METRICS.pop("peek_Nm")
    assert seen and all(
        text.startswith(f"{folder}: in use by qualify judge (pid ") for text in seen
    )
    with folder_lock(folder, "run"), pytest.raises(OutputError) as caught:
        judge_folder(folder)
    assert str(caught.value).startswith(f"{folder}: in use by qualify run (pid ")


def _criterion(cid: str, verdict: str, value: float | None) -> dict:
    return {
        "id": cid,
        "metric": "torque_max_Nm",
        "unit": "Nm",
        "limit": 0.3,
        "value": value,
        "margin": None if value is None else round(0.3 - value, 12),
        "verdict": verdict,
        "time_s": None,
        "message": "" if value is not None else "zero reference",
        "reading": "measured",
    }


def test_junit_counts_and_words_every_error_and_failure(tmp_path: Path) -> None:
    """Two runs that no criterion judges, in error; a criterion in error; two criteria
    judged on yields that fail."""
    criteria = [
        {"id": "A", "metric": "torque_max_Nm", "min_yield_pct": None},
        {"id": "Y1", "metric": "torque_max_Nm", "min_yield_pct": 90.0},
        {"id": "Y2", "metric": "position_max_deg", "min_yield_pct": 90.0},
    ]
    stats = {"runs": 2, "passed": 1, "yield_pct": 50.0, "unit": "Nm", "verdict": FAIL}
    runs = [
        {"id": "e1", "verdict": ERROR, "wall_s": 0.1, "error": "diverged", "criteria": []},
        {"id": "e2", "verdict": ERROR, "wall_s": 0.1, "error": "NaN in u", "criteria": []},
        {
            "id": "r1",
            "verdict": ERROR,
            "wall_s": 0.3,
            "error": None,
            "criteria": [
                _criterion("A", ERROR, None),
                _criterion("Y1", PASS, 0.1),
                _criterion("Y2", FAIL, 0.5),
            ],
        },
        {
            "id": "r2",
            "verdict": FAIL,
            "wall_s": 0.3,
            "error": None,
            "criteria": [
                *not_evaluated([{"id": "A", "metric": "torque_max_Nm", "limit": 0.3}], "x"),
                _criterion("Y1", FAIL, 0.5),
                _criterion("Y2", PASS, 0.1),
            ],
        },
    ]
    document = {
        "campaign": {"name": "rig"},
        "verdict": ERROR,
        "counts": {PASS: 0, FAIL: 1, ERROR: 3},
        "provenance": {"campaign_sha256": "ab" * 32, "seed": 1, "qualify_version": "1"},
        "criteria": criteria,
        "statistics": [{"id": "A", "verdict": ERROR}]
        + [{"id": k, **stats, "min_yield_pct": 90.0} for k in ("Y1", "Y2")],
        "runs": runs,
    }
    write_junit(tmp_path / "junit.xml", document)
    import xml.etree.ElementTree as ET

    suite = ET.parse(tmp_path / "junit.xml").getroot().find("testsuite")
    assert (suite.get("errors"), suite.get("failures")) == ("4", "2")
    cases = {(c.get("classname"), c.get("name")): c for c in suite.iter("testcase")}
    for run, text in (("e1", "diverged"), ("e2", "NaN in u")):
        error = cases[(f"rig.{run}", "run")].find("error")
        assert (error.get("message"), error.text, error.get("type")) == (text, text, "error")
    error = cases[("rig.r1", "A")].find("error")
    assert (error.text, error.get("type")) == ("zero reference", "torque_max_Nm")
    for cid, metric in (("Y1", "torque_max_Nm"), ("Y2", "position_max_deg")):
        failure = cases[("rig.yield", cid)].find("failure")
        assert failure.get("type") == metric and failure.text == failure.get("message")


def test_a_new_provenance_lists_the_plugins_loaded(tmp_path: Path, monkeypatch) -> None:
    from qualify.sinks.results import provenance

    monkeypatch.setattr(plugins, "_LOADED", {})
    assert provenance(tmp_path / "c.yaml", "ab" * 32, 1)["plugins"] == []
    module = tmp_path / "other_plugin.py"
    module.write_text('"""Another plug-in that adds nothing."""\n')
    entry = plugins.load_plugin(str(module))
    assert provenance(tmp_path / "c.yaml", "ab" * 32, 1)["plugins"] == [entry]
    assert entry["sha256"] == __import__("hashlib").sha256(module.read_bytes()).hexdigest()


def test_the_git_commit_is_the_package_s_wherever_qualify_runs(tmp_path: Path, monkeypatch):
    from qualify.sinks import results
    from qualify.sinks.results import git_commit, provenance

    package = Path(results.__file__).resolve().parent
    expected = git_commit(package)
    monkeypatch.chdir(tmp_path)  # a folder of no repository: the package's commit all the same
    assert provenance(tmp_path / "c.yaml", "ab" * 32, 1)["git_commit"] == expected
