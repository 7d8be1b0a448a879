"""The rig's measurement chain: what the controllers and the actuator's servo can read.

Each sensor is a compiled function of the true quantity and its own state;
the time loop's measure stage (:mod:`qualify.sim.measure`) calls them once a
control period. Models (parameters in :class:`qualify.rig.params.Sensors`):

- torque flange: T = (1 + gain error) T_L + offset through a second-order
  low-pass (flange and anti-alias filter), then noise and the converter's
  step. The filter is continuous and is advanced exactly over a control
  period with the true torque taken as linear between samples (first-order
  hold): exact for a ramp, stable for any bandwidth, no extra RK4 state.
- encoder: the angle truncated to whole counts (floor, as a counter does).
- speed from counts: a tracking observer (alpha-beta filter with both poles at
  p = exp(-2 pi f T): alpha = 1 - p^2, beta = (1 - p)^2), or the backward
  difference through a first-order low-pass, or the exact speed.
- current converter: noise and quantisation.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.linalg import expm

from qualify.jit import jit
from qualify.rig.params import Rig

SPEED_OBSERVER, SPEED_DIFFERENCE, SPEED_IDEAL = 0, 1, 2
SPEED_METHODS = {"observer": SPEED_OBSERVER, "difference": SPEED_DIFFERENCE, "ideal": SPEED_IDEAL}


class SensorConstants(NamedTuple):
    """Flat constants of the measurement chain at one control period, for the kernel."""

    torque_scale: float  # 1 + gain error
    torque_offset: float  # [Nm]
    torque_filtered: bool
    # exact first-order-hold discretisation of the filter: x+ = F x + G0 u_k + G1 u_k+1
    f11: float
    f12: float
    f21: float
    f22: float
    g0_1: float
    g0_2: float
    g1_1: float
    g1_2: float
    torque_resolution: float  # [Nm]
    motor_quantum: float  # [rad] (0: exact)
    actuator_quantum: float  # [rad]
    speed_method: int
    observer_alpha: float
    observer_beta_over_T: float  # [1/s]
    difference_gain: float  # T / (tau + T)
    accel_gain: float  # T / (tau + T) of the acceleration estimate
    current_resolution: float  # [A]
    delay_samples: int
    period_s: float


def filter_discretisation(
    bandwidth_Hz: float, damping: float, period_s: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """F, G0, G1 of w^2 / (s^2 + 2 zeta w s + w^2) over one period, input linear in between.

    State (y, dy/dt); from the matrix exponential of the system augmented with
    the input and its slope.
    """
    w = 2.0 * math.pi * bandwidth_Hz
    augmented = np.zeros((4, 4))
    augmented[0, 1] = 1.0
    augmented[1, 0], augmented[1, 1], augmented[1, 2] = -w * w, -2.0 * damping * w, w * w
    augmented[2, 3] = 1.0 / period_s
    phi = expm(augmented * period_s)
    F, gamma_u, gamma_slope = phi[:2, :2], phi[:2, 2], phi[:2, 3]
    return F, gamma_u - gamma_slope, gamma_slope


def sensor_constants(rig: Rig, period_s: float) -> SensorConstants:
    """Flatten the rig's sensors for a control period of ``period_s``."""
    s = rig.sensors
    torque = s.torque
    filtered = torque.bandwidth_Hz > 0.0
    F, G0, G1 = np.eye(2), np.zeros(2), np.zeros(2)
    if filtered:
        F, G0, G1 = filter_discretisation(torque.bandwidth_Hz, torque.damping_ratio, period_s)
    pole = math.exp(-2.0 * math.pi * s.speed_estimation.bandwidth_Hz * period_s)
    corner_tau = 1.0 / (2.0 * math.pi * s.speed_estimation.bandwidth_Hz)
    two_pi = 2.0 * math.pi

    def quantum(counts: float) -> float:
        return two_pi / counts if counts > 0.0 else 0.0

    return SensorConstants(
        torque_scale=1.0 + torque.gain_error_pct / 100.0,
        torque_offset=torque.offset_Nm,
        torque_filtered=filtered,
        f11=F[0, 0],
        f12=F[0, 1],
        f21=F[1, 0],
        f22=F[1, 1],
        g0_1=G0[0],
        g0_2=G0[1],
        g1_1=G1[0],
        g1_2=G1[1],
        torque_resolution=torque.resolution_Nm,
        motor_quantum=quantum(s.motor_encoder.counts_per_rev),
        actuator_quantum=quantum(s.actuator_encoder.counts_per_rev),
        speed_method=SPEED_METHODS[s.speed_estimation.method],
        observer_alpha=1.0 - pole * pole,
        observer_beta_over_T=(1.0 - pole) ** 2 / period_s,
        difference_gain=period_s / (corner_tau + period_s),
        accel_gain=period_s / (s.acceleration_filter_time_constant_s + period_s),
        current_resolution=s.current.resolution_A,
        delay_samples=rig.timing.computation_delay_samples,
        period_s=period_s,
    )


@jit
def quantize(value: float, quantum: float) -> float:
    """value rounded to the nearest multiple of quantum (unchanged for quantum 0): a converter."""
    if quantum > 0.0:
        return quantum * math.floor(value / quantum + 0.5)
    return value


@jit
def encoder_angle(angle: float, quantum: float) -> float:
    """The angle an encoder of step ``quantum`` reports: truncated to whole counts."""
    if quantum > 0.0:
        return quantum * math.floor(angle / quantum)
    return angle


@jit
def torque_filter_step(c: SensorConstants, state: np.ndarray, i: int, u_next: float) -> float:
    """Advance the read-out filter (state[i], state[i+1]; previous input state[i+2]) to the
    next sample, whose input is ``u_next``; returns its output there."""
    if not c.torque_filtered:
        state[i] = u_next
        return u_next
    y, dy, u = state[i], state[i + 1], state[i + 2]
    state[i] = c.f11 * y + c.f12 * dy + c.g0_1 * u + c.g1_1 * u_next
    state[i + 1] = c.f21 * y + c.f22 * dy + c.g0_2 * u + c.g1_2 * u_next
    state[i + 2] = u_next
    return state[i]


@jit
def speed_estimate(
    c: SensorConstants, state: np.ndarray, i: int, counted: float, true_speed: float
) -> float:
    """The speed estimate [rad/s] from an encoder's counted angle at this sample.

    Observer: state[i], state[i+1] = angle and speed estimates (predicted over
    the period, corrected by the count's residual); difference: previous
    count and filtered speed. Call :func:`start_speed_estimate` first.
    """
    if c.speed_method == SPEED_OBSERVER:
        predicted = state[i] + c.period_s * state[i + 1]
        residual = counted - predicted
        state[i] = predicted + c.observer_alpha * residual
        state[i + 1] += c.observer_beta_over_T * residual
        return state[i + 1]
    if c.speed_method == SPEED_DIFFERENCE:
        raw = (counted - state[i]) / c.period_s
        state[i] = counted
        state[i + 1] += c.difference_gain * (raw - state[i + 1])
        return state[i + 1]
    return true_speed


@jit
def start_speed_estimate(state: np.ndarray, i: int, counted: float) -> None:
    """Initialise an estimator at rest on its first count."""
    state[i] = counted
    state[i + 1] = 0.0
