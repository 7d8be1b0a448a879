"""Batch throughput and scaling of the simulation itself (no I/O), for make bench.

- batch: 100 Monte Carlo runs of the 10 s case study (K_s dispersed) on 1 and
  on 2 worker processes; real-time factor per core;
- length: one run of 1, 10 and 100 s (best of three, and the first); wall time should
  grow linearly;
- memory: peak resident memory of a fresh worker process after 5 and after
  50 runs of a logged campaign (simulate, store, log to Rerun, render the
  page; bounded: it must not grow with the number of runs).
"""

from __future__ import annotations

import multiprocessing
import resource
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from qualify.control import AdaptiveFuzzySlidingMode
from qualify.loads import ProportionalLoad
from qualify.profiles import ManoeuvreProfile
from qualify.rig import Rig
from qualify.sim import Scenario, simulate

RUNS = 100
MEMORY_RUNS = (5, 50)
DURATION_S = 10.0


def _stiffness(index: int) -> float:
    rng = np.random.default_rng([7, index])
    return float(950.0 * (1 + 0.07 * rng.standard_normal()))


def _run(index: int) -> int:
    rig = Rig().with_overrides({"shaft.stiffness_Nm_per_rad": _stiffness(index)})
    scenario = Scenario(
        duration_s=DURATION_S,
        profile=ManoeuvreProfile(),
        load=ProportionalLoad(gradient_Nm_per_deg=10),
    )
    simulate(rig, AdaptiveFuzzySlidingMode(), scenario)
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # kB on Linux


def batch(workers: int) -> dict[str, float]:
    """Wall time and real-time factor per core of RUNS runs on ``workers`` processes."""
    _run(0)  # compiled (the forked workers inherit it)
    start = time.perf_counter()
    if workers == 1:
        for i in range(RUNS):
            _run(i)
    else:
        with multiprocessing.get_context("fork").Pool(workers) as pool:
            pool.map(_run, range(RUNS), chunksize=5)
    wall = time.perf_counter() - start
    return {
        "workers": workers,
        "wall_s": wall,
        "rtf_per_core": RUNS * DURATION_S / wall / workers,
    }


def _memory_probe(_: int) -> tuple[float, float]:
    """Peak memory after 5 and after 50 runs of the logged bench campaign, as a worker runs them."""
    from dataclasses import asdict

    from benchmarks.run import CAMPAIGN_100
    from qualify.campaign.expand import expand
    from qualify.campaign.loader import load_campaign
    from qualify.run.worker import execute_run
    from qualify.sinks.recording import RecordingOptions

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "memory.yaml"
        path.write_text(CAMPAIGN_100.replace("runs: 100", f"runs: {MEMORY_RUNS[-1]}"))
        specs = [asdict(spec) for spec in expand(load_campaign(path))]
        peaks = []
        for spec in specs:
            run_dir = Path(tmp) / "runs" / spec["id"]
            execute_run(spec, str(run_dir), "bench-100", RecordingOptions())
            shutil.rmtree(run_dir)  # the disk, not the worker, holds a campaign's files
            peaks.append(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)  # kB on Linux
    return peaks[MEMORY_RUNS[0] - 1], peaks[-1]


def worker_memory() -> dict[str, float]:
    """Peak resident memory [MB] of a fresh (spawned) worker running, storing, logging and
    reporting runs as in a campaign, after 5 and after 50 of them."""
    with multiprocessing.get_context("spawn").Pool(1) as pool:
        first, last = pool.map(_memory_probe, [0])[0]
    return {
        f"peak_rss_after_{MEMORY_RUNS[0]}_runs_MB": first,
        f"peak_rss_after_{MEMORY_RUNS[1]}_runs_MB": last,
    }


def length_scaling() -> dict[str, float]:
    """Wall time of one run against its simulated length: the best of three runs, and the
    first run of each length in this process (which also pays for first-touch memory)."""
    out = {}
    for duration in (1.0, 10.0, 100.0):
        scenario = Scenario(
            duration_s=duration, profile=ManoeuvreProfile(), load=ProportionalLoad()
        )
        walls = []
        for _ in range(3):
            start = time.perf_counter()
            simulate(Rig(), AdaptiveFuzzySlidingMode(), scenario)
            walls.append(time.perf_counter() - start)
        out[f"{duration:g}_s"] = min(walls)
        out[f"{duration:g}_s_first"] = walls[0]
    return out
