"""Baseline criteria on real pairs, and `qualify baseline accept`.

A short campaign (one PID + FF run of 0.5 s) is run and accepted as a baseline; then the
same campaign with baseline criteria (bit-identical: zero excess), with a changed
controller gain (the excess checked against the difference of the two signal tables,
read back with pyarrow), and with the profile shifted by a known 2 ms (absorbed by a time
tolerance of 2 ms, not by 1 ms: the band computed here by brute force). The band is on
the run page and in the recording; `qualify judge` judges under baseline criteria; every
way a baseline can be missing, changed or unreadable ends in one clear message.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from rerun.chunk import RrdReader

from qualify.cli import main

CAMPAIGN = """\
campaign: {{name: short, description: A short run for the baseline tests.}}
seed: 5
simulation: {{duration_s: 0.5}}
profiles:
  sine: {{type: sine, amplitude_deg: 4, frequency_Hz: 1.5, phase_deg: {phase}}}
loads:
  spring: {{type: proportional, gradient_Nm_per_deg: 8}}
controllers:
  pid: {{type: pid_ff, kp_V_per_Nm: {kp}}}
criteria:
  - {{id: TT-1, metric: torque_max_Nm, limit: 5 Nm, window: {{start_s: 0.1}}}}
{baselines}"""
BASELINE_CRITERIA = """\
  - id: BL-T
    baseline: {{folder: {folder}, signal: torque_meas_Nm, abs_tol: 0.01 Nm, rel_tol_pct: 0.05}}
    window: {{start_s: 0.1}}
  - id: BL-A
    baseline: {{folder: {folder}, signal: theta_a_meas_rad, abs_tol: 0.05 deg}}
  - id: BL-C2
    baseline: {{folder: {folder}, signal: theta_cmd_rad, abs_tol: 1e-9, time_tol_s: 0.002}}
    window: {{end_s: 0.45}}
  - id: BL-C1
    baseline: {{folder: {folder}, signal: theta_cmd_rad, abs_tol: 1e-9, time_tol_s: 0.001}}
    window: {{end_s: 0.45}}
"""
SHIFT_S = 0.002  # the shifted profile leads the baseline's by this much
SHIFT_PHASE_DEG = 360.0 * 1.5 * SHIFT_S
GAIN = 0.3  # kp, against the default 0.1


def _campaign(
    folder: Path, name: str, baseline: str | None, kp: float = 0.1, phase: float = 0.0
) -> Path:
    criteria = BASELINE_CRITERIA.format(folder=baseline) if baseline else ""
    path = folder / f"{name}.yaml"
    path.write_text(CAMPAIGN.format(kp=kp, phase=phase, baselines=criteria))
    return path


def _run(campaign: Path, out: Path) -> tuple[int, dict]:
    status = main(["run", str(campaign), "--out", str(out), "--jobs", "1"])
    return status, json.loads((out / "short" / "results.json").read_text())


def _criteria(document: dict) -> dict[str, dict]:
    (run,) = document["runs"]
    return {c["id"]: c for c in run["criteria"]}


def _signal(folder: Path, column: str) -> tuple[np.ndarray, np.ndarray]:
    table = pq.read_table(folder / "runs" / "nominal" / "signals.parquet")
    return table.column("time_s").to_numpy(), table.column(column).to_numpy()


@pytest.fixture(scope="module")
def pairs(tmp_path_factory) -> dict[str, Path]:
    """The baseline (accepted from the first run) and the three runs judged against it."""
    root = tmp_path_factory.mktemp("baselines")
    status, _ = _run(_campaign(root, "a", None), root / "a")
    assert status == 0
    assert main(["baseline", "accept", str(root / "a" / "short"), "--to", str(root / "bl")]) == 0
    folders = {"root": root, "a": root / "a" / "short", "baseline": root / "bl"}
    for name, kp, phase in (("same", 0.1, 0.0), ("gain", GAIN, 0.0), ("shift", 0.1, None)):
        phase = SHIFT_PHASE_DEG if phase is None else phase
        campaign = _campaign(root, name, "bl", kp, phase)
        _run(campaign, root / name)
        folders[name] = root / name / "short"
        folders[f"{name}.yaml"] = campaign
    return folders


def test_the_same_campaign_again_is_bit_identical_and_passes_with_zero_excess(pairs) -> None:
    for column in ("torque_meas_Nm", "theta_a_meas_rad", "theta_cmd_rad"):
        assert np.array_equal(_signal(pairs["a"], column)[1], _signal(pairs["same"], column)[1])
    document = json.loads((pairs["same"] / "results.json").read_text())
    assert document["verdict"] == "pass"
    for cid in ("BL-T", "BL-A", "BL-C2", "BL-C1"):
        c = _criteria(document)[cid]
        assert (c["value"], c["margin"], c["verdict"], c["time_s"]) == (0.0, 0.0, "pass", None)
    assert _criteria(document)["BL-T"]["metric"] == "baseline_excess_Nm"
    assert _criteria(document)["BL-A"]["unit"] == "rad"


def test_a_changed_gain_fails_by_the_excess_of_the_two_signal_tables(pairs) -> None:
    """kp 0.1 -> 0.3 changes the measured torque: the worst excess over the band
    max(0.01 Nm, 0.05 % |x_b|), from 0.1 s on, is what the two stored tables say."""
    t, base = _signal(pairs["baseline"], "torque_meas_Nm")
    t_b, run = _signal(pairs["gain"], "torque_meas_Nm")
    assert np.array_equal(t, t_b)
    judged = t >= 0.1 - 1e-12
    excess = np.abs(run - base) - np.maximum(0.01, 0.0005 * np.abs(base))
    excess = np.where(judged, np.maximum(excess, 0.0), 0.0)
    worst = int(np.argmax(excess))
    assert excess[worst] > 0.005  # a real difference, not rounding
    document = json.loads((pairs["gain"] / "results.json").read_text())
    c = _criteria(document)["BL-T"]
    assert c["verdict"] == "fail" and document["verdict"] == "fail"
    assert c["value"] == pytest.approx(excess[worst], rel=1e-12, abs=1e-15)
    assert c["margin"] == -c["value"]
    assert c["time_s"] == t[worst]
    # the command does not depend on the controller: the command criteria pass
    assert _criteria(document)["BL-C1"]["value"] == 0.0


def _brute_force_excess(t, x, base, tolerance, time_tol, end_s) -> tuple[float, float | None]:
    """The worst excess of x over the band, sample by sample."""
    worst, when = 0.0, None
    for i in np.flatnonzero(t < end_s - 1e-12):
        near = np.abs(t - t[i]) <= time_tol + 1e-9
        upper = np.max(base[near] + tolerance)
        lower = np.min(base[near] - tolerance)
        excess = max(x[i] - upper, lower - x[i], 0.0)
        if excess > worst:
            worst, when = excess, float(t[i])
    return worst, when


def test_a_time_tolerance_absorbs_a_known_shift(pairs) -> None:
    """The profile leads by 2 ms: with time_tol_s 2 ms the command is inside the band at
    every sample; with 1 ms it is not, by the excess the band computed here gives."""
    t, base = _signal(pairs["baseline"], "theta_cmd_rad")
    _, shifted = _signal(pairs["shift"], "theta_cmd_rad")
    lead = round(SHIFT_S * 10_000)  # samples at 10 kHz
    assert np.allclose(shifted[:-lead], base[lead:], atol=1e-12, rtol=0)  # the known shift
    criteria = _criteria(json.loads((pairs["shift"] / "results.json").read_text()))
    assert (criteria["BL-C2"]["value"], criteria["BL-C2"]["verdict"]) == (0.0, "pass")
    expected, when = _brute_force_excess(t, shifted, base, 1e-9, 0.001, 0.45)
    assert expected > 1e-5
    assert criteria["BL-C1"]["verdict"] == "fail"
    assert criteria["BL-C1"]["value"] == pytest.approx(expected, rel=1e-9)
    assert criteria["BL-C1"]["time_s"] == pytest.approx(when, abs=1e-12)


def test_the_band_is_on_the_run_page_and_in_the_recording(pairs) -> None:
    page = (pairs["gain"] / "runs" / "nominal" / "index.html").read_text()
    assert "BL-T: torque_meas_Nm against baseline bl" in page
    assert page.count("band: upper edge") >= 4  # one chart per baseline criterion
    reader = RrdReader(pairs["gain"] / "runs" / "nominal" / "recording.rrd")
    entry = next(iter(reader.recordings()))
    logged = {}
    for chunk in reader.stream(store=entry).filter(is_static=False):
        batch = chunk.to_record_batch()
        if chunk.entity_path.startswith("/baseline/") and "Scalars:scalars" in batch.schema.names:
            rows = np.array(batch.column("Scalars:scalars").to_pylist())
            logged.setdefault(chunk.entity_path, []).append(rows)
    assert set(logged) == {"/baseline/BL-T", "/baseline/BL-A", "/baseline/BL-C2", "/baseline/BL-C1"}
    rows = np.concatenate(logged["/baseline/BL-T"])
    run, base, lower, upper = rows.T
    assert np.all(lower <= base) and np.all(base <= upper)
    _, stored = _signal(pairs["gain"], "torque_meas_Nm")
    assert stored.max() in run and stored[1000:].min() in run  # min/max decimated, exact


def test_provenance_and_report_name_the_baseline_and_its_hash(pairs) -> None:
    manifest = json.loads((pairs["baseline"] / "baseline.json").read_text())
    from qualify.io.files import sha256_of

    assert manifest["results_sha256"] == sha256_of(pairs["a"] / "results.json")
    assert manifest["verdict"] == "pass" and manifest["campaign"] == "short"
    document = json.loads((pairs["gain"] / "results.json").read_text())
    folder = str(pairs["baseline"].resolve())
    assert (
        document["provenance"]["baselines"][folder]["results_sha256"]
        == (manifest["results_sha256"])
    )
    (listed,) = [f for f in document["inputs"] if f["role"] == "baseline"]
    assert listed["sha256"] == manifest["results_sha256"]
    assert _criteria(document)["BL-T"]["baseline"]["results_sha256"] == manifest["results_sha256"]
    assert manifest["results_sha256"] in (pairs["gain"] / "index.html").read_text()


def test_judge_adds_baseline_criteria_to_stored_runs(pairs, tmp_path: Path) -> None:
    """The accepted campaign itself, re-judged under baseline criteria against its own
    copy: every run passes with zero excess, and nothing is simulated again."""
    folder = tmp_path / "a"
    shutil.copytree(pairs["a"], folder)
    baseline = pairs["baseline"].resolve()
    campaign = _campaign(pairs["root"], "a-judged", str(baseline))
    assert main(["judge", str(folder), "--campaign", str(campaign)]) == 0
    document = json.loads((folder / "results.json").read_text())
    assert [c["value"] for c in document["runs"][0]["criteria"][1:]] == [0.0] * 4
    assert document["provenance"]["judgements"][-1]["resimulated_runs"] == 0
    assert str(baseline) in document["provenance"]["baselines"]


# ----------------------------------------------------------------------------- clear errors


def _edited_baseline(pairs, tmp_path: Path) -> Path:
    copy = tmp_path / "bl"
    shutil.copytree(pairs["baseline"], copy)
    return copy


def _judged_against(pairs, tmp_path: Path, baseline: Path) -> dict[str, dict]:
    """The 'same' campaign's stored run judged against ``baseline``."""
    folder = tmp_path / "same"
    shutil.copytree(pairs["same"], folder)
    campaign = _campaign(tmp_path, "judged", str(baseline))
    main(["judge", str(folder), "--campaign", str(campaign)])
    return _criteria(json.loads((folder / "results.json").read_text()))


def test_a_baseline_changed_after_acceptance_is_refused_at_validate(
    pairs, tmp_path: Path, capsys
) -> None:
    copy = _edited_baseline(pairs, tmp_path)
    with (copy / "results.json").open("a") as handle:
        handle.write("\n")
    campaign = _campaign(tmp_path, "c", str(copy))
    capsys.readouterr()
    assert main(["validate", str(campaign)]) == 2
    err = capsys.readouterr().err
    assert f"{campaign}:13: criteria[1].baseline.folder: {copy}/results.json: SHA-256" in err
    assert "the baseline changed after acceptance" in err
    assert "Traceback" not in err


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda bl: shutil.rmtree(bl), "no such baseline folder"),
        (lambda bl: (bl / "baseline.json").unlink(), "not an accepted baseline (no baseline.json)"),
        (lambda bl: (bl / "baseline.json").write_text("{"), "not a readable baseline manifest"),
    ],
    ids=["missing", "not-accepted", "unreadable-manifest"],
)
def test_a_missing_or_unaccepted_baseline_folder_exits_2_at_validate(
    pairs, tmp_path: Path, capsys, make, message
) -> None:
    copy = _edited_baseline(pairs, tmp_path)
    make(copy)
    campaign = _campaign(tmp_path, "c", str(copy))
    capsys.readouterr()
    assert main(["validate", str(campaign)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"qualify: error: {campaign}:13: criteria[1].baseline.folder: ")
    assert message in err and len(err.splitlines()) == 1


def test_a_baseline_without_the_run_or_the_signal_or_of_another_format_errors(
    pairs, tmp_path: Path
) -> None:
    # the run: the baseline's run renamed
    copy = _edited_baseline(pairs, tmp_path / "run")
    results = json.loads((copy / "results.json").read_text())
    results["runs"][0]["id"] = "other"
    (copy / "results.json").write_text(json.dumps(results))
    manifest = json.loads((copy / "baseline.json").read_text())
    from qualify.io.files import sha256_of

    manifest["results_sha256"] = sha256_of(copy / "results.json")  # accepted like that
    (copy / "baseline.json").write_text(json.dumps(manifest))
    criteria = _judged_against(pairs, tmp_path / "run", copy)
    assert criteria["BL-T"]["verdict"] == "error"
    assert criteria["BL-T"]["message"] == (
        f"not evaluated: baseline {copy} has no run nominal (its runs: other)"
    )
    assert criteria["TT-1"]["verdict"] == "pass"  # the other criteria are judged
    # another results format
    results["runs"][0]["id"] = "nominal"
    results["format_version"] = 1
    (copy / "results.json").write_text(json.dumps(results))
    manifest["results_sha256"] = sha256_of(copy / "results.json")
    (copy / "baseline.json").write_text(json.dumps(manifest))
    criteria = _judged_against(pairs, tmp_path / "format", copy)
    assert criteria["BL-A"]["verdict"] == "error"
    assert "results format 1, this qualify 0.1.0 reads format 2" in criteria["BL-A"]["message"]
    # a signal the baseline has not; a signals file changed after acceptance
    copy = _edited_baseline(pairs, tmp_path / "signal")
    campaign_dir = tmp_path / "signal"
    folder = campaign_dir / "same"
    shutil.copytree(pairs["same"], folder)
    text = _campaign(campaign_dir, "j", str(copy)).read_text()
    (campaign_dir / "j.yaml").write_text(
        text.replace("signal: theta_a_meas_rad", "signal: theta_x_rad")
    )
    assert main(["judge", str(folder), "--campaign", str(campaign_dir / "j.yaml")]) == 1
    criteria = _criteria(json.loads((folder / "results.json").read_text()))
    assert criteria["BL-A"]["verdict"] == "error"
    assert (
        "no signal 'theta_x_rad' (did you mean 'theta_m_rad'?) in the baseline's run"
        in (criteria["BL-A"]["message"])
    )
    signals = copy / "runs" / "nominal" / "signals.parquet"
    signals.write_bytes(signals.read_bytes()[:-1] + b"\0")
    criteria = _judged_against(pairs, tmp_path / "damaged", copy)
    assert criteria["BL-T"]["verdict"] == "error"
    assert "the baseline changed after acceptance" in criteria["BL-T"]["message"]


# ----------------------------------------------------------------------------- accept


def test_accept_copies_records_and_refuses_what_is_no_finished_campaign(
    pairs, tmp_path: Path, capsys
) -> None:
    source = tmp_path / "out" / "short"
    shutil.copytree(pairs["a"], source)
    target = tmp_path / "b"
    assert main(["baseline", "accept", str(source), "--to", str(target)]) == 0
    assert (target / "runs" / "nominal" / "signals.parquet").read_bytes() == (
        source / "runs" / "nominal" / "signals.parquet"
    ).read_bytes()
    assert not (target / ".qualify-campaign").exists()  # qualify run never replaces it
    capsys.readouterr()
    assert main(["baseline", "accept", str(source), "--to", str(target)]) == 2
    assert "exists (a baseline); --replace replaces it" in capsys.readouterr().err
    assert main(["baseline", "accept", str(source), "--to", str(target), "--replace"]) == 0

    def refused(edit, message: str) -> None:
        broken = tmp_path / "broken" / "short"
        shutil.rmtree(broken.parent, ignore_errors=True)
        shutil.copytree(pairs["a"], broken)
        edit(broken)
        capsys.readouterr()
        assert main(["baseline", "accept", str(broken), "--to", str(tmp_path / "x")]) == 2
        err = capsys.readouterr().err
        assert message in err and "Traceback" not in err
        assert not (tmp_path / "x").exists()  # nothing half-written
        assert not list(tmp_path.glob(".x.*"))

    refused(lambda f: (f / "results.json").unlink(), "no results.json: not a finished campaign")

    def errored(folder: Path) -> None:
        document = json.loads((folder / "results.json").read_text())
        document["runs"][0]["error"] = "diverged"
        (folder / "results.json").write_text(json.dumps(document))

    refused(errored, "(runs in error: nominal)")

    def criterion_errored(folder: Path) -> None:  # the run completed; a criterion could not
        document = json.loads((folder / "results.json").read_text())
        document["verdict"] = document["runs"][0]["verdict"] = "error"
        (folder / "results.json").write_text(json.dumps(document))

    refused(criterion_errored, "campaign verdict error (runs in error: nominal)")
    refused(
        lambda f: (f / "runs" / "nominal" / "signals.parquet").unlink(),
        "not the file results.json lists: the folder is unfinished",
    )


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (
            ("baseline: {folder", "metric: torque_max_Nm\n    baseline: {folder"),
            "criteria[1]: metric: a baseline criterion judges its signal's worst excess",
        ),
        (
            ("signal: torque_meas_Nm", "signal: mach"),
            "criteria[1].baseline.signal: expected a signal whose name ends in its unit",
        ),
        (
            ("abs_tol: 0.01 Nm", "abs_tol: 0.01 deg"),
            "criteria[1].baseline.abs_tol: expected a torque in Nm, got '0.01 deg' (an angle)",
        ),
        (
            ("metric: torque_max_Nm, limit: 5 Nm", "metric: baseline_excess_Nm, limit: 0"),
            "criteria[0]: metric: baseline_excess_Nm is a baseline criterion's value",
        ),
    ],
    ids=["metric-and-baseline", "signal-without-unit", "tolerance-unit", "baseline-metric"],
)
def test_malformed_baseline_criteria_exit_2_and_the_json_schema_refuses_them(
    pairs, tmp_path: Path, capsys, edit, message
) -> None:
    import jsonschema
    from ruamel.yaml import YAML  # YAML 1.2, as qualify and editors read campaigns

    text = _campaign(tmp_path, "c", str(pairs["baseline"])).read_text()
    assert edit[0] in text
    campaign = tmp_path / "bad.yaml"
    campaign.write_text(text.replace(edit[0], edit[1], 1))
    capsys.readouterr()
    assert main(["validate", str(campaign)]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1, err
    schema = json.loads((Path(__file__).parent.parent / "schema/campaign.schema.json").read_text())
    validator = jsonschema.Draft202012Validator(schema)
    assert not validator.is_valid(YAML(typ="safe").load(campaign.read_text()))
    assert validator.is_valid(YAML(typ="safe").load(text))  # the campaign as written is valid


# ----------------------------------------------------------------------------- measured runs

ROOT = Path(__file__).resolve().parent.parent
STEP_NM = 0.2  # added to the log's flange torque from 2 s on


def _measured_campaign(folder: Path, log: Path, baseline: Path | None) -> Path:
    """The shipped measured campaign on ``log``, with a baseline criterion on the measured
    torque against ``baseline`` when given."""
    text = (ROOT / "campaigns" / "measured_bench.yaml").read_text()
    text = text.replace("../rigs/seed_rig.yaml", str(ROOT / "rigs" / "seed_rig.yaml"))
    text = text.replace("../logs/bench_chirp.csv", str(log))
    if baseline is not None:
        text += (
            f"  - {{id: BL-T, baseline: {{folder: {baseline}, signal: torque_meas_Nm, "
            "abs_tol: 0.05 Nm}}\n"
        )
    path = folder / "measured.yaml"
    path.write_text(text)
    return path


def test_baseline_criteria_and_compare_work_on_a_measured_campaign(tmp_path: Path) -> None:
    """The shipped bench log accepted as a baseline; the same log judged against it has zero
    excess, a log with a 0.2 Nm step in its torque exceeds the 0.05 Nm band by 0.15 Nm, and
    `qualify compare` matches the measured run and calls the step a regression."""
    log = tmp_path / "same" / "bench_chirp.csv"
    log.parent.mkdir()
    shutil.copy(ROOT / "logs" / "bench_chirp.csv", log)
    argv = ["--jobs", "1", "--no-rerun"]
    accepted = _measured_campaign(log.parent, log, None)
    assert main(["run", str(accepted), "--out", str(tmp_path / "a"), *argv]) == 0
    baseline = tmp_path / "bl"
    assert (
        main(["baseline", "accept", str(tmp_path / "a" / "measured-bench"), "--to", str(baseline)])
        == 0
    )

    lines = log.read_text().splitlines(keepends=True)
    header = next(i for i, line in enumerate(lines) if line.startswith("Time [ms]"))
    columns = lines[header].strip().split(",")
    stepped = lines[: header + 1]
    for line in lines[header + 1 :]:
        cells = line.strip().split(",")
        if float(cells[0]) >= 2000.0:
            torque = columns.index("T_flange")
            cells[torque] = repr(float(cells[torque]) + STEP_NM)
        stepped.append(",".join(cells) + "\n")
    changed = tmp_path / "step" / "bench_chirp.csv"
    changed.parent.mkdir()
    changed.write_text("".join(stepped))

    results = {}
    for name, file in (("same", log), ("step", changed)):
        campaign = _measured_campaign(file.parent, file, baseline)
        code = main(["run", str(campaign), "--out", str(tmp_path / name), *argv])
        results[name] = json.loads(
            (tmp_path / name / "measured-bench" / "results.json").read_text()
        )
        assert code == (0 if name == "same" else 1)
    same, step = (_criteria(results[n])["BL-T"] for n in ("same", "step"))
    assert (same["verdict"], same["value"]) == ("pass", 0.0)
    assert step["verdict"] == "fail"
    assert step["value"] == pytest.approx(STEP_NM - 0.05, abs=1e-9)
    assert step["time_s"] >= 2.0
    log_hash = {
        n: next(i["sha256"] for i in results[n]["inputs"] if i["role"] == "log") for n in results
    }
    assert log_hash["same"] != log_hash["step"]

    out = tmp_path / "cmp"
    folders = [str(tmp_path / n / "measured-bench") for n in ("same", "step")]
    assert main(["compare", *folders, "--out", str(out)]) == 1
    comparison = json.loads((out / "comparison.json").read_text())
    assert comparison["runs"]["matched"] == 1 and comparison["runs"]["only_a"] == []
    kinds = {(r["kind"], r["criterion"]) for r in comparison["regressions"]}
    assert ("run_criterion_verdict", "BL-T") in kinds
    assert comparison["inputs"]["runs_from_other_inputs"] == 1
