"""Bad input gets a clear message naming the field; sensors and drive limits behave."""

from __future__ import annotations

import numpy as np
import pytest

from qualify.control import OpenLoop
from qualify.errors import ParameterError, SimulationDiverged
from qualify.profiles import FunctionProfile
from qualify.rig import Rig, build_rig
from qualify.rig.plant import STATE_NAMES
from qualify.sim import Scenario, SimOptions, simulate


def test_out_of_range_parameter_names_the_field_and_value() -> None:
    with pytest.raises(ParameterError) as err:
        build_rig({"loading_motor": {"resistance_ohm": -7.5}}, source="campaigns/x.yaml")
    message = str(err.value)
    assert "campaigns/x.yaml: loading_motor.resistance_ohm" in message
    assert "greater than 0" in message and "-7.5" in message


def test_unknown_parameter_is_rejected() -> None:
    with pytest.raises(ParameterError, match=r"friction\.stribeck_speed"):
        build_rig({"friction": {"stribeck_speed": 0.01}})
    with pytest.raises(ParameterError, match="no parameter 'stifness_Nm_per_rad'"):
        Rig().with_overrides({"shaft.stifness_Nm_per_rad": 1.0})


def test_static_friction_below_coulomb_is_rejected() -> None:
    with pytest.raises(ParameterError, match="static_Nm"):
        Rig().with_overrides({"friction.static_Nm": 2.0})


def test_scenario_errors_are_reported_not_raised_from_numpy() -> None:
    with pytest.raises(ParameterError, match="duration_s"):
        simulate(Rig(), OpenLoop(), Scenario(duration_s=0.00015))
    with pytest.raises(ParameterError, match="actuator: expected one of"):
        simulate(Rig(), OpenLoop(), Scenario(duration_s=0.1, actuator="clamped"))
    with pytest.raises(ParameterError, match="prescribed mode needs"):
        simulate(Rig(), OpenLoop(), Scenario(duration_s=0.1, actuator="prescribed"))
    broken = FunctionProfile(lambda t: (np.full_like(t, np.nan), 0, 0), 0.1)
    with pytest.raises(ParameterError, match="non-finite"):
        simulate(Rig(), OpenLoop(), Scenario(profile=broken))
    rig = Rig().with_overrides({"actuator.servo.sample_rate_Hz": 3000.0})
    with pytest.raises(ParameterError, match="integer divisor"):
        simulate(rig, OpenLoop(), Scenario(duration_s=0.1))


def test_substeps_outside_rk4_stability_are_rejected() -> None:
    """A 20 kHz current loop cannot be integrated with one RK4 step per 100 us."""
    rig = Rig().with_overrides(
        {"loading_motor.current_loop": {"enabled": True, "bandwidth_Hz": 20_000.0}}
    )
    drive = OpenLoop(amplitude_V=1.0, frequency_Hz=5.0)
    with pytest.raises(ParameterError, match=r"options.substeps: 1 .* needs at least 5"):
        simulate(rig, drive, Scenario(0.1, "locked"), SimOptions(substeps=1))
    # the automatic choice keeps h times the fastest mode (1.26e5 1/s) at most 1
    result = simulate(rig, drive, Scenario(0.1, "locked"))
    assert result.substeps == 13
    k_ci = rig.loading_motor.amplifier_gain_V_per_V / rig.loading_motor.resistance_ohm
    assert result.signals.i_q_A.abs().max() == pytest.approx(k_ci * 1.0, rel=0.01)


def test_numerically_unstable_run_is_diagnosed() -> None:
    """Nearly frictionless bristles (F_c = 1 mNm) make the LuGre mode sigma0 |v| / F_c stiff at
    speed: forced to one RK4 step per period, the run diverges and says when and where."""
    rig = Rig().with_overrides(
        {"friction.coulomb_Nm": 0.001, "friction.static_Nm": 0.001, "shaft.stiffness_Nm_per_rad": 0}
    )
    with pytest.raises(SimulationDiverged, match=r"diverged at t = 0\.\d{6} s: \w+ ") as err:
        simulate(rig, OpenLoop(offset_V=20.0), Scenario(0.5, "locked"), SimOptions(substeps=1))
    assert 0.0 < err.value.time_s < 0.5
    assert err.value.state in STATE_NAMES


def test_torque_sensor_noise_and_quantisation() -> None:
    rig = Rig.ideal().with_overrides({"sensors.torque.noise_std_Nm": 0.05})
    sig = simulate(
        rig, OpenLoop(amplitude_V=2.0, frequency_Hz=3.0), Scenario(1.0, "locked")
    ).signals
    noise = sig.torque_meas_Nm - sig.torque_load_Nm
    assert noise.std() == pytest.approx(0.05, rel=0.03)
    assert abs(noise.mean()) < 0.005

    rig = Rig.ideal().with_overrides({"sensors.torque.resolution_Nm": 0.1})
    sig = simulate(
        rig, OpenLoop(amplitude_V=2.0, frequency_Hz=3.0), Scenario(1.0, "locked")
    ).signals
    steps = sig.torque_meas_Nm / 0.1
    assert np.allclose(steps, np.round(steps), atol=1e-9)
    assert (sig.torque_meas_Nm - sig.torque_load_Nm).abs().max() <= 0.05 + 1e-12


def test_voltage_mode_current_limit_holds_the_settled_current() -> None:
    rig = Rig()  # 30 A limit; asking for 80 V / 7.5 ohm x 10 = 107 A at stall
    # the window is set from the estimated speed: exact once the shaft mode has settled
    sig = simulate(rig, OpenLoop(offset_V=80.0), Scenario(0.4, "locked")).signals
    assert sig.i_q_A.iloc[-1] == pytest.approx(rig.loading_motor.current_limit_A, rel=2e-3)


def test_current_loop_static_gain() -> None:
    rig = Rig().with_overrides(
        {"loading_motor.current_loop": {"enabled": True}, "friction.enabled": False}
    )
    lm = rig.loading_motor
    # with the current regulated, only B damps the shaft mode (B / 2J = 3 1/s): let it settle
    sig = simulate(rig, OpenLoop(offset_V=2.0), Scenario(6.0, "locked")).signals.iloc[-1]
    expected_current = 2.0 * lm.amplifier_gain_V_per_V / lm.resistance_ohm  # default k_u / R
    assert sig.i_q_A == pytest.approx(expected_current, rel=1e-6)
    assert sig.torque_load_Nm == pytest.approx(
        lm.torque_constant_Nm_per_A * expected_current, rel=1e-6
    )
