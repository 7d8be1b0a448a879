"""Torque controllers: fuzzy basis, feedforward derivation, sliding-mode error dynamics."""

from __future__ import annotations

import numpy as np
import pytest

from qualify.control import (
    AdaptiveFuzzySlidingMode,
    FuzzyInput,
    FuzzySystem,
    OpenLoop,
    PidFeedforward,
    SlidingMode,
)
from qualify.control.fuzzy import MAX_INPUTS, MAX_SETS, fuzzy_basis
from qualify.control.interface import M_OMEGA_M, M_TORQUE, N_MEASUREMENTS
from qualify.profiles import SineProfile
from qualify.rig import Rig
from qualify.sim import Scenario, simulate

FRICTIONLESS = Rig.ideal().with_overrides({"friction.enabled": False})


def _basis(system: FuzzySystem, omega: float, torque: float) -> np.ndarray:
    measurement = np.zeros(N_MEASUREMENTS)
    measurement[M_OMEGA_M], measurement[M_TORQUE] = omega, torque
    scratch = np.zeros(system.rules + MAX_INPUTS * MAX_SETS)
    fuzzy_basis(system.layout(), measurement, 0.0, 0.0, scratch, system.rules, 0)
    return scratch[: system.rules]


def test_fuzzy_basis_is_a_normalised_product_of_gaussians() -> None:
    system = FuzzySystem()  # omega_m: 9 sets on [-4, 4]; torque: 5 sets on [-150, 150]
    for omega, torque in [(0.0, 0.0), (1.3, -40.0), (3.9, 149.0), (50.0, -1e4)]:
        xi = _basis(system, omega, torque)
        assert xi.sum() == pytest.approx(1.0, abs=1e-12)
        assert np.all(xi >= 0)
    # at a pair of centres, the rule of those centres fires hardest; rules are omega-major
    xi = _basis(system, 1.0, 75.0)  # omega centre 5 of 9, torque centre 3 of 5
    assert np.argmax(xi) == 5 + 9 * 3
    mu = np.exp(-0.5 * (np.arange(9) - 5) ** 2)
    nu = np.exp(-0.5 * (np.arange(5) - 3) ** 2)
    assert np.allclose(xi, np.outer(nu / nu.sum(), mu / mu.sum()).ravel(), atol=1e-14)


def test_fuzzy_set_width_is_configurable() -> None:
    narrow = FuzzySystem(
        inputs=[FuzzyInput(signal="omega_m", minimum=-1, maximum=1, sets=3, width_factor=0.5)]
    )
    xi = _basis(narrow, 0.5, 0.0)  # half-way between the centres 0 and 1, sigma = 0.5
    assert xi[1] == pytest.approx(xi[2]) and xi[1] / xi[0] == pytest.approx(np.exp(-0.5 * (1 - 9)))


def test_fuzzy_input_ranges_are_validated() -> None:
    with pytest.raises(ValueError, match="must exceed minimum"):
        FuzzyInput(signal="omega_m", minimum=1.0, maximum=-1.0)
    with pytest.raises(ValueError, match=r"greater than or equal to 0\.05"):
        FuzzyInput(signal="omega_m", minimum=-1.0, maximum=1.0, width_factor=0.02)
    narrowest = FuzzySystem(
        inputs=[FuzzyInput(signal="omega_m", minimum=-4, maximum=4, sets=9, width_factor=0.05)]
    )
    xi = _basis(narrowest, 0.37, 0.0)
    assert np.all(np.isfinite(xi)) and xi.sum() == pytest.approx(1.0, abs=1e-12)


def test_narrow_sets_far_outside_their_range_give_the_edge_set_everything() -> None:
    # sigma = 0.05 spacing: 100 Nm below the first centre, exp(d r - r^2/2) underflows to 0
    system = FuzzySystem(
        inputs=[FuzzyInput(signal="torque", minimum=100, maximum=150, sets=5, width_factor=0.05)]
    )
    for torque, edge in [(0.0, 0), (-1e4, 0), (1e4, 4), (400.0, 4)]:
        xi = _basis(system, 0.0, torque)
        assert xi.tolist() == [float(j == edge) for j in range(5)]
    # with no load the torque stays near 0, far below that range: the run completes
    controller = AdaptiveFuzzySlidingMode(fuzzy=system)
    result = simulate(Rig(), controller, Scenario(0.2, "coupled", profile=SineProfile()))
    assert np.all(np.isfinite(result.signals.torque_load_Nm))


def test_structure_invariance_feedforward_cancels_the_surplus_torque() -> None:
    """Feedforward alone (no feedback), no friction: the loading motor moves with the actuator."""
    motion = Scenario(
        actuator="prescribed", profile=SineProfile(amplitude_deg=5, frequency_Hz=2, duration_s=2)
    )
    feedforward = PidFeedforward(kp_V_per_Nm=0, ki_V_per_Nm_s=0, kd_V_s_per_Nm=0)
    uncompensated = simulate(FRICTIONLESS, OpenLoop(), motion).signals
    compensated = simulate(FRICTIONLESS, feedforward, motion).signals
    late = uncompensated.time_s >= 1.0
    ratio = (
        compensated.torque_load_Nm[late].abs().max()
        / uncompensated.torque_load_Nm[late].abs().max()
    )
    assert ratio < 0.02


def test_sliding_mode_with_an_exact_model_tracks_a_sine() -> None:
    """No friction, nominal = true: the only errors left are L, the hold and the filters."""
    w = 2 * np.pi * 5.0
    scenario = Scenario(
        duration_s=1.0,
        actuator="locked",
        torque_ref=lambda t: (
            20 * np.sin(w * t),
            20 * w * np.cos(w * t),
            -20 * w * w * np.sin(w * t),
        ),
    )
    sig = simulate(FRICTIONLESS, SlidingMode(), scenario).signals
    late = sig.time_s >= 0.2
    error = (sig.torque_load_Nm - sig.torque_ref_Nm)[late]
    assert error.abs().max() < 0.002 * 20  # 0.2 % of the amplitude
    assert sig.ctrl_sliding_Nm_s[late].abs().max() < SlidingMode().boundary_layer_Nm_s


def test_controller_acts_on_the_measured_torque_and_respects_its_clamp() -> None:
    rig = Rig.ideal().with_overrides({"sensors.torque.noise_std_Nm": 0.5})
    scenario = Scenario(
        duration_s=0.5, actuator="locked", torque_ref=lambda t: (50 + 0 * t, 0 * t, 0 * t)
    )
    clean = simulate(Rig.ideal(), SlidingMode(output_limit_V=10.0), scenario).signals
    noisy = simulate(rig, SlidingMode(output_limit_V=10.0), scenario).signals
    assert not np.array_equal(clean.u_V, noisy.u_V)  # it sees the sensor, not the shaft
    assert clean.u_V.abs().max() == pytest.approx(10.0)  # clamped while the torque builds up
    assert noisy.u_V.abs().max() <= 10.0


def test_afsmc_weights_stay_within_their_projection_bound() -> None:
    controller = AdaptiveFuzzySlidingMode(weight_bound_Nm_s2=1e3, adaptation_gain_1_per_s2=1e8)
    scenario = Scenario(
        actuator="prescribed", profile=SineProfile(amplitude_deg=5, frequency_Hz=2, duration_s=1)
    )
    sig = simulate(Rig(), controller, scenario).signals
    assert sig.ctrl_fuzzy_estimate_Nm_s2.abs().max() <= 1e3 * (1 + 1e-12)
