"""Generate the shipped sample rig log, logs/bench_chirp.csv, that docs/measured.md qualifies.

    .venv/bin/python scripts/make_rig_logs.py

Deterministic (fixed seed): rerunning rewrites the same file. The log stands
in for a test bench's DAQ file: a 1 kHz CSV of a chirp run on a rig that is
not quite the model's (25 % more loading-motor inertia, a torque flange
reading 0.15 Nm high), written as a logger writes it: time in ms, angles in
deg, six significant digits, a comment line naming the rig.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from qualify.control import AdaptiveFuzzySlidingMode
from qualify.loads import ProportionalLoad
from qualify.profiles import ChirpProfile
from qualify.rig import Rig
from qualify.sim import Scenario, SimOptions, simulate

ROOT = Path(__file__).resolve().parent.parent
LOG = ROOT / "logs" / "bench_chirp.csv"
LOGGER_RATE_HZ = 1000.0
OFFSET_NM = 0.15  # the bench's torque flange reads this much high
BENCH = {"loading_motor.inertia_kg_m2": 0.05}  # the model's 0.04 kg m^2, plus 25 %


def main() -> None:
    rig = Rig().with_overrides(BENCH)
    scenario = Scenario(
        duration_s=4.0,
        actuator="coupled",
        profile=ChirpProfile(
            amplitude_deg=3.0, start_frequency_Hz=0.5, end_frequency_Hz=8.0, duration_s=4.0
        ),
        load=ProportionalLoad(gradient_Nm_per_deg=3.0),
    )
    signals = simulate(rig, AdaptiveFuzzySlidingMode(), scenario, SimOptions(seed=20)).signals
    every = round(10_000.0 / LOGGER_RATE_HZ)
    s = signals.iloc[::every]
    frame = pd.DataFrame(
        {
            "Time [ms]": s.time_s * 1e3,
            "T_ref": s.torque_ref_Nm,
            "T_flange": s.torque_meas_Nm + OFFSET_NM,
            "Fin_cmd": np.degrees(s.theta_cmd_rad),
            "Fin_pos": np.degrees(s.theta_a_meas_rad),
            "U_amp": s.u_V,
            "I_q": s.i_q_meas_A,
        }
    )
    LOG.parent.mkdir(exist_ok=True)
    with LOG.open("w", newline="\n") as handle:
        handle.write("# bench ELS-2, AFSMC, chirp 0.5-8 Hz 3 deg, 3 Nm/deg spring (sample)\n")
        frame.to_csv(handle, index=False, float_format="%.6g", lineterminator="\n")
    print(f"{LOG.relative_to(ROOT)}: {len(frame)} samples, {LOG.stat().st_size} bytes")


if __name__ == "__main__":
    main()
