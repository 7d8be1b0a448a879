"""Load calculators: ISA atmosphere, sign conventions, hinge moments, reference derivatives."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from qualify.control import OpenLoop
from qualify.errors import ParameterError
from qualify.loads import (
    HingeMomentLoad,
    HingeTable,
    LinearHingeCoefficients,
    LoadError,
    ProportionalLoad,
    load_reference,
)
from qualify.loads.atmosphere import density, speed_of_sound, temperature_pressure
from qualify.loads.calculators import dynamic_pressure
from qualify.profiles import (
    ConstantFlight,
    FlightConditions,
    ManoeuvreProfile,
    RecordedProfile,
    SineProfile,
)
from qualify.rig import Rig
from qualify.sim import Scenario, simulate

ROOT = Path(__file__).resolve().parent.parent
DT = 1e-4


@pytest.mark.parametrize(
    ("altitude_m", "temperature_K", "pressure_Pa", "density_kg_m3"),
    [  # ICAO standard atmosphere tables (geopotential altitude)
        (0.0, 288.15, 101_325.0, 1.2250),
        (5_000.0, 255.65, 54_019.9, 0.73612),
        (11_000.0, 216.65, 22_632.1, 0.36391),
        (15_000.0, 216.65, 12_044.6, 0.19367),
        (25_000.0, 221.65, 2_511.0, 0.039466),
    ],
)
def test_isa_matches_the_standard_tables(
    altitude_m: float, temperature_K: float, pressure_Pa: float, density_kg_m3: float
) -> None:
    T, p = temperature_pressure(np.array([altitude_m]))
    assert T[0] == pytest.approx(temperature_K, abs=0.01)
    assert p[0] == pytest.approx(pressure_Pa, rel=2e-4)
    assert density(np.array([altitude_m]))[0] == pytest.approx(density_kg_m3, rel=3e-4)


def test_dynamic_pressure_from_mach_equals_that_from_airspeed() -> None:
    h = np.array([0.0, 3000.0, 9000.0, 20000.0])
    mach = np.array([0.5, 0.9, 2.0, 3.0])
    airspeed = mach * speed_of_sound(h)
    q_mach = dynamic_pressure(FlightConditions(altitude_m=h, alpha_rad=0 * h, mach=mach))
    q_speed = dynamic_pressure(
        FlightConditions(altitude_m=h, alpha_rad=0 * h, airspeed_m_s=airspeed)
    )
    assert np.allclose(q_mach, q_speed, rtol=1e-12)


def test_proportional_load_opposes_deflection_with_exact_derivatives() -> None:
    profile = SineProfile(amplitude_deg=5, frequency_Hz=2)
    t = np.arange(0, 1, DT)
    reference = load_reference(ProportionalLoad(gradient_Nm_per_deg=10), profile, t, DT)
    angle, rate, accel = profile.command(t)
    C = 10 / np.radians(1)
    assert np.allclose(
        reference.base, np.column_stack([-C * angle, -C * rate, -C * accel]), atol=1e-9
    )
    assert reference.base[np.argmax(angle), 0] < 0  # positive deflection, negative (opposing) load


def test_linear_hinge_moment_is_q_S_c_Ch() -> None:
    flight = ConstantFlight(mach=2.0, altitude_m=5000.0, alpha_deg=3.0)
    profile = SineProfile(amplitude_deg=4, frequency_Hz=1, flight=flight)
    load = HingeMomentLoad(
        coefficients=LinearHingeCoefficients(
            C_h0=0.001, C_h_alpha_per_deg=-0.004, C_h_delta_per_deg=-0.008
        )
    )
    t = np.arange(0, 1, DT)
    T_r = load_reference(load, profile, t, DT).base[:, 0]
    q = 0.7 * 54_019.9 * 2.0**2  # (gamma/2) p M^2 at 5 km (ICAO table)
    delta_deg = np.degrees(profile.command(t)[0])
    expected = q * 0.025 * 0.18 * (0.001 - 0.004 * 3.0 - 0.008 * delta_deg)
    assert np.allclose(T_r, expected, rtol=2e-4)


def test_table_hinge_moment_and_its_derivatives() -> None:
    load = HingeMomentLoad(coefficients=HingeTable(file=ROOT / "tables" / "fin_hinge_moment.csv"))
    profile = RecordedProfile(file=ROOT / "profiles" / "intercept_climb.csv")
    t = np.arange(0, profile.duration_s, DT)
    base = load_reference(load, profile, t, DT).base
    # the derivatives are those of the reference itself (checked by differencing it)
    inner = slice(1000, -1000)
    assert np.allclose(
        np.gradient(base[:, 0], DT)[inner], base[inner, 1], atol=2e-3 * np.abs(base[:, 1]).max()
    )
    assert np.allclose(
        np.gradient(base[:, 1], DT)[inner], base[inner, 2], atol=2e-2 * np.abs(base[:, 2]).max()
    )
    # at a grid point the table gives C_h = C_N (x_hinge - x_cp): Mach 2, local angle 8 deg
    conditions = FlightConditions(
        altitude_m=np.array([5000.0]), alpha_rad=np.array([0.0]), mach=np.array([2.0])
    )
    moment, _, _ = load.moment(conditions, np.radians([8.0]))
    row = (
        __import__("pandas")
        .read_csv(ROOT / "tables" / "fin_hinge_moment.csv")
        .query("mach == 2.0 and local_angle_deg == 8")
    )
    c_h = row.normal_force_coeff.iloc[0] * (0.35 - row.center_of_pressure_frac.iloc[0])
    assert moment[0] == pytest.approx(0.7 * 54_019.9 * 4.0 * 0.025 * 0.18 * c_h, rel=2e-4)


def test_table_load_needs_the_commanded_angle() -> None:
    load = HingeMomentLoad(
        coefficients=HingeTable(file=ROOT / "tables" / "fin_hinge_moment.csv"),
        angle_source="measured",
    )
    with pytest.raises(LoadError, match="angle_source"):
        load_reference(load, SineProfile(), np.arange(0, 0.1, DT), DT)


def test_missing_table_is_named(tmp_path: Path) -> None:
    load = HingeMomentLoad(coefficients=HingeTable(file=tmp_path / "none.csv"))
    with pytest.raises(LoadError, match=r"none\.csv: hinge-moment table not found"):
        load_reference(load, SineProfile(), np.arange(0, 0.1, DT), DT)


def test_measured_angle_load_follows_the_actual_deflection() -> None:
    """With a coupled actuator the load computed in the loop uses the measured angle."""
    profile = ManoeuvreProfile()
    load = ProportionalLoad(gradient_Nm_per_deg=10, angle_source="measured")
    sig = simulate(
        Rig.ideal(), OpenLoop(), Scenario(duration_s=3.0, profile=profile, load=load)
    ).signals
    C = 10 / np.radians(1)
    assert np.allclose(sig.torque_ref_Nm, -C * sig.theta_a_rad, rtol=0, atol=1e-9)
    commanded = -C * sig.theta_cmd_rad
    assert np.abs(sig.torque_ref_Nm - commanded).max() > 0.5  # the servo lags: they differ


def test_load_without_profile_is_rejected() -> None:
    with pytest.raises(ParameterError, match="needs a profile"):
        simulate(
            Rig.ideal(),
            OpenLoop(),
            Scenario(duration_s=0.1, actuator="locked", load=ProportionalLoad()),
        )
