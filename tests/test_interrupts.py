"""Stopping a campaign: Ctrl-C and SIGTERM on several workers, a killed parent, and two
commands on one output folder."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from qualify.cli import main
from tests.campaign_files import write_small


def _children(pid: int) -> set[int]:
    found = subprocess.run(
        ["ps", "-o", "pid=", "--ppid", str(pid)], capture_output=True, text=True, check=False
    )
    return {int(line) for line in found.stdout.split()}


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split()[2]
    except OSError:
        return False
    return state != "Z"


def _start(campaign: Path, out: Path, jobs: int = 2) -> subprocess.Popen:
    command = [sys.executable, "-m", "qualify.cli", "run", str(campaign), "--out", str(out)]
    return subprocess.Popen(
        [*command, "--jobs", str(jobs), "--no-rerun"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )


def _wait_for_runs(runs: Path, count: int, process: subprocess.Popen) -> None:
    deadline = time.monotonic() + 120
    while len(list(runs.glob("*/result.json"))) < count:
        assert process.poll() is None and time.monotonic() < deadline, "the campaign ended early"
        time.sleep(0.02)


@pytest.mark.parametrize(
    ("signum", "status", "word"),
    [(signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "terminated")],
    ids=["ctrl-c", "sigterm"],
)
def test_a_signal_stops_every_worker_and_keeps_the_finished_runs(
    tmp_path: Path, signum, status, word
) -> None:
    campaign = write_small(tmp_path, runs=30, duration=2.0)  # 60 runs of ~0.1 s
    out = tmp_path / "out"
    process = _start(campaign, out)
    runs = out / "small" / "runs"
    _wait_for_runs(runs, 4, process)
    workers = _children(process.pid)
    assert workers, "the campaign runs on worker processes"
    process.send_signal(signum)  # to the parent only, as kill or a CI timeout sends it
    _, err = process.communicate(timeout=60)
    assert process.returncode == status
    assert err.strip().splitlines()[-1] == f"qualify: {word}; finished runs are kept (use --resume)"
    assert "Traceback" not in err
    time.sleep(0.5)
    assert not [pid for pid in workers if _alive(pid)], "a worker outlived the campaign"
    finished = sorted(runs.glob("*/result.json"))
    assert 4 <= len(finished) < 30, "the queued runs were not run"
    assert {p.parent for p in finished} == set(runs.iterdir())  # no partial run folders
    time.sleep(0.5)
    assert sorted(runs.glob("*/result.json")) == finished  # nothing writes after the exit
    assert not (out / "small" / "results.json").exists()


def test_workers_die_with_a_parent_killed_outright(tmp_path: Path) -> None:
    campaign = write_small(tmp_path, runs=30, duration=2.0)
    out = tmp_path / "out"
    process = _start(campaign, out)
    runs = out / "small" / "runs"
    _wait_for_runs(runs, 2, process)
    workers = _children(process.pid)
    process.kill()
    process.wait()
    deadline = time.monotonic() + 10
    while [pid for pid in workers if _alive(pid)] and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not [pid for pid in workers if _alive(pid)], "workers outlived their killed parent"


def test_a_second_command_on_a_folder_in_use_says_who_holds_it(tmp_path: Path, capsys) -> None:
    campaign = write_small(tmp_path, runs=100, duration=10.0)  # 200 runs: busy while we try
    out = tmp_path / "out"
    process = _start(campaign, out, jobs=1)
    try:
        _wait_for_runs(out / "small" / "runs", 1, process)
        folder = out / "small"
        for argv in (
            ["run", str(campaign), "--out", str(out), "--no-rerun"],
            ["run", str(campaign), "--out", str(out), "--resume", "--no-rerun"],
            ["judge", str(folder)],
            ["report", str(folder)],
        ):
            capsys.readouterr()
            assert main(argv) == 2, argv
            err = capsys.readouterr().err
            assert f"{folder}: in use by qualify run (pid {process.pid} on " in err, err
    finally:
        process.kill()
        process.wait()
    # once it ended (even killed) the folder is free again
    assert main(["report", str(folder)]) == 2  # free, but the killed run wrote no results
    assert "no results.json here" in capsys.readouterr().err
