"""Where a run's time goes: the compiled loop per controller and mode, and the Python around it.

    .venv/bin/python -m benchmarks.profile_kernel

Times the kernel alone (by wrapping it) against the whole ``simulate`` call,
minimum of 7 runs of 10 s at 10 kHz. Reproduces the table in docs/performance.md.
"""

from __future__ import annotations

import sys
import time

from qualify.control import AdaptiveFuzzySlidingMode, OpenLoop, PidFeedforward, SlidingMode
from qualify.rig import Rig
from qualify.sim import Scenario, SimOptions, simulate
from qualify.studies.case_study import case_study_scenario

REPEATS = 7
STEPS = 100_000  # 10 s at 10 kHz
TRACKING = SimOptions(signals="tracking")  # what a run that keeps no detail records


def main() -> None:
    """Print kernel and total time per configuration."""
    module = sys.modules["qualify.sim.kernel"]  # kernel_for returns its run_kernel
    original = module.run_kernel
    kernel_times: list[float] = []

    def timed(*args):
        start = time.perf_counter()
        result = original(*args)
        kernel_times.append(time.perf_counter() - start)
        return result

    module.run_kernel = timed
    case = case_study_scenario()
    frictionless = Rig().with_overrides({"friction.enabled": False})
    configurations = [
        ("locked, open loop, no friction", frictionless, OpenLoop(), Scenario(10.0, "locked")),
        ("coupled, open loop", Rig(), OpenLoop(), case),
        ("coupled, PID + feedforward", Rig(), PidFeedforward(), case),
        ("coupled, SMC", Rig(), SlidingMode(), case),
        ("coupled, AFSMC", Rig(), AdaptiveFuzzySlidingMode(), case),
        ("coupled, AFSMC, tracking signals", Rig(), AdaptiveFuzzySlidingMode(), case, TRACKING),
    ]
    print(f"{'configuration':<34} {'kernel ms':>10} {'ns/step':>8} {'total ms':>9}")
    for label, rig, controller, scenario, *options in configurations:
        simulate(rig, controller, scenario, *options)
        kernel_times.clear()
        totals = []
        for _ in range(REPEATS):
            start = time.perf_counter()
            simulate(rig, controller, scenario, *options)
            totals.append(time.perf_counter() - start)
        kernel, total = min(kernel_times), min(totals)
        per_step = 1e9 * kernel / STEPS
        print(f"{label:<34} {1e3 * kernel:>10.1f} {per_step:>8.0f} {1e3 * total:>9.1f}")
    module.run_kernel = original


if __name__ == "__main__":
    main()
