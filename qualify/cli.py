"""The ``qualify`` command line.

Until the campaign runner exists, ``qualify demo`` runs one demonstration of
the coupled rig and prints its key numbers. User mistakes are reported as one
clear message on stderr with exit status 2, never as a traceback.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from qualify import __version__
from qualify.control import OpenLoop
from qualify.errors import QualifyError
from qualify.profiles import MultiSineProfile, SineComponent
from qualify.rig import Rig
from qualify.sim import Scenario, SimulationResult, simulate
from qualify.units import DEG_PER_RAD

# A smooth deflection history with reversals: 6 deg at 0.7 Hz plus 2 deg at 3.1 Hz.
DEMO_PROFILE = MultiSineProfile(
    components=[
        SineComponent(amplitude_deg=6.0, frequency_Hz=0.7),
        SineComponent(amplitude_deg=2.0, frequency_Hz=3.1),
    ]
)


def run_demo(duration_s: float) -> tuple[SimulationResult, float]:
    """The coupled rig, actuator following ``DEMO_PROFILE``, loading motor uncompensated."""
    scenario = Scenario(duration_s=duration_s, actuator="coupled", profile=DEMO_PROFILE)
    simulate(Rig(), OpenLoop(), Scenario(duration_s=0.01, profile=DEMO_PROFILE))  # warm-up
    start = time.perf_counter()
    result = simulate(Rig(), OpenLoop(), scenario)
    return result, time.perf_counter() - start


def _print_demo(result: SimulationResult, wall_s: float, duration_s: float) -> None:
    sig = result.signals
    error_deg = (sig.theta_a_rad - sig.theta_cmd_rad) * DEG_PER_RAD
    energy = result.energy
    rows = [
        ("simulated time", f"{duration_s:g} s at {1 / result.control_period_s:g} Hz control"),
        ("integration", f"RK4, {result.substeps} substep(s), h = {result.step_s * 1e6:g} us"),
        ("wall time", f"{wall_s:.3f} s ({duration_s / wall_s:.0f}x real time)"),
        ("surplus torque, peak", f"{sig.torque_load_Nm.abs().max():.2f} Nm (controller output 0)"),
        ("friction, peak", f"{sig.friction_Nm.abs().max():.2f} Nm"),
        ("position error, RMS", f"{math.sqrt(np.mean(error_deg**2)):.3f} deg"),
        ("position error, max", f"{error_deg.abs().max():.3f} deg"),
        ("actuator current, peak", f"{sig.i_a_A.abs().max():.2f} A"),
        ("energy in", f"{energy.electrical_in_J:.2f} J"),
        ("energy balance residual", f"{energy.residual_J / energy.electrical_in_J:.1e} of input"),
    ]
    print("qualify demo: uncompensated loading motor on the coupled rig (seed parameters)")
    width = max(len(name) for name, _ in rows)
    for name, value in rows:
        print(f"  {name:<{width}}  {value}")


def _write_csv_atomically(result: SimulationResult, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", newline="") as handle:
            result.signals.to_csv(handle, index=False)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="qualify", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"qualify {__version__}")
    commands = parser.add_subparsers(dest="command", required=True)
    demo = commands.add_parser("demo", help="run one demonstration simulation of the rig")
    demo.add_argument("--duration-s", type=float, default=10.0, help="simulated time [s]")
    demo.add_argument("--signals", type=Path, help="write the signal table to this CSV file")
    commands.add_parser("case-study", help="the seed's case study in numbers (about a minute)")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``qualify`` command."""
    args = _parser().parse_args(argv)
    try:
        if args.command == "demo":
            result, wall_s = run_demo(args.duration_s)
            _print_demo(result, wall_s, args.duration_s)
            if args.signals:
                _write_csv_atomically(result, args.signals)
                print(f"  signals written to {args.signals}")
        elif args.command == "case-study":
            from qualify.studies.case_study import case_study_report

            print(case_study_report())
    except QualifyError as exc:
        print(f"qualify: error: {exc}", file=sys.stderr)
        return exc.exit_status
    return 0


if __name__ == "__main__":
    sys.exit(main())
