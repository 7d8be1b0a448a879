"""Friction: LuGre's Stribeck steady state and pre-sliding stiffness (Canudas de Wit 1995);
Coulomb + viscous in the rig; the rig's choice of model."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from qualify.control import OpenLoop
from qualify.errors import ParameterError
from qualify.profiles import FunctionProfile, SineProfile
from qualify.rig import Rig
from qualify.rig.friction import CoulombViscousFriction, LuGreFriction, lugre
from qualify.rig.params import build_rig
from qualify.sim import Scenario, simulate

FR = Rig.ideal().friction
F_c, F_s, v_s = FR.coulomb_Nm, FR.static_Nm, FR.stribeck_velocity_rad_s
sigma0, sigma1, sigma2 = FR.sigma0_Nm_per_rad, FR.sigma1_Nm_s_per_rad, FR.sigma2_Nm_s_per_rad
PARAMS = (F_c, F_s, v_s, sigma0, sigma1, sigma2)


def stribeck_steady_state(v: float) -> float:
    """Steady-state LuGre friction: g(v) sgn(v) + sigma2 v."""
    return (F_c + (F_s - F_c) * np.exp(-((v / v_s) ** 2))) * np.sign(v) + sigma2 * v


@pytest.mark.parametrize("v_over_vs", [-2.0, 0.3, 0.7, 1.0, 1.5, 2.0, 3.0, 10.0])
def test_component_steady_state_is_the_stribeck_curve(v_over_vs: float) -> None:
    """The model's own functions, integrated at an imposed velocity by an independent solver."""
    v = v_over_vs * v_s
    tau = F_s / (sigma0 * abs(v))  # slowest bristle time constant
    sol = solve_ivp(
        lambda t, z: [lugre(v, z[0], *PARAMS)[0]],
        (0, 30 * tau),
        [0.0],
        method="LSODA",
        rtol=1e-12,
        atol=1e-15,
    )
    _, friction = lugre(v, sol.y[0, -1], *PARAMS)
    assert friction == pytest.approx(stribeck_steady_state(v), rel=1e-3)


def _ramp(speed: float, duration_s: float) -> FunctionProfile:
    return FunctionProfile(lambda t: (speed * t, speed, 0.0), duration_s)


@pytest.mark.parametrize("v_over_vs", [3.0, 5.0, 10.0, 100.0, 1000.0, -1000.0])
def test_rig_sliding_at_constant_speed_settles_on_stribeck_curve(v_over_vs: float) -> None:
    """The loading motor dragged at constant speed through the shaft (prescribed actuator).

    Below ~2.6 v_s steady sliding is unstable here: the Stribeck slope is steeper
    than the motor's damping (k_t k_b / R + B + sigma2 = 4.7 Nm s/rad), so those
    speeds are checked on the component above.
    """
    v = v_over_vs * v_s
    tau = F_s / (sigma0 * abs(v))
    duration = round(max(1.0, 12 * tau), 1)
    scenario = Scenario(actuator="prescribed", profile=_ramp(v, duration))
    result = simulate(Rig.ideal(), OpenLoop(), scenario)
    sig = result.signals.iloc[-1]
    expected = stribeck_steady_state(v)
    assert sig.omega_m_rad_s == pytest.approx(v, rel=1e-4)
    assert sig.friction_Nm == pytest.approx(expected, rel=1e-3)
    # the torque balance of the loading motor, from measured quantities only
    lm = Rig.ideal().loading_motor
    inferred = (
        lm.torque_constant_Nm_per_A * sig.i_q_A
        - lm.viscous_damping_Nm_s_per_rad * sig.omega_m_rad_s
        - sig.torque_load_Nm
    )
    assert inferred == pytest.approx(expected, rel=1e-3)


def test_presliding_small_motion_shows_bristle_stiffness() -> None:
    """Motion of ~1e-5 rad (0.1 % of F_c / sigma0): friction is a spring sigma0 plus damping."""
    motion = SineProfile(amplitude_deg=np.degrees(1e-5), frequency_Hz=1.0, duration_s=3.0)
    sig = simulate(Rig.ideal(), OpenLoop(), Scenario(actuator="prescribed", profile=motion)).signals
    steady = sig[sig.time_s >= 1.0]
    basis = np.column_stack([steady.theta_m_rad, steady.omega_m_rad_s, np.ones(len(steady))])
    (stiffness, damping, _), *_ = np.linalg.lstsq(basis, steady.friction_Nm, rcond=None)
    assert stiffness == pytest.approx(sigma0, rel=0.01)
    assert damping == pytest.approx(sigma1 + sigma2, rel=0.05)
    assert steady.friction_Nm.abs().max() < 0.01 * F_c  # far from breakaway


COULOMB_VISCOUS = Rig.ideal().with_overrides(
    {"friction": {"model": "coulomb_viscous", "viscous_Nm_s_per_rad": 0.05}}
)


@pytest.mark.parametrize("speed", [-2.0, 0.004, 0.02, 0.5, 3.0])
def test_coulomb_viscous_in_the_rig_is_its_formula(speed: float) -> None:
    """Dragged at constant speed: T_f = F_c tanh(v / v_e) + B_f v, no state, and the motor's
    torque balance agrees."""
    fr = COULOMB_VISCOUS.friction
    scenario = Scenario(actuator="prescribed", profile=_ramp(speed, 4.0))  # c / K_s: 0.3 s
    sig = simulate(COULOMB_VISCOUS, OpenLoop(), scenario).signals
    expected = fr.coulomb_Nm * np.tanh(sig.omega_m_rad_s / fr.smoothing_velocity_rad_s)
    expected += fr.viscous_Nm_s_per_rad * sig.omega_m_rad_s
    np.testing.assert_allclose(sig.friction_Nm, expected, rtol=1e-12, atol=1e-14)
    assert (sig.bristle_z_rad == 0.0).all()
    last = sig.iloc[-1]
    assert last.omega_m_rad_s == pytest.approx(speed, rel=1e-4)
    lm = COULOMB_VISCOUS.loading_motor
    inferred = (
        lm.torque_constant_Nm_per_A * last.i_q_A
        - lm.viscous_damping_Nm_s_per_rad * last.omega_m_rad_s
        - last.torque_load_Nm
    )
    assert inferred == pytest.approx(last.friction_Nm, rel=1e-3)


def test_the_rig_chooses_its_friction_model() -> None:
    assert isinstance(Rig().friction, LuGreFriction)  # a group without `model` is LuGre
    assert build_rig({"friction": {"coulomb_Nm": 2.0}}).friction.coulomb_Nm == 2.0
    switched = Rig().with_overrides({"friction.model": "coulomb_viscous"})
    assert switched.friction == CoulombViscousFriction()  # its own defaults, not LuGre's keys
    assert switched.with_overrides({"friction.model": "lugre"}) == Rig()
    with pytest.raises(ParameterError, match=r"friction\.model: unknown friction model, "):
        build_rig({"friction": {"model": "dahl"}})
    with pytest.raises(
        ParameterError,
        match=r"friction\.sigma0_Nm_per_rad: unknown key .*\(not a parameter of model 'coulomb_",
    ):
        build_rig({"friction": {"model": "coulomb_viscous", "sigma0_Nm_per_rad": 1.0}})
