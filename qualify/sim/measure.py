"""The measure stage of the time loop: the rig's sensors read the plant once a period.

Everything a torque controller or the actuator's servo reads passes through
here (:mod:`qualify.rig.sensors` holds the sensor models); the stage writes
the measurement vector of :mod:`qualify.control.interface`. Its state lives
in one array, laid out below.
"""

from __future__ import annotations

import numpy as np

from qualify.control.interface import (
    M_ACCEL_A,
    M_I_A,
    M_I_Q,
    M_OMEGA_A,
    M_OMEGA_M,
    M_THETA_A,
    M_THETA_M,
    M_TORQUE,
)
from qualify.jit import jit
from qualify.rig.sensors import (
    SensorConstants,
    encoder_angle,
    quantize,
    speed_estimate,
    start_speed_estimate,
    torque_filter_step,
)

# --- state of the chain ---------------------------------------------------------
C_TORQUE = 0  # read-out filter: output, its rate, previous input
C_MOTOR = 3  # motor-side speed estimator (two slots)
C_ACTUATOR = 5  # actuator-side speed estimator (two slots)
C_ACCEL = 7  # actuator acceleration estimate
C_SPEED_PREVIOUS = 8  # previous actuator speed estimate
N_CHAIN = 9

# --- noise channels (rows of the pre-drawn noise table) ---------------------------
NOISE_TORQUE, NOISE_MOTOR_CURRENT, NOISE_ACTUATOR_CURRENT = range(3)
N_NOISE = 3


@jit
def measure(
    c: SensorConstants,
    chain: np.ndarray,
    k: int,
    torque: float,
    theta_m: float,
    omega_m: float,
    theta_a: float,
    omega_a: float,
    i_q: float,
    i_a: float,
    noise: np.ndarray,
    meas: np.ndarray,
) -> None:
    """Read the true quantities at sample k into ``meas`` (the chain starts at rest at k = 0).

    ``noise`` is the (N_NOISE, steps) table of unit-scaled draws times each
    channel's standard deviation, or has no columns when all are zero.
    """
    flange = c.torque_scale * torque + c.torque_offset
    theta_m_counted = encoder_angle(theta_m, c.motor_quantum)
    theta_a_counted = encoder_angle(theta_a, c.actuator_quantum)
    if k == 0:
        chain[C_TORQUE] = flange
        chain[C_TORQUE + 1] = 0.0
        chain[C_TORQUE + 2] = flange
        start_speed_estimate(chain, C_MOTOR, theta_m_counted)
        start_speed_estimate(chain, C_ACTUATOR, theta_a_counted)
        reading = flange
    else:
        reading = torque_filter_step(c, chain, C_TORQUE, flange)
    omega_m_est = speed_estimate(c, chain, C_MOTOR, theta_m_counted, omega_m)
    omega_a_est = speed_estimate(c, chain, C_ACTUATOR, theta_a_counted, omega_a)
    if k > 0:
        raw = (omega_a_est - chain[C_SPEED_PREVIOUS]) / c.period_s
        chain[C_ACCEL] += c.accel_gain * (raw - chain[C_ACCEL])
    chain[C_SPEED_PREVIOUS] = omega_a_est
    if noise.shape[1] > 0:
        reading += noise[NOISE_TORQUE, k]
        i_q += noise[NOISE_MOTOR_CURRENT, k]
        i_a += noise[NOISE_ACTUATOR_CURRENT, k]
    meas[M_TORQUE] = quantize(reading, c.torque_resolution)
    meas[M_THETA_M] = theta_m_counted
    meas[M_OMEGA_M] = omega_m_est
    meas[M_THETA_A] = theta_a_counted
    meas[M_OMEGA_A] = omega_a_est
    meas[M_ACCEL_A] = chain[C_ACCEL]
    meas[M_I_Q] = quantize(i_q, c.current_resolution)
    meas[M_I_A] = quantize(i_a, c.current_resolution)
