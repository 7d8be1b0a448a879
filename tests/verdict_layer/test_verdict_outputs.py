"""The verdict layer's writers read back: junit.xml's counts, texts and properties from
constructed results documents, and results.json's format check."""

from __future__ import annotations

import json
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import xmlschema

import qualify
from qualify import __version__
from qualify.errors import OutputError
from qualify.evaluate.criteria import not_evaluated
from qualify.evaluate.statistics import yield_text
from qualify.sinks.junit import class_part, write_junit
from qualify.sinks.results import (
    RESULTS_FORMAT,
    provenance,
    read_results,
    sources_sha256,
    write_results,
)
from scripts.junit_schema import SCHEMA as SCHEMA_FILE

CRITERION_Y = {"id": "Y", "metric": "torque_max_Nm", "limit": 0.3}


def entry(cid: str, verdict: str, value: float, limit: float = 0.3, **more) -> dict:
    margin = round(limit - value, 12)
    return {
        "id": cid,
        "metric": "torque_max_Nm",
        "unit": "Nm",
        "value": value,
        "limit": limit,
        "margin": margin,
        "verdict": verdict,
        **more,
    }


def document(runs: list[dict], verdict: str, yield_stats: dict | None = None) -> dict:
    criteria = [{"id": "A", "metric": "torque_max_Nm", "min_yield_pct": None}]
    statistics = [{"id": "A", "verdict": "fail" if verdict == "fail" else "pass"}]
    if yield_stats is not None:
        criteria.append({"id": "Y", "metric": "torque_max_Nm", "min_yield_pct": 50.0})
        statistics.append({"id": "Y", "unit": "Nm", **yield_stats})
    return {
        "campaign": {"name": "rig"},
        "verdict": verdict,
        "counts": {"pass": 1, "fail": 2, "error": 0},
        "provenance": {
            "date_utc": "2026-01-02T03:04:05+00:00",
            "campaign_sha256": "ab" * 32,
            "seed": 7,
            "qualify_version": "9.9",
        },
        "criteria": criteria,
        "statistics": statistics,
        "runs": runs,
    }


def read(path: Path) -> ET.Element:
    xmlschema.XMLSchema(SCHEMA_FILE).validate(str(path))
    return ET.parse(path).getroot()


def cases(root: ET.Element) -> dict[tuple[str, str], ET.Element]:
    return {(c.get("classname"), c.get("name")): c for c in root.iter("testcase")}


def test_every_failing_testcase_is_counted_once(tmp_path: Path) -> None:
    runs = [
        {"id": "r.1", "verdict": "fail", "wall_s": 0.6, "criteria": [entry("A", "fail", 0.5)]},
        {"id": "r2", "verdict": "pass", "wall_s": 0.2, "criteria": [entry("A", "pass", 0.1)]},
        {"id": "r3", "verdict": "fail", "wall_s": 0.4, "criteria": [entry("A", "fail", 0.4)]},
    ]
    write_junit(tmp_path / "junit.xml", document(runs, "fail"))
    root = read(tmp_path / "junit.xml")
    suite = root.find("testsuite")
    assert [suite.get(k) for k in ("tests", "failures", "errors", "skipped")] == [
        "3",
        "2",
        "0",
        "0",
    ]
    assert [root.get(k) for k in ("name", "tests", "failures", "errors")] == ["rig", "3", "2", "0"]
    assert root.get("time") == suite.get("time") == "1.200"
    assert len(list(root.iter("failure"))) == 2 and not list(root.iter("error"))
    failure = cases(root)[("rig.r_1", "A")].find("failure")
    assert (
        failure.get("message")
        == failure.text
        == ("torque_max_Nm = 0.5 Nm, limit 0.3 Nm, margin -0.2 Nm")
    )
    assert failure.get("type") == "torque_max_Nm"
    assert cases(root)[("rig.r2", "A")].find("failure") is None
    assert cases(root)[("rig.r2", "A")].get("time") == "0.200"
    properties = {p.get("name"): p.get("value") for p in suite.iter("property")}
    assert properties == {
        "campaign": "rig",
        "verdict": "fail",
        "runs": "3",
        "runs_pass": "1",
        "runs_fail": "2",
        "runs_error": "0",
        "campaign_sha256": "ab" * 32,
        "seed": "7",
        "qualify_version": "9.9",
    }
    assert suite.get("timestamp") == "2026-01-02T03:04:05+00:00"


def test_the_yield_testcase_lists_every_runs_outcome(tmp_path: Path) -> None:
    runs = [
        {
            "id": "a",
            "verdict": "pass",
            "wall_s": 0.3,
            "criteria": [entry("A", "pass", 0.1), entry("Y", "pass", 0.2)],
        },
        {
            "id": "b",
            "verdict": "fail",
            "wall_s": 0.5,
            "criteria": [entry("A", "pass", 0.1), entry("Y", "fail", 0.45)],
        },
    ]
    stats = {
        "verdict": "pass",
        "runs": 2,
        "passed": 1,
        "yield_pct": 50.0,
        "min_yield_pct": 50.0,
        "judged_on": "observed",
        "worst": 0.45,
        "worst_run": "b",
    }
    write_junit(tmp_path / "junit.xml", document(runs, "pass", stats))
    root = read(tmp_path / "junit.xml")
    suite = root.find("testsuite")
    assert [suite.get(k) for k in ("tests", "failures", "errors")] == ["3", "0", "0"]
    case = cases(root)[("rig.yield", "Y")]
    assert case.find("failure") is None and case.get("time") == "0.400"  # 0.15 + 0.25
    assert case.find("system-out").text.splitlines() == [
        "yield 50 % (1 of 2 runs pass), minimum 50 %, judged on observed; worst 0.45 Nm (b)",
        "a: pass: torque_max_Nm = 0.2 Nm, limit 0.3 Nm, margin 0.1 Nm",
        "b: fail: torque_max_Nm = 0.45 Nm, limit 0.3 Nm, margin -0.15 Nm",
    ]
    failed = {**stats, "verdict": "fail"}
    write_junit(tmp_path / "junit.xml", document(runs, "fail", failed))
    root = read(tmp_path / "junit.xml")
    assert root.find("testsuite").get("failures") == "1"
    failure = cases(root)[("rig.yield", "Y")].find("failure")
    assert failure.get("message") == failure.text == case.find("system-out").text.splitlines()[0]


def test_a_yield_with_an_errored_run_is_an_error(tmp_path: Path) -> None:
    runs = [
        {"id": "a", "verdict": "pass", "wall_s": 0.2, "criteria": [entry("Y", "pass", 0.2)]},
        {
            "id": "b",
            "verdict": "error",
            "wall_s": 0.1,
            "error": "diverged",
            "criteria": not_evaluated([CRITERION_Y], "diverged"),
        },
        {
            "id": "c",
            "verdict": "error",
            "wall_s": 0.1,
            "error": None,
            "criteria": [
                {**entry("Y", "error", 0.0), "value": None, "margin": None, "message": "zero"}
            ],
        },
    ]
    stats = {"verdict": "error", "runs": 3, "passed": 1, "yield_pct": 100 / 3}
    doc = document(runs, "error", stats)
    doc["criteria"] = doc["criteria"][1:]
    write_junit(tmp_path / "junit.xml", doc)
    root = read(tmp_path / "junit.xml")
    assert [root.find("testsuite").get(k) for k in ("tests", "failures", "errors")] == [
        "1",
        "0",
        "1",
    ]
    case = cases(root)[("rig.yield", "Y")]
    error = case.find("error")
    assert (
        error.get("message")
        == "2 of 3 runs errored; yield 33.33 % (1 of 3 runs pass), minimum 50 %"
    )
    assert error.get("type") == "error"
    assert error.text.splitlines()[1:] == ["b: not evaluated: diverged", "c: zero"]
    lines = case.find("system-out").text.splitlines()
    assert lines[2:] == ["b: error: not evaluated: diverged", "c: error: zero"]


def test_an_errored_run_that_no_criterion_judges_is_one_testcase(tmp_path: Path) -> None:
    """A run in error that no criterion judges (applies_to) is a testcase of its own, with
    its error; a passing one that none judges has none; a failing criterion's type is its
    metric and the suite counts every failure."""
    runs = [
        {"id": "bad", "verdict": "error", "wall_s": 0.3, "error": "diverged", "criteria": []},
        {"id": "fine", "verdict": "pass", "wall_s": 0.2, "criteria": []},
        {"id": "f1", "verdict": "fail", "wall_s": 0.1, "criteria": [entry("A", "fail", 0.5)]},
        {"id": "f2", "verdict": "fail", "wall_s": 0.1, "criteria": [entry("A", "fail", 0.7)]},
    ]
    write_junit(tmp_path / "junit.xml", document(runs, "error"))
    root = read(tmp_path / "junit.xml")
    suite = root.find("testsuite")
    assert [suite.get(k) for k in ("tests", "failures", "errors", "time")] == [
        "3",
        "2",
        "1",
        "0.700",
    ]
    bad = cases(root)[("rig.bad", "run")]
    assert bad.get("time") == "0.300" and bad.find("error").get("message") == "diverged"
    assert bad.find("error").get("type") == "error"
    failure = cases(root)[("rig.f2", "A")].find("failure")
    assert failure.get("type") == "torque_max_Nm"
    assert failure.get("message") == "torque_max_Nm = 0.7 Nm, limit 0.3 Nm, margin -0.4 Nm"


@pytest.mark.parametrize("verdict", ["fail", "error"])
def test_a_campaign_verdict_without_a_testcase_to_carry_it_gets_one(tmp_path, verdict) -> None:
    runs = [{"id": "a", "verdict": "pass", "wall_s": 0.2, "criteria": [entry("A", "pass", 0.1)]}]
    doc = document(runs, verdict)
    del doc["provenance"]["date_utc"], doc["counts"]
    write_junit(tmp_path / "junit.xml", doc)
    root = read(tmp_path / "junit.xml")
    suite = root.find("testsuite")
    counts = (
        {"failures": "1", "errors": "0"} if verdict == "fail" else {"failures": "0", "errors": "1"}
    )
    assert {k: suite.get(k) for k in counts} == counts and suite.get("tests") == "2"
    assert suite.get("timestamp") is None
    carrier = cases(root)[("rig.campaign", "verdict")]
    result = carrier.find(verdict if verdict == "error" else "failure")
    assert result.get("message") == result.text == f"the campaign's verdict is {verdict}"
    assert carrier.get("time") == "0.000"
    properties = {p.get("name") for p in suite.iter("property")}
    assert "runs_pass" not in properties and "seed" in properties


def test_yield_texts() -> None:
    base = {"yield_pct": 97.5, "passed": 39, "runs": 40, "min_yield_pct": 95.0}
    assert yield_text(base) == "yield 97.5 % (39 of 40 runs pass), minimum 95 %"
    bounded = {
        **base,
        "yield_lower_bound_pct": 88.68,
        "yield_confidence": 0.95,
        "judged_on": "lower_bound",
        "worst": 2.0,
        "unit": "Nm",
        "worst_run": "r7",
    }
    assert yield_text(bounded) == (
        "yield 97.5 % (39 of 40 runs pass), minimum 95 %, lower bound 88.68 % at 95 % "
        "confidence, judged on the lower bound; worst 2 Nm (r7)"
    )
    unconfident = {**base, "yield_lower_bound_pct": 50.0}
    assert yield_text(unconfident).endswith("minimum 95 %, lower bound 50 %")
    assert yield_text({"min_yield_pct": 60}) == "yield 0 % (0 of 0 runs pass), minimum 60 %"


def test_class_names_keep_the_run_id_whole() -> None:
    assert class_part("k=1.5e-06") == "k=1p5e-06"
    assert class_part("a.b-2.5.x") == "a_b-2p5_x"
    assert class_part("plain-id") == "plain-id"


def test_junit_times_are_never_negative(tmp_path: Path) -> None:
    runs = [
        {"id": "a", "verdict": "pass", "wall_s": -1.0, "criteria": [entry("A", "pass", 0.1)]},
        {"id": "b", "verdict": "pass", "criteria": [entry("A", "pass", 0.1)]},
    ]
    write_junit(tmp_path / "junit.xml", document(runs, "pass"))
    root = read(tmp_path / "junit.xml")
    assert [c.get("time") for c in root.iter("testcase")] == ["0.000", "0.000"]


def test_results_are_strict_json_of_this_format(tmp_path: Path) -> None:
    path = tmp_path / "results.json"
    document = {"format_version": RESULTS_FORMAT, "verdict": "pass", "value": 1.5, "runs": []}
    write_results(path, document)
    assert json.loads(path.read_text()) == document
    assert read_results(path)["value"] == 1.5
    with pytest.raises(ValueError):
        write_results(path, {"value": float("inf")})
    path.write_text(json.dumps({"verdict": "pass"}))
    with pytest.raises(
        OutputError,
        match=f"results format 1, this qualify {__version__} reads "
        f"format {RESULTS_FORMAT}; run the campaign again",
    ):
        read_results(path)
    path.write_text("[1, 2]")
    with pytest.raises(OutputError, match="results format None"):
        read_results(path)
    path.write_text("{not json")
    with pytest.raises(OutputError, match="not a readable results document"):
        read_results(path)
    with pytest.raises(
        OutputError, match=re.escape("no results.json here; expected <out>/<campaign>")
    ):
        read_results(tmp_path / "nowhere" / "results.json")


def test_provenance_names_the_campaign_the_software_and_the_date(tmp_path: Path) -> None:
    record = provenance(tmp_path / "c.yaml", "cd" * 32, 42)
    assert record["campaign_file"] == str(tmp_path / "c.yaml")
    assert (record["campaign_sha256"], record["seed"]) == ("cd" * 32, 42)
    assert record["qualify_version"] == __version__
    assert set(record["packages"]) == {
        "numpy",
        "scipy",
        "numba",
        "pandas",
        "pydantic",
        "pyarrow",
        "rerun-sdk",
    }
    assert all(record["packages"].values())
    code = sources_sha256(Path(qualify.__file__).parent)
    assert record["code_sha256"] == code and len(code) == 64
    assert record["simulated_under"] == {
        "campaign_sha256": "cd" * 32,
        "date_utc": record["date_utc"],
        "qualify_version": __version__,
        "code_sha256": code,
    }
    assert record["judgements"] == [] and record["date_utc"].endswith("+00:00")
    commit = record["git_commit"]
    assert commit is None or len(commit.removesuffix("-dirty")) == 40


def test_criteria_not_evaluated_keep_their_limits_units_and_readings() -> None:
    criteria = [
        {"id": "A", "metric": "torque_max_Nm", "limit": 0.3},
        {"id": "B", "metric": "position_max_deg", "limit": 0.5, "reading": "true"},
    ]
    assert not_evaluated(criteria, "diverged") == [
        {
            "id": "A",
            "metric": "torque_max_Nm",
            "unit": "Nm",
            "limit": 0.3,
            "value": None,
            "margin": None,
            "verdict": "error",
            "time_s": None,
            "message": "not evaluated: diverged",
            "reading": "measured",
        },
        {
            "id": "B",
            "metric": "position_max_deg",
            "unit": "deg",
            "limit": 0.5,
            "value": None,
            "margin": None,
            "verdict": "error",
            "time_s": None,
            "message": "not evaluated: diverged",
            "reading": "true",
        },
    ]
