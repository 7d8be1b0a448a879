"""Generate the shipped recorded-style profiles and the fin's hinge-moment table.

    .venv/bin/python scripts/make_profiles.py

Deterministic (fixed seeds): rerunning rewrites the same files. The profiles
stand in for flight-test recordings: 200 Hz logs of the autopilot's fin
command with Mach number, altitude and angle of attack; the table is a
slender-fin estimate of the normal force and its centre of pressure.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parent.parent
RATE_HZ = 200.0


def smooth_command(rng: np.random.Generator, t: np.ndarray, amplitude_deg: float) -> np.ndarray:
    """Band-limited random deflections (0.15-2.5 Hz), faded in and out, peak = amplitude."""
    frequencies = np.geomspace(0.15, 2.5, 9)
    signal = np.zeros_like(t)
    for f in frequencies:
        signal += (
            rng.normal() / math.sqrt(f) * np.sin(2 * math.pi * f * t + rng.uniform(0, 2 * math.pi))
        )
    fade = np.clip(t / 0.8, 0, 1) ** 2 * np.clip((t[-1] - t) / 0.8, 0, 1) ** 2
    signal *= fade
    return amplitude_deg * signal / np.max(np.abs(signal))


def flight_profile(
    seed: int,
    duration_s: float,
    mach: tuple[float, float],
    altitude_m: tuple[float, float],
    amplitude_deg: float,
) -> pd.DataFrame:
    """One recorded-style profile: time, command, Mach, altitude, angle of attack."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration_s + 0.5 / RATE_HZ, 1.0 / RATE_HZ)
    command = smooth_command(rng, t, amplitude_deg)
    progress = 0.5 - 0.5 * np.cos(math.pi * t / duration_s)  # smooth start and end
    return pd.DataFrame(
        {
            "time_s": np.round(t, 6),
            "theta_cmd_deg": np.round(command, 5),
            "mach": np.round(mach[0] + (mach[1] - mach[0]) * progress, 5),
            "altitude_m": np.round(altitude_m[0] + (altitude_m[1] - altitude_m[0]) * progress, 2),
            # the vehicle trims with an angle of attack of about a third of the fin angle
            "alpha_deg": np.round(-0.35 * np.convolve(command, np.ones(21) / 21, "same"), 5),
        }
    )


def normal_force_slope_per_rad(mach: float, aspect_ratio: float = 1.5) -> float:
    """C_N,alpha of a low-aspect-ratio fin: Helmbold (subsonic), Ackeret (supersonic)."""
    if mach <= 0.95:
        beta2 = 1 - mach**2
        return 2 * math.pi * aspect_ratio / (2 + math.sqrt(4 + aspect_ratio**2 * beta2))
    if mach >= 1.1:
        return 4 / math.sqrt(mach**2 - 1)
    low, high = normal_force_slope_per_rad(0.95), normal_force_slope_per_rad(1.1)
    return low + (high - low) * (mach - 0.95) / 0.15  # transonic: bridged linearly


def hinge_table() -> pd.DataFrame:
    """C_N and x_cp/c over Mach and local angle; cp moves aft from 0.25 c to 0.45 c."""
    rows = []
    for mach in [0.5, 0.8, 0.95, 1.1, 1.5, 2.0, 2.5, 3.0]:
        slope = normal_force_slope_per_rad(mach)
        x_cp0 = 0.25 if mach <= 0.95 else min(0.45, 0.25 + 0.2 * (mach - 0.95) / 0.55)
        for angle_deg in range(-20, 21, 4):
            a = math.radians(angle_deg)
            normal = slope * a + 1.2 * a * abs(a)  # linear lift plus cross-flow
            x_cp = x_cp0 + 0.04 * abs(a) / math.radians(20)
            rows.append((mach, angle_deg, round(normal, 6), round(x_cp, 6)))
    return pd.DataFrame(
        rows, columns=["mach", "local_angle_deg", "normal_force_coeff", "center_of_pressure_frac"]
    )


def main() -> None:
    """Write profiles/*.csv and tables/fin_hinge_moment.csv."""
    outputs = {
        ROOT / "profiles" / "intercept_climb.csv": flight_profile(
            seed=20261213,
            duration_s=12.0,
            mach=(1.2, 2.5),
            altitude_m=(4000.0, 9000.0),
            amplitude_deg=7.0,
        ),
        ROOT / "profiles" / "terminal_dive.csv": flight_profile(
            seed=7,
            duration_s=10.0,
            mach=(0.9, 1.6),
            altitude_m=(6000.0, 500.0),
            amplitude_deg=6.0,
        ),
        ROOT / "tables" / "fin_hinge_moment.csv": hinge_table(),
    }
    for path, frame in outputs.items():
        path.parent.mkdir(parents=True, exist_ok=True)
        frame.to_csv(path, index=False, lineterminator="\n")
        print(f"wrote {path.relative_to(ROOT)} ({len(frame)} rows)")


if __name__ == "__main__":
    main()
