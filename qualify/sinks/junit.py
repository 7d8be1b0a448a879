"""JUnit XML: one testcase per run and criterion, as Jenkins and GitLab read it."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

from qualify.sinks.files import atomic_write


def _fmt(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.6g}"


def write_junit(path: Path, campaign: str, runs: list[dict[str, Any]]) -> None:
    """Write ``junit.xml`` for the campaign's runs (failures carry value, limit and unit)."""
    cases, failures, errors = [], 0, 0
    for run in runs:
        if run["verdict"] == "error" and not run.get("criteria"):
            case = ET.Element(
                "testcase",
                classname=campaign,
                name=f"{run['id']}",
                time=f"{run.get('wall_s', 0):.3f}",
            )
            ET.SubElement(case, "error", message=run.get("error") or "run failed").text = run.get(
                "error"
            )
            cases.append(case)
            errors += 1
            continue
        for c in run["criteria"]:
            case = ET.Element(
                "testcase", classname=f"{campaign}.{run['id']}", name=c["id"], time="0"
            )
            limit = f"{_fmt(c['limit'])} {c['unit']}"
            if c["verdict"] == "fail":
                failures += 1
                message = (
                    f"{c['metric']} = {_fmt(c['value'])} {c['unit']}, limit {limit}, "
                    f"margin {_fmt(c['margin'])} {c['unit']}"
                )
                ET.SubElement(case, "failure", message=message, type=c["metric"]).text = message
            elif c["verdict"] == "error":
                errors += 1
                ET.SubElement(case, "error", message=c["message"], type=c["metric"]).text = c[
                    "message"
                ]
            cases.append(case)
    suite = ET.Element(
        "testsuite",
        name=campaign,
        tests=str(len(cases)),
        failures=str(failures),
        errors=str(errors),
    )
    suite.extend(cases)
    root = ET.Element("testsuites")
    root.append(suite)
    ET.indent(root)
    data = ET.tostring(root, encoding="utf-8", xml_declaration=True) + b"\n"
    atomic_write(path, lambda handle: handle.write(data))
