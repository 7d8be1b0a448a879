"""The keep policy: which runs keep their detail, from the results alone; every run judged.

The selection is checked against a brute-force ranking, the campaign's outputs against a
campaign that keeps every run (same numbers, every run in results.json and junit.xml), and
``judge`` on runs that kept no signals against the same judgement of that campaign.
"""

from __future__ import annotations

import json
import random
import shutil
from pathlib import Path

import pandas as pd
import pytest
from junitparser import JUnitXml

from qualify.campaign.schema import KeepSpec
from qualify.cli import main
from qualify.run.keep import kept_runs, planned_details, ranked_sample, worst_runs
from qualify.sim.signals import FLIGHT_NAMES, SIGNAL_NAMES
from tests.campaign_files import kept_campaign


def campaign_text(keep: str, start_s: float = 0.1) -> str:
    """The 16-run campaign `kept` under ``keep`` (also test_judge_keeps.py's)."""
    return kept_campaign("kept", keep, "PT-2", "position_max_deg", "1 deg", start_s)


POLICY = "{all_up_to: 0, worst: 2, sample: 2, envelope_sample_runs: 6, envelope_rate_Hz: 50}"
DETAIL_FILES = ("signals.parquet", "controller.parquet", "recording.rrd", "index.html")


def _record(index: int, verdict: str, margins: dict[str, float | None]) -> dict:
    criteria = [
        {"id": k, "margin": m, "value": None if m is None else 1.0, "verdict": v}
        for k, m in margins.items()
        for v in ["fail" if m is None or m < 0 else "pass"]
    ]
    return {"index": index, "id": f"r{index}", "verdict": verdict, "criteria": criteria}


def test_the_worst_runs_are_the_smallest_margins_ties_to_the_first_run() -> None:
    rng = random.Random(4)
    margins = [rng.choice([0.5, 0.1, 0.1, 2.0, -0.3, 0.7]) for _ in range(40)]
    records = [_record(i, "pass", {"A": m}) for i, m in enumerate(margins)]
    brute = sorted(range(40), key=lambda i: (margins[i], i))[:7]
    assert worst_runs(records, "A", 7) == brute
    shuffled = records[:]
    rng.shuffle(shuffled)
    assert worst_runs(shuffled, "A", 7) == brute  # not the order runs finished in


def test_a_value_beyond_any_limit_is_worst_and_errored_runs_are_not_ranked() -> None:
    records = [
        _record(0, "pass", {"A": 0.2}),
        _record(1, "fail", {"A": None}),  # +inf of a max metric: null, fail
        _record(2, "error", {"A": 0.0}),
        _record(3, "pass", {"A": 0.1}),
    ]
    records[2]["error"] = "diverged"
    assert worst_runs(records, "A", 3) == [1, 3, 0]


def test_the_kept_set_is_failures_worst_and_sample_whatever_the_order() -> None:
    keep = KeepSpec(all_up_to=0, worst=2, sample=3)
    margins = [0.9, 0.4, -0.1, 0.8, 0.05, 0.6, 0.3, 0.7, 0.5, 0.2]
    records = [
        _record(i, "fail" if m < 0 else "pass", {"A": m, "B": 1 - m}) for i, m in enumerate(margins)
    ]
    kept = kept_runs(keep, 11, records, ["A", "B"])
    sample = [records[p]["index"] for p in ranked_sample(11, [r["id"] for r in records], 3, "keep")]
    expected = {2} | {2, 4} | {0, 3} | set(sample)
    assert set(kept) == expected
    assert kept[2][:2] == ["failed", "worst:A"] and "worst:B" in kept[0]
    assert all("sample" in kept[i] for i in sample)
    reversed_kept = kept_runs(keep, 11, records[::-1], ["A", "B"])
    assert reversed_kept == kept
    # planned before any run: the sample full, every other run full only if it fails
    plan = planned_details(keep, 11, [r["id"] for r in records], 10_000.0)
    assert {i for i, d in plan.items() if d.full} == set(sample)
    assert all(
        plan[i].keeps("fail") and not plan[i].keeps("pass") for i in set(range(10)) - set(sample)
    )
    # a run judged on a rig log is the evidence: planned full, and kept for that reason
    log_run = min(set(range(10)) - set(sample))
    plan = planned_details(keep, 11, [r["id"] for r in records], 10_000.0, [log_run])
    assert {i for i, d in plan.items() if d.full} == set(sample) | {log_run}
    records[log_run]["measured"] = {"name": "bench"}
    assert "measured" in kept_runs(keep, 11, records, ["A", "B"])[log_run]


def test_a_sampled_run_stays_sampled_when_an_axis_grows() -> None:
    """The sample ranks run ids, not indices: runs added beside the others (a controller
    first in the matrix, so every index moves) can only take a place in the sample, never
    bring an old run in or push one out but by ranking before it."""
    before = [f"{c}-mc{d:04d}" for c in ("afsmc", "smc") for d in range(300)]
    after = [f"{c}-mc{d:04d}" for c in ("pid", "afsmc", "smc") for d in range(300)]
    old = {before[p] for p in ranked_sample(7, before, 10, "keep")}
    new = {after[p] for p in ranked_sample(7, after, 10, "keep")}
    assert new - old <= {i for i in after if i.startswith("pid-")}
    assert len(old - new) == len(new - old)
    assert old & new  # some of the old sample stays (6 of 10 here)


def test_a_small_campaign_keeps_every_run() -> None:
    keep = KeepSpec()
    records = [_record(i, "pass", {"A": 1.0}) for i in range(keep.all_up_to)]
    assert set(kept_runs(keep, 0, records, ["A"])) == set(range(keep.all_up_to))
    records.append(_record(keep.all_up_to, "pass", {"A": 1.0}))
    assert len(kept_runs(keep, 0, records, ["A"])) == keep.worst + keep.sample


def _run(tmp_path: Path, name: str, keep: str, jobs: int) -> Path:
    campaign = tmp_path / f"{name}.yaml"
    campaign.write_text(campaign_text(keep))
    main(["run", str(campaign), "--out", str(tmp_path / name), "--jobs", str(jobs)])
    return tmp_path / name / "kept"


def _numbers(folder: Path) -> list[dict]:
    document = json.loads((folder / "results.json").read_text())
    return [
        {
            k: v
            for k, v in r.items()
            if k not in ("wall_s", "timing", "files", "detail", "judged_utc")
        }
        for r in document["runs"]
    ]


@pytest.fixture(scope="module")
def folders(tmp_path_factory) -> dict[str, Path]:
    tmp = tmp_path_factory.mktemp("keep")
    return {
        "policy": _run(tmp, "policy", POLICY, 2),
        "serial": _run(tmp, "serial", POLICY, 1),
        "everything": _run(tmp, "everything", "{all_up_to: 100}", 2),
    }


def test_every_run_is_judged_and_only_the_kept_keep_their_detail(folders) -> None:
    folder = folders["policy"]
    document = json.loads((folder / "results.json").read_text())
    everything = json.loads((folders["everything"] / "results.json").read_text())
    assert _numbers(folder) == _numbers(folders["everything"])  # the same numbers, every run
    assert document["statistics"] == everything["statistics"]
    assert document["verdict"] == everything["verdict"] and len(document["runs"]) == 16
    cases = list(JUnitXml.fromfile(str(folder / "junit.xml")))
    assert sum(len(list(suite)) for suite in cases) == 16 * 2
    policy = KeepSpec(all_up_to=0, worst=2, sample=2)  # POLICY's selection
    kept = kept_runs(policy, 3, document["runs"], ["TT-2", "PT-2"])
    assert set(document["kept"]["runs"]) == {document["runs"][i]["id"] for i in kept}
    assert 0 < len(kept) < 16 and any(r["verdict"] == "fail" for r in document["runs"])
    for run in document["runs"]:
        run_dir = folder / "runs" / run["id"]
        full = run["index"] in kept
        assert run["detail"] == ("full" if full else "summary")
        for name in DETAIL_FILES:
            assert (run_dir / name).is_file() == full, (run["id"], name)
        assert (run_dir / "result.json").is_file()
    assert set(
        json.loads((folders["everything"] / "results.json").read_text())["kept"]["runs"]
    ) == {r["id"] for r in document["runs"]}


def test_a_failing_run_simulated_with_the_tracking_signals_alone_keeps_every_signal(
    folders,
) -> None:
    """A run that keeps its detail only if it fails records the tracking signals alone (its
    criteria read no other); one that fails runs again with every signal. Its stored
    signals are those of the campaign that recorded every signal of every run."""
    document = json.loads((folders["policy"] / "results.json").read_text())
    reasons = document["kept"]["runs"].values()
    assert any("failed" in why and "sample" not in why for why in reasons)  # not planned full
    for run_id in document["kept"]["runs"]:
        stored = pd.read_parquet(folders["policy"] / "runs" / run_id / "signals.parquet")
        expected = pd.read_parquet(folders["everything"] / "runs" / run_id / "signals.parquet")
        assert list(stored.columns) == [*SIGNAL_NAMES, *FLIGHT_NAMES]
        pd.testing.assert_frame_equal(stored, expected, check_exact=True)


def test_the_kept_set_is_the_same_for_any_number_of_workers(folders) -> None:
    one = json.loads((folders["serial"] / "results.json").read_text())
    two = json.loads((folders["policy"] / "results.json").read_text())
    assert one["kept"] == two["kept"]
    assert [r["detail"] for r in one["runs"]] == [r["detail"] for r in two["runs"]]


def test_resume_restores_the_kept_set_and_the_detail(folders, tmp_path: Path) -> None:
    """Runs lost (a kept one, an unkept one) run again; a kept run stored as summary (as
    after a policy or criteria change) gets its detail, deterministically."""
    folder = tmp_path / "kept"
    shutil.copytree(folders["policy"], folder)
    document = json.loads((folder / "results.json").read_text())
    kept = [r for r in document["runs"] if r["detail"] == "full"]
    unkept = [r for r in document["runs"] if r["detail"] == "summary"]
    shutil.rmtree(folder / "runs" / kept[0]["id"])
    shutil.rmtree(folder / "runs" / unkept[0]["id"])
    demoted = folder / "runs" / kept[1]["id"]
    record = json.loads((demoted / "result.json").read_text())
    for name in DETAIL_FILES:
        (demoted / name).unlink()
    record["detail"] = "summary"
    record["files"] = {k: v for k, v in record["files"].items() if k not in DETAIL_FILES}
    (demoted / "result.json").write_text(json.dumps(record))
    campaign = tmp_path / "kept.yaml"
    campaign.write_text(campaign_text(POLICY))
    main(["run", str(campaign), "--out", str(tmp_path), "--jobs", "2", "--resume"])
    again = json.loads((folder / "results.json").read_text())
    assert again["kept"]["runs"] == document["kept"]["runs"]
    assert _numbers(folder) == _numbers(folders["policy"])
    for run in again["runs"]:
        for name in DETAIL_FILES:
            assert (folder / "runs" / run["id"] / name).is_file() == (run["detail"] == "full")


def test_judge_on_runs_without_signals_says_so_and_judges_as_a_full_campaign(
    folders, tmp_path: Path, capsys
) -> None:
    """A new window needs signals the unkept runs did not keep: judge simulates them again
    (and says so); its verdicts are those of the same judgement of a campaign keeping all."""
    results = {}
    for name in ("policy", "everything"):
        folder = tmp_path / name / "kept"
        shutil.copytree(folders[name], folder)
        keep = POLICY if name == "policy" else "{all_up_to: 100}"
        campaign = tmp_path / f"{name}.yaml"
        campaign.write_text(campaign_text(keep, start_s=0.2))  # a new window for TT-2
        capsys.readouterr()
        main(["judge", str(folder), "--campaign", str(campaign), "--jobs", "2"])
        results[name] = (capsys.readouterr().out, _numbers(folder))
    out, numbers = results["policy"]
    unkept = sum(
        r["detail"] == "summary"
        for r in json.loads((folders["policy"] / "results.json").read_text())["runs"]
    )
    assert f"{unkept} run(s) kept no full-rate signals (keep policy)" in out
    assert "kept no full-rate signals" not in results["everything"][0]
    assert numbers == results["everything"][1]
    before = [
        c["value"] for r in _numbers(folders["policy"]) for c in r["criteria"] if c["id"] == "TT-2"
    ]
    after = [c["value"] for r in numbers for c in r["criteria"] if c["id"] == "TT-2"]
    assert before != after  # the new window changed the values: they were computed again


def test_a_run_judged_on_a_rig_log_always_keeps_its_detail() -> None:
    keep = KeepSpec(all_up_to=0, worst=0, sample=0, failed=False)
    records = [_record(i, "pass", {"A": 1.0}) for i in range(5)]
    records[3]["measured"] = {"name": "bench", "file": "bench.csv"}
    assert kept_runs(keep, 1, records, ["A"]) == {3: ["measured"]}
