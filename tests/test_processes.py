"""Processes that run runs keep the memory they free for the next run
(:func:`qualify.processes.hold_freed_memory`): page faults counted, not time."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from qualify.processes import glibc
from tests.campaign_files import write_small

# Runs one after the other in a fresh process, as a worker does, and prints the minor page
# faults of each run. argv: campaign file, run folder, "hold" or "give back".
FAULTS_PER_RUN = """
import dataclasses, json, resource, sys
from pathlib import Path
from qualify.campaign.expand import expand
from qualify.campaign.loader import load_campaign
from qualify.run import worker
from qualify.run.keep import Detail
if sys.argv[3] == "give back":  # the process as it was before: glibc's own settings
    worker.hold_freed_memory = lambda: None
specs = expand(load_campaign(Path(sys.argv[1])))
lean = dataclasses.asdict(Detail(False, False, None))  # a run that keeps no detail
faults = []
for spec in specs:
    folder = Path(sys.argv[2]) / spec.id
    folder.mkdir(parents=True)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    record = worker.execute_run({**vars(spec), "detail": lean}, str(folder), "small")
    assert record["error"] is None, record["error"]
    faults.append(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
print(json.dumps(faults))
"""


def _faults_per_run(tmp_path: Path, mode: str) -> float:
    campaign = write_small(tmp_path, runs=4, duration=4.0, name=f"{mode}.yaml")
    # Dask's workers run with this setting, which also stops glibc raising its thresholds
    environment = {**os.environ, "MALLOC_TRIM_THRESHOLD_": "65536"}
    done = subprocess.run(
        [sys.executable, "-c", FAULTS_PER_RUN, str(campaign), str(tmp_path / mode), mode],
        capture_output=True,
        text=True,
        env=environment,
        cwd=Path(__file__).resolve().parent.parent,
    )
    assert done.returncode == 0, done.stderr
    faults = json.loads(done.stdout.strip().splitlines()[-1])
    # the runs: 4 of AFSMC, then 4 of PID + FF; the last 3, after a run of each warmed up
    return sum(faults[-3:]) / 3


@pytest.mark.skipif(not glibc(), reason="glibc's allocator")
def test_a_process_running_runs_faults_in_a_few_pages_a_run_not_its_tables_again(tmp_path):
    held = _faults_per_run(tmp_path, "hold")
    given_back = _faults_per_run(tmp_path, "give back")
    # a 4 s run at 10 kHz allocates tables of 40,000 rows (320 kB a column) each run
    assert given_back > 1000, given_back  # what the setting cost: every table faulted in
    assert held < given_back / 10, (held, given_back)
