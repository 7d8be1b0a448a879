"""The rig against its analytic transfer functions (seed Eq. 4-6, derived in docs/model.md)."""

from __future__ import annotations

import numpy as np
import pytest

from qualify.control import OpenLoop
from qualify.profiles import SineProfile
from qualify.rig import Rig
from qualify.sim import Scenario, simulate
from tests.sine_fit import phasor, steady_window

RIG = Rig.ideal().with_overrides({"friction.enabled": False})
LM = RIG.loading_motor
R, L, J, B = LM.resistance_ohm, LM.inductance_q_H, LM.inertia_kg_m2, LM.viscous_damping_Nm_s_per_rad
k_t, k_b, k_u = LM.torque_constant_Nm_per_A, LM.back_emf_constant_V_s_per_rad, 10.0
K_s = RIG.shaft.stiffness_Nm_per_rad
CONTROL_PERIOD = 1e-4


def torque_per_volt(f_Hz: float) -> complex:
    """T_L/u = K_s k_t k_u / ((L s + R)(J s^2 + B s + K_s) + k_t k_b s), actuator locked."""
    s = 2j * np.pi * f_Hz
    return K_s * k_t * k_u / ((L * s + R) * (J * s**2 + B * s + K_s) + k_t * k_b * s)


def surplus_torque_per_rad(f_Hz: float) -> complex:
    """T_L/theta_a with u = 0 (seed Eq. 6, its "T" read as K_s).

    -K_s s [(Ls+R)(Js+B) + k_t k_b] / [(Ls+R)(Js^2+Bs+K_s) + k_t k_b s]
    """
    s = 2j * np.pi * f_Hz
    electromechanical = (L * s + R) * (J * s + B) + k_t * k_b
    return -K_s * s * electromechanical / ((L * s + R) * (J * s**2 + B * s + K_s) + k_t * k_b * s)


def zero_order_hold(f_Hz: float) -> complex:
    """Fundamental of a sampled-and-held sine: (1 - e^{-sT}) / (sT)."""
    sT = 2j * np.pi * f_Hz * CONTROL_PERIOD
    return (1 - np.exp(-sT)) / sT


def _settle_and_periods(f_Hz: float) -> tuple[float, int]:
    # the slowest pole decays at ~58 1/s (shaft mode, zeta 0.38): 0.3 s is 17 time constants
    periods = max(2, int(np.ceil(0.2 * f_Hz)))
    return 0.3, periods


@pytest.mark.parametrize("f_Hz", [0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 24.5, 40.0, 80.0])
def test_locked_open_loop_gain_and_phase_match_analytic(f_Hz: float) -> None:
    settle, periods = _settle_and_periods(f_Hz)
    duration = round((settle + periods / f_Hz) / CONTROL_PERIOD + 1) * CONTROL_PERIOD
    controller = OpenLoop(amplitude_V=1.0, frequency_Hz=f_Hz)
    result = simulate(RIG, controller, Scenario(duration_s=duration, actuator="locked"))
    sig = result.signals
    window = steady_window(sig.time_s.values, f_Hz, settle, periods)
    measured = phasor(sig.time_s.values[window], sig.torque_load_Nm.values[window], f_Hz)
    expected = torque_per_volt(f_Hz) * zero_order_hold(f_Hz)  # u is the held sine of 1 V
    gain_error = abs(measured) / abs(expected) - 1
    phase_error_deg = np.degrees(np.angle(measured / expected))
    assert abs(gain_error) < 0.005, f"{f_Hz} Hz: gain off by {gain_error:.3%}"
    assert abs(phase_error_deg) < 0.5, f"{f_Hz} Hz: phase off by {phase_error_deg:.3f} deg"


def test_transfer_function_agrees_with_independent_figures() -> None:
    # figures from an independent implementation (shared/notes/physics.md)
    for f_Hz, gain, phase_deg in [(1, 7.6523, -1.803), (5, 7.8701, -9.302), (20, 10.8836, -61.550)]:
        h = torque_per_volt(f_Hz)
        assert abs(h) == pytest.approx(gain, rel=2e-4)
        assert np.degrees(np.angle(h)) == pytest.approx(phase_deg, abs=0.01)


@pytest.mark.parametrize("f_Hz", [0.5, 2.0, 5.0, 10.0, 20.0, 40.0])
def test_prescribed_sine_surplus_torque_matches_analytic(f_Hz: float) -> None:
    settle, periods = _settle_and_periods(f_Hz)
    duration = round((settle + periods / f_Hz) / CONTROL_PERIOD + 1) * CONTROL_PERIOD
    motion = SineProfile(amplitude_deg=5.0, frequency_Hz=f_Hz)
    scenario = Scenario(duration_s=duration, actuator="prescribed", profile=motion)
    sig = simulate(RIG, OpenLoop(), scenario).signals
    window = steady_window(sig.time_s.values, f_Hz, settle, periods)
    t = sig.time_s.values[window]
    measured = phasor(t, sig.torque_load_Nm.values[window], f_Hz) / phasor(
        t, sig.theta_a_rad.values[window], f_Hz
    )
    expected = surplus_torque_per_rad(f_Hz)
    assert abs(measured / expected - 1) < 0.01, (
        f"{f_Hz} Hz: |T_L/theta_a| {abs(measured):.2f} vs {abs(expected):.2f} Nm/rad, "
        f"phase {np.degrees(np.angle(measured)):.2f} vs {np.degrees(np.angle(expected)):.2f} deg"
    )
