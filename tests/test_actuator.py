"""The actuator under test against its datasheet and its discrete-time linear model."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from qualify.control import OpenLoop
from qualify.profiles import SineProfile, StepProfile
from qualify.rig import ACTUATOR_DATASHEET, Rig
from qualify.sim import Scenario, simulate
from tests.sine_fit import phasor, steady_window

UNLOADED = Rig.ideal().with_overrides({"shaft.stiffness_Nm_per_rad": 0.0})  # output shaft free
ACT = UNLOADED.actuator
SMALL_STEP = np.radians(0.5)  # small enough that no limit is reached


def linear_closed_loop() -> tuple[np.ndarray, np.ndarray, float]:
    """(A, b, T) of the sampled servo loop: ZOH-exact motor model, the servo's difference equations.

    State [i_a, w_a, th_a, I_pos, I_vel, I_cur], input th_cmd, output th_a.
    """
    m, s = ACT.motor, ACT.servo
    N, J, B = ACT.gear_ratio, ACT.output_inertia_total_kg_m2, ACT.output_damping_Nm_s_per_rad
    R, L, k_t, k_b = (
        m.resistance_ohm,
        m.inductance_H,
        m.torque_constant_Nm_per_A,
        m.back_emf_constant_V_s_per_rad,
    )
    T = 1.0 / s.sample_rate_Hz
    A_c = np.array([[-R / L, -k_b * N / L, 0], [N * k_t / J, -B / J, 0], [0, 1, 0]])
    b_c = np.array([[1 / L], [0], [0]])
    A_d, b_d, *_ = scipy.signal.cont2discrete((A_c, b_c, np.eye(3), np.zeros((3, 1))), T, "zoh")

    def step(z: np.ndarray, th_cmd: float) -> np.ndarray:
        i, w, th, I_p, I_v, I_i = z
        e_p = th_cmd - th
        rate_cmd = s.position_kp_1_per_s * e_p + I_p
        e_v = rate_cmd - w
        i_cmd = s.velocity_kp_A_s_per_rad * e_v + I_v
        e_i = i_cmd - i
        v = s.current_kp_V_per_A * e_i + I_i
        plant = A_d @ np.array([i, w, th]) + b_d[:, 0] * v
        integrals = [
            I_p + s.position_ki_1_per_s2 * T * e_p,
            I_v + s.velocity_ki_A_per_rad * T * e_v,
            I_i + s.current_ki_V_per_A_s * T * e_i,
        ]
        return np.concatenate([plant, integrals])

    A = np.column_stack([step(e, 0.0) for e in np.eye(6)])
    return A, step(np.zeros(6), 1.0), T


def linear_response(f_Hz: np.ndarray) -> np.ndarray:
    A, b, T = linear_closed_loop()
    z = np.exp(2j * np.pi * np.asarray(f_Hz) * T)
    return np.array([np.linalg.solve(zz * np.eye(6) - A, b)[2] for zz in z])


def linear_bandwidth_Hz() -> float:
    f = np.linspace(5.0, 60.0, 55001)
    return float(f[np.argmax(np.abs(linear_response(f)) < 10 ** (-3 / 20))])


def linear_step_overshoot_pct() -> float:
    A, b, _ = linear_closed_loop()
    z, peak = np.zeros(6), 0.0
    for _ in range(5000):
        z = A @ z + b
        peak = max(peak, z[2])
    return 100 * (peak - 1.0)


def simulated_gain(f_Hz: float) -> complex:
    amplitude = np.radians(0.5)
    periods = max(3, int(0.25 * f_Hz))
    duration = round((0.3 + periods / f_Hz) * 1e4 + 1) / 1e4
    command = SineProfile(amplitude_deg=0.5, frequency_Hz=f_Hz)
    scenario = Scenario(duration, profile=command)
    sig = simulate(UNLOADED, OpenLoop(), scenario).signals
    window = steady_window(sig.time_s.values, f_Hz, 0.3, periods)
    return phasor(sig.time_s.values[window], sig.theta_a_rad.values[window], f_Hz) / amplitude


def test_small_signal_response_matches_linear_model() -> None:
    for f_Hz in (2.0, 10.0, 20.0, 30.0):
        measured, expected = simulated_gain(f_Hz), linear_response([f_Hz])[0]
        assert abs(measured / expected - 1) < 0.005, f"{f_Hz} Hz: {measured} vs {expected}"


def test_unloaded_bandwidth_is_the_datasheet_value() -> None:
    # bracket the -3 dB point with simulated gains, interpolate in dB
    freqs = np.array([22.0, 23.0, 24.0, 25.0, 26.0])
    gains_dB = np.array([20 * np.log10(abs(simulated_gain(f))) for f in freqs])
    assert gains_dB[0] > -3 > gains_dB[-1]
    bandwidth = float(np.interp(3.0, -gains_dB, freqs))
    assert bandwidth == pytest.approx(ACTUATOR_DATASHEET.bandwidth_Hz, abs=0.1)
    assert bandwidth == pytest.approx(linear_bandwidth_Hz(), abs=0.05)
    assert bandwidth >= 10.0  # the requirement on the unit under test


def test_unloaded_step_overshoot_is_the_datasheet_value() -> None:
    scenario = Scenario(
        profile=StepProfile(amplitude_deg=np.degrees(SMALL_STEP), step_time_s=0.0, duration_s=0.5)
    )
    sig = simulate(UNLOADED, OpenLoop(), scenario).signals
    overshoot_pct = 100 * (sig.theta_a_rad.max() / SMALL_STEP - 1)
    assert sig.theta_a_rad.iloc[-1] == pytest.approx(SMALL_STEP, rel=1e-3)
    assert overshoot_pct == pytest.approx(ACTUATOR_DATASHEET.step_overshoot_pct, abs=0.1)
    assert overshoot_pct == pytest.approx(linear_step_overshoot_pct(), abs=0.05)


def _holding_against(load_Nm: float) -> tuple[float, float]:
    """Hold 5 deg while the loading motor (open loop, friction off) pushes with load_Nm.

    Returns (settled shaft torque, settled position error [rad]).
    """
    rig = Rig.ideal().with_overrides({"friction.enabled": False})
    lm = rig.loading_motor
    u = load_Nm * lm.resistance_ohm / (lm.torque_constant_Nm_per_A * lm.amplifier_gain_V_per_V)
    target = np.radians(5.0)
    scenario = Scenario(profile=StepProfile(amplitude_deg=5.0, step_time_s=0.0, duration_s=3.0))
    sig = simulate(rig, OpenLoop(offset_V=u), scenario).signals.iloc[-1]
    return sig.torque_load_Nm, sig.theta_a_rad - target


def test_holds_position_under_constant_opposing_load() -> None:
    load = -0.8 * ACTUATOR_DATASHEET.stall_torque_Nm  # opposing a positive deflection
    torque, error = _holding_against(load)
    # static torque of the loading motor: k_t k_u u / R, exactly what was asked
    assert torque == pytest.approx(load, rel=1e-4)
    assert abs(error) <= ACTUATOR_DATASHEET.static_error_rad


def test_is_backdriven_beyond_stall_torque() -> None:
    load = -1.1 * ACTUATOR_DATASHEET.stall_torque_Nm
    _, error = _holding_against(load)
    assert error < -np.radians(5.0)  # pushed back past zero
    assert ACT.stall_torque_Nm == pytest.approx(ACTUATOR_DATASHEET.stall_torque_Nm)
