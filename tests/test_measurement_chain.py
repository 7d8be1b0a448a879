"""The measurement chain and the drive's limits against closed forms and independent tools."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from ruamel.yaml import YAML
from scipy.signal import cont2discrete, dlsim

from qualify.control import OpenLoop
from qualify.evaluate.metrics import phasor
from qualify.profiles import SineProfile
from qualify.rig import Rig
from qualify.rig.analysis import torque_readout_response
from qualify.rig.params import idealisations
from qualify.rig.sensors import (
    filter_discretisation,
    sensor_constants,
    speed_estimate,
    start_speed_estimate,
)
from qualify.sim import Scenario, simulate

ROOT = Path(__file__).resolve().parent.parent
DT = 1e-4


def test_the_realistic_rig_file_states_the_defaults_and_the_ideal_preset_idealises() -> None:
    yaml = YAML(typ="safe")
    shipped = Rig.model_validate(yaml.load((ROOT / "rigs" / "seed_rig.yaml").read_text()))
    assert shipped == Rig()
    ideal = Rig.model_validate(yaml.load((ROOT / "rigs" / "ideal_rig.yaml").read_text()))
    assert ideal == Rig.ideal()
    assert idealisations(Rig()) == []
    assert len(idealisations(Rig.ideal())) == 8
    # the drive's ratings are the same in both: no target is met by raising a rating
    assert ideal.loading_motor.current_limit_A == Rig().loading_motor.current_limit_A


def test_read_out_filter_is_the_exact_first_order_hold_discretisation() -> None:
    """Driven by a ramp from rest, the discrete filter lands on the continuous ramp response
    (closed form) and on scipy's own first-order-hold discretisation, sample for sample."""
    w, zeta = 2 * math.pi * 2000.0, 0.7071
    F, G0, G1 = filter_discretisation(2000.0, zeta, DT)
    ramp = np.arange(41.0)  # u_k = k: slope 1 / T
    ours = np.zeros((41, 2))
    for k in range(40):
        ours[k + 1] = F @ ours[k] + G0 * ramp[k] + G1 * ramp[k + 1]
    A = np.array([[0.0, 1.0], [-w * w, -2 * zeta * w]])
    B = np.array([[0.0], [w * w]])
    discrete = cont2discrete((A, B, np.eye(2), np.zeros((2, 1))), DT, method="foh")
    _, theirs, _ = dlsim((*discrete[:4], DT), ramp)
    assert np.allclose(ours, theirs, rtol=1e-10, atol=1e-10)
    t = 40 * DT
    wd = w * math.sqrt(1 - zeta**2)
    exact = (
        t
        - 2 * zeta / w
        + math.exp(-zeta * w * t)
        * (2 * zeta / w * math.cos(wd * t) + (2 * zeta**2 - 1) / wd * math.sin(wd * t))
    ) / DT
    assert ours[40, 0] == pytest.approx(exact, rel=1e-10)


def test_measured_torque_lags_the_true_torque_as_its_read_out_says() -> None:
    """A 300 Hz torque on the locked rig: reading / truth = (1 + gain error) H(j w)."""
    rig = Rig().with_overrides({"sensors.torque": {"noise_std_Nm": 0.0, "resolution_Nm": 0.0}})
    drive = OpenLoop(amplitude_V=2.0, frequency_Hz=300.0)
    sig = simulate(rig, drive, Scenario(0.2, "locked")).signals
    late = sig.time_s.to_numpy() >= 0.05
    t = sig.time_s.to_numpy()[late]
    ratio = phasor(t, sig.torque_meas_Nm.to_numpy()[late], 300.0) / phasor(
        t, sig.torque_load_Nm.to_numpy()[late], 300.0
    )
    expected = torque_readout_response(rig, 300.0)
    # the true torque is taken as linear between samples: a sine loses (w T)^2 / 12
    interpolation = (2 * math.pi * 300.0 * DT) ** 2 / 12
    assert abs(ratio / expected - 1) < 1.1 * interpolation
    assert math.degrees(np.angle(ratio)) == pytest.approx(math.degrees(np.angle(expected)), abs=0.1)
    assert math.degrees(np.angle(expected)) < -10  # the 2 kHz read-out lags 12 deg at 300 Hz


def test_encoders_count_whole_steps_and_the_observer_follows_a_constant_speed() -> None:
    rig = Rig().with_overrides({"sensors.actuator_encoder.counts_per_rev": 4096.0})
    sig = simulate(rig, OpenLoop(), Scenario(0.5, "prescribed", _sine(5.0, 2.0))).signals
    quantum = 2 * math.pi / 4096
    counts = sig.theta_a_meas_rad / quantum
    assert np.allclose(counts, np.round(counts), rtol=0, atol=1e-9)
    assert np.array_equal(np.round(counts), np.floor(sig.theta_a_rad / quantum))

    c = sensor_constants(Rig(), DT)
    state = np.zeros(2)
    start_speed_estimate(state, 0, 0.0)
    speed = 0.0
    for k in range(1, 400):  # 3 rad/s through 20-bit counts; poles at 1 kHz settle in ~2 ms
        speed = speed_estimate(
            c, state, 0, math.floor(3.0 * k * DT / c.motor_quantum) * c.motor_quantum, 0.0
        )
    assert speed == pytest.approx(3.0, abs=c.motor_quantum / DT * 0.1)


def test_computation_delay_holds_the_command_for_whole_periods() -> None:
    for delay in (0, 1, 3):
        rig = Rig().with_overrides({"timing.computation_delay_samples": delay})
        sig = simulate(rig, OpenLoop(amplitude_V=1.0, frequency_Hz=7.0), Scenario(0.05, "locked"))
        u, applied = sig.signals.u_V.to_numpy(), sig.signals.u_applied_V.to_numpy()
        assert np.array_equal(applied[delay:], u[: u.size - delay])
        assert np.all(applied[:delay] == 0.0)


def test_amplifier_lag_is_first_order_with_its_bandwidth() -> None:
    """A constant input from rest: v_q(t) = k_u u (1 - exp(-t / tau)) at every sample."""
    rig = Rig.ideal().with_overrides({"loading_motor.amplifier_bandwidth_Hz": 500.0})
    sig = simulate(rig, OpenLoop(offset_V=0.5), Scenario(0.01, "locked")).signals
    tau = 1 / (2 * math.pi * 500.0)
    expected = 10.0 * 0.5 * -np.expm1(-sig.time_s.to_numpy() / tau)
    assert np.allclose(sig.v_q_V.to_numpy(), expected, rtol=1e-12, atol=1e-12)


def test_i2t_folds_the_current_limit_back_when_its_time_is_up() -> None:
    """Held at the 30 A peak from cold, the drive folds back to 12 A after
    -tau ln(1 - 12^2 / 30^2) = 2.09 s, and the RMS state never exceeds the peak."""
    rig = Rig()
    lm = rig.loading_motor
    sig = simulate(rig, OpenLoop(offset_V=80.0), Scenario(3.0, "locked")).signals
    expected = -lm.thermal_time_constant_s * math.log(
        1 - (lm.continuous_current_A / lm.current_limit_A) ** 2
    )
    folded = sig.time_s[sig.current_limit_A < lm.current_limit_A].iloc[0]
    assert folded == pytest.approx(expected, rel=0.01)
    assert sig.i_q_A.iloc[-1] == pytest.approx(lm.continuous_current_A, rel=0.02)
    assert sig.current_limited.iloc[-1] == 1.0
    assert sig.i2t_rms_A.max() <= lm.current_limit_A


def _sine(amplitude_deg: float, frequency_Hz: float) -> SineProfile:
    return SineProfile(amplitude_deg=amplitude_deg, frequency_Hz=frequency_Hz, duration_s=1.0)
