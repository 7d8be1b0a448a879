"""Flight profiles: analytic derivatives, shapes, and recorded CSV files read back."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from qualify.profiles import (
    ChirpProfile,
    ManoeuvreProfile,
    MultiSineProfile,
    ProfileError,
    RecordedProfile,
    SineComponent,
    SineProfile,
    StepProfile,
    StepSequenceProfile,
    TrapezoidProfile,
)

ROOT = Path(__file__).resolve().parent.parent
SMOOTH = [
    SineProfile(amplitude_deg=5, frequency_Hz=3, phase_deg=30, offset_deg=1),
    MultiSineProfile(
        components=[
            SineComponent(amplitude_deg=2, frequency_Hz=1),
            SineComponent(amplitude_deg=1, frequency_Hz=7),
        ]
    ),
    ChirpProfile(amplitude_deg=2, start_frequency_Hz=0.5, end_frequency_Hz=20, sweep="linear"),
    ChirpProfile(amplitude_deg=2, start_frequency_Hz=0.5, end_frequency_Hz=20, sweep="log"),
    ManoeuvreProfile(),
]


@pytest.mark.parametrize("profile", SMOOTH, ids=lambda p: p.type + getattr(p, "sweep", ""))
def test_rate_and_acceleration_are_the_derivatives_of_the_angle(profile) -> None:
    t = np.linspace(0.0, profile.duration_s, 200_001)
    angle, rate, accel = profile.command(t)
    h = t[1] - t[0]
    assert np.allclose(np.gradient(angle, h)[1:-1], rate[1:-1], atol=1e-4 * np.abs(rate).max())
    assert np.allclose(np.gradient(rate, h)[1:-1], accel[1:-1], atol=2e-3 * np.abs(accel).max())


def test_chirp_sweeps_between_its_frequencies() -> None:
    for sweep in ("linear", "log"):
        chirp = ChirpProfile(
            amplitude_deg=1, start_frequency_Hz=1, end_frequency_Hz=10, sweep=sweep
        )
        t = np.array([0.0, chirp.duration_s])
        _, rate, _ = chirp.command(t)
        # rate = A cos(phi) phi', and phi(0) = 0: instantaneous frequency at the start
        assert rate[0] / np.radians(1) / (2 * np.pi) == pytest.approx(1.0)


@pytest.mark.parametrize("sweep", ["linear", "log"])
def test_chirp_reaches_its_end_frequency(sweep) -> None:
    """The instantaneous frequency near the end, measured from the angle's zero crossings,
    is the closed form's f(t) = f0 + (f1 - f0) t / T or f0 (f1 / f0)^(t / T), reaching f1 at
    T; and the angle and rate at T are those of the closed-form phase 2 pi N, N the cycles
    swept: (f0 + f1) T / 2 linear, (f1 - f0) T / ln(f1 / f0) logarithmic."""
    f0, f1, T, A = 1.0, 10.0, 10.0, np.radians(1)
    chirp = ChirpProfile(
        amplitude_deg=1, start_frequency_Hz=f0, end_frequency_Hz=f1, duration_s=T, sweep=sweep
    )
    t = np.linspace(T - 0.5, T, 500_001)
    angle, _, _ = chirp.command(t)
    i = np.flatnonzero(np.sign(angle[:-1]) != np.sign(angle[1:]))
    crossings = t[i] - angle[i] * (t[i + 1] - t[i]) / (angle[i + 1] - angle[i])
    middle = 0.5 * (crossings[1:] + crossings[:-1])
    measured = 0.5 / np.diff(crossings)  # two zero crossings a period
    if sweep == "linear":
        expected, cycles = f0 + (f1 - f0) * middle / T, 0.5 * (f0 + f1) * T
    else:
        expected, cycles = f0 * (f1 / f0) ** (middle / T), (f1 - f0) * T / np.log(f1 / f0)
    assert measured == pytest.approx(expected, rel=2e-3)
    assert measured[-1] == pytest.approx(f1, rel=1e-2)  # the last half period ends at T
    end_angle, end_rate, _ = chirp.command(np.array([T]))
    phase = 2 * np.pi * cycles
    assert end_angle[0] == pytest.approx(A * np.sin(phase), abs=1e-9)
    assert end_rate[0] == pytest.approx(A * np.cos(phase) * 2 * np.pi * f1, rel=1e-9, abs=1e-9)


def test_manoeuvre_passes_its_waypoints_smoothly() -> None:
    profile = ManoeuvreProfile()
    times = np.array([w.time_s for w in profile.waypoints])
    angle, rate, accel = profile.command(times)
    assert np.allclose(np.degrees(angle), [w.angle_deg for w in profile.waypoints], atol=1e-12)
    assert np.allclose(rate, 0.0) and np.allclose(accel, 0.0, atol=1e-9)
    t = np.linspace(0, 10, 100_001)
    angle, rate, _ = profile.command(t)
    assert np.degrees(np.abs(angle)).max() == pytest.approx(8.0, abs=1e-9)
    moving = np.sign(rate[np.abs(rate) > 1e-9])
    assert np.count_nonzero(np.diff(moving)) == 4  # four reversals of the deflection


def test_step_like_profiles() -> None:
    t = np.array([0.0, 0.099, 0.1, 1.5, 2.5, 10.0])
    angle, rate, accel = StepProfile(amplitude_deg=2, step_time_s=0.1).command(t)
    assert np.allclose(np.degrees(angle), [0, 0, 2, 2, 2, 2]) and not rate.any() and not accel.any()
    angle, _, _ = StepSequenceProfile(levels_deg=[1, -2, 3], dwell_s=1.0).command(t)
    assert np.allclose(np.degrees(angle), [1, 1, 1, -2, 3, 3])
    trapezoid = TrapezoidProfile(amplitude_deg=4, start_s=0.5, ramp_s=1.0, hold_s=1.0)
    angle, rate, _ = trapezoid.command(np.array([0.5, 1.0, 2.0, 3.0, 4.0]))
    assert np.allclose(np.degrees(angle), [0, 2, 4, 2, 0])
    assert np.allclose(np.degrees(rate), [4, 4, 0, -4, 0])


def _write(tmp_path: Path, text: str, name: str = "p.csv") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_recorded_profile_resamples_smoothly(tmp_path: Path) -> None:
    """Samples of a known function at 200 Hz read back, resampled at 10 kHz with derivatives."""
    t = np.arange(0, 4.0001, 0.005)
    angle_deg = 5 * np.sin(2 * np.pi * 0.8 * t)
    lines = ["time_s,theta_cmd_deg,mach,altitude_m,alpha_deg"]
    lines += [
        f"{a:.6f},{b:.9f},{1.5 + 0.1 * a:.6f},{5000 - 100 * a:.3f},1.0"
        for a, b in zip(t, angle_deg, strict=True)
    ]
    profile = RecordedProfile(file=_write(tmp_path, "\n".join(lines))).load()
    fine = np.linspace(0.5, 3.5, 30_001)
    angle, rate, accel = profile.command(fine)
    w, a = 2 * np.pi * 0.8, np.radians(5)
    assert np.allclose(angle, a * np.sin(w * fine), atol=1e-7)
    assert np.allclose(rate, a * w * np.cos(w * fine), atol=1e-5)
    assert np.allclose(accel, -a * w * w * np.sin(w * fine), atol=2e-3)
    conditions = profile.conditions(fine)
    assert np.allclose(conditions.mach, 1.5 + 0.1 * fine)
    assert np.allclose(conditions.altitude_m, 5000 - 100 * fine)
    assert np.allclose(conditions.alpha_rad, np.radians(1.0))
    assert conditions.airspeed_m_s is None
    assert profile.duration_s == pytest.approx(4.0)


def test_recorded_profile_without_flight_channels_uses_defaults(tmp_path: Path) -> None:
    path = _write(tmp_path, "time_ms,theta_cmd_rad\n0,0\n10,0.01\n20,0.02\n30,0.03\n")
    profile = RecordedProfile(file=path, flight={"airspeed_m_s": 250.0, "altitude_m": 1000.0})
    conditions = profile.conditions(np.array([0.0, 0.01]))
    assert conditions.mach is None and np.allclose(conditions.airspeed_m_s, 250.0)
    assert profile.duration_s == pytest.approx(0.03)
    assert profile.command(np.array([0.015]))[0][0] == pytest.approx(0.015)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("time_s,angle_deg\n0,1\n", r"missing column theta_cmd_deg or theta_cmd_rad"),
        ("time_s,theta_cmd_mrad\n0,1\n", r"column 'theta_cmd_mrad': unknown unit 'mrad'"),
        ("time_s,theta_cmd\n0,1\n", r"column 'theta_cmd': unknown unit '\(none\)'"),
        ("time,theta_cmd_deg\n0,1\n", r"column 'time': unknown unit"),
        (
            "time_s,theta_cmd_deg\n0,0\n0.1,1\n0.1,2\n0.3,1\n0.4,0\n",
            r"p\.csv:4: time must increase",
        ),
        (
            "time_s,theta_cmd_deg\n0,0\n0.1,nan\n0.2,1\n0.3,0\n",
            r"p\.csv:3: column 'theta_cmd_deg': expected a finite",
        ),
        ("time_s,theta_cmd_deg\n0,0\n0.1,x\n0.2,1\n0.3,0\n", r"p\.csv:3: .* got 'x'"),
        ("time_s,theta_cmd_deg\n0,0\n0.1,1\n0.2,1\n5.0,0\n5.1,0\n", r"p\.csv:5: gap of 4\.8 s"),
        ("time_s,theta_cmd_deg\n0,0\n0.1,1\n", r"at least 4 samples"),
        ("time_s,theta_cmd_deg,mach,airspeed_m_s\n0,0,1,1\n", r"only one of the columns mach"),
        ("time_s,theta_cmd_deg,theta_cmd_rad\n0,0,0\n", r"both give theta_cmd"),
    ],
)
def test_malformed_recorded_profiles_are_reported_with_file_and_line(
    tmp_path: Path, text: str, message: str
) -> None:
    with pytest.raises(ProfileError, match=message):
        RecordedProfile(file=_write(tmp_path, text)).load()


def test_missing_profile_file_is_named(tmp_path: Path) -> None:
    with pytest.raises(ProfileError, match=r"nowhere\.csv: profile file not found"):
        RecordedProfile(file=tmp_path / "nowhere.csv").load()


@pytest.mark.parametrize("name", ["intercept_climb.csv", "terminal_dive.csv"])
def test_shipped_profiles_load(name: str) -> None:
    profile = RecordedProfile(file=ROOT / "profiles" / name).load()
    t = np.linspace(0, profile.duration_s, 1001)
    angle, _, _ = profile.command(t)
    assert 5.0 < np.degrees(np.abs(angle)).max() < 8.0
    assert profile.conditions(t).mach.min() > 0.5


def test_a_synthetic_profile_on_the_control_grid_is_its_command_computed_once() -> None:
    dt = 1e-4
    t = np.arange(100_000) * dt
    manoeuvre = ManoeuvreProfile()
    table = manoeuvre.command_on_grid(t.size, dt)
    for cached, computed in zip(table, manoeuvre.command(t), strict=True):
        assert np.array_equal(cached, computed) and not cached.flags.writeable
    assert ManoeuvreProfile().command_on_grid(t.size, dt)[0] is table[0]  # equal fields: shared
    scaled = ManoeuvreProfile(scale=0.5).command_on_grid(t.size, dt)
    assert np.array_equal(scaled[0], 0.5 * table[0])
    with pytest.raises(ValueError, match="read-only"):
        table[0][0] = 1.0
