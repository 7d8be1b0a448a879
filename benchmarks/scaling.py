"""Batch throughput and scaling of the simulation itself (no I/O), for make bench.

- batch: 100 Monte Carlo runs of the 10 s case study (K_s dispersed) on 1 and
  on 2 worker processes; real-time factor per core;
- length: one run of 1, 10 and 100 s; wall time should grow linearly;
- memory: peak resident memory of a fresh worker process after 5 and after
  20 runs (bounded: it must not grow with the number of runs).
"""

from __future__ import annotations

import multiprocessing
import resource
import time

import numpy as np

from qualify.control import AdaptiveFuzzySlidingMode
from qualify.loads import ProportionalLoad
from qualify.profiles import ManoeuvreProfile
from qualify.rig import Rig
from qualify.sim import Scenario, simulate

RUNS = 100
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
    peaks = [_run(i) for i in range(20)]
    return peaks[4] / 1024, peaks[-1] / 1024


def worker_memory() -> dict[str, float]:
    """Peak resident memory [MB] of a fresh (spawned) worker after 5 and after 20 runs."""
    with multiprocessing.get_context("spawn").Pool(1) as pool:
        after_5, after_20 = pool.map(_memory_probe, [0])[0]
    return {"peak_rss_after_5_runs_MB": after_5, "peak_rss_after_20_runs_MB": after_20}


def length_scaling() -> dict[str, float]:
    """Wall time of one run against its simulated length."""
    out = {}
    for duration in (1.0, 10.0, 100.0):
        scenario = Scenario(
            duration_s=duration, profile=ManoeuvreProfile(), load=ProportionalLoad()
        )
        simulate(
            Rig(), AdaptiveFuzzySlidingMode(), Scenario(duration_s=0.01, profile=ManoeuvreProfile())
        )
        start = time.perf_counter()
        simulate(Rig(), AdaptiveFuzzySlidingMode(), scenario)
        out[f"{duration:g}_s"] = time.perf_counter() - start
    return out
