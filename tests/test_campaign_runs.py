"""Campaigns end to end through the command line: outputs read back, determinism, resume."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from qualify.campaign.expand import expand
from qualify.campaign.loader import load_campaign
from qualify.cli import main
from qualify.sim.signals import SIGNAL_NAMES
from qualify.sinks import results
from qualify.sinks.results import code_sha256, sources_sha256
from tests.campaign_files import SHIPPED, write_small

ROOT = Path(__file__).resolve().parent.parent


def _runs_without_timing(folder: Path) -> list[dict]:
    document = json.loads((folder / "results.json").read_text())
    return [
        {k: v for k, v in r.items() if k not in ("wall_s", "timing", "files")}
        for r in document["runs"]
    ]


def test_campaign_outputs_read_back(tmp_path: Path, capsys) -> None:
    campaign = write_small(tmp_path)
    status = main(["run", str(campaign), "--out", str(tmp_path / "out"), "--jobs", "1"])
    folder = tmp_path / "out" / "small"
    document = json.loads((folder / "results.json").read_text())
    assert status == (0 if document["verdict"] == "pass" else 1)
    assert len(document["runs"]) == 6
    assert document["provenance"]["campaign_sha256"] == load_campaign(campaign).sha256
    assert document["provenance"]["qualify_version"]
    run = document["runs"][0]
    assert run["id"] == "afsmc-mc0000" and set(run["parameters"]) >= {
        "controller",
        "rig.shaft.stiffness_Nm_per_rad",
    }
    criterion = run["criteria"][1]
    assert criterion["unit"] == "Nm" and criterion["limit"] == 0.3
    assert criterion["margin"] == pytest.approx(0.3 - criterion["value"])
    # the signal table at the storage rate (1 kHz of a 10 kHz run), names with units
    signals = pd.read_parquet(folder / "runs" / run["id"] / "signals.parquet")
    assert len(signals) == 500 and set(SIGNAL_NAMES) <= set(signals.columns)
    assert signals.time_s.diff().iloc[1] == pytest.approx(1e-3)
    # JUnit: one testcase per run and criterion
    suite = ET.parse(folder / "junit.xml").getroot().find("testsuite")
    assert int(suite.get("tests")) == 6 * 3
    statistics = {s["id"]: s for s in document["statistics"]}
    assert statistics["TT-1"]["runs"] == 6 and 0 <= statistics["TT-1"]["yield_pct"] <= 100
    assert "small: " in capsys.readouterr().out


def test_results_are_identical_for_any_number_of_jobs(tmp_path: Path) -> None:
    campaign = write_small(tmp_path, runs=4)
    main(["run", str(campaign), "--out", str(tmp_path / "one"), "--jobs", "1"])
    main(["run", str(campaign), "--out", str(tmp_path / "two"), "--jobs", "2"])
    assert _runs_without_timing(tmp_path / "one" / "small") == _runs_without_timing(
        tmp_path / "two" / "small"
    )
    for run in ("afsmc-mc0002", "pid-mc0003"):
        a = pd.read_parquet(tmp_path / "one" / "small" / "runs" / run / "signals.parquet")
        b = pd.read_parquet(tmp_path / "two" / "small" / "runs" / run / "signals.parquet")
        assert a.equals(b)


def test_monte_carlo_draws_follow_the_campaign_seed(tmp_path: Path) -> None:
    first = expand(load_campaign(write_small(tmp_path, runs=5)))
    again = expand(load_campaign(write_small(tmp_path, runs=5)))
    assert [s.parameters for s in first] == [s.parameters for s in again]
    stiffness = [s.parameters["rig.shaft.stiffness_Nm_per_rad"] for s in first]
    # one draw per Monte Carlo index, the same for both controllers (paired comparison)
    assert len(set(stiffness[:5])) == 5 and stiffness[:5] == stiffness[5:]
    assert len({s.seed for s in first}) == len(first)  # but every run has its own seed
    other = (tmp_path / "small.yaml").read_text().replace("seed: 11", "seed: 12")
    (tmp_path / "other.yaml").write_text(other)
    assert expand(load_campaign(tmp_path / "other.yaml"))[0].parameters != first[0].parameters


def test_killed_campaign_resumes_to_the_same_results(tmp_path: Path) -> None:
    campaign = write_small(tmp_path, runs=6, duration=3.0)  # ~0.3 s a run: the kill lands mid-way
    reference = tmp_path / "reference"
    main(["run", str(campaign), "--out", str(reference), "--jobs", "1"])

    out = tmp_path / "interrupted"
    command = [
        sys.executable,
        "-m",
        "qualify.cli",
        "run",
        str(campaign),
        "--out",
        str(out),
        "--jobs",
        "2",
    ]
    process = subprocess.Popen(
        command, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    runs = out / "small" / "runs"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(list(runs.glob("*/result.json"))) < 3:
        time.sleep(0.05)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    finished = len(list(runs.glob("*/result.json")))
    assert 3 <= finished < 12, "the kill should land mid-campaign"
    assert not (out / "small" / "results.json").exists()

    result = subprocess.run([*command, "--resume"], capture_output=True, text=True, check=False)
    assert f"{finished} resumed" in result.stdout or f"{finished + 1} resumed" in result.stdout
    assert _runs_without_timing(out / "small") == _runs_without_timing(reference / "small")
    # the envelopes of the runs finished before the kill (none saved: simulated again for
    # them) and after it are those of the uninterrupted campaign, bit for bit
    pd.testing.assert_frame_equal(
        pd.read_parquet(out / "small" / "envelopes.parquet"),
        pd.read_parquet(reference / "small" / "envelopes.parquet"),
        check_exact=True,
    )
    for run in _runs_without_timing(reference / "small"):
        assert (out / "small" / "runs" / run["id"] / "recording.rrd").is_file()


def test_resume_runs_again_a_run_whose_files_were_damaged(tmp_path: Path, capsys) -> None:
    campaign = write_small(tmp_path, runs=2, duration=0.5)
    out = tmp_path / "out"
    status = main(["run", str(campaign), "--out", str(out), "--jobs", "1"])
    reference = _runs_without_timing(out / "small")
    runs = sorted((out / "small" / "runs").iterdir())
    damaged = runs[1] / "signals.parquet"
    original = pd.read_parquet(damaged)
    damaged.write_bytes(damaged.read_bytes()[:100])  # as an operating-system crash may leave it
    capsys.readouterr()

    assert main(["run", str(campaign), "--out", str(out), "--jobs", "1", "--resume"]) == status
    assert f"{len(reference) - 1} resumed" in capsys.readouterr().out
    assert _runs_without_timing(out / "small") == reference
    pd.testing.assert_frame_equal(pd.read_parquet(damaged), original)


def test_resume_and_judge_refuse_the_runs_of_other_code(tmp_path: Path, capsys) -> None:
    """A run simulated by other qualify code (its ``code_sha256``) is simulated again on
    resume, never mixed in; judge refuses to simulate it again under this code."""
    campaign = write_small(tmp_path, runs=1, duration=0.5)
    out = tmp_path / "out"
    status = main(["run", str(campaign), "--out", str(out), "--jobs", "1"])
    reference = _runs_without_timing(out / "small")
    assert {r["code_sha256"] for r in reference} == {code_sha256()}
    provenance = json.loads((out / "small" / "results.json").read_text())["provenance"]
    assert provenance["code_sha256"] == provenance["simulated_under"]["code_sha256"]
    record_file = out / "small" / "runs" / "pid-mc0000" / "result.json"
    record = json.loads(record_file.read_text())
    record_file.write_text(json.dumps({**record, "code_sha256": "0" * 64}))
    results = out / "small" / "results.json"
    document = json.loads(results.read_text())
    for run in document["runs"]:
        run["code_sha256"] = "0" * 64 if run["id"] == "pid-mc0000" else run["code_sha256"]
    results.write_text(json.dumps(document))
    before = results.read_bytes()
    leftover = record_file.parent / "baseline.parquet"  # a file this run does not write
    leftover.write_bytes(b"written by the other code")
    state = np.load(out / "small" / ".envelopes-state.npz")
    assert str(state["code"]) == code_sha256()  # the envelopes saved are of this code
    capsys.readouterr()

    # stored at 1 kHz of 10: judge would simulate it again, with other numbers
    assert main(["judge", str(out / "small"), "--jobs", "1"]) == 2
    message = capsys.readouterr().err
    assert "1 runs (pid-mc0000) were simulated by other qualify code" in message
    assert "qualify run --resume" in message and "Traceback" not in message
    assert results.read_bytes() == before

    assert main(["run", str(campaign), "--out", str(out), "--jobs", "1", "--resume"]) == status
    assert f"{len(reference) - 1} resumed" in capsys.readouterr().out
    assert _runs_without_timing(out / "small") == reference
    assert not leftover.exists()  # simulated again from an empty folder
    assert not leftover.exists()  # simulated again from an empty folder


def test_the_code_digest_follows_every_source_and_only_the_sources(
    tmp_path: Path, monkeypatch
) -> None:
    package = ROOT / "qualify"
    copy = tmp_path / "qualify"
    shutil.copytree(package, copy, ignore=shutil.ignore_patterns("__pycache__"))
    digest = sources_sha256(copy)
    assert digest == sources_sha256(package)
    (copy / "sim" / "__pycache__").mkdir()
    (copy / "sim" / "__pycache__" / "kernel.cpython.pyc").write_bytes(b"compiled")
    (copy / "_data" / "notes.txt").write_text("not code")
    assert sources_sha256(copy) == digest
    kernel = copy / "sim" / "kernel.py"
    source = kernel.read_text()
    kernel.write_text(source + "# a comment\n")
    assert sources_sha256(copy) != digest
    kernel.write_text(source)
    (copy / "sim" / ".#kernel.py").symlink_to("nowhere")  # an editor's lock: not a source
    assert sources_sha256(copy) == digest
    (copy / "sim" / "kernel.py").rename(copy / "sim" / "kernel2.py")
    assert sources_sha256(copy) != digest
    (copy / "sim" / "kernel2.py").rename(copy / "sim" / "kernel.py")
    assert sources_sha256(copy) == digest
    # another numerical library or Python: other code
    version = results.metadata.version
    monkeypatch.setattr(
        results.metadata, "version", lambda n: "0" if n == "llvmlite" else version(n)
    )
    assert sources_sha256(copy) != digest
    monkeypatch.undo()
    monkeypatch.setattr(results.platform, "python_version", lambda: "3.99.0")
    assert sources_sha256(copy) != digest


def test_judge_reports_changed_verdicts(tmp_path: Path, capsys) -> None:
    campaign = write_small(tmp_path, runs=1)
    out = tmp_path / "out"
    main(["run", str(campaign), "--out", str(out), "--jobs", "1"])
    strict = campaign.read_text().replace("limit: 0.3 Nm", "limit: 0.00001 Nm")
    edited = tmp_path / "edited.yaml"
    edited.write_text(strict)
    capsys.readouterr()
    status = main(["judge", str(out / "small"), "--campaign", str(edited), "--jobs", "1"])
    output = capsys.readouterr().out
    assert status == 1
    assert "afsmc-mc0000 TT-2: pass -> fail" in output
    document = json.loads((out / "small" / "results.json").read_text())
    assert document["runs"][0]["criteria"][1]["limit"] == pytest.approx(1e-5)


def test_schema_and_reference_are_current(capsys) -> None:
    from qualify.campaign.reference import render_reference

    main(["schema"])
    schema = json.loads(capsys.readouterr().out)
    assert schema == json.loads((ROOT / "schema" / "campaign.schema.json").read_text())
    assert {"campaign", "controllers", "criteria", "matrix", "monte_carlo"} <= set(
        schema["properties"]
    )
    assert render_reference() == (ROOT / "docs" / "campaigns.md").read_text(), (
        "docs/campaigns.md is stale: run `qualify schema --markdown > docs/campaigns.md`"
    )


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_shipped_campaigns_validate(path: Path) -> None:
    assert main(["validate", str(path)]) == 0


def test_rig_characterisation_campaign_matches_the_analytic_transfer_function(
    tmp_path: Path,
) -> None:
    status = main(
        [
            "run",
            str(ROOT / "campaigns" / "rig_characterisation.yaml"),
            "--out",
            str(tmp_path),
            "--jobs",
            "2",
        ]
    )
    document = json.loads((tmp_path / "rig-characterisation" / "results.json").read_text())
    assert status == 0 and document["verdict"] == "pass"
    worst = max(
        c["value"]
        for r in document["runs"]
        for c in r["criteria"]
        if c["metric"] == "rig_gain_error_pct"
    )
    assert worst < 0.01  # % : agreement far inside the 0.5 % requirement


def test_a_failed_campaign_recording_leaves_the_results(
    tmp_path: Path, capsys, monkeypatch
) -> None:
    from qualify.run import executor

    def fail(*_: object) -> None:
        raise RuntimeError("the campaign's recording could not be written: disk full")

    monkeypatch.setattr(executor, "write_envelope_recording", fail)
    campaign = write_small(tmp_path, runs=1, duration=0.3)
    status = main(["run", str(campaign), "--out", str(tmp_path / "out"), "--jobs", "1"])
    folder = tmp_path / "out" / "small"
    document = json.loads((folder / "results.json").read_text())
    assert status in (0, 1) and len(document["runs"]) == 2
    assert document["recording_error"] == "the campaign's recording could not be written: disk full"
    assert (folder / "junit.xml").is_file() and (folder / "index.html").is_file()
    assert not (folder / "small.rrd").exists() and not list(folder.glob(".small.rrd*"))
    assert "warning: small: no campaign recording: the campaign's recording could not" in (
        capsys.readouterr().err
    )
