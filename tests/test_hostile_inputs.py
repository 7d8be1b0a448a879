"""Broken and hostile inputs: one clear line naming the file or field, exit 2, no traceback,
nothing half-written and earlier outputs untouched (issue 23's corpus, one case each)."""

from __future__ import annotations

import contextlib
import errno
import json
import os
import re
import subprocess
import threading
from collections.abc import Callable
from pathlib import Path

import pandas as pd
import pytest

from qualify.cli import main
from qualify.sinks.recording import RecordingOptions, write_run_recording
from tests.campaign_files import write_small

TABLE_CAMPAIGN = """\
campaign: {{name: hostile}}
simulation: {{duration_s: 0.2}}
actuator: coupled
profiles:
  sine: {{type: sine, amplitude_deg: 3, frequency_Hz: 1}}
loads:
  aero:
    type: hinge_moment
    fin: {{area_m2: 0.025, chord_m: 0.18, hinge_position_frac: 0.35}}
    coefficients: {{type: table, file: {table}}}
controllers:
  afsmc: {{type: afsmc}}
criteria:
  - {{id: TT-1, metric: torque_rms_pct, limit: 1.0}}
"""

RECORDED_CAMPAIGN = """\
campaign: {name: hostile}
actuator: coupled
profiles: {log: {type: recorded, file: log.csv}}
loads: {spring: {type: proportional, gradient_Nm_per_deg: 5}}
controllers: {afsmc: {type: afsmc}}
criteria: [{id: PT-1, metric: position_max_deg, limit: 5 deg}]
"""
LOG = "time_s,theta_cmd_deg\n0,0\n0.1,1\n0.2,2\n0.3,1\n0.4,0\n"


def _table(content: bytes) -> Callable[[Path], Path]:
    def make(folder: Path) -> Path:
        (folder / "table.csv").write_bytes(content)
        (folder / "c.yaml").write_text(TABLE_CAMPAIGN.format(table="table.csv"))
        return folder / "c.yaml"

    return make


def _text(campaign: str, **files: str) -> Callable[[Path], Path]:
    def make(folder: Path) -> Path:
        for name, content in files.items():
            (folder / name.replace("_", ".")).write_text(content)
        (folder / "c.yaml").write_text(campaign)
        return folder / "c.yaml"

    return make


SECRET = "root:x:0:0:root:/root:/bin/bash\ndaemon:x:1:1:daemon:/usr/sbin:/usr/sbin/nologin\n"
BOMB = "campaign: {name: bomb}\na0: &a0 [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 10)}]\n" for i in range(1, 9)
)

# (case, make the campaign in a folder -> its path, message pattern on the one error line)
CASES = [
    ("ragged-table", _table(b"mach,alpha\n0.5,0\n0.8,1,2,3\n"), r"table\.csv: not a CSV .*line 3"),
    ("empty-table", _table(b""), r"table\.csv: empty; expected a header row"),
    ("binary-table", _table(bytes(range(128, 256)) * 3), r"table\.csv: not a UTF-8 text file"),
    ("system-file-as-table", _table(SECRET.encode()), r"table\.csv: (not a CSV|missing column)"),
    (
        "huge-value-in-a-profile",
        _text(RECORDED_CAMPAIGN, log_csv=LOG.replace("0.2,2", "0.2,1e308")),
        r"log\.csv:4: column 'theta_cmd_deg': 1e\+308 is outside \[-180, 180\]",
    ),
    (
        "yaml-nested-50000-deep",
        _text("campaign: {name: deep}\nseed: " + "[" * 50000 + "]" * 50000 + "\n"),
        r"c\.yaml:2: invalid YAML: nested more deeply than 200 levels",
    ),
    (
        "yaml-nested-40-deep",
        _text("campaign: {name: deep}\nseed: " + "[" * 40 + "]" * 40 + "\n"),
        r"c\.yaml: nested more than 32 levels deep",
    ),
    (
        "5000-digit-integer",
        _text("campaign: {name: big}\nseed: " + "9" * 5000 + "\n"),
        r"c\.yaml: invalid YAML: Exceeds the limit \(4300 digits\)",
    ),
    ("alias-bomb", _text(BOMB), r"c\.yaml: more than 100000 values once its aliases"),
    (
        "missing-file-in-a-matrix",
        _text(RECORDED_CAMPAIGN + "matrix: {profile.file: [log.csv, gone.csv]}\n", log_csv=LOG),
        r"c\.yaml:7: matrix\.profile\.file: .*gone\.csv: profile file not found",
    ),
    (
        "campaign-named-index.html",
        _text(RECORDED_CAMPAIGN.replace("name: hostile", "name: index.html"), log_csv=LOG),
        r"c\.yaml:1: campaign\.name: expected letters, digits",
    ),
    (
        "boolean-as-a-number",
        _text(RECORDED_CAMPAIGN.replace("gradient_Nm_per_deg: 5", "gradient_Nm_per_deg: true")),
        r"c\.yaml:4: loads\.spring: gradient_Nm_per_deg: expected a number, got true",
    ),
    (  # found by the fuzzer: the key went raw into the field path and split the line
        "newline-and-escape-in-a-key",
        _text(RECORDED_CAMPAIGN + '"a\\nb\\x1b[31m": 0\n', log_csv=LOG),
        r"c\.yaml:7: a\\nb\\x1b\[31m: unknown key 'a\\nb\\x1b\[31m'$",
    ),
    (  # found by the fuzzer: U+0085 (NEL) is a line break to Python and some terminals
        "next-line-in-a-matrix-axis",
        _text(RECORDED_CAMPAIGN + 'matrix: {"rig.\\x85": [1]}\n', log_csv=LOG),
        r"c\.yaml:7: matrix\.rig\.\\x85: no parameter",
    ),
    (  # a newline in a matrix axis that reaches the expansion: still one line
        "newline-in-a-matrix-parameter-path",
        _text(RECORDED_CAMPAIGN + 'matrix: {"rig.a\\nb": [1]}\n', log_csv=LOG),
        r"c\.yaml:7: matrix\.rig\.a\\nb: no parameter 'a\\nb'",
    ),
    (  # found by the fuzzer: no field in the message
        "no-duration-and-no-profile",
        _text(
            "campaign: {name: x}\nactuator: locked\ncontrollers: {ol: {type: open_loop}}\n"
            "criteria: [{id: C, metric: control_effort_rms_V, limit: 5}]\n"
        ),
        r"c\.yaml:1: simulation\.duration_s: required key missing \(no profile gives",
    ),
    (
        "typo-in-a-rig-files-friction",
        _text(
            RECORDED_CAMPAIGN + "rig: {from: rig.yaml}\n",
            log_csv=LOG,
            rig_yaml="friction: {coulomb_nm: 2}\n",
        ),
        r"rig\.yaml:1: friction\.coulomb_nm: unknown key .*did you mean 'coulomb_Nm'",
    ),
    (
        "rig-file-that-is-not-a-rig",
        _text(RECORDED_CAMPAIGN + "rig: {from: passwd}\n", log_csv=LOG, passwd=SECRET),
        r"passwd:1: expected a mapping of rig parameters .*got text$",
    ),
]


@pytest.mark.parametrize(("case", "make", "pattern"), CASES, ids=[c[0] for c in CASES])
def test_a_hostile_campaign_is_one_clear_line(tmp_path: Path, capsys, case, make, pattern) -> None:
    path = make(tmp_path)
    out = tmp_path / "out"
    for command in (["validate", str(path)], ["run", str(path), "--out", str(out)]):
        capsys.readouterr()
        assert main(command) == 2, f"{case}: {command[0]}"
        err = capsys.readouterr().err
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("qualify: error: "), err
        assert re.search(pattern, lines[0]), lines[0]
        assert "root:x:0" not in err  # no file's contents echoed
    assert not out.exists()


@pytest.fixture
def finished(tmp_path: Path) -> Path:
    """A small finished campaign (2 runs), its folder."""
    campaign = write_small(tmp_path, runs=1, duration=0.3)
    main(["run", str(campaign), "--out", str(tmp_path / "out"), "--jobs", "1", "--no-rerun"])
    return tmp_path / "out" / "small"


def _one_error_line(capsys, pattern: str) -> None:
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and re.search(pattern, lines[0]), err


def test_out_that_is_a_file(tmp_path: Path, capsys) -> None:
    campaign = write_small(tmp_path, runs=1, duration=0.3)
    (tmp_path / "afile").write_text("keep me")
    assert main(["run", str(campaign), "--out", str(tmp_path / "afile")]) == 2
    _one_error_line(capsys, r"afile: expected a folder for the outputs, found a file")
    assert (tmp_path / "afile").read_text() == "keep me"


def test_a_scheduler_that_is_not_an_address(tmp_path: Path, capsys) -> None:
    pytest.importorskip("distributed")
    campaign = write_small(tmp_path, runs=1, duration=0.3)
    argv = ["run", str(campaign), "--out", str(tmp_path / "out"), "--executor", "dask"]
    assert main([*argv, "--scheduler", "not-a-url"]) == 2
    _one_error_line(capsys, r"--scheduler not-a-url: not a scheduler address")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("command", ["report", "judge"])
def test_a_corrupt_results_file(finished: Path, capsys, command) -> None:
    (finished / "results.json").write_text('{"runs": [')
    assert main([command, str(finished)]) == 2
    _one_error_line(capsys, r"results\.json: not a readable results document")


@pytest.mark.parametrize("command", ["report", "judge"])
def test_run_ids_that_point_outside_the_folder(finished: Path, capsys, command) -> None:
    document = json.loads((finished / "results.json").read_text())
    document["runs"][0]["id"] = "../../../escaped"
    (finished / "results.json").write_text(json.dumps(document))
    assert main([command, str(finished)]) == 2
    _one_error_line(capsys, r"results\.json: its runs are not what qualify writes")
    assert not (finished.parent.parent.parent / "escaped").exists()


@pytest.mark.parametrize("command", ["judge", "report"])
@pytest.mark.parametrize("damage", ["missing", "truncated"])
def test_damaged_signals_are_refused_naming_the_file(
    finished: Path, capsys, damage, command
) -> None:
    signals = finished / "runs" / "afsmc-mc0000" / "signals.parquet"
    if damage == "missing":
        signals.unlink()
    else:
        signals.write_bytes(signals.read_bytes()[:100])
    before = (finished / "results.json").read_bytes()
    assert main([command, str(finished)]) == 2
    _one_error_line(capsys, r"afsmc-mc0000/signals\.parquet: missing, or its size or SHA-256")
    assert (finished / "results.json").read_bytes() == before


@pytest.mark.parametrize(
    "edit",
    [
        lambda r: [],  # a result.json of the wrong shape
        lambda r: {**r, "files": "x"},
        lambda r: {**r, "verdict": "pass", "criteria": [{**r["criteria"][0], "verdict": "pass"}]},
        lambda r: {**r, "criteria": [{**c, "verdict": "pass"} for c in r["criteria"]]},
    ],
    ids=["a-list", "files-not-a-mapping", "criteria-dropped", "verdicts-edited-by-hand"],
)
def test_resume_runs_again_a_run_whose_record_does_not_hold(finished: Path, capsys, edit) -> None:
    record_file = finished / "runs" / "pid-mc0000" / "result.json"
    original = json.loads(record_file.read_text())
    assert any(c["verdict"] == "fail" for c in original["criteria"])  # the edit would hide it
    record_file.write_text(json.dumps(edit(original)))
    campaign = Path(
        json.loads((finished / "results.json").read_text())["provenance"]["campaign_file"]
    )
    capsys.readouterr()
    status = main(["run", str(campaign), "--out", str(finished.parent), "--resume", "--no-rerun"])
    assert "1 resumed" in capsys.readouterr().out
    again = json.loads(record_file.read_text())
    assert again["criteria"] == original["criteria"] and again["verdict"] == original["verdict"]
    assert status == 1


RUNAWAY = """\
campaign: {{name: runaway}}
simulation: {{duration_s: {duration}, control_rate_Hz: {rate}}}
actuator: locked
controllers: {{ol: {{type: open_loop, amplitude_V: 1.0, frequency_Hz: 5.0}}}}
criteria: [{{id: C, metric: control_effort_rms_V, limit: 5}}]
{extra}
"""


# (duration, control rate, more of the campaign, message pattern), refused by their cost
RUNAWAY_CASES = [
    (
        0.1,
        10000,
        "matrix: {" + ", ".join(f"controller.p{i}: {list(range(100))}" for i in range(4)) + "}",
        r"100000000 runs, more than the cap of 100000",
    ),
    (
        0.1,
        10000,
        "matrix: {controller.amplitude_V: " + str(list(range(1, 1001))) + "}\n"
        "monte_carlo: {runs: 100000, dispersions: {controller.frequency_Hz: "
        "{distribution: uniform, low: 4, high: 6}}}",
        r"100000000 runs, more than the cap",
    ),
    (
        1e9,
        10000,
        "",
        r"[\d.]+ PB of memory \(1 worker\(s\) of [\d.]+ PB: 10000000000000 control periods",
    ),
    (
        1.0,
        1e9,
        "",
        r"[\d.]+ GB of memory \(1 worker\(s\) of [\d.]+ GB: 1000000000 control periods a run",
    ),
]
RUNAWAY_IDS = ["1e8-run-matrix", "1e5-draws-x-1e3-points", "duration-1e9-s", "rate-1e9-Hz"]


@pytest.mark.parametrize("duration", ["1.7976931348623155e+304", "1e12"])
def test_a_run_too_long_to_estimate_is_refused_naming_its_length(tmp_path, capsys, duration):
    """Found by the fuzzer: 1.8e304 s overflowed the estimate (a traceback)."""
    path = tmp_path / "c.yaml"
    path.write_text(RUNAWAY.format(duration=duration, rate=10000, extra=""))
    assert main(["validate", str(path)]) == 2
    _one_error_line(
        capsys,
        r"c\.yaml:2: simulation\.duration_s: a run of [\d.e+]+ s at 10000 Hz is "
        r"(inf|[\d.e+]+) control periods; expected at most 1e\+15 \(1e\+11 s at that rate\)",
    )


@pytest.mark.parametrize(("duration", "rate", "extra", "pattern"), RUNAWAY_CASES, ids=RUNAWAY_IDS)
def test_a_runaway_campaign_is_refused_before_anything_runs(
    tmp_path: Path, capsys, duration, rate, extra, pattern
) -> None:
    path = tmp_path / "c.yaml"
    path.write_text(RUNAWAY.format(duration=duration, rate=rate, extra=extra))
    for command in (["validate", str(path)], ["run", str(path), "--out", str(tmp_path / "out")]):
        capsys.readouterr()
        assert main(command) == 2
        _one_error_line(capsys, r"c\.yaml: too large for this machine: " + pattern)
    assert not (tmp_path / "out").exists()


def test_the_run_cap_is_the_users_to_set(tmp_path: Path, capsys) -> None:
    campaign = write_small(tmp_path, runs=3, duration=0.3)  # 6 runs
    assert main(["validate", str(campaign), "--max-runs", "5"]) == 2
    _one_error_line(capsys, r"6 runs, more than the cap of 5 \(--max-runs\)")
    assert main(["validate", str(campaign), "--max-runs", "5", "--force"]) == 0
    assert main(["validate", str(campaign), "--max-runs", "6"]) == 0
    assert "6 run(s), 1.8 s simulated" in capsys.readouterr().out


def test_the_disk_estimate_is_within_a_factor_of_two_of_what_is_written(tmp_path: Path) -> None:
    from qualify.campaign.cost import estimate
    from qualify.campaign.loader import load_campaign

    campaign = write_small(tmp_path, runs=2, duration=1.0)
    main(["run", str(campaign), "--out", str(tmp_path / "out"), "--jobs", "1"])
    written = sum(p.stat().st_size for p in (tmp_path / "out").rglob("*") if p.is_file())
    estimated = estimate(load_campaign(campaign)).disk_bytes
    assert 0.5 < estimated / written < 2.0, (estimated, written)


@pytest.fixture
def small_disk(tmp_path: Path):
    """A 3 MB file system (tmpfs; needs root), grown to 64 MB by ``grow()``."""
    mount = tmp_path / "disk"
    mount.mkdir()
    made = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=3m", "tmpfs", str(mount)],
        capture_output=True,
        check=False,
    )
    if made.returncode != 0:
        pytest.skip(f"cannot mount a small file system here: {made.stderr.decode().strip()}")

    def grow() -> None:
        subprocess.run(["mount", "-o", "remount,size=64m", str(mount)], check=True)

    try:
        yield mount, grow
    finally:
        subprocess.run(["umount", str(mount)], check=False)


def test_a_full_disk_is_one_line_leaves_no_temporary_file_and_resumes(
    tmp_path: Path, small_disk, capsys
) -> None:
    mount, grow = small_disk
    campaign = write_small(tmp_path, runs=3, duration=1.0)  # about 14 MB of output
    out = mount / "out"
    assert main(["run", str(campaign), "--out", str(out)]) == 2  # refused by its estimate
    _one_error_line(capsys, r"too large for this machine: [\d.]+ MB of output, [\d.]+ MB free")
    assert main(["run", str(campaign), "--out", str(out), "--force"]) == 2
    err = capsys.readouterr().err
    assert "qualify: error: " in err and "Traceback" not in err
    assert re.search(r"no space left on the device \(the campaign needs about [\d.]+ MB", err)
    assert not list(out.rglob("*.tmp"))
    grow()
    status = main(["run", str(campaign), "--out", str(out), "--resume"])
    assert status in (0, 1)
    document = json.loads((out / "small" / "results.json").read_text())
    assert len(document["runs"]) == 6 and document["counts"]["error"] == 0


def test_a_run_recording_on_a_full_disk_is_an_error_not_a_hang(tmp_path: Path, small_disk) -> None:
    """The SDK's own file sink (0.41) blocked forever when the disk filled as it wrote (and
    raised a RuntimeError of its own on a full one): a run's recording is made in memory
    and written by qualify, which fails with ENOSPC, in time, and leaves nothing."""
    mount, _ = small_disk
    campaign = write_small(tmp_path, runs=1)
    assert main(["run", str(campaign), "--out", str(tmp_path / "out"), "--no-rerun"]) in (0, 1)
    run_dir = next((tmp_path / "out" / "small" / "runs").iterdir())
    record = json.loads((run_dir / "result.json").read_text())
    spec = json.loads((run_dir / "spec.json").read_text())
    signals = pd.read_parquet(run_dir / "signals.parquet")
    filler = os.open(mount / "filler", os.O_WRONLY | os.O_CREAT)
    with contextlib.suppress(OSError):  # write until the disk is full
        while os.write(filler, b"\0" * 65536):
            pass
    os.close(filler)
    outcome: list[BaseException | None] = []

    def write() -> None:
        try:
            target = mount / "run" / "recording.rrd"
            write_run_recording(
                target, "qualify-small", record, spec, signals, 1000.0, RecordingOptions()
            )
            outcome.append(None)
        except BaseException as exc:  # what the worker would report as recording_error
            outcome.append(exc)

    writer = threading.Thread(target=write, daemon=True)
    writer.start()
    writer.join(timeout=60)
    assert outcome, "writing a recording to a full disk did not return within 60 s"
    assert isinstance(outcome[0], OSError) and outcome[0].errno == errno.ENOSPC
    assert not (mount / "run").exists() or not list((mount / "run").iterdir())  # no .tmp


def test_confine_keeps_every_read_inside_the_campaigns_folder(tmp_path: Path, capsys) -> None:
    inside = tmp_path / "campaign"
    inside.mkdir()
    (inside / "log.csv").write_text(LOG)
    (tmp_path / "outside.csv").write_text(LOG)
    (inside / "linked.csv").symlink_to(tmp_path / "outside.csv")
    path = inside / "c.yaml"
    path.write_text(RECORDED_CAMPAIGN)
    assert main(["validate", "--confine", str(path)]) == 0
    for matrix, named in (
        ("[log.csv, ../outside.csv]", "outside.csv"),
        ("[log.csv, linked.csv]", "linked.csv"),
    ):
        path.write_text(RECORDED_CAMPAIGN + f"matrix: {{profile.file: {matrix}}}\n")
        assert main(["validate", str(path)]) == 0  # trusted by default
        capsys.readouterr()
        assert main(["validate", "--confine", str(path)]) == 2
        _one_error_line(
            capsys, rf"c\.yaml:7: matrix\.profile\.file: .*{named} is outside the campaign's"
        )
    path.write_text(RECORDED_CAMPAIGN + "rig: {from: ../rig.yaml}\n")
    (tmp_path / "rig.yaml").write_text("{}\n")
    assert main(["validate", "--confine", str(path)]) == 2
    _one_error_line(capsys, r"c\.yaml:7: rig\.from: .*rig\.yaml is outside the campaign's folder")


def test_matrix_files_are_read_relative_to_the_campaign_not_the_current_folder(
    tmp_path: Path, monkeypatch, capsys
) -> None:
    (tmp_path / "log.csv").write_text(LOG)
    (tmp_path / "c.yaml").write_text(RECORDED_CAMPAIGN + "matrix: {profile.file: [log.csv]}\n")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    assert main(["validate", str(tmp_path / "c.yaml")]) == 0
