"""The seed's case study (its section 3.1.3-3.1.4, Figures 3-4) in numbers.

Scenario: the coupled rig with the actuator under test following the
flight-like manoeuvre (:class:`~qualify.profiles.ManoeuvreProfile`, 10 s, up
to 8 deg, four reversals) under the proportional load T_r = -C theta_cmd with
C = 10 Nm/deg (the seed prints "C = 10" and "T_r = 16 theta_a" with no unit;
we take 10 Nm/deg, 80 Nm at the largest deflection), friction on, on the
realistic rig (``Rig()``, ``rigs/seed_rig.yaml``: sensors, computation delay,
drive ratings). Errors are those the rig measures (torque flange reading,
actuator-side encoder), after an initial transient of 0.5 s.

Beside it: the controllers compared with the plant off their nominal model
(ablations), weights learned on one profile replayed on another, surplus
torque, and double-ten bandwidths against amplitude, with and without the
reference's feedforward, and as a yield over model mismatch.

``qualify case-study`` prints every number; ``tests/test_case_study.py``
asserts the targets.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from functools import cache

import numpy as np

from qualify.control import (
    AdaptiveFuzzySlidingMode,
    FuzzyInput,
    FuzzySystem,
    NominalRig,
    OpenLoop,
    PidFeedforward,
    SlidingMode,
    TorqueController,
)
from qualify.control.tuning import MAX_SENSITIVITY, tune_pi
from qualify.evaluate.metrics import meets_double_ten, peak_abs, response_ratio, tracking_error
from qualify.loads import ProportionalLoad
from qualify.profiles import ManoeuvreProfile, MultiSineProfile, SineComponent, SineProfile
from qualify.rig import Rig
from qualify.sim import Scenario, SimulationResult, simulate
from qualify.sim.simulate import sine_torque_reference

GRADIENT_NM_PER_DEG = 10.0
TRANSIENT_S = 0.5
CONTROL_RATE_HZ = 10_000.0
POSITION_RMS_LIMIT_DEG = 0.2  # the case study's position requirement (our assumption)
POSITION_MAX_LIMIT_DEG = 0.5
SURPLUS_MOTION = SineProfile(amplitude_deg=5.0, frequency_Hz=2.0, duration_s=3.0)
DOUBLE_TEN_AMPLITUDE_NM = 10.0
AMPLITUDES_NM = (1.0, 10.0, 50.0)
MOVING_ACTUATOR = SineProfile(amplitude_deg=2.0, frequency_Hz=2.0)
# a second flight-like profile, for weights learned on the manoeuvre and replayed
REPLAY_PROFILE = MultiSineProfile(
    components=[
        SineComponent(amplitude_deg=4.0, frequency_Hz=0.9),
        SineComponent(amplitude_deg=1.5, frequency_Hz=2.3),
    ],
    duration_s=10.0,
)
# the plant off the controllers' nominal model: J, K_s, R (hot), k_t and L scaled together
MISMATCHES_PCT = (-30.0, -10.0, 0.0, 10.0, 30.0)
YIELD_DRAWS = 40
YIELD_TARGET_HZ = 50.0


@cache
def tuned_pi() -> tuple[float, float]:
    """MIGO PI gains (kp, ki) on the nominal model with the realistic rig's chain."""
    tuning = tune_pi(NominalRig(), Rig(), CONTROL_RATE_HZ)
    return tuning.kp_V_per_Nm, tuning.ki_V_per_Nm_s


def controllers() -> dict[str, TorqueController]:
    """The controllers compared, and the ablations of the AFSMC."""
    kp, ki = tuned_pi()
    plain = {
        "reference_feedforward": False,
        "velocity_feedforward": False,
        "acceleration_feedforward": False,
        "reference_dynamics": False,
    }
    constant_basis = FuzzySystem(
        inputs=[FuzzyInput(signal="omega_m", minimum=-1000.0, maximum=1000.0, sets=2)]
    )
    return {
        "AFSMC": AdaptiveFuzzySlidingMode(),
        "AFSMC, adaptation frozen": AdaptiveFuzzySlidingMode(adaptation=False),
        "AFSMC, constant basis": AdaptiveFuzzySlidingMode(fuzzy=constant_basis),
        "SMC": SlidingMode(),
        "PID + feedforward": PidFeedforward(),
        "tuned PI": PidFeedforward(kp_V_per_Nm=kp, ki_V_per_Nm_s=ki, kd_V_s_per_Nm=0.0, **plain),
        "tuned PI + feedforward": PidFeedforward(
            kp_V_per_Nm=kp, ki_V_per_Nm_s=ki, kd_V_s_per_Nm=0.0
        ),
    }


CONTROLLERS = controllers()
COMPARED = ("AFSMC", "SMC", "PID + feedforward", "tuned PI + feedforward", "tuned PI")


def scaled_rig(rig: Rig, scales: tuple[float, float, float, float, float]) -> Rig:
    """The rig with J, K_s, R, k_t (and k_b with it) and L (both axes) multiplied by
    ``scales``, in that order: the plant off the controllers' nominal model."""
    lm = rig.loading_motor
    inertia, stiffness, resistance, torque_constant, inductance = scales
    return rig.with_overrides(
        {
            "loading_motor.inertia_kg_m2": lm.inertia_kg_m2 * inertia,
            "shaft.stiffness_Nm_per_rad": rig.shaft.stiffness_Nm_per_rad * stiffness,
            "loading_motor.resistance_ohm": lm.resistance_ohm * resistance,
            "loading_motor.torque_constant_Nm_per_A": lm.torque_constant_Nm_per_A * torque_constant,
            "loading_motor.back_emf_constant_V_s_per_rad": lm.back_emf_constant_V_s_per_rad
            * torque_constant,
            "loading_motor.inductance_q_H": lm.inductance_q_H * inductance,
            "loading_motor.inductance_d_H": lm.inductance_d_H * inductance,
        }
    )


def mismatched_rig(percent: float, rig: Rig | None = None) -> Rig:
    """The rig with J, K_s, R, k_t (and k_b with it) and L off the nominal by ``percent``."""
    scale = 1.0 + percent / 100.0
    return scaled_rig(rig or Rig(), (scale,) * 5)


def case_study_scenario(profile=None) -> Scenario:
    """The seed's case study: coupled actuator, manoeuvre (or ``profile``), 10 Nm/deg load."""
    return Scenario(
        actuator="coupled",
        profile=profile or ManoeuvreProfile(),
        load=ProportionalLoad(gradient_Nm_per_deg=GRADIENT_NM_PER_DEG),
    )


@dataclass(frozen=True)
class TrackingRow:
    """Torque and position tracking of one controller on the case study, as measured."""

    controller: str
    torque_rms_pct: float
    torque_max_pct: float
    position_rms_deg: float
    position_max_deg: float


def run_case_study(
    controller: TorqueController, rig: Rig | None = None, profile=None
) -> SimulationResult:
    """Simulate the case study with the given torque controller (realistic rig by default)."""
    return simulate(rig or Rig(), controller, case_study_scenario(profile))


def tracking_row(name: str, result: SimulationResult) -> TrackingRow:
    """Tracking metrics of one case-study run, on the rig's readings."""
    sig = result.signals
    torque = tracking_error(sig, "torque_meas_Nm", "torque_ref_Nm", TRANSIENT_S)
    position = tracking_error(sig, "theta_a_meas_rad", "theta_cmd_rad", TRANSIENT_S)
    return TrackingRow(
        controller=name,
        torque_rms_pct=torque.rms_pct,
        torque_max_pct=torque.max_pct,
        position_rms_deg=math.degrees(position.rms),
        position_max_deg=math.degrees(position.max),
    )


def replayed_weights() -> dict[str, float]:
    """Torque RMS [% of peak] on the replay profile: adapting, learned weights frozen, zero."""
    learner = AdaptiveFuzzySlidingMode()
    learned = learner.learned_weights(run_case_study(learner).controller_state)
    cases = {
        "adapting": learner,
        "learned on the manoeuvre, frozen": AdaptiveFuzzySlidingMode(
            adaptation=False, initial_weights_Nm_s2=learned
        ),
        "zero weights": AdaptiveFuzzySlidingMode(adaptation=False),
    }
    return {
        name: tracking_row(name, run_case_study(c, profile=REPLAY_PROFILE)).torque_rms_pct
        for name, c in cases.items()
    }


def surplus_peak_Nm(controller: TorqueController, rig: Rig | None = None) -> float:
    """Peak surplus torque as read by the flange, the actuator prescribed on 5 deg at 2 Hz and
    T_r = 0 (after 1 s)."""
    scenario = Scenario(actuator="prescribed", profile=SURPLUS_MOTION)
    return peak_abs(simulate(rig or Rig(), controller, scenario).signals, "torque_meas_Nm", 1.0)


def torque_response(
    controller: TorqueController,
    frequency_Hz: float,
    moving: bool = False,
    amplitude_Nm: float = DOUBLE_TEN_AMPLITUDE_NM,
    rig: Rig | None = None,
) -> complex:
    """Reading / T_r at one frequency for a sinusoidal reference (actuator locked, or moving)."""
    periods = max(4, math.ceil(0.3 * frequency_Hz))
    settle = 0.4
    duration = round((settle + periods / frequency_Hz) * 1e4 + 1) / 1e4
    scenario = Scenario(
        duration_s=duration,
        actuator="prescribed" if moving else "locked",
        profile=MOVING_ACTUATOR if moving else None,
        torque_ref=sine_torque_reference(amplitude_Nm, frequency_Hz),
    )
    sig = simulate(rig or Rig(), controller, scenario).signals
    window = sig.time_s.to_numpy() >= settle
    t = sig.time_s.to_numpy()[window]
    reject = (MOVING_ACTUATOR.frequency_Hz, 2 * MOVING_ACTUATOR.frequency_Hz) if moving else ()
    measured, wanted = sig.torque_meas_Nm.to_numpy()[window], sig.torque_ref_Nm.to_numpy()[window]
    return response_ratio(t, measured, wanted, frequency_Hz, reject)


def double_ten_bandwidth_Hz(
    controller: TorqueController,
    moving: bool = False,
    resolution_Hz: float = 0.5,
    amplitude_Nm: float = DOUBLE_TEN_AMPLITUDE_NM,
    rig: Rig | None = None,
) -> float:
    """Highest frequency up to which amplitude stays within 10 % and phase within 10 deg.

    A scan on a log grid from 1 Hz finds the first failing frequency; bisection
    then narrows the edge to ``resolution_Hz``.
    """

    def meets(f: float) -> bool:
        return meets_double_ten(torque_response(controller, f, moving, amplitude_Nm, rig))

    grid = [1, 2, 3, 5, 7, 10, 14, 20, 28, 40, 56, 80, 113, 160]
    passed = 0.0
    for f in grid:
        if not meets(f):
            failed = float(f)
            break
        passed = float(f)
    else:
        return passed
    while failed - passed > resolution_Hz:
        middle = 0.5 * (passed + failed)
        if meets(middle):
            passed = middle
        else:
            failed = middle
    return passed


def mismatch_draws(
    draws: int = YIELD_DRAWS, spread_pct: float = 10.0, seed: int = 15
) -> Iterator[Rig]:
    """Rigs with J, K_s, R, k_t (and k_b) and L each drawn uniformly within +-spread_pct."""
    rng = np.random.default_rng(seed)
    base = Rig()
    for _ in range(draws):
        scale = 1.0 + rng.uniform(-spread_pct, spread_pct, 5) / 100.0
        yield scaled_rig(base, tuple(scale))


def bandwidth_yield(controller: TorqueController, draws: int = YIELD_DRAWS) -> tuple[float, float]:
    """Share [%] of mismatch draws with a double-ten bandwidth >= 50 Hz at 10 Nm, and the
    lowest bandwidth [Hz] among them."""
    bandwidths = [
        double_ten_bandwidth_Hz(controller, resolution_Hz=1.0, rig=rig)
        for rig in mismatch_draws(draws)
    ]
    met = sum(b >= YIELD_TARGET_HZ for b in bandwidths)
    return 100.0 * met / len(bandwidths), min(bandwidths)


def case_study_report() -> str:
    """Every number of the case study, as a text table."""
    lines = [
        f"Case study: manoeuvre profile, T_r = -{GRADIENT_NM_PER_DEG:g} Nm/deg x theta_cmd, "
        f"coupled actuator, friction on, realistic rig (rigs/seed_rig.yaml); errors as the rig "
        f"measures them, after {TRANSIENT_S} s",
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
    kp, ki = tuned_pi()
    ideal = tracking_row("ideal", run_case_study(CONTROLLERS["AFSMC"], Rig.ideal()))
    lines += [
        f"tuned PI: MIGO on the nominal model, max sensitivity <= {MAX_SENSITIVITY:g}: "
        f"kp = {kp:.4g} V/Nm, ki = {ki:.4g} V/(Nm s)",
        f"AFSMC with ideal sensing (rigs/ideal_rig.yaml): torque RMS {ideal.torque_rms_pct:.4f} "
        f"%, max {ideal.torque_max_pct:.4f} %",
        f"position limits: RMS <= {POSITION_RMS_LIMIT_DEG} deg, "
        f"max <= {POSITION_MAX_LIMIT_DEG} deg",
        "",
        "Torque RMS [% of peak] with the plant off the controllers' nominal model "
        "(J, K_s, R, k_t, L together)",
        f"{'controller':<26}" + "".join(f"{p:>+9.0f}%" for p in MISMATCHES_PCT),
    ]
    rigs = {p: mismatched_rig(p) for p in MISMATCHES_PCT}
    for name, controller in CONTROLLERS.items():
        cells = []
        for rig in rigs.values():
            try:
                cells.append(
                    f"{tracking_row(name, run_case_study(controller, rig)).torque_rms_pct:>10.4f}"
                )
            except Exception:  # a diverged run is a result of the ablation, not a failure
                cells.append(f"{'diverged':>10}")
        lines.append(f"{name:<26}" + "".join(cells))
    replay = replayed_weights()
    lines += [
        "",
        "AFSMC on a second profile (multi-sine 4 deg at 0.9 Hz + 1.5 deg at 2.3 Hz): torque RMS",
        *(f"  {name:<36} {value:>8.4f} %" for name, value in replay.items()),
        "",
        "Surplus torque: actuator prescribed 5 deg at 2 Hz, T_r = 0 (flange reading)",
        f"{'controller':<26} {'peak Nm':>10} {'suppression':>12}",
    ]
    uncompensated = surplus_peak_Nm(OpenLoop())
    lines.append(f"{'uncompensated (u = 0)':<26} {uncompensated:>10.3f} {'-':>12}")
    for name in COMPARED:
        peak = surplus_peak_Nm(CONTROLLERS[name])
        lines.append(f"{name:<26} {peak:>10.3f} {100 * (1 - peak / uncompensated):>11.2f}%")
    lines += [
        "",
        "Double-ten bandwidth [Hz] of the flange reading, actuator locked; moving: prescribed "
        f"{MOVING_ACTUATOR.amplitude_deg:g} deg at {MOVING_ACTUATOR.frequency_Hz:g} Hz",
        f"{'controller':<26}"
        + "".join(f"{f'{a:g} Nm':>9}" for a in AMPLITUDES_NM)
        + f"{'moving':>9}{'-10 %':>9}{'+10 %':>9}",
    ]
    feedback_only = {
        "AFSMC, feedback only": AdaptiveFuzzySlidingMode(reference_feedforward=False),
        "SMC, feedback only": SlidingMode(reference_feedforward=False),
    }
    for name, controller in {**{n: CONTROLLERS[n] for n in COMPARED}, **feedback_only}.items():
        cells = [double_ten_bandwidth_Hz(controller, amplitude_Nm=a) for a in AMPLITUDES_NM]
        cells.append(double_ten_bandwidth_Hz(controller, moving=True))
        cells += [double_ten_bandwidth_Hz(controller, rig=mismatched_rig(p)) for p in (-10, 10)]
        lines.append(f"{name:<26}" + "".join(f"{c:>9.1f}" for c in cells))
    share, lowest = bandwidth_yield(CONTROLLERS["AFSMC"])
    lines += [
        "",
        f"AFSMC bandwidth yield over {YIELD_DRAWS} draws of J, K_s, R, k_t, L uniform within "
        f"+-10 %: {share:.0f} % reach {YIELD_TARGET_HZ:g} Hz at 10 Nm (lowest {lowest:.1f} Hz)",
    ]
    return "\n".join(lines)
