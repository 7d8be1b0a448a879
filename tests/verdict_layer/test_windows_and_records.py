"""What the first complete mutation run found untested: windows that end before the run
does, criteria on values that are not numbers, statistics of few runs, junit.xml's bytes,
the git commit in provenance, results.json's check of its runs, and what judge keeps."""

from __future__ import annotations

import json
import math
import platform
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from qualify.cli import main
from qualify.errors import OutputError
from qualify.evaluate import statistics as statistics_module
from qualify.evaluate.criteria import (
    ERROR,
    FAIL,
    PASS,
    EvaluationError,
    evaluate,
    frequency_response,
    window,
    worst_verdict,
)
from qualify.evaluate.metrics import METRICS, Metric, MetricValue, RunContext, register_metric
from qualify.evaluate.statistics import criterion_statistics, yield_lower_bound
from qualify.sinks import results as results_module
from qualify.sinks.junit import write_junit
from qualify.sinks.results import git_commit, provenance, read_results
from tests.campaign_files import write_small

# a time base whose samples are not the decimal values they print as (0.1 * 3 > 0.3)
T = np.arange(12) * 0.1


def test_a_window_holds_its_start_and_not_its_end_whatever_the_float_error() -> None:
    signals = pd.DataFrame({"time_s": T, "x": np.arange(12.0)})
    assert T[3] != 0.3 and T[6] != 0.6  # 0.30000000000000004, 0.6000000000000001
    assert window(signals, 0.3, 0.6).x.tolist() == [3.0, 4.0, 5.0]
    assert window(signals, 0.3, None).x.tolist() == [float(i) for i in range(3, 12)]
    assert window(signals, 0.95, 1.15).x.tolist() == [10.0, 11.0]  # two samples are enough


@pytest.mark.parametrize(
    ("start", "end", "message"),
    [
        (1.05, None, "the window from 1.05 s to the end holds fewer than 2 samples"),
        (0.25, 0.35, "the window from 0.25 s to 0.35 s holds fewer than 2 samples"),
    ],
)
def test_a_window_of_fewer_than_two_samples_says_so(start, end, message) -> None:
    signals = pd.DataFrame({"time_s": T, "x": np.arange(12.0)})
    with pytest.raises(EvaluationError) as caught:
        window(signals, start, end)
    assert str(caught.value) == message


def test_a_criterion_is_computed_over_its_window_only() -> None:
    """The error is 1 Nm before 0.6 s and 3 Nm after: the window [0.2, 0.6) sees 1 Nm."""
    reference = np.full(T.size, 10.0)
    signals = pd.DataFrame(
        {"time_s": T, "torque_ref_Nm": reference, "torque_load_Nm": reference + (T > 0.55) * 2 + 1}
    )
    result = evaluate("TT", "torque_max_Nm", 5.0, 0.2, 0.6, signals, RunContext(), "true")
    assert (result.value, result.time_s) == (1.0, T[2])
    late = evaluate("TT", "torque_max_Nm", 5.0, 0.2, None, signals, RunContext(), "true")
    assert late.value == 3.0


def test_a_criterion_that_cannot_be_computed_keeps_what_it_was_about() -> None:
    flat = pd.DataFrame({"time_s": T, "theta_a_rad": 0.0, "theta_cmd_rad": 0.0})
    result = evaluate("ST-2", "settling_time_s", 0.4, 0.0, None, flat, RunContext(), "true")
    assert result.as_dict() == {
        "id": "ST-2",
        "metric": "settling_time_s",
        "unit": "s",
        "limit": 0.4,
        "value": None,
        "margin": None,
        "verdict": ERROR,
        "time_s": None,
        "message": "no step in the window: the command ends where the angle starts",
        "reading": "true",
    }


@pytest.fixture
def constant_metrics():
    """Two metrics (one of each sense) whose value is given by the test."""
    value = {"x": 0.0}
    names = []
    for sense in ("max", "min"):
        metric = Metric(
            f"given_{sense}_Nm",
            "Nm",
            sense,
            "the value the test gives",
            lambda w, c: MetricValue(value["x"], 0.5, "as given"),
        )
        names.append(register_metric(metric).name)
    yield value
    for name in names:
        METRICS.pop(name)


@pytest.mark.parametrize(
    ("sense", "value", "verdict"),
    [
        ("max", math.inf, FAIL),
        ("max", -math.inf, ERROR),
        ("min", -math.inf, FAIL),
        ("min", math.inf, ERROR),
        ("max", math.nan, ERROR),
        ("min", math.nan, ERROR),
    ],
)
def test_a_value_that_is_not_a_number_fails_only_beyond_the_limit(
    constant_metrics, sense, value, verdict
) -> None:
    constant_metrics["x"] = value
    signals = pd.DataFrame({"time_s": T})
    result = evaluate("G", f"given_{sense}_Nm", 1.0, 0.0, None, signals, RunContext(), "true")
    assert (result.value, result.margin, result.verdict) == (None, None, verdict)
    assert (result.message, result.time_s) == ("as given", 0.5)


def test_the_position_error_is_worst_where_it_peaks() -> None:
    command = np.zeros(T.size)
    angle = np.where(np.arange(T.size) == 7, 0.01, 0.0)
    signals = pd.DataFrame({"time_s": T, "theta_cmd_rad": command, "theta_a_rad": angle})
    result = evaluate("P", "position_max_deg", 1.0, 0.0, None, signals, RunContext(), "true")
    assert result.value == pytest.approx(math.degrees(0.01)) and result.time_s == T[7]


def test_the_frequency_response_is_taken_over_a_window_that_ends() -> None:
    t = np.arange(0, 2.0, 1e-3)
    reference = np.sin(2 * np.pi * 10 * t)
    torque = np.where(t < 1.0, 0.9, 0.5) * reference
    signals = pd.DataFrame({"time_s": t, "torque_ref_Nm": reference, "torque_meas_Nm": torque})
    criteria = [{"metric": "double_ten_gain_error_pct", "start_s": 0.2, "end_s": 1.0}]
    response = frequency_response(
        [{**criteria[0], "reading": "measured"}], signals, RunContext(reference_frequency_Hz=10.0)
    )
    assert response["gain"] == pytest.approx(0.9, rel=1e-9)
    assert response["window_s"] == [0.2, 1.0]


def test_no_verdicts_are_a_pass() -> None:
    assert worst_verdict([]) == PASS


def _run(values: list[float]) -> list[dict]:
    return [
        {
            "id": f"r{i}",
            "criteria": [{"id": "K", "value": v, "verdict": PASS if v <= 1 else FAIL}],
        }
        for i, v in enumerate(values)
    ]


def test_statistics_of_no_run_one_run_and_two_runs() -> None:
    criterion = {"id": "K", "metric": "torque_rms_Nm", "limit": 1.0}
    none = criterion_statistics(criterion, [])
    assert (none["runs"], none["yield_pct"], none["yield_lower_bound_pct"]) == (0, 0.0, 0.0)
    assert none["verdict"] == FAIL and "worst" not in none
    one = criterion_statistics(criterion, _run([0.5]))
    assert (one["std"], one["verdict"]) == (0.0, PASS)
    two = criterion_statistics(criterion, _run([0.25, 0.75]))
    assert two["std"] == pytest.approx(math.sqrt(0.125), rel=1e-12)  # ddof 1: (0.25^2 * 2) / 1


def test_statistics_show_the_confidence_the_criterion_asks_for() -> None:
    criterion = {"id": "K", "metric": "torque_rms_Nm", "limit": 1.0, "yield_confidence": 0.8}
    stats = criterion_statistics(criterion, _run([0.5] * 9 + [2.0]))
    assert stats["yield_confidence"] == 0.8
    assert stats["yield_lower_bound_pct"] == pytest.approx(100 * yield_lower_bound(9, 10, 0.8))
    default = criterion_statistics({**criterion, "yield_confidence": None}, _run([0.5]))
    assert default["yield_confidence"] == statistics_module.DEFAULT_CONFIDENCE


def test_an_impossible_yield_bound_says_what_it_got() -> None:
    with pytest.raises(ValueError, match=r"^need 0 <= passed <= runs and runs > 0, got 3 of 2$"):
        yield_lower_bound(3, 2, 0.95)


def test_junit_is_utf8_with_its_declaration(tmp_path: Path) -> None:
    """Bytes as CI tools read them: the declaration, and a non-ASCII message in UTF-8."""
    failing = {
        "id": "A",
        "metric": "position_max_deg",
        "unit": "°",
        "value": None,
        "limit": 0.5,
        "margin": None,
        "verdict": FAIL,
        "message": "never settled",
    }
    document = {
        "campaign": {"name": "rig"},
        "verdict": FAIL,
        "counts": {"pass": 0, "fail": 1, "error": 0},
        "provenance": {"campaign_sha256": "ab" * 32, "seed": 1, "qualify_version": "1"},
        "criteria": [{"id": "A", "metric": "position_max_deg", "min_yield_pct": None}],
        "statistics": [{"id": "A", "verdict": FAIL}],
        "runs": [{"id": "r", "verdict": FAIL, "wall_s": 0.1, "criteria": [failing]}],
    }
    write_junit(tmp_path / "junit.xml", document)
    data = (tmp_path / "junit.xml").read_bytes()
    assert data.startswith(b"<?xml version='1.0' encoding='utf-8'?>\n")
    assert "limit 0.5 °".encode() in data and b"&#" not in data
    assert b"position_max_deg = n/a \xc2\xb0" in data  # no value: n/a, in its unit


def _git(folder: Path, *args: str) -> str:
    return subprocess.run(
        ["git", *args], cwd=folder, capture_output=True, text=True, check=True
    ).stdout.strip()


@pytest.mark.skipif(shutil.which("git") is None, reason="git is not installed")
def test_the_git_commit_is_the_folder_s_and_says_when_it_is_modified(tmp_path: Path) -> None:
    repo = tmp_path / "repo"
    repo.mkdir()
    _git(repo, "init", "-q")
    (repo / "a.txt").write_text("a\n")
    _git(repo, "add", "a.txt")
    _git(repo, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "a")
    head = _git(repo, "rev-parse", "HEAD")
    assert git_commit(repo) == head
    (repo / "a.txt").write_text("b\n")
    assert git_commit(repo) == f"{head}-dirty"
    outside = tmp_path / "plain"
    outside.mkdir()
    if subprocess.run(["git", "rev-parse"], cwd=outside, capture_output=True).returncode == 0:
        pytest.skip(f"{tmp_path} is inside a git repository")
    assert git_commit(outside) is None  # not a repository: no commit


def test_provenance_names_the_python_and_a_package_that_is_not_installed(
    tmp_path: Path, monkeypatch
) -> None:
    monkeypatch.setattr(results_module, "_PACKAGES", ("numpy", "no-such-package-qualify"))
    record = provenance(tmp_path / "c.yaml", "ab" * 32, 3)
    assert record["python"] == platform.python_version()
    assert record["packages"]["no-such-package-qualify"] is None
    assert record["packages"]["numpy"] == np.__version__
    package = Path(results_module.__file__).resolve().parent
    assert record["git_commit"] == git_commit(package)


@pytest.fixture(scope="module")
def small_folder(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("small")
    campaign = write_small(folder, runs=1, duration=0.3)
    argv = ["run", str(campaign), "--out", str(folder / "out"), "--no-rerun", "--jobs", "1"]
    assert main(argv) in (0, 1)  # it ran; the verdict does not matter here
    return folder / "out" / "small"


@pytest.mark.parametrize(
    "runs",
    [
        {"a": 1},  # not a list
        [["a"]],  # a record that is not a mapping
        [{"id": 7}],  # an id that is not a string
        [{"id": "../escape"}],  # an id that is not a folder name
    ],
)
def test_results_whose_runs_qualify_did_not_write_are_refused(small_folder, runs, tmp_path):
    document = json.loads((small_folder / "results.json").read_text())
    document["runs"] = runs
    edited = tmp_path / "results.json"
    edited.write_text(json.dumps(document))
    with pytest.raises(OutputError) as caught:
        read_results(edited)
    assert str(caught.value) == (
        f"{edited}: its runs are not what qualify writes (a run id that is not a folder "
        "name, or a record of another shape); the folder was edited: run the campaign again"
    )


def test_judge_keeps_what_it_does_not_remake(small_folder) -> None:
    """The campaign's recording is not re-made by judge: its entry (or the reason there is
    none) stays as the run wrote it."""
    import hashlib

    path = small_folder / "results.json"
    recording = small_folder / "small.rrd"
    recording.write_bytes(b"a recording")
    entries = [
        {
            "recording": {
                "file": "small.rrd",
                "size": recording.stat().st_size,
                "sha256": hashlib.sha256(recording.read_bytes()).hexdigest(),
            }
        },
        {"recording_error": "the merge failed: no space left on device"},
    ]
    for judged_before, entry in enumerate(entries):
        document = json.loads(path.read_text())
        document.pop("recording", None)
        document.update(entry)
        path.write_text(json.dumps(document))
        assert main(["judge", str(small_folder), "--jobs", "1"]) in (0, 1)
        judged = json.loads(path.read_text())
        assert {key: judged.get(key) for key in entry} == entry
        assert len(judged["provenance"]["judgements"]) == judged_before + 1


@pytest.mark.parametrize(("shift_deg", "verdict"), [(-7.0, PASS), (12.0, FAIL), (-12.0, FAIL)])
def test_the_double_ten_phase_bounds_a_lead_as_well_as_a_lag(shift_deg, verdict) -> None:
    """T_L = 0.95 T_r shifted by shift_deg (negative: a lag): the criterion judges its size."""
    t = np.arange(0, 2.0, 1e-3)
    reference = np.sin(2 * np.pi * 10 * t)
    load = 0.95 * np.sin(2 * np.pi * 10 * t + math.radians(shift_deg))
    signals = pd.DataFrame({"time_s": t, "torque_ref_Nm": reference, "torque_load_Nm": load})
    context = RunContext(reference_frequency_Hz=10.0)
    phase = evaluate("DT-P", "double_ten_phase_lag_deg", 10.0, 0.0, None, signals, context, "true")
    assert phase.value == pytest.approx(abs(shift_deg), rel=1e-9) and phase.verdict == verdict
