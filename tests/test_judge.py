"""`qualify judge`: the campaign's own verdict, re-judged under edited criteria only, with
every artefact agreeing afterwards."""

from __future__ import annotations

import hashlib
import json
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from qualify.cli import main
from tests.campaign_files import SHIPPED, write_small

ROOT = Path(__file__).resolve().parent.parent


def _results(folder: Path) -> dict:
    return json.loads((folder / "results.json").read_text())


def _judged_values(document: dict) -> list:
    criteria = [(r["id"], r["verdict"], r["criteria"]) for r in document["runs"]]
    return [criteria, document["statistics"], document["verdict"]]


@pytest.fixture(scope="module")
def shipped(shipped_results: Path, tmp_path_factory) -> Path:
    """A copy of every shipped campaign's results (judge adds to each one's history)."""
    out = tmp_path_factory.mktemp("judged") / "shipped"
    shutil.copytree(shipped_results, out)
    return out


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_judge_reproduces_every_value_of_every_shipped_campaign(shipped, path, capsys) -> None:
    """Stored below the control rate (Monte Carlo: 200 Hz) or at it: the same numbers."""
    folder = next(
        f
        for f in shipped.iterdir()
        if (f / "results.json").is_file()
        and _results(f)["provenance"]["campaign_file"] == str(path.resolve())
    )
    before = _results(folder)
    status = main(["judge", str(folder), "--jobs", "2"])
    after = _results(folder)
    assert _judged_values(after) == _judged_values(before)
    assert status == (0 if before["verdict"] == "pass" else 1)
    assert "0 verdict(s) changed" in capsys.readouterr().out
    judgement = after["provenance"]["judgements"][-1]
    assert (judgement["verdict_before"], judgement["verdict_after"]) == (
        before["verdict"],
        before["verdict"],
    )
    storage = before["configuration"]["simulation"]["storage_rate_Hz"]
    rate = before["configuration"]["simulation"]["control_rate_Hz"]
    if storage is not None and storage < rate:  # judged on signals simulated again
        assert judgement["resimulated_runs"] == len(before["runs"])


@pytest.fixture
def small_run(tmp_path: Path) -> tuple[Path, Path]:
    """The small campaign with limits it meets (one Monte Carlo draw, 2 controllers)."""
    campaign = write_small(tmp_path, runs=1)
    text = campaign.read_text().replace("limit: 0.3 Nm", "limit: 0.4 Nm")
    campaign.write_text(text.replace("limit: 0.5 deg", "limit: 1 deg"))
    out = tmp_path / "out"
    assert main(["run", str(campaign), "--out", str(out), "--jobs", "1", "--no-rerun"]) == 0
    return campaign, out / "small"


def _edited(campaign: Path, old: str, new: str) -> Path:
    text = campaign.read_text()
    assert old in text
    edited = campaign.with_name("edited.yaml")
    edited.write_text(text.replace(old, new))
    return edited


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


@pytest.mark.parametrize(
    ("old", "new", "named"),
    [
        (
            "gradient_Nm_per_deg: 8",
            "gradient_Nm_per_deg: 12",
            "configuration.loads.spring.gradient_Nm_per_deg: 8.0 -> 12.0",
        ),
        ("seed: 11", "seed: 12", "seed: 11 -> 12"),
        ("frequency_Hz: 1.5", "frequency_Hz: 2", "profiles.sine.frequency_Hz: 1.5 -> 2.0"),
        ("sigma_pct: 10", "sigma_pct: 20", "monte_carlo.dispersions"),
    ],
)
def test_judge_refuses_a_changed_run_definition_and_names_the_key(
    small_run, old, new, named, capsys
) -> None:
    campaign, folder = small_run
    before = _snapshot(folder)
    assert main(["judge", str(folder), "--campaign", str(_edited(campaign, old, new))]) == 2
    message = capsys.readouterr().err
    assert named in message and "qualify run --resume" in message
    assert _snapshot(folder) == before  # nothing rewritten


def test_judge_refuses_a_changed_profile_file(tmp_path: Path, capsys) -> None:
    profile = tmp_path / "cmd.csv"
    profile.write_text("time_s,theta_cmd_deg\n0,0\n0.1,1\n0.2,2\n0.3,1\n0.4,0\n")
    campaign = tmp_path / "recorded.yaml"
    campaign.write_text(
        "campaign: {name: recorded}\nactuator: coupled\n"
        "profiles: {log: {type: recorded, file: cmd.csv}}\n"
        "loads: {spring: {type: proportional, gradient_Nm_per_deg: 5}}\n"
        "controllers: {afsmc: {type: afsmc}}\n"
        "criteria: [{id: PT-1, metric: position_max_deg, limit: 5 deg}]\n"
    )
    out = tmp_path / "out"
    main(["run", str(campaign), "--out", str(out), "--jobs", "1", "--no-rerun"])
    document = _results(out / "recorded")
    assert document["runs"][0]["error"] is None  # it ran (and its profile file was read)
    entry = next(f for f in document["inputs"] if f["role"] == "profile")
    assert entry["sha256"] == hashlib.sha256(profile.read_bytes()).hexdigest()
    assert entry["size"] == profile.stat().st_size
    assert {f["role"] for f in document["inputs"]} == {"campaign", "profile"}
    profile.write_text(profile.read_text().replace("0.2,2", "0.2,3"))
    capsys.readouterr()
    assert main(["judge", str(out / "recorded")]) == 2
    assert f"input files.{profile.resolve()}" in capsys.readouterr().err


def test_judge_under_edited_criteria_leaves_every_artefact_agreeing(small_run, capsys) -> None:
    campaign, folder = small_run
    simulated = _results(folder)
    strict = _edited(campaign, "limit: 0.4 Nm", "limit: 0.00001 Nm")
    capsys.readouterr()
    assert main(["judge", str(folder), "--campaign", str(strict), "--jobs", "1"]) == 1
    assert "afsmc-mc0000 TT-2: pass -> fail" in capsys.readouterr().out
    document = _results(folder)
    assert document["verdict"] == "fail"
    for record in document["runs"]:
        stored = json.loads((folder / "runs" / record["id"] / "result.json").read_text())
        assert stored == record  # each run's result.json is what results.json says
        tt2 = next(c for c in stored["criteria"] if c["id"] == "TT-2")
        assert (tt2["limit"], tt2["verdict"]) == (pytest.approx(1e-5), "fail")
        page = (folder / "runs" / record["id"] / "index.html").read_text()
        assert "Re-judged on" in page and "FAIL" in page
    suite = ET.parse(folder / "junit.xml").getroot().find("testsuite")
    assert int(suite.get("failures")) >= 1
    page = (folder / "index.html").read_text()
    assert "FAIL: criteria not met" in page and "≤ 1×10⁻⁵ Nm" in page
    assert 'id="judgements"' in page and "PASS &rarr; FAIL" in page
    for python in ("None", "True", "False"):  # the configuration reads as text, not Python
        assert f"<td>{python}</td>" not in page
    provenance = document["provenance"]
    sha = hashlib.sha256(strict.read_bytes()).hexdigest()
    assert provenance["simulated_under"] == simulated["provenance"]["simulated_under"]
    assert provenance["campaign_sha256"] == sha != provenance["simulated_under"]["campaign_sha256"]
    (judgement,) = provenance["judgements"]
    assert judgement["campaign_sha256"] == sha and judgement["verdict_changes"] >= 1
    # the edited campaign resumes from the judged runs: nothing is simulated again
    out = folder.parent
    assert main(["run", str(strict), "--out", str(out), "--resume", "--no-rerun"]) == 1
    assert "2 resumed" in capsys.readouterr().out


def test_judge_of_results_from_another_format_says_so(small_run, capsys) -> None:
    _, folder = small_run
    document = _results(folder)
    document["format_version"] = 1
    (folder / "results.json").write_text(json.dumps(document))
    assert main(["judge", str(folder)]) == 2
    assert "results format 1" in capsys.readouterr().err


def test_a_window_outside_the_run_is_rejected_before_running(tmp_path: Path, capsys) -> None:
    campaign = write_small(tmp_path, runs=1, duration=0.4)
    late = _edited(
        campaign, "window: {start_s: 0.2}}\n  - {id: TT-2", "window: {start_s: 12}}\n  - {id: TT-2"
    )
    assert main(["validate", str(late)]) == 2
    message = capsys.readouterr().err
    line = next(
        i for i, text in enumerate(late.read_text().splitlines(), 1) if "start_s: 12" in text
    )
    assert f"edited.yaml:{line}: criteria[0] (TT-1).window.start_s: 12 s is outside run" in message
    assert "lasts 0.4 s" in message
    shutil.rmtree(tmp_path / "out", ignore_errors=True)


DOUBLE_TEN = """\
campaign: {name: response, description: Two frequencies of the double-ten response.}
actuator: locked
simulation: {duration_s: 0.8}
torque_reference: {type: sine, amplitude_Nm: 10, frequency_Hz: 10}
controllers: {afsmc: {type: afsmc}}
matrix: {torque_reference.frequency_Hz: [5, 40]}
criteria:
  - {id: DT-A, metric: double_ten_gain_error_pct, limit: 10, window: {start_s: 0.3}}
  - {id: DT-P, metric: double_ten_phase_lag_deg, limit: 10 deg, window: {start_s: 0.3}}
"""


def test_the_stored_frequency_response_is_the_double_ten_criteria_s(tmp_path: Path) -> None:
    """Each run's results hold T_L/T_r over the double-ten window: the same gain and phase as
    its criteria, before and after judge moves the window; the campaign page plots them."""
    campaign = tmp_path / "response.yaml"
    campaign.write_text(DOUBLE_TEN)
    out = tmp_path / "out"
    assert main(["run", str(campaign), "--out", str(out), "--jobs", "1", "--no-rerun"]) == 0
    folder = out / "response"

    def check(start_s: float) -> None:
        for record in _results(folder)["runs"]:
            response = record["frequency_response"]
            values = {c["id"]: c["value"] for c in record["criteria"]}
            assert response["window_s"] == [start_s, None]
            assert 100 * abs(response["gain"] - 1) == pytest.approx(values["DT-A"], rel=1e-12)
            assert abs(response["phase_deg"]) == pytest.approx(values["DT-P"], rel=1e-12)
        assert "Amplitude ratio |T_L / T_r|" in (folder / "index.html").read_text()

    check(0.3)
    frequencies = [r["frequency_response"]["frequency_Hz"] for r in _results(folder)["runs"]]
    assert sorted(frequencies) == [5.0, 40.0]
    later = _edited(campaign, "start_s: 0.3", "start_s: 0.5")
    assert main(["judge", str(folder), "--campaign", str(later), "--jobs", "1"]) == 0
    check(0.5)
