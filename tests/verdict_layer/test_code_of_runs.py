"""The code a run was simulated by (its ``code_sha256``) in judge: a run judged on its
stored signals may come from other code, a run judge would simulate again may not."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from qualify.cli import main
from qualify.plugins import plugins_sha256
from qualify.run.judge import judge_folder
from qualify.sinks.results import code_sha256
from tests.campaign_files import write_small
from tests.verdict_layer.test_judge_verdicts import FULL_RATE

OTHER = "0" * 64


def _results(folder: Path) -> dict:
    return json.loads((folder / "results.json").read_text())


def _as_if_simulated_by_other_code(folder: Path, runs: int | None = None) -> None:
    """The first ``runs`` runs (all if None) as if simulated by other code."""
    document = _results(folder)
    document["provenance"]["code_sha256"] = OTHER
    document["provenance"]["simulated_under"]["code_sha256"] = OTHER
    for run in document["runs"][:runs]:
        run["code_sha256"] = OTHER
    (folder / "results.json").write_text(json.dumps(document))


def test_runs_of_other_code_judged_on_their_stored_signals(tmp_path: Path, monkeypatch) -> None:
    campaign = tmp_path / "full.yaml"
    campaign.write_text(FULL_RATE)  # stored at the control rate; one run errors
    main(["run", str(campaign), "--out", str(tmp_path / "out"), "--jobs", "1", "--no-rerun"])
    folder = tmp_path / "out" / "full-rate"
    before = _results(folder)
    assert {r["code_sha256"] for r in before["runs"]} == {code_sha256()}
    assert before["provenance"]["code_sha256"] == code_sha256()
    # the plug-ins loaded in this process (by earlier tests, or none) simulated the runs
    assert {r["plugins_sha256"] for r in before["runs"]} == {plugins_sha256()}
    _as_if_simulated_by_other_code(folder)

    judging = "1" * 64  # judged as with a plug-in loaded: the values are of its metrics
    monkeypatch.setattr("qualify.run.judge.plugins_sha256", lambda: judging)
    judgement = judge_folder(folder, jobs=1)
    assert judgement.resimulated == 0
    after = _results(folder)
    assert [r["criteria"] for r in after["runs"]] == [r["criteria"] for r in before["runs"]]
    assert {r["code_sha256"] for r in after["runs"]} == {OTHER}  # the code that simulated it
    assert {r["plugins_sha256"] for r in after["runs"]} == {judging}  # those that judged it
    assert after["provenance"]["code_sha256"] == code_sha256()  # the code that judged it
    assert after["provenance"]["simulated_under"]["code_sha256"] == OTHER
    assert after["provenance"]["judgements"][-1]["code_sha256"] == code_sha256()


@pytest.mark.parametrize(
    ("runs", "listed"),
    [
        (5, "5 runs (afsmc-mc0000, afsmc-mc0001, afsmc-mc0002, pid-mc0000, pid-mc0001)"),
        (6, "6 runs (afsmc-mc0000, afsmc-mc0001, afsmc-mc0002, pid-mc0000, pid-mc0001 and 1 more)"),
    ],
)
def test_runs_of_other_code_judge_would_simulate_again_are_refused(
    tmp_path: Path, capsys, runs: int, listed: str
) -> None:
    campaign = write_small(tmp_path, runs=3, duration=0.3)  # 6 runs stored at 1 kHz of 10
    main(["run", str(campaign), "--out", str(tmp_path / "out"), "--jobs", "1", "--no-rerun"])
    folder = tmp_path / "out" / "small"
    _as_if_simulated_by_other_code(folder, runs)
    before = (folder / "results.json").read_bytes()
    capsys.readouterr()

    assert main(["judge", str(folder), "--jobs", "1"]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.endswith(
        f"{folder}: {listed} were simulated by other qualify code than this one (code_sha256 "
        f"{code_sha256()[:12]}) and judge would simulate them again (their signals are not "
        "stored at the control rate): their numbers would change, not only their verdicts; "
        "run the campaign again with qualify run --resume, which simulates them under this code"
    )
    assert (folder / "results.json").read_bytes() == before
