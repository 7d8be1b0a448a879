"""The International Standard Atmosphere (ISA 1976), from -500 m to 32 km geopotential altitude.

Layers: troposphere (lapse -6.5 K/km to 11 km), tropopause (isothermal
216.65 K to 20 km), lower stratosphere (+1 K/km to 32 km).
"""

from __future__ import annotations

import numpy as np

G0 = 9.80665  # m/s^2
R_AIR = 287.05287  # J/(kg K)
GAMMA = 1.4
T0, P0 = 288.15, 101_325.0
T11, P11 = 216.65, 22_632.06
P20 = 5_474.889
ALTITUDE_RANGE_M = (-500.0, 32_000.0)


def temperature_pressure(altitude_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Static temperature [K] and pressure [Pa] at geopotential altitude [m]."""
    h = np.asarray(altitude_m, dtype=float)
    if np.any(h < ALTITUDE_RANGE_M[0]) or np.any(h > ALTITUDE_RANGE_M[1]):
        raise ValueError(f"ISA altitude outside {ALTITUDE_RANGE_M} m")
    troposphere = h <= 11_000.0
    stratosphere = h > 20_000.0
    T = np.where(troposphere, T0 - 0.0065 * h, T11)
    T = np.where(stratosphere, T11 + 0.001 * (h - 20_000.0), T)
    p_tropo = P0 * (T / T0) ** (G0 / (0.0065 * R_AIR))
    p_pause = P11 * np.exp(-G0 * (h - 11_000.0) / (R_AIR * T11))
    p_strato = P20 * (T / T11) ** (-G0 / (0.001 * R_AIR))
    p = np.where(troposphere, p_tropo, np.where(stratosphere, p_strato, p_pause))
    return T, p


def density(altitude_m: np.ndarray) -> np.ndarray:
    """Air density [kg/m^3]."""
    T, p = temperature_pressure(altitude_m)
    return p / (R_AIR * T)


def speed_of_sound(altitude_m: np.ndarray) -> np.ndarray:
    """Speed of sound [m/s]."""
    T, _ = temperature_pressure(altitude_m)
    return np.sqrt(GAMMA * R_AIR * T)
