"""What CI and data tools read: junit.xml against the Jenkins xunit schema and through
junitparser, and every run's Parquet files through DuckDB, Polars and pyarrow."""

from __future__ import annotations

import json
import re
from pathlib import Path

import duckdb
import junitparser
import pandas as pd
import polars as pl
import pytest
import xmlschema

from qualify.cli import main
from qualify.io.files import file_entry, sha256_of
from qualify.sim.signals import FLIGHT_NAMES, SIGNAL_NAMES
from qualify.sinks.junit import class_part, write_junit
from qualify.sinks.parquet import FORMAT_VERSION, read_metadata, read_run_signals
from scripts.junit_schema import SCHEMA as SCHEMA_FILE
from tests.campaign_files import write_small

assert SCHEMA_FILE.is_file(), (
    f"{SCHEMA_FILE} missing: `make test` fetches it (scripts/junit_schema.py)"
)
SCHEMA = xmlschema.XMLSchema(SCHEMA_FILE)

# 2 amplitudes x 3 draws of a locked open-loop run: EFF-1 passes on exactly half of them
# (RMS 0.36 V and 2.14 V against 1 V), EFF-2 on all; run ids with a dot (amplitude_V=0.5)
YIELD = """\
campaign: {{name: yield-{minimum}}}
seed: 3
actuator: locked
simulation: {{duration_s: 0.1}}
controllers: {{ol: {{type: open_loop, amplitude_V: 1.0, frequency_Hz: 40.0}}}}
criteria:
  - {{id: EFF-1, metric: control_effort_rms_V, limit: 1.0, min_yield_pct: {minimum}}}
  - {{id: EFF-2, metric: control_effort_rms_V, limit: 5.0}}
matrix: {{controller.amplitude_V: [0.5, 3]}}
monte_carlo:
  runs: 3
  dispersions: {{controller.frequency_Hz: {{distribution: uniform, low: 38, high: 42}}}}
"""

# a current loop too fast for one RK4 step per period: the 20 kHz runs error
DIVERGE = """\
campaign: {name: diverge}
actuator: locked
simulation: {duration_s: 0.2, substeps: 1}
rig: {set: {loading_motor.current_loop: {enabled: true}}}
controllers: {ol: {type: open_loop, amplitude_V: 1.0, frequency_Hz: 5.0}}
criteria:
  - {id: C-1, metric: control_effort_rms_V, limit: 5}
  - {id: C-2, metric: control_effort_rms_V, limit: 5, min_yield_pct: 10}
matrix: {rig.loading_motor.current_loop.bandwidth_Hz: [1000.5, 20000]}
monte_carlo:
  runs: 2
  dispersions: {controller.frequency_Hz: {distribution: uniform, low: 4, high: 6}}
"""


def _read_junit(path: Path) -> junitparser.TestSuite:
    """Validate against the xunit plugin's schema, then parse as junitparser does."""
    SCHEMA.validate(str(path))
    xml = junitparser.JUnitXml.fromfile(str(path))
    suites = list(xml)
    assert len(suites) == 1
    return suites[0]


def _check_names_and_times(suite: junitparser.TestSuite, document: dict) -> None:
    """Classnames Jenkins splits into <campaign> and a class without dots; real times."""
    campaign = document["campaign"]["name"]
    cases = list(suite)
    for case in cases:
        package, cls = case.classname.rsplit(".", 1)
        assert package == campaign and "." not in cls
        assert case.time > 0
    assert suite.time == pytest.approx(sum(c.time for c in cases), abs=1e-3 * len(cases))
    assert suite.time == pytest.approx(sum(r["wall_s"] for r in document["runs"]), abs=0.01)
    assert suite.timestamp == document["provenance"]["date_utc"]


def _results(case: junitparser.TestCase) -> list[str]:
    return [type(r).__name__ for r in case.result]


@pytest.mark.parametrize(("minimum", "verdict"), [(40, "pass"), (60, "fail")])
def test_a_yield_criterion_is_one_testcase_and_the_ci_verdict_is_the_campaigns(
    tmp_path: Path, minimum: int, verdict: str, capsys
) -> None:
    campaign = tmp_path / "yield.yaml"
    campaign.write_text(YIELD.format(minimum=minimum))
    out = tmp_path / "out"
    status = main(["run", str(campaign), "--out", str(out), "--jobs", "1", "--no-rerun"])
    folder = out / f"yield-{minimum}"
    document = json.loads((folder / "results.json").read_text())
    assert document["verdict"] == verdict and status == (0 if verdict == "pass" else 1)
    assert document["counts"] == {"pass": 3, "fail": 3, "error": 0}  # runs fail either way
    suite = _read_junit(folder / "junit.xml")
    assert suite.tests == 1 + 6 and suite.errors == 0
    assert suite.failures == (0 if verdict == "pass" else 1)
    _check_names_and_times(suite, document)
    cases = {(c.classname, c.name): c for c in suite}
    run_class = f"yield-{minimum}.amplitude_V=0p5-mc0000"
    assert class_part("amplitude_V=0.5-mc0000") == "amplitude_V=0p5-mc0000"
    assert _results(cases[(run_class, "EFF-2")]) == []
    assert not any(name == "EFF-1" and cls != f"yield-{minimum}.yield" for cls, name in cases)
    yield_case = cases[(f"yield-{minimum}.yield", "EFF-1")]
    assert _results(yield_case) == ([] if verdict == "pass" else ["Failure"])
    printed = capsys.readouterr().out.splitlines()
    reasons = [line for line in printed if line.startswith("  ")]  # under the verdict line
    if verdict == "fail":
        message = yield_case.result[0].message
        assert "yield 50 % (3 of 6 runs pass), minimum 60 %" in message
        assert reasons == [f"  EFF-1: {message}"]  # the command line says what junit.xml says
    else:
        assert reasons == []  # EFF-2 passes every run, EFF-1 its yield
    lines = yield_case.system_out.splitlines()
    assert len(lines) == 1 + 6 and lines[1].startswith("amplitude_V=0.5-mc0000: pass: ")
    assert sum(line.split(": ")[1] == "fail" for line in lines[1:]) == 3
    # qualify judge writes the same verdict into junit.xml, and prints the same reasons
    assert main(["judge", str(folder), "--jobs", "1"]) == status
    assert [line for line in capsys.readouterr().out.splitlines() if line.startswith("  ")] == (
        reasons
    )
    again = _read_junit(folder / "junit.xml")
    assert (again.tests, again.failures, again.errors) == (suite.tests, suite.failures, 0)


def test_an_errored_run_keeps_a_testcase_per_criterion_marked_error(tmp_path: Path) -> None:
    campaign = tmp_path / "diverge.yaml"
    campaign.write_text(DIVERGE)
    status = main(["run", str(campaign), "--out", str(tmp_path / "out"), "--jobs", "1"])
    folder = tmp_path / "out" / "diverge"
    document = json.loads((folder / "results.json").read_text())
    assert document["verdict"] == "error" and status == 1
    assert document["counts"] == {"pass": 2, "fail": 0, "error": 2}
    suite = _read_junit(folder / "junit.xml")
    # C-1 for each of the 4 runs, C-2 on its yield; the errored runs' C-1 and the yield error
    assert (suite.tests, suite.failures, suite.errors) == (5, 0, 3)
    _check_names_and_times(suite, document)
    cases = {(c.classname, c.name): c for c in suite}
    for draw in ("mc0000", "mc0001"):
        good = cases[(f"diverge.bandwidth_Hz=1000p5-{draw}", "C-1")]
        bad = cases[(f"diverge.bandwidth_Hz=20000-{draw}", "C-1")]
        assert _results(good) == [] and _results(bad) == ["Error"]
        assert "outside RK4's stability region" in bad.result[0].message
    yield_case = cases[("diverge.yield", "C-2")]
    assert _results(yield_case) == ["Error"]
    assert yield_case.result[0].message.startswith("2 of 4 runs errored; yield 50 %")
    assert "bandwidth_Hz=20000-mc0001: error: " in yield_case.system_out


def _document(runs: list[dict], verdict: str, **statistics: object) -> dict:
    criteria = [
        {"id": "A", "metric": "torque_max_Nm", "min_yield_pct": None},
        {"id": "Y", "metric": "torque_rms_pct", "min_yield_pct": 50.0},
    ]
    stats = [
        {"id": "A", "verdict": "pass", "runs": len(runs), "passed": len(runs)},
        {
            "id": "Y",
            "unit": "%",
            "verdict": statistics.pop("yield_verdict", "pass"),
            "runs": len(runs),
            "passed": 1,
            "yield_pct": 100.0 / len(runs),
            "min_yield_pct": 50.0,
            **statistics,
        },
    ]
    return {
        "campaign": {"name": "rig.v2"},
        "verdict": verdict,
        "counts": {},
        "provenance": {"date_utc": "2026-01-02T03:04:05+00:00"},
        "criteria": criteria,
        "statistics": stats,
        "runs": runs,
    }


def _passing(run_id: str) -> dict:
    entry = {"metric": "torque_max_Nm", "value": 0.1, "limit": 0.3, "unit": "Nm", "margin": 0.2}
    return {
        "id": run_id,
        "verdict": "pass",
        "wall_s": 0.4,
        "error": None,
        "criteria": [
            {**entry, "id": "A", "verdict": "pass"},
            {**entry, "id": "Y", "verdict": "pass"},
        ],
    }


def test_an_errored_record_gives_a_testcase_per_criterion(tmp_path: Path) -> None:
    """The record of a run that did not complete holds one error per criterion (the
    worker's error_record), each a testcase in error with the run's reason."""
    from qualify.evaluate.criteria import not_evaluated

    error = "SimulationError: diverged at t = 0.1 s"
    criteria = [
        {**c, "message": error}
        for c in not_evaluated(
            [{"id": k, "metric": "torque_max_Nm", "limit": 0.3} for k in "AY"], ""
        )
    ]
    bad = {"id": "k=1.5e-06", "verdict": "error", "wall_s": 0.2, "error": error}
    document = _document([_passing("k=2.5"), {**bad, "criteria": criteria}], "error")
    write_junit(tmp_path / "junit.xml", document)
    suite = _read_junit(tmp_path / "junit.xml")
    assert (suite.tests, suite.failures, suite.errors) == (3, 0, 2)
    cases = {(c.classname, c.name): c for c in suite}
    assert set(cases) == {("rig.v2.k=2p5", "A"), ("rig.v2.k=1p5e-06", "A"), ("rig.v2.yield", "Y")}
    assert cases[("rig.v2.k=1p5e-06", "A")].result[0].message == error
    assert cases[("rig.v2.k=1p5e-06", "A")].time == pytest.approx(0.1)  # 0.2 s over 2 criteria
    assert cases[("rig.v2.yield", "Y")].time == pytest.approx(0.3)
    assert suite.timestamp == "2026-01-02T03:04:05+00:00"


def test_a_yield_judged_on_its_lower_bound_says_so(tmp_path: Path) -> None:
    document = _document(
        [_passing("a"), {**_passing("b"), "verdict": "fail"}],
        "fail",
        yield_verdict="fail",
        yield_lower_bound_pct=1.3,
        yield_confidence=0.95,
        judged_on="lower_bound",
    )
    document["runs"][1]["criteria"][1]["verdict"] = "fail"
    write_junit(tmp_path / "junit.xml", document)
    suite = _read_junit(tmp_path / "junit.xml")
    assert (suite.tests, suite.failures, suite.errors) == (3, 1, 0)
    (failed,) = [c for c in suite if c.result]
    assert failed.name == "Y" and failed.result[0].message == (
        "yield 50 % (1 of 2 runs pass), minimum 50 %, lower bound 1.3 % at 95 % confidence, "
        "judged on the lower bound"
    )


def test_every_runs_signals_read_as_one_table(tmp_path: Path) -> None:
    """Runs of two controllers (AFSMC, PID + FF): one column set in signals.parquet, the
    diagnostics in controller.parquet, metadata naming the run."""
    campaign = write_small(tmp_path, runs=1, duration=0.3)
    argv = ["run", str(campaign), "--out", str(tmp_path / "out"), "--jobs", "1", "--no-rerun"]
    assert main(argv) in (0, 1)
    folder = tmp_path / "out" / "small"
    document = json.loads((folder / "results.json").read_text())
    glob = str(folder / "runs" / "*" / "signals.parquet")
    count = duckdb.sql(f"select count(*) from read_parquet('{glob}')").fetchone()[0]
    assert count == 2 * 300  # 0.3 s stored at 1 kHz, two runs
    by_run = duckdb.sql(
        f"select count(distinct filename) from read_parquet('{glob}', filename = true)"
    ).fetchone()[0]
    assert by_run == 2
    frame = pl.scan_parquet(glob).collect()
    assert frame.height == 600 and frame.columns == [*SIGNAL_NAMES, *FLIGHT_NAMES]
    assert pl.read_parquet(glob).height == 600
    controllers = duckdb.sql(
        "select count(*) from read_parquet("
        f"'{folder / 'runs' / '*' / 'controller.parquet'}', union_by_name = true)"
    ).fetchone()[0]
    assert controllers == 600
    for run in document["runs"]:
        run_dir = folder / "runs" / run["id"]
        meta = read_metadata(run_dir / "signals.parquet")
        assert meta["run_id"] == run["id"] and meta["campaign"] == "small"
        assert float(meta["control_rate_Hz"]) == 10000 and float(meta["storage_rate_Hz"]) == 1000
        assert meta["format_version"] == FORMAT_VERSION and meta["version"]
        assert meta["file"] == "signals" and meta["run_index"] == str(run["index"])
        assert meta["units"]["torque_load_Nm"] == "Nm" and meta["units"]["time_s"] == "s"
        assert meta["units"]["omega_m_rad_s"] == "rad/s" and meta["units"]["current_limited"] == "1"
        assert set(meta["units"]) == {*SIGNAL_NAMES, *FLIGHT_NAMES} and all(meta["units"].values())
        diag = read_metadata(run_dir / "controller.parquet")
        assert diag["run_id"] == run["id"] and diag["file"] == "controller"
        assert (
            diag["controller"]
            == {"afsmc": "afsmc", "pid": "pid_ff"}[run["parameters"]["controller"]]
        )
        assert all(diag["units"].values())
        entry = run["files"]["controller.parquet"]
        assert entry["sha256"] == sha256_of(run_dir / "controller.parquet")
        joined = read_run_signals(run_dir)
        ctrl = [c for c in joined.columns if c.startswith("ctrl_")]
        assert len(ctrl) == (4 if run["parameters"]["controller"] == "afsmc" else 2)
        assert pd.read_parquet(run_dir / "controller.parquet").time_s.equals(joined.time_s)


def test_resume_runs_again_a_run_stored_in_the_older_layout(tmp_path: Path, capsys) -> None:
    """A run whose signals.parquet has the ctrl_* columns and no metadata (format 1), its
    record intact, is run again: the campaign's signals stay one table."""
    campaign = write_small(tmp_path, runs=1, duration=0.3)
    out = tmp_path / "out"
    args = ["run", str(campaign), "--out", str(out), "--jobs", "1", "--no-rerun"]
    status = main(args)
    run_dir = out / "small" / "runs" / "pid-mc0000"
    old = read_run_signals(run_dir)
    old.to_parquet(run_dir / "signals.parquet", index=False)  # as qualify 0.1 wrote it
    record = json.loads((run_dir / "result.json").read_text())
    record["files"]["signals.parquet"] = file_entry(run_dir / "signals.parquet")
    (run_dir / "result.json").write_text(json.dumps(record))
    capsys.readouterr()
    assert main([*args, "--resume"]) == status
    assert "1 resumed" in capsys.readouterr().out
    assert read_metadata(run_dir / "signals.parquet")["format_version"] == FORMAT_VERSION
    glob = str(out / "small" / "runs" / "*" / "signals.parquet")
    assert duckdb.sql(f"select count(*) from read_parquet('{glob}')").fetchone()[0] == 600


def _markdown_rows(text: str, header: str) -> list[list[str]]:
    """The cells of the markdown table that starts with ``header``, without backticks."""
    lines = text[text.index(header) :].splitlines()[2:]
    rows = []
    for line in lines:
        if not line.startswith("|"):
            break
        rows.append([cell.strip().replace("`", "") for cell in line.strip("|").split("|")])
    return rows


UNIT_OF_SUFFIX = {"_rad_s2": "rad/s^2", "_rad_s": "rad/s", "_rad": "rad", "_Nm": "Nm", "_V": "V"}
UNIT_OF_SUFFIX |= {"_A": "A", "_s": "s"}


def test_docs_model_lists_every_signal_in_order_with_its_unit_description_and_recording():
    from qualify.sim.signals import SIGNALS, TRACKING_SIGNALS

    text = (Path(__file__).parent.parent / "docs" / "model.md").read_text()
    rows = _markdown_rows(text, "| column | unit | what | tracking |")
    assert [r[0] for r in rows] == list(SIGNAL_NAMES)
    for (name, unit, what, tracking), (_, description) in zip(rows, SIGNALS, strict=True):
        suffix = max((s for s in UNIT_OF_SUFFIX if name.endswith(s)), key=len, default=None)
        assert unit == (UNIT_OF_SUFFIX[suffix] if suffix else "1"), name
        assert what == description, name
        assert (tracking == "yes") == (name in TRACKING_SIGNALS), name


def test_docs_model_lists_each_built_in_controllers_diagnostics_as_the_table_names_them():
    from qualify.control import AdaptiveFuzzySlidingMode, OpenLoop, PidFeedforward, SlidingMode

    text = (Path(__file__).parent.parent / "docs" / "model.md").read_text()
    listed = {}
    for kinds, cell in _markdown_rows(text, "| controller (`type`) | diagnostics |"):
        names = re.findall(r"\bctrl_\w+", cell)
        listed |= {kind.strip(): names for kind in kinds.split(",")}
    controllers = (OpenLoop(), PidFeedforward(), SlidingMode(), AdaptiveFuzzySlidingMode())
    assert listed == {c.type: [f"ctrl_{d}" for d in c.diagnostics] for c in controllers}
