"""JUnit XML of a campaign, as Jenkins (junit and xunit plugins), GitLab and junitparser read it.

The CI verdict is the campaign's: the file has failures exactly when the
campaign fails, errors exactly when it errors (the command line's exit status
1), neither when it passes (exit status 0).

- A criterion judged on a yield (``min_yield_pct`` set) is one testcase,
  classname ``<campaign>.yield``: its yield against the minimum, a
  ``<failure>`` when the campaign's statistics fail it, an ``<error>`` when a
  run errored; each run's outcome for it is a line of its ``<system-out>``.
- Every other criterion is one testcase per run, classname
  ``<campaign>.<run id>``, name the criterion's id.
- A run that errored keeps a testcase per criterion, marked ``<error>`` with
  the run's error (from its record's criteria, or the campaign's criteria for
  records that list none).
- Jenkins splits a classname at its last dot into package and class, so the
  run id's dots are replaced: ``.`` between digits becomes ``p``
  (``frequency_Hz=24.5`` -> ``frequency_Hz=24p5``), any other ``.`` ``_``.
- Times: a run's wall time shared among its criteria; a yield testcase the
  sum of its runs' shares; the suite the sum of its testcases (the runs'
  total wall time, not the elapsed time on several workers). ``timestamp``
  is the campaign's date (``results.json`` provenance, ISO 8601, UTC).
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

from qualify.evaluate.criteria import ERROR, FAIL, PASS
from qualify.evaluate.statistics import yield_text
from qualify.io.files import atomic_write

YIELD_CLASS = "yield"


def _fmt(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.6g}"


def _seconds(value: float) -> str:
    """A time as the xunit schema's SUREFIRE_TIME accepts it: digits, at most 3 decimals."""
    return f"{max(value, 0.0):.3f}"


def class_part(run_id: str) -> str:
    """``run_id`` without dots, so Jenkins keeps it whole as the class name."""
    return re.sub(r"(?<=\d)\.(?=\d)", "p", run_id).replace(".", "_")


def _outcome(c: dict[str, Any]) -> str:
    """One line: a run's result for one criterion."""
    if c["verdict"] == ERROR:
        return f"error: {c['message']}"
    return f"{c['verdict']}: {_failure_text(c)}"


def _failure_text(c: dict[str, Any]) -> str:
    """The criterion's value against its limit, with the margin."""
    unit = c["unit"]
    return (
        f"{c['metric']} = {_fmt(c['value'])} {unit}, limit {_fmt(c['limit'])} "
        f"{unit}, margin {_fmt(c['margin'])} {unit}"
    )


def _case(classname: str, name: str, seconds: float) -> ET.Element:
    return ET.Element("testcase", classname=classname, name=name, time=_seconds(seconds))


def write_junit(path: Path, document: dict[str, Any]) -> None:
    """Write ``junit.xml`` from the campaign's results document (``results.json``'s content)."""
    campaign = document["campaign"]["name"]
    criteria = document["criteria"]
    statistics = {s["id"]: s for s in document["statistics"]}
    on_yield = [k for k in criteria if k.get("min_yield_pct") is not None]
    yield_ids = {k["id"] for k in on_yield}
    runs = document["runs"]

    cases: list[ET.Element] = []
    failures = errors = 0
    total = 0.0
    yield_time = dict.fromkeys(yield_ids, 0.0)
    yield_lines: dict[str, list[str]] = {k: [] for k in yield_ids}
    yield_errors: dict[str, list[str]] = {k: [] for k in yield_ids}
    for run in runs:
        results = run["criteria"]  # those judging the run (for one in error: not evaluated)
        wall = float(run.get("wall_s") or 0.0)
        classname = f"{campaign}.{class_part(run['id'])}"
        if not results:  # no criterion judges this run
            if run["verdict"] == ERROR:  # it did not complete
                case = _case(classname, "run", wall)
                message = run["error"]
                ET.SubElement(case, "error", message=message, type="error").text = message
                errors += 1
                cases.append(case)
            total += wall
            continue
        share = wall / len(results)
        for c in results:
            total += share
            if c["id"] in yield_ids:
                yield_time[c["id"]] += share
                yield_lines[c["id"]].append(f"{run['id']}: {_outcome(c)}")
                if c["verdict"] == ERROR:
                    yield_errors[c["id"]].append(f"{run['id']}: {c['message']}")
                continue
            case = _case(classname, c["id"], share)
            if c["verdict"] == FAIL:
                failures += 1
                text = _failure_text(c)
                ET.SubElement(case, "failure", message=text, type=c["metric"]).text = text
            elif c["verdict"] == ERROR:
                errors += 1
                text = c["message"]
                ET.SubElement(case, "error", message=text, type=c["metric"]).text = text
            cases.append(case)

    for k in on_yield:
        cid = k["id"]
        stats = statistics[cid]
        case = _case(f"{campaign}.{YIELD_CLASS}", cid, yield_time[cid])
        summary = yield_text({"min_yield_pct": k["min_yield_pct"], **stats})
        if yield_errors[cid]:
            errors += 1
            text = f"{len(yield_errors[cid])} of {len(runs)} runs errored; {summary}"
            ET.SubElement(case, "error", message=text, type="error").text = "\n".join(
                [text, *yield_errors[cid]]
            )
        elif stats["verdict"] == FAIL:
            failures += 1
            ET.SubElement(case, "failure", message=summary, type=k["metric"]).text = summary
        ET.SubElement(case, "system-out").text = "\n".join([summary, *yield_lines[cid]]) + "\n"
        cases.append(case)

    verdict = document.get("verdict")
    if (verdict == ERROR and errors == 0) or (verdict == FAIL and failures == 0):
        # not reached from qualify's own records; kept so the CI verdict is the campaign's
        case = _case(f"{campaign}.campaign", "verdict", 0.0)
        text = f"the campaign's verdict is {verdict}"
        ET.SubElement(case, "error" if verdict == ERROR else "failure", message=text).text = text
        cases.append(case)
        errors += verdict == ERROR
        failures += verdict == FAIL

    provenance = document.get("provenance") or {}
    attributes = {
        "name": campaign,
        "tests": str(len(cases)),
        "failures": str(failures),
        "errors": str(errors),
        "skipped": "0",
        "time": _seconds(total),
    }
    if provenance.get("date_utc"):
        attributes["timestamp"] = provenance["date_utc"]
    suite = ET.Element("testsuite", attributes)
    properties = ET.SubElement(suite, "properties")
    counts = document.get("counts") or {}
    for name, value in (
        ("campaign", campaign),
        ("verdict", verdict),
        ("runs", len(runs)),
        *((f"runs_{v}", counts.get(v)) for v in (PASS, FAIL, ERROR)),
        ("campaign_sha256", provenance.get("campaign_sha256")),
        ("seed", provenance.get("seed")),
        ("qualify_version", provenance.get("qualify_version")),
    ):
        if value is not None:
            ET.SubElement(properties, "property", name=name, value=str(value))
    suite.extend(cases)
    root = ET.Element(
        "testsuites",
        name=campaign,
        tests=attributes["tests"],
        failures=attributes["failures"],
        errors=attributes["errors"],
        time=attributes["time"],
    )
    root.append(suite)
    ET.indent(root)
    data = ET.tostring(root, encoding="utf-8", xml_declaration=True) + b"\n"
    atomic_write(path, lambda handle: handle.write(data))
