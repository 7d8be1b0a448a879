"""What judge says of the keep policy: the kept set after a judgement, the runs it simulates
again because they kept no full-rate signals (or only low-rate ones), the runs the policy now
keeps without their detail, and records written before the policy (no ``detail``)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from qualify.campaign.schema import KeepSpec
from qualify.cli import main
from qualify.run.judge import judge_folder
from qualify.run.keep import kept_runs
from tests.verdict_layer.test_keep_policy import POLICY, campaign_text

LOW_RATE = POLICY.replace("}", ", others_rate_Hz: 100}")  # the unkept keep 100 Hz signals
CRITERIA = ["TT-2", "PT-2"]


def _results(folder: Path) -> dict:
    return json.loads((folder / "results.json").read_text())


def _values(document: dict) -> list:
    return [(r["id"], [(c["id"], c["value"]) for c in r["criteria"]]) for r in document["runs"]]


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> dict[str, Path]:
    tmp = tmp_path_factory.mktemp("judge-keeps")
    folders = {}
    for name, keep in (("policy", POLICY), ("low-rate", LOW_RATE)):
        campaign = tmp / f"{name}.yaml"
        campaign.write_text(campaign_text(keep))
        main(["run", str(campaign), "--out", str(tmp / name), "--jobs", "1", "--no-rerun"])
        folders[name] = tmp / name / "kept"
    return folders


def _copy(finished: dict[str, Path], name: str, tmp_path: Path) -> Path:
    folder = tmp_path / name / "kept"
    shutil.copytree(finished[name], folder)
    return folder


def test_judge_keeps_the_kept_set_and_counts_the_runs_without_signals(
    finished, tmp_path: Path
) -> None:
    folder = _copy(finished, "policy", tmp_path)
    before = _results(folder)
    summary = [r["id"] for r in before["runs"] if r["detail"] == "summary"]
    assert 0 < len(summary) < len(before["runs"])
    judgement = judge_folder(folder, jobs=1)
    after = _results(folder)
    assert after["kept"] == before["kept"]  # the policy and the same runs, for the same reasons
    assert after["kept"]["policy"] == KeepSpec.model_validate_json(
        POLICY.replace("{", '{"').replace(": ", '": ').replace(", ", ', "')
    ).model_dump(mode="json")
    assert (judgement.resimulated, judgement.unkept) == (len(summary), len(summary))
    assert judgement.detail_missing == ()
    assert _values(after) == _values(before)


def test_judge_names_the_runs_the_policy_now_keeps_without_their_detail(
    finished, tmp_path: Path, capsys
) -> None:
    folder = _copy(finished, "policy", tmp_path)
    before = _results(folder)
    edited = tmp_path / "edited.yaml"  # the 4 worst runs of each criterion, not 2
    edited.write_text(campaign_text(POLICY.replace("worst: 2", "worst: 4")))
    capsys.readouterr()
    main(["judge", str(folder), "--campaign", str(edited), "--jobs", "1"])
    out = capsys.readouterr().out
    after = _results(folder)
    kept = kept_runs(KeepSpec(all_up_to=0, worst=4, sample=2), 3, after["runs"], CRITERIA)
    detail = {r["id"]: r["detail"] for r in before["runs"]}
    missing = [
        after["runs"][i]["id"] for i in sorted(kept) if detail[after["runs"][i]["id"]] != "full"
    ]
    assert missing, "the 3rd and 4th worst runs kept no detail"
    assert set(after["kept"]["runs"]) == {after["runs"][i]["id"] for i in kept}
    shown = ", ".join(missing[:5]) + (", ..." if len(missing) > 5 else "")
    said = f"{len(missing)} run(s) the keep policy now keeps have no stored detail ({shown})"
    assert f"{said}: qualify run --resume stores it" in out
    judgement = judge_folder(folder, edited, jobs=1)
    assert sorted(judgement.detail_missing) == sorted(missing)


def test_runs_that_kept_low_rate_signals_are_simulated_again(finished, tmp_path: Path) -> None:
    """signals.parquet at others_rate_Hz is the run's summary, never judged on."""
    folder = _copy(finished, "low-rate", tmp_path)
    before = _results(folder)
    summary = [r for r in before["runs"] if r["detail"] == "summary"]
    assert summary and all("signals.parquet" in r["files"] for r in summary)
    judgement = judge_folder(folder, jobs=1)
    assert judgement.resimulated == len(summary)
    assert _values(_results(folder)) == _values(before)


def test_records_from_before_the_keep_policy_are_full(finished, tmp_path: Path) -> None:
    """Results written before the policy have no ``detail``: every run kept everything."""
    folder = _copy(finished, "policy", tmp_path)
    document = _results(folder)
    full = [r for r in document["runs"] if r["detail"] == "full"]
    for run in document["runs"]:
        del run["detail"]
    (folder / "results.json").write_text(json.dumps(document))
    judgement = judge_folder(folder, jobs=1)
    # the runs without signals are simulated again; the others are read back, none unkept
    assert judgement.resimulated == len(document["runs"]) - len(full)
    assert (judgement.unkept, judgement.detail_missing) == (0, ())
