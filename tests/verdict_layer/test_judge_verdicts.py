"""`judge` in one process, read back: which runs it simulates again, what it keeps of a run
that errored, the verdict changes it lists, and how it names a changed definition."""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

import pytest

from qualify import __version__
from qualify.cli import main
from qualify.errors import OutputError
from qualify.run.judge import Judgement, definition, differences, judge_folder
from tests.campaign_files import write_small

# full-rate storage (no storage_rate_Hz), a baseline for the suppression criterion, and a
# current loop too fast for one RK4 step per period in one of the two runs
FULL_RATE = """\
campaign: {name: full-rate}
actuator: locked
simulation: {duration_s: 0.1, substeps: 1, control_rate_Hz: 20000}
rig: {set: {loading_motor.current_loop: {enabled: true}}}
controllers: {ol: {type: open_loop, amplitude_V: 1.0, frequency_Hz: 40.0}}
criteria:
  - {id: EFF-1, metric: control_effort_rms_V, limit: 1.0}
  - {id: SUP-1, metric: surplus_suppression_pct, limit: -1000000}
matrix: {rig.loading_motor.current_loop.bandwidth_Hz: [1000, 20000]}
"""


def _results(folder: Path) -> dict:
    return json.loads((folder / "results.json").read_text())


def _criteria(document: dict) -> list:
    return [(r["id"], r["verdict"], r["error"], r["criteria"]) for r in document["runs"]]


@pytest.fixture
def full_rate(tmp_path: Path) -> Path:
    campaign = tmp_path / "full.yaml"
    campaign.write_text(FULL_RATE)
    main(["run", str(campaign), "--out", str(tmp_path / "out"), "--jobs", "1", "--no-rerun"])
    return tmp_path / "out" / "full-rate"


def test_judge_reads_full_rate_signals_back_and_keeps_an_errored_run(full_rate: Path) -> None:
    before = _results(full_rate)
    assert before["verdict"] == "error"
    judgement = judge_folder(full_rate, jobs=1)
    assert dataclasses.replace(judgement, reasons=()) == Judgement([], "error", "error", 0)
    bad_id = next(r["id"] for r in before["runs"] if r["verdict"] == "error")
    assert [reason.split("; ")[0] for reason in judgement.reasons] == [
        "EFF-1: could not be judged on 1 of 2 runs",
        "SUP-1: could not be judged on 1 of 2 runs",
    ]
    assert all(
        reason.split("; ", 1)[1].startswith(f"{bad_id}: not evaluated: the run did not complete: ")
        for reason in judgement.reasons
    )
    after = _results(full_rate)
    assert _criteria(after) == _criteria(before)
    bad = next(r for r in after["runs"] if r["verdict"] == "error")
    assert [c["verdict"] for c in bad["criteria"]] == ["error", "error"]
    assert bad["criteria"][0]["message"].startswith("not evaluated: the run did not complete: ")
    good = next(r for r in after["runs"] if r["verdict"] != "error")
    stored = json.loads((full_rate / "runs" / good["id"] / "result.json").read_text())
    assert stored["judged_utc"] == after["provenance"]["date_utc"]
    assert stored["criteria_sha256"] == good["criteria_sha256"]
    (judgement,) = after["provenance"]["judgements"]
    assert judgement["resimulated_runs"] == 0 and judgement["verdict_changes"] == 0
    # a damaged baseline is refused, naming the file, and nothing is rewritten
    good_dir = full_rate / "runs" / good["id"]
    (good_dir / "baseline.parquet").write_bytes(b"damaged")
    kept = (full_rate / "results.json").read_bytes()
    with pytest.raises(OutputError, match=r"baseline\.parquet: missing, or its size or SHA-256"):
        judge_folder(full_rate, jobs=1)
    assert (full_rate / "results.json").read_bytes() == kept


def test_judge_lists_each_verdict_change(full_rate: Path, tmp_path: Path) -> None:
    good = next(r for r in _results(full_rate)["runs"] if r["verdict"] != "error")
    bad = next(r for r in _results(full_rate)["runs"] if r["verdict"] == "error")

    def as_if_older(document: dict) -> None:  # an errored run's record listing no criteria
        document["provenance"].update(date_utc="2000-01-01T00:00:00+00:00", qualify_version="0")
        next(r for r in document["runs"] if r["id"] == bad["id"]).pop("criteria")

    _tampered(full_rate, as_if_older)
    strict = tmp_path / "strict.yaml"
    strict.write_text(FULL_RATE.replace("limit: 1.0}", "limit: 0.001}"))
    judgement = judge_folder(full_rate, strict, jobs=1)
    assert judgement.changed == [
        f"{good['id']} EFF-1: pass -> fail",
        f"{bad['id']} EFF-1: new -> error",
        f"{bad['id']} SUP-1: new -> error",
    ]
    record = next(r for r in _results(full_rate)["runs"] if r["id"] == good["id"])
    stored = json.loads((full_rate / "runs" / good["id"] / "result.json").read_text())
    assert record["verdict"] == stored["verdict"] == "fail"
    assert (judgement.verdict, judgement.verdict_before) == ("error", "error")
    document = _results(full_rate)
    provenance = document["provenance"]
    assert provenance["campaign_file"] == str(strict.resolve())
    assert provenance["qualify_version"] == __version__
    assert provenance["date_utc"] == record["judged_utc"] != "2000-01-01T00:00:00+00:00"
    (entry,) = provenance["judgements"]
    assert entry["changes"] == judgement.changed and entry["verdict_changes"] == 3
    assert entry["date_utc"] == provenance["date_utc"]


def test_judge_simulates_again_the_runs_stored_below_the_control_rate(tmp_path: Path) -> None:
    campaign = write_small(tmp_path, runs=1, duration=0.3)  # stored at 1 kHz of 10 kHz
    out = tmp_path / "out"
    main(["run", str(campaign), "--out", str(out), "--jobs", "1", "--no-rerun"])
    before = _results(out / "small")
    judgement = judge_folder(out / "small", jobs=1)
    assert (judgement.changed, judgement.resimulated) == ([], 2)
    assert judgement.verdict == judgement.verdict_before == before["verdict"]
    assert _criteria(_results(out / "small")) == _criteria(before)


def test_judge_refuses_a_campaign_of_another_name(full_rate: Path, tmp_path: Path, capsys) -> None:
    other = tmp_path / "other.yaml"
    other.write_text(FULL_RATE.replace("name: full-rate", "name: other"))
    assert main(["judge", str(full_rate), "--campaign", str(other), "--jobs", "1"]) == 2
    message = capsys.readouterr().err
    assert f"campaign 'other', but {full_rate} holds campaign 'full-rate'" in message


def test_judge_refuses_a_run_missing_from_the_folder(full_rate: Path, capsys) -> None:
    run = next(iter((full_rate / "runs").iterdir()))
    (run / "result.json").unlink()
    assert main(["judge", str(full_rate), "--jobs", "1"]) == 2
    message = capsys.readouterr().err
    assert f"run {run.name} has no result.json; run the campaign again with qualify run " in message


def test_judge_refuses_a_changed_matrix(full_rate: Path, tmp_path: Path, capsys) -> None:
    fewer = tmp_path / "fewer.yaml"
    fewer.write_text(FULL_RATE.replace("[1000, 20000]", "[1000]"))
    assert main(["judge", str(full_rate), "--campaign", str(fewer), "--jobs", "1"]) == 2
    message = capsys.readouterr().err
    assert "configuration.matrix.rig.loading_motor.current_loop.bandwidth_Hz" in message
    assert "judge re-judges stored runs under new criteria" in message


def test_differences_name_every_changed_leaf() -> None:
    old = {"a": 1, "b": {"c": 2, "d": 3}, "l": [1, 2]}
    new = {"a": 1, "b": {"c": 4, "e": 5}, "l": [1, 3]}
    assert differences(old, new) == [
        "b.c: 2 -> 4",
        "b.d: removed (was 3)",
        "b.e: added (5)",
        "l: [1, 2] -> [1, 3]",
    ]
    assert differences(old, old) == []
    assert differences(1, 2, "top") == ["top: 1 -> 2"]
    long, edge = "x" * 79, "y" * 78  # 81 and 80 characters as JSON
    assert differences({"k": long}, {"k": edge}) == [f'k: "{"x" * 76}... -> "{edge}"']
    assert differences({"k": {"b": 1, "a": 2}}, {"k": 3}) == ['k: {"a": 2, "b": 1} -> 3']


def test_the_definition_is_everything_but_the_criteria() -> None:
    document = {
        "campaign": {"name": "c", "unit_under_test": {"serial": "7"}, "description": "d"},
        "configuration": {"rig": {"k": 1}},
        "provenance": {"seed": 3, "date_utc": "today"},
        "criteria": [{"id": "A"}],
        "inputs": [
            {"path": "c.yaml", "sha256": "1", "role": "campaign"},
            {"path": "rig.yaml", "sha256": "2", "role": "rig"},
        ],
    }
    assert definition(document) == {
        "campaign": {"name": "c", "unit_under_test": {"serial": "7"}},
        "configuration": {"rig": {"k": 1}},
        "seed": 3,
        "input files": {"rig.yaml": "2"},
    }


def test_judge_at_full_rate_needs_no_baseline_without_a_suppression_criterion(
    tmp_path: Path,
) -> None:
    campaign = tmp_path / "plain.yaml"
    campaign.write_text(
        FULL_RATE.replace("  - {id: SUP-1, metric: surplus_suppression_pct, limit: -1000000}\n", "")
    )
    main(["run", str(campaign), "--out", str(tmp_path / "out"), "--jobs", "1", "--no-rerun"])
    folder = tmp_path / "out" / "full-rate"
    assert not list(folder.glob("runs/*/baseline.parquet"))
    before = _results(folder)
    assert judge_folder(folder, jobs=1).resimulated == 0
    assert _criteria(_results(folder)) == _criteria(before)


@pytest.mark.skipif(
    bool(os.environ.get("MUTANT_UNDER_TEST")),
    reason="a process pool forked inside mutmut's forked workers hangs (docs/verification.md)",
)
def test_judge_on_two_processes_gives_the_same_records(full_rate: Path, tmp_path: Path) -> None:
    added = tmp_path / "added.yaml"
    sup = "  - {id: SUP-1, metric: surplus_suppression_pct, limit: -1000000}\n"
    added.write_text(
        FULL_RATE.replace(sup, sup + "  - {id: EFF-2, metric: control_effort_rms_V, limit: 5.0}\n")
    )
    judgement = judge_folder(full_rate, added, jobs=2)
    good = next(r for r in _results(full_rate)["runs"] if r["verdict"] != "error")
    assert f"{good['id']} EFF-2: new -> pass" in judgement.changed
    on_two = _criteria(_results(full_rate))
    judge_folder(full_rate, added, jobs=1)
    assert _criteria(_results(full_rate)) == on_two


def _tampered(folder: Path, change) -> None:
    document = _results(folder)
    change(document)
    (folder / "results.json").write_text(json.dumps(document))


def test_judge_refuses_runs_that_differ_from_the_matrix(full_rate: Path, capsys) -> None:
    first = _results(full_rate)["runs"][0]["id"]

    def expect(change, line: str) -> None:
        original = (full_rate / "results.json").read_text()
        _tampered(full_rate, change)
        assert main(["judge", str(full_rate), "--jobs", "1"]) == 2
        message = capsys.readouterr().err
        assert (
            f"{full_rate}: judge re-judges stored runs under new criteria, but what defines "
            "the runs changed since they were simulated:\n"
        ) in message
        assert f"\n  {line}\n" in message
        assert message.rstrip().endswith(
            "re-run with qualify run --resume (unchanged runs are kept)"
        )
        (full_rate / "results.json").write_text(original)

    expect(lambda d: d["runs"].pop(0), "runs: 1 not stored, 0 no longer in the matrix")
    extra = lambda d: d["runs"].append({**d["runs"][0], "id": "gone"})  # noqa: E731
    expect(extra, "runs: 0 not stored, 1 no longer in the matrix")
    other = lambda d: d["runs"][0].update(inputs_sha256="0" * 64)  # noqa: E731
    expect(other, f"runs.{first}: simulated from other inputs")


def test_judge_lists_forty_changes_and_counts_the_rest(full_rate: Path, capsys) -> None:
    _tampered(full_rate, lambda d: d["configuration"].update({f"x{i:02d}": i for i in range(41)}))
    assert main(["judge", str(full_rate), "--jobs", "1"]) == 2
    message = capsys.readouterr().err
    lines = [line for line in message.splitlines() if line.startswith("  configuration.x")]
    assert lines == [f"  configuration.x{i:02d}: removed (was {i})" for i in range(40)]
    assert "\n  ... and 1 more\n" in message
    _tampered(full_rate, lambda d: d["configuration"].update({f"x{i:02d}": i for i in range(40)}))
    _tampered(full_rate, lambda d: d["configuration"].pop("x40"))
    assert main(["judge", str(full_rate), "--jobs", "1"]) == 2
    message = capsys.readouterr().err
    assert "more" not in message and message.count("  configuration.x") == 40
