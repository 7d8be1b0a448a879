"""The actuator under test's own digital position autopilot (its firmware).

A P-PI cascade with an inner current loop, run at the servo rate:

    rate command    w* = clamp(Kp_p e_th + I_p,   rate limit)     e_th = th_cmd - th
    current command i* = clamp(Kp_v (w* - w) + I_v, current limit)
    motor voltage   v  = clamp(Kp_i (i* - i) + I_i, supply)

Each integral I advances by ``Ki T_s error`` (forward Euler) except while its
output is clamped and the error would drive it further (conditional
integration anti-windup). The servo reads its own sensors: output angle and
speed and motor current.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from qualify.jit import jit
from qualify.numerics import pi_step
from qualify.rig.params import ActuatorUnderTest

N_SERVO_STATES = 3  # integrals of the position, velocity and current loops


class ServoConstants(NamedTuple):
    """Flat constants of the servo as the compiled kernel reads them."""

    T_s: float
    Kp_p: float
    Ki_p: float
    rate_limit: float
    Kp_v: float
    Ki_v: float
    current_limit: float
    Kp_i: float
    Ki_i: float
    supply: float


def servo_constants(actuator: ActuatorUnderTest) -> ServoConstants:
    """Flatten the actuator's servo gains and limits."""
    s = actuator.servo
    return ServoConstants(
        T_s=1.0 / s.sample_rate_Hz,
        Kp_p=s.position_kp_1_per_s,
        Ki_p=s.position_ki_1_per_s2,
        rate_limit=s.rate_limit_rad_s,
        Kp_v=s.velocity_kp_A_s_per_rad,
        Ki_v=s.velocity_ki_A_per_rad,
        current_limit=actuator.current_limit_A,
        Kp_i=s.current_kp_V_per_A,
        Ki_i=s.current_ki_V_per_A_s,
        supply=actuator.supply_voltage_V,
    )


@jit
def _pi_stage(
    error: float, state: np.ndarray, index: int, kp: float, ki: float, T_s: float, limit: float
) -> float:
    out, state[index] = pi_step(error, state[index], kp, ki, T_s, limit)
    return out


@jit
def servo_step(
    s: ServoConstants,
    state: np.ndarray,
    theta_cmd: float,
    theta: float,
    omega: float,
    current: float,
) -> float:
    """One servo sample: the motor voltage [V] to hold until the next one."""
    rate_cmd = _pi_stage(theta_cmd - theta, state, 0, s.Kp_p, s.Ki_p, s.T_s, s.rate_limit)
    current_cmd = _pi_stage(rate_cmd - omega, state, 1, s.Kp_v, s.Ki_v, s.T_s, s.current_limit)
    return _pi_stage(current_cmd - current, state, 2, s.Kp_i, s.Ki_i, s.T_s, s.supply)
