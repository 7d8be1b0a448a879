"""`make bench`: speed of the simulation, as ratios measured in this one process.

Writes ``bench/results.json`` and prints a table. Measured now:

- ``cold_start_s``: a fresh interpreter importing qualify and running a short
  simulation, with the compiled kernel loaded from numba's on-disk cache;
- ``single_run_rtf``: simulated seconds per wall second of one 10 s run of the
  full coupled rig: the seed's case study (actuator under test with its servo,
  LuGre friction on, the AFSMC at 10 kHz, 10 Nm/deg load), median of repeats.
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from qualify.control import AdaptiveFuzzySlidingMode
from qualify.rig import Rig
from qualify.sim import Scenario, simulate
from qualify.studies.case_study import case_study_scenario

OUT = Path("bench/results.json")
DURATION_S = 10.0
REPEATS = 7

COLD_START = """
import time; t = time.perf_counter()
from qualify.control import AdaptiveFuzzySlidingMode
from qualify.rig import Rig
from qualify.sim import simulate
from qualify.studies.case_study import case_study_scenario
simulate(Rig(), AdaptiveFuzzySlidingMode(), case_study_scenario())
print(time.perf_counter() - t)
"""


def cold_start_s() -> float:
    """Seconds for a fresh process to import and run one 10 s case-study run (cache warm)."""
    subprocess.run([sys.executable, "-c", COLD_START], check=True, capture_output=True)
    out = subprocess.run([sys.executable, "-c", COLD_START], check=True, capture_output=True)
    return float(out.stdout.decode().strip().splitlines()[-1])


def single_run_wall_s() -> list[float]:
    """Wall times of REPEATS full coupled 10 s runs."""
    scenario = case_study_scenario()
    controller = AdaptiveFuzzySlidingMode()
    warm_up = Scenario(0.01, profile=scenario.profile, load=scenario.load)
    simulate(Rig(), controller, warm_up)
    times = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        simulate(Rig(), controller, scenario)
        times.append(time.perf_counter() - start)
    return times


def main() -> None:
    """Run the benchmarks, print a table, write bench/results.json."""
    cold = cold_start_s()
    walls = single_run_wall_s()
    median = statistics.median(walls)
    results = {
        "single_run_rtf": DURATION_S / median,
        "single_run_wall_s": median,
        "single_run_wall_s_all": walls,
        "cold_start_s": cold,
        "numpy": np.__version__,
    }
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(results, indent=2) + "\n")
    print(f"{'benchmark':<34} {'value':>12}")
    print(f"{'one 10 s coupled run, wall [s]':<34} {median:>12.4f}")
    print(f"{'real-time factor [sim s / wall s]':<34} {results['single_run_rtf']:>12.1f}")
    print(f"{'cold start + one run, cached [s]':<34} {cold:>12.3f}")
    print(f"written to {OUT}")


if __name__ == "__main__":
    main()
