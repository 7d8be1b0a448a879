"""Step convergence, energy conservation and determinism on nonlinear runs."""

from __future__ import annotations

import numpy as np
import pytest

from qualify.control import OpenLoop
from qualify.profiles import FunctionProfile, SineProfile
from qualify.rig import Rig
from qualify.sim import Scenario, SimOptions, simulate


def command(t: np.ndarray) -> np.ndarray:
    """Deflections with reversals and a step the servo can only follow at its rate limit."""
    smooth = np.radians(6.0) * np.sin(2 * np.pi * 1.5 * t)
    return smooth + np.radians(2.0) * np.sin(2 * np.pi * 7.0 * t) + np.radians(8.0) * (t >= 1.0)


# friction on, servo rate limit and current limit active, loading motor pushing back
NONLINEAR = Scenario(actuator="coupled", profile=FunctionProfile(lambda t: (command(t), 0, 0), 2.0))
PUSHBACK = OpenLoop(amplitude_V=4.0, frequency_Hz=3.0, offset_V=-1.0)


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def test_halving_the_step_changes_rms_by_less_than_a_tenth_percent() -> None:
    coarse = simulate(Rig.ideal(), PUSHBACK, NONLINEAR, SimOptions(substeps=1)).signals
    fine = simulate(Rig.ideal(), PUSHBACK, NONLINEAR, SimOptions(substeps=2)).signals
    for name in ("torque_load_Nm", "theta_a_rad"):
        change = abs(_rms(fine[name]) / _rms(coarse[name]) - 1)
        assert change < 1e-3, f"{name}: RMS changed by {change:.2e}"
    # the run really is nonlinear: friction slides and the servo hits its rate limit
    assert coarse.friction_Nm.abs().max() > 0.9 * Rig.ideal().friction.coulomb_Nm
    assert coarse.omega_a_rad_s.abs().max() > 0.95 * Rig.ideal().actuator.servo.rate_limit_rad_s


@pytest.mark.parametrize(
    ("label", "overrides"),
    [
        ("voltage mode", {}),
        ("current loop", {"loading_motor.current_loop": {"enabled": True}}),
        ("salient motor", {"loading_motor.inductance_d_H": 0.6e-3}),
    ],
)
def test_energy_balance_closes(label: str, overrides: dict) -> None:
    """Electrical energy in = resistive + viscous + friction losses + change in stored energy."""
    rig = Rig.ideal().with_overrides(overrides)
    result = simulate(rig, PUSHBACK, NONLINEAR)
    energy = result.energy
    assert energy.electrical_in_J > 10.0
    assert abs(energy.residual_J) < 0.005 * energy.electrical_in_J, f"{label}: {energy}"


def test_energy_bookkeeping_matches_the_signal_table() -> None:
    """The resistive loss integral agrees with the recorded currents (trapezoid rule)."""
    rig = Rig.ideal()
    result = simulate(rig, PUSHBACK, NONLINEAR)
    sig = result.signals
    lm, motor = rig.loading_motor, rig.actuator.motor
    power = lm.resistance_ohm * (sig.i_q_A**2 + sig.i_d_A**2) + motor.resistance_ohm * sig.i_a_A**2
    recorded = np.trapezoid(power, sig.time_s)
    assert recorded == pytest.approx(result.energy.resistive_J, rel=0.005)


def test_energy_balance_with_prescribed_motion() -> None:
    """With the actuator prescribed, the imposed motion's work on the shaft counts as input."""
    motion = SineProfile(amplitude_deg=5.0, frequency_Hz=2.0, duration_s=1.0)
    scenario = Scenario(actuator="prescribed", profile=motion)
    energy = simulate(Rig.ideal(), PUSHBACK, scenario).energy
    assert abs(energy.residual_J) < 0.005 * abs(energy.electrical_in_J)


def test_same_inputs_give_bit_identical_signals() -> None:
    rig = Rig.ideal().with_overrides({"sensors.torque.noise_std_Nm": 0.2})
    first = simulate(rig, PUSHBACK, NONLINEAR, SimOptions(seed=7)).signals
    second = simulate(rig, PUSHBACK, NONLINEAR, SimOptions(seed=7)).signals
    other_seed = simulate(rig, PUSHBACK, NONLINEAR, SimOptions(seed=8)).signals
    assert first.equals(second)
    assert not first.torque_meas_Nm.equals(other_seed.torque_meas_Nm)
