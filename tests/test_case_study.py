"""The seed's case study in numbers: the targets of the torque and position loops."""

from __future__ import annotations

import math

import numpy as np
import pytest

from qualify.control import AdaptiveFuzzySlidingMode, OpenLoop
from qualify.control.nominal import NominalRig
from qualify.rig import Rig
from qualify.studies.case_study import (
    COMPARED,
    CONTROLLERS,
    POSITION_MAX_LIMIT_DEG,
    POSITION_RMS_LIMIT_DEG,
    bandwidth_yield,
    double_ten_bandwidth_Hz,
    mismatched_rig,
    replayed_weights,
    run_case_study,
    surplus_peak_Nm,
    tracking_row,
)


@pytest.fixture(scope="module")
def runs():
    return {name: run_case_study(controller) for name, controller in CONTROLLERS.items()}


@pytest.fixture(scope="module")
def rows(runs):
    return {name: tracking_row(name, result) for name, result in runs.items()}


def test_afsmc_torque_tracking_meets_its_targets(rows) -> None:
    afsmc = rows["AFSMC"]
    assert afsmc.torque_rms_pct <= 1.0
    assert afsmc.torque_max_pct <= 3.0


def test_actuator_tracks_its_command_under_the_load(rows) -> None:
    for row in rows.values():
        assert row.position_rms_deg <= POSITION_RMS_LIMIT_DEG, row
        assert row.position_max_deg <= POSITION_MAX_LIMIT_DEG, row


def test_adaptation_lowers_the_error_by_at_least_70_percent(rows) -> None:
    frozen, adaptive = rows["AFSMC, adaptation frozen"], rows["AFSMC"]
    assert adaptive.torque_rms_pct <= 0.3 * frozen.torque_rms_pct


def test_no_controller_reads_the_plants_state() -> None:
    """4096-count encoders and a noiseless flange: every controller tracks clearly worse than
    with ideal sensing, so each reads the encoders' counts, not the state vector."""
    coarse = Rig.ideal().with_overrides(
        {
            "sensors.motor_encoder.counts_per_rev": 4096.0,
            "sensors.actuator_encoder.counts_per_rev": 4096.0,
            "sensors.speed_estimation.method": "observer",
        }
    )
    for name in ("AFSMC", "SMC", "PID + feedforward"):
        ideal = tracking_row(name, run_case_study(CONTROLLERS[name], Rig.ideal()))
        counted = tracking_row(name, run_case_study(CONTROLLERS[name], coarse))
        assert counted.torque_rms_pct > 10 * ideal.torque_rms_pct, name


def test_weights_learned_on_one_profile_do_not_carry_to_another() -> None:
    """What docs/control.md says of the fuzzy term: it acts as integral action. Frozen after
    the manoeuvre and replayed on a multi-sine, its weights track worse than zero weights;
    adapting on the new profile tracks best."""
    replay = replayed_weights()
    assert replay["adapting"] < replay["zero weights"] < replay["learned on the manoeuvre, frozen"]


def test_fuzzy_estimate_converges_to_the_unknown_part_of_f() -> None:
    """With exact readings (the ideal preset) the fuzzy term learns what the measured part
    of f leaves out (friction, filter lag): the adaptive law's algebra, free of sensor noise."""
    sig = run_case_study(CONTROLLERS["AFSMC"], Rig.ideal()).signals
    n = NominalRig()
    K_s, J = n.stiffness_Nm_per_rad, n.inertia_kg_m2
    accel = np.gradient(sig.omega_a_rad_s.to_numpy(), sig.time_s.to_numpy())
    f_true = (K_s / J) * (sig.torque_load_Nm + sig.friction_Nm) + K_s * (
        accel + n.a * sig.omega_a_rad_s
    )
    unknown = f_true - sig.ctrl_measured_term_Nm_s2
    mismatch = sig.ctrl_fuzzy_estimate_Nm_s2 - unknown

    def relative(lo: float, hi: float) -> float:
        window = (sig.time_s >= lo) & (sig.time_s < hi)
        return float(np.sqrt(np.mean(mismatch[window] ** 2) / np.mean(unknown[window] ** 2)))

    assert relative(0.8, 0.9) > 0.3  # first motion: not learnt yet
    assert relative(5.0, 10.0) < 0.05  # later: within 5 %
    late = sig.time_s >= 5.0
    assert np.corrcoef(sig.ctrl_fuzzy_estimate_Nm_s2[late], unknown[late])[0, 1] > 0.99


def test_controllers_side_by_side(rows) -> None:
    afsmc = rows["AFSMC"].torque_rms_pct
    for name in COMPARED[1:]:
        assert afsmc < rows[name].torque_rms_pct, name


def test_the_seeds_gains_do_not_work_on_this_rig() -> None:
    """lambda K_d = 150 against K_s/J = 23750, and a learning rate of 1e-4: why we retuned."""
    seed_gains = AdaptiveFuzzySlidingMode(
        lambda_1_per_s=15,
        K_d_1_per_s=10,
        switching_gain_Nm_s2=1.5,
        boundary_layer_Nm_s=1.0,
        adaptation_gain_1_per_s2=1e-4,
    )
    assert tracking_row("seed", run_case_study(seed_gains)).torque_rms_pct > 10.0


def test_afsmc_suppresses_the_surplus_torque() -> None:
    uncompensated = surplus_peak_Nm(OpenLoop())
    assert uncompensated > 5.0  # 5.1 Nm of back-emf and viscous drag plus 2.7 Nm friction
    assert 1 - surplus_peak_Nm(CONTROLLERS["AFSMC"]) / uncompensated >= 0.95


@pytest.mark.parametrize("moving", [False, True], ids=["locked", "moving"])
def test_double_ten_bandwidths(moving: bool) -> None:
    pid = double_ten_bandwidth_Hz(CONTROLLERS["PID + feedforward"], moving)
    afsmc = double_ten_bandwidth_Hz(CONTROLLERS["AFSMC"], moving)
    assert 10.0 <= pid <= 25.0  # the published range for PID + feedforward
    assert afsmc >= 4 * pid


@pytest.mark.parametrize("percent", [-10.0, 10.0])
def test_afsmc_double_ten_reaches_50_Hz_off_its_nominal_model(percent: float) -> None:
    assert double_ten_bandwidth_Hz(CONTROLLERS["AFSMC"], rig=mismatched_rig(percent)) >= 50.0


def test_at_50_Nm_the_drives_peak_current_sets_the_bandwidth() -> None:
    """Locked, T_L = K_s theta_m needs k_t i = (K_s - J w^2) theta_m: at 50 Nm the 30 A peak
    allows at most sqrt((K_s + k_t I K_s / 50) / J) / (2 pi) = 51.7 Hz."""
    rig = Rig()
    lm, K_s = rig.loading_motor, rig.shaft.stiffness_Nm_per_rad
    peak = lm.torque_constant_Nm_per_A * lm.current_limit_A
    bound = math.sqrt((K_s + peak * K_s / 50.0) / lm.inertia_kg_m2) / (2 * math.pi)
    reached = double_ten_bandwidth_Hz(CONTROLLERS["AFSMC"], amplitude_Nm=50.0)
    assert 0.9 * bound <= reached <= bound


def test_feedback_alone_is_a_fraction_of_the_bandwidth() -> None:
    """Without the reference's derivatives the AFSMC's bandwidth is its feedback's: the
    double-ten figure is mostly model inversion."""
    feedback = double_ten_bandwidth_Hz(AdaptiveFuzzySlidingMode(reference_feedforward=False))
    assert feedback < 0.25 * double_ten_bandwidth_Hz(CONTROLLERS["AFSMC"])


def test_afsmc_bandwidth_yield_over_model_mismatch() -> None:
    share, lowest = bandwidth_yield(CONTROLLERS["AFSMC"], draws=20)
    assert share == 100.0 and lowest >= 50.0
