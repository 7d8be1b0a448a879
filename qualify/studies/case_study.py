"""The seed's case study (its section 3.1.3-3.1.4, Figures 3-4) in numbers.

Scenario: the coupled rig with the actuator under test following the
flight-like manoeuvre (:class:`~qualify.profiles.ManoeuvreProfile`, 10 s, up
to 8 deg, four reversals) under the proportional load T_r = -C theta_cmd with
C = 10 Nm/deg (the seed prints "C = 10" and "T_r = 16 theta_a" with no unit;
we take 10 Nm/deg, 80 Nm at the largest deflection), friction on, ideal
sensors. Errors are measured after an initial transient of 0.5 s.

``qualify case-study`` prints every number; ``tests/test_case_study.py``
asserts the targets.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from qualify.control import (
    AdaptiveFuzzySlidingMode,
    OpenLoop,
    PidFeedforward,
    SlidingMode,
    TorqueController,
)
from qualify.evaluate.metrics import (
    meets_double_ten,
    peak_abs,
    phasor,
    position_tracking,
    torque_tracking,
)
from qualify.loads import ProportionalLoad
from qualify.profiles import ManoeuvreProfile, SineProfile
from qualify.rig import Rig
from qualify.sim import Scenario, SimulationResult, simulate

GRADIENT_NM_PER_DEG = 10.0
TRANSIENT_S = 0.5
POSITION_RMS_LIMIT_DEG = 0.2  # the case study's position requirement (our assumption)
POSITION_MAX_LIMIT_DEG = 0.5
SURPLUS_MOTION = SineProfile(amplitude_deg=5.0, frequency_Hz=2.0, duration_s=3.0)
DOUBLE_TEN_AMPLITUDE_NM = 10.0
MOVING_ACTUATOR = SineProfile(amplitude_deg=2.0, frequency_Hz=2.0)

CONTROLLERS: dict[str, TorqueController] = {
    "AFSMC": AdaptiveFuzzySlidingMode(),
    "AFSMC, adaptation frozen": AdaptiveFuzzySlidingMode(adaptation=False),
    "SMC": SlidingMode(),
    "PID + feedforward": PidFeedforward(),
}
COMPARED = ("AFSMC", "SMC", "PID + feedforward")


def case_study_scenario() -> Scenario:
    """The seed's case study: coupled actuator, manoeuvre, 10 Nm/deg load."""
    return Scenario(
        actuator="coupled",
        profile=ManoeuvreProfile(),
        load=ProportionalLoad(gradient_Nm_per_deg=GRADIENT_NM_PER_DEG),
    )


@dataclass(frozen=True)
class TrackingRow:
    """Torque and position tracking of one controller on the case study."""

    controller: str
    torque_rms_pct: float
    torque_max_pct: float
    position_rms_deg: float
    position_max_deg: float


def run_case_study(controller: TorqueController, rig: Rig | None = None) -> SimulationResult:
    """Simulate the case study with the given torque controller."""
    return simulate(rig or Rig(), controller, case_study_scenario())


def tracking_row(name: str, result: SimulationResult) -> TrackingRow:
    """Tracking metrics of one case-study run."""
    torque = torque_tracking(result.signals, TRANSIENT_S)
    position = position_tracking(result.signals, TRANSIENT_S)
    return TrackingRow(
        controller=name,
        torque_rms_pct=torque.rms_pct,
        torque_max_pct=torque.max_pct,
        position_rms_deg=math.degrees(position.rms),
        position_max_deg=math.degrees(position.max),
    )


def surplus_peak_Nm(controller: TorqueController) -> float:
    """Peak surplus torque with the actuator prescribed on 5 deg at 2 Hz and T_r = 0 (after 1 s)."""
    scenario = Scenario(actuator="prescribed", profile=SURPLUS_MOTION)
    return peak_abs(simulate(Rig(), controller, scenario).signals, "torque_load_Nm", 1.0)


def torque_response(
    controller: TorqueController,
    frequency_Hz: float,
    moving: bool = False,
    amplitude_Nm: float = DOUBLE_TEN_AMPLITUDE_NM,
) -> complex:
    """T_L / T_r at one frequency for a sinusoidal reference (actuator locked, or moving)."""
    w = 2 * math.pi * frequency_Hz
    periods = max(4, math.ceil(0.3 * frequency_Hz))
    settle = 0.4
    duration = round((settle + periods / frequency_Hz) * 1e4 + 1) / 1e4

    def reference(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s, c = np.sin(w * t), np.cos(w * t)
        return amplitude_Nm * s, amplitude_Nm * w * c, -amplitude_Nm * w * w * s

    scenario = Scenario(
        duration_s=duration,
        actuator="prescribed" if moving else "locked",
        profile=MOVING_ACTUATOR if moving else None,
        torque_ref=reference,
    )
    sig = simulate(Rig(), controller, scenario).signals
    window = sig.time_s.to_numpy() >= settle
    t = sig.time_s.to_numpy()[window]
    reject = (MOVING_ACTUATOR.frequency_Hz, 2 * MOVING_ACTUATOR.frequency_Hz) if moving else ()
    measured = phasor(t, sig.torque_load_Nm.to_numpy()[window], frequency_Hz, reject)
    return measured / phasor(t, sig.torque_ref_Nm.to_numpy()[window], frequency_Hz, reject)


def double_ten_bandwidth_Hz(
    controller: TorqueController, moving: bool = False, resolution_Hz: float = 0.5
) -> float:
    """Highest frequency up to which amplitude stays within 10 % and phase within 10 deg.

    A scan on a log grid from 1 Hz finds the first failing frequency; bisection
    then narrows the edge to ``resolution_Hz``.
    """
    grid = [1, 2, 3, 5, 7, 10, 14, 20, 28, 40, 56, 80, 113, 160]
    passed = 0.0
    for f in grid:
        if not meets_double_ten(torque_response(controller, f, moving)):
            failed = float(f)
            break
        passed = float(f)
    else:
        return passed
    while failed - passed > resolution_Hz:
        middle = 0.5 * (passed + failed)
        if meets_double_ten(torque_response(controller, middle, moving)):
            passed = middle
        else:
            failed = middle
    return passed


def case_study_report() -> str:
    """Every number of the case study, as a text table."""
    lines = [
        f"Case study: manoeuvre profile, T_r = -{GRADIENT_NM_PER_DEG:g} Nm/deg x theta_cmd, "
        f"coupled actuator, friction on; errors after {TRANSIENT_S} s",
        "",
        f"{'controller':<26} {'torque RMS':>10} {'torque max':>10} {'pos RMS':>9} {'pos max':>9}",
        f"{'':<26} {'% peak':>10} {'% peak':>10} {'deg':>9} {'deg':>9}",
    ]
    rows = {name: tracking_row(name, run_case_study(c)) for name, c in CONTROLLERS.items()}
    for row in rows.values():
        lines.append(
            f"{row.controller:<26} {row.torque_rms_pct:>10.4f} {row.torque_max_pct:>10.4f} "
            f"{row.position_rms_deg:>9.3f} {row.position_max_deg:>9.3f}"
        )
    frozen = rows["AFSMC, adaptation frozen"].torque_rms_pct
    reduction = 1 - rows["AFSMC"].torque_rms_pct / frozen
    lines += [
        f"adaptation lowers the torque RMS error by {100 * reduction:.1f} % (target >= 80 %)",
        f"position limits: RMS <= {POSITION_RMS_LIMIT_DEG} deg, "
        f"max <= {POSITION_MAX_LIMIT_DEG} deg",
        "",
        "Surplus torque: actuator prescribed 5 deg at 2 Hz, T_r = 0",
        f"{'controller':<26} {'peak Nm':>10} {'suppression':>12}",
    ]
    uncompensated = surplus_peak_Nm(OpenLoop())
    lines.append(f"{'uncompensated (u = 0)':<26} {uncompensated:>10.3f} {'-':>12}")
    for name in COMPARED:
        peak = surplus_peak_Nm(CONTROLLERS[name])
        lines.append(f"{name:<26} {peak:>10.3f} {100 * (1 - peak / uncompensated):>11.2f}%")
    lines += [
        "",
        f"Double-ten bandwidth, sinusoidal T_r of {DOUBLE_TEN_AMPLITUDE_NM:g} Nm "
        f"(moving: actuator prescribed {MOVING_ACTUATOR.amplitude_deg:g} deg at "
        f"{MOVING_ACTUATOR.frequency_Hz:g} Hz)",
        f"{'controller':<26} {'locked Hz':>10} {'moving Hz':>10}",
    ]
    for name in COMPARED:
        locked = double_ten_bandwidth_Hz(CONTROLLERS[name])
        moving = double_ten_bandwidth_Hz(CONTROLLERS[name], moving=True)
        lines.append(f"{name:<26} {locked:>10.1f} {moving:>10.1f}")
    return "\n".join(lines)
