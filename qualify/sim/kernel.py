"""The compiled time loop: measure, control, actuate, record, integrate.

At each control instant t_k = k T the loop

1. **measures**: the rig's sensors read the plant (:mod:`qualify.sim.measure`:
   torque flange through its filter, encoders in whole counts, speed and
   acceleration estimates, current converters); the torque reference is
   evaluated (:mod:`qualify.loads.reference`) on those readings;
2. **controls**: the torque controller runs on the measurement vector;
3. **actuates**: its output waits ``delay`` periods (computation delay),
   becomes the drive's held input (amplifier voltage, or current command)
   under the current limit in force (peak, or continuous once the drive's
   I^2 t model folds it back), and reaches the motor through the
   amplifier's first-order lag; the actuator's servo runs at its own rate
   (an integer divisor of 1/T) on its sensors;
4. **records** the signal row for t_k (true state, readings, inputs applied);
5. **integrates** the plant over [t_k, t_{k+1}] with classical RK4 in
   ``n_sub`` equal substeps; the amplifier's output and a prescribed
   actuator motion are evaluated exactly at every RK4 stage time;
6. stops with a status code if the state is no longer finite or beyond
   physical bounds.
"""

from __future__ import annotations

import math

import numpy as np

from qualify.control.dispatch import torque_controller_step
from qualify.control.interface import (
    M_ACCEL_A,
    M_I_A,
    M_I_Q,
    M_OMEGA_A,
    M_OMEGA_M,
    M_THETA_A,
    M_THETA_M,
    M_TIME,
    M_TORQUE,
    M_TORQUE_REF,
    M_TORQUE_REF_ACCEL,
    M_TORQUE_REF_RATE,
    N_MEASUREMENTS,
)
from qualify.control.servo import N_SERVO_STATES, ServoConstants, servo_step
from qualify.jit import borrowed, jit
from qualify.rig.loading_motor import drive_command
from qualify.rig.plant import (
    ACTUATOR_COUPLED,
    ACTUATOR_PRESCRIBED,
    N_STATES,
    X_IA,
    X_ID,
    X_IQ,
    X_THA,
    X_THM,
    X_WA,
    X_WM,
    X_Z,
    PlantConstants,
    derivatives,
    drive_voltages,
    friction_torque,
)
from qualify.rig.sensors import SensorConstants
from qualify.sim.measure import N_CHAIN, measure
from qualify.sim.signals import (
    N_SIGNALS,
    S_ACCEL_A_EST,
    S_BRISTLE,
    S_CURRENT_LIMIT,
    S_CURRENT_LIMITED,
    S_FRICTION,
    S_I2T_RMS,
    S_I_A,
    S_I_A_MEAS,
    S_I_D,
    S_I_Q,
    S_I_Q_MEAS,
    S_OMEGA_A,
    S_OMEGA_A_EST,
    S_OMEGA_M,
    S_OMEGA_M_EST,
    S_THETA_A,
    S_THETA_A_MEAS,
    S_THETA_CMD,
    S_THETA_M,
    S_THETA_M_MEAS,
    S_TIME,
    S_TORQUE_LOAD,
    S_TORQUE_MEAS,
    S_TORQUE_REF,
    S_U,
    S_U_APPLIED,
    S_V_A,
    S_V_D,
    S_V_Q,
    S_VOLTAGE_LIMITED,
)

STATUS_OK = 0
STATUS_NOT_FINITE = 1  # a state became NaN or infinite
STATUS_OUT_OF_BOUNDS = 2  # a speed or current beyond what any rig could reach
STATUS_BAD_CONTROL = 3  # the torque controller returned NaN or infinity

MAX_SPEED_RAD_S = 1.0e4
MAX_CURRENT_A = 1.0e4
_BOUNDED_STATES = ((X_WM, MAX_SPEED_RAD_S), (X_WA, MAX_SPEED_RAD_S))
_BOUNDED_STATES += ((X_IQ, MAX_CURRENT_A), (X_ID, MAX_CURRENT_A), (X_IA, MAX_CURRENT_A))


@jit
def torque_reference(
    k: int,
    base: np.ndarray,
    gain: np.ndarray,
    measured: bool,
    theta: float,
    omega: float,
    alpha: float,
) -> tuple[float, float, float]:
    """T_r, dT_r/dt, d2T_r/dt2 at sample k (product rule on A(t) + G(t) theta when measured)."""
    if not measured:
        return base[k, 0], base[k, 1], base[k, 2]
    g0, g1, g2 = gain[k, 0], gain[k, 1], gain[k, 2]
    return (
        base[k, 0] + g0 * theta,
        base[k, 1] + g1 * theta + g0 * omega,
        base[k, 2] + g2 * theta + 2.0 * g1 * omega + g0 * alpha,
    )


@jit
def _rk4_substep(
    x, h, qa, qb, qc, v_a, mode, th0, w0, th1, w1, th2, w2, p, f, k1, k2, k3, k4, xs
) -> None:
    """One RK4 step; q-axis input qa, qb, qc at its start, middle and end."""
    n = x.shape[0]
    derivatives(x, qa, v_a, mode, th0, w0, p, f, k1)
    for i in range(n):
        xs[i] = x[i] + 0.5 * h * k1[i]
    derivatives(xs, qb, v_a, mode, th1, w1, p, f, k2)
    for i in range(n):
        xs[i] = x[i] + 0.5 * h * k2[i]
    derivatives(xs, qb, v_a, mode, th1, w1, p, f, k3)
    for i in range(n):
        xs[i] = x[i] + h * k3[i]
    derivatives(xs, qc, v_a, mode, th2, w2, p, f, k4)
    for i in range(n):
        x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


def kernel_workspace(n_diagnostics: int, delay_samples: int) -> np.ndarray:
    """Scratch for :func:`run_kernel`: diagnostics, measurements, the measurement chain,
    servo, the delay line, RK4 stages."""
    size = n_diagnostics + N_MEASUREMENTS + N_CHAIN + N_SERVO_STATES + delay_samples
    return np.zeros(size + 5 * N_STATES)


@jit
def run_kernel(
    p: PlantConstants,
    friction,
    c: SensorConstants,
    s: ServoConstants,
    controller,
    controller_state: np.ndarray,
    mode: int,
    dt: float,
    n_sub: int,
    servo_every: int,
    theta_cmd: np.ndarray,
    reference_base: np.ndarray,
    reference_gain: np.ndarray,
    prescribed_angle: np.ndarray,
    prescribed_speed: np.ndarray,
    noise: np.ndarray,
    x: np.ndarray,
    out: np.ndarray,
    workspace: np.ndarray,
) -> tuple[int, int, int]:
    """Simulate ``out.shape[1]`` control periods; returns (status, step reached, state index).

    ``out`` is (signals + controller diagnostics) x steps: row ``S_*`` holds
    that signal over time, the rows after ``N_SIGNALS`` the diagnostics.

    ``x`` holds the initial state and is advanced in place. ``theta_cmd`` [rad]
    and the torque-reference tables (``reference_gain`` empty for a reference
    that does not use the measured angle) are on the control grid;
    ``prescribed_angle`` and ``prescribed_speed`` hold the actuator's motion
    at every half substep in prescribed mode (empty otherwise); ``noise``
    is the sensors' (channels x steps) noise table, or has no columns.
    ``workspace`` (:func:`kernel_workspace`) is the loop's scratch.

    Called from Python, which owns every array for the whole call: the loop
    borrows them.
    """
    # Borrowed views: numba's reference counting of arrays passed around the
    # loop is atomic and cost a third of each step (docs/performance.md).
    controller_state = borrowed(controller_state)
    theta_cmd = borrowed(theta_cmd)
    reference_base = borrowed(reference_base)
    reference_gain = borrowed(reference_gain)
    prescribed_angle = borrowed(prescribed_angle)
    prescribed_speed = borrowed(prescribed_speed)
    noise = borrowed(noise)
    x = borrowed(x)
    out = borrowed(out)
    workspace = borrowed(workspace)
    n_steps = out.shape[1]
    n_diag = out.shape[0] - N_SIGNALS
    delay = c.delay_samples
    diagnostics = workspace[:n_diag]
    at = n_diag
    meas = workspace[at : at + N_MEASUREMENTS]
    at += N_MEASUREMENTS
    chain = workspace[at : at + N_CHAIN]
    at += N_CHAIN
    servo_state = workspace[at : at + N_SERVO_STATES]
    at += N_SERVO_STATES
    delay_line = workspace[at : at + delay]
    at += delay
    k1 = workspace[at : at + N_STATES]
    k2 = workspace[at + N_STATES : at + 2 * N_STATES]
    k3 = workspace[at + 2 * N_STATES : at + 3 * N_STATES]
    k4 = workspace[at + 3 * N_STATES : at + 4 * N_STATES]
    xs = workspace[at + 4 * N_STATES : at + 5 * N_STATES]
    h = dt / n_sub
    measured_load = reference_gain.shape[0] > 0
    lagging = p.amplifier_tau > 0.0 and not p.current_loop
    lag_half = math.exp(-0.5 * h / p.amplifier_tau) if lagging else 0.0
    thermal_gain = -math.expm1(-dt / p.thermal_tau)
    continuous_squared = p.I_cont * p.I_cont
    thermal = 0.0  # the drive's I^2 t state: i^2 low-passed with the thermal time constant
    amplifier = 0.0  # the amplifier's output voltage (voltage mode with a lag)
    v_a = 0.0
    th0 = w0 = th1 = w1 = th2 = w2 = 0.0

    for k in range(n_steps):
        # 1. measure
        if mode == ACTUATOR_COUPLED:
            th_a = x[X_THA]
            w_a = x[X_WA]
            th_cmd = theta_cmd[k]
        elif mode == ACTUATOR_PRESCRIBED:
            th_a = prescribed_angle[2 * k * n_sub]
            w_a = prescribed_speed[2 * k * n_sub]
            th_cmd = th_a
        else:
            th_a = 0.0
            w_a = 0.0
            th_cmd = 0.0
        torque_true = p.K_s * (x[X_THM] - th_a)
        i_a = x[X_IA] if mode == ACTUATOR_COUPLED else 0.0
        measure(c, chain, k, torque_true, x[X_THM], x[X_WM], th_a, w_a, x[X_IQ], i_a, noise, meas)
        T_r, dT_r, d2T_r = torque_reference(
            k,
            reference_base,
            reference_gain,
            measured_load,
            meas[M_THETA_A],
            meas[M_OMEGA_A],
            meas[M_ACCEL_A],
        )
        meas[M_TIME] = k * dt
        meas[M_TORQUE_REF] = T_r
        meas[M_TORQUE_REF_RATE] = dT_r
        meas[M_TORQUE_REF_ACCEL] = d2T_r

        # 2. control
        u = torque_controller_step(controller, controller_state, meas, diagnostics)
        if not math.isfinite(u):
            return STATUS_BAD_CONTROL, k, -1

        # 3. actuate: the computation delay, the limit in force, the held drive input
        u_applied = u
        if delay > 0:
            slot = k % delay
            u_applied = delay_line[slot]
            delay_line[slot] = u
        current_limit = p.I_max if thermal < continuous_squared else p.I_cont
        command, current_limited, voltage_limited = drive_command(
            u_applied,
            meas[M_OMEGA_M],
            p.k_u,
            p.R,
            p.k_b,
            current_limit,
            p.V_max,
            p.current_loop,
            p.k_ci,
        )
        if not lagging:
            amplifier = command
        if mode == ACTUATOR_COUPLED and k % servo_every == 0:
            v_a = servo_step(s, servo_state, th_cmd, meas[M_THETA_A], meas[M_OMEGA_A], meas[M_I_A])

        # 4. record
        u_q, u_d, _, _ = drive_voltages(x, amplifier, p)
        _, T_f = friction_torque(x, friction)
        out[S_TIME, k] = k * dt
        out[S_THETA_CMD, k] = th_cmd
        out[S_THETA_A, k] = th_a
        out[S_OMEGA_A, k] = w_a
        out[S_THETA_M, k] = x[X_THM]
        out[S_OMEGA_M, k] = x[X_WM]
        out[S_TORQUE_REF, k] = T_r
        out[S_TORQUE_LOAD, k] = torque_true
        out[S_TORQUE_MEAS, k] = meas[M_TORQUE]
        out[S_FRICTION, k] = T_f
        out[S_BRISTLE, k] = x[X_Z]
        out[S_U, k] = u
        out[S_V_Q, k] = u_q
        out[S_V_D, k] = u_d
        out[S_I_Q, k] = x[X_IQ]
        out[S_I_D, k] = x[X_ID]
        out[S_I_A, k] = i_a
        out[S_V_A, k] = v_a
        out[S_THETA_A_MEAS, k] = meas[M_THETA_A]
        out[S_OMEGA_A_EST, k] = meas[M_OMEGA_A]
        out[S_THETA_M_MEAS, k] = meas[M_THETA_M]
        out[S_OMEGA_M_EST, k] = meas[M_OMEGA_M]
        out[S_ACCEL_A_EST, k] = meas[M_ACCEL_A]
        out[S_I_Q_MEAS, k] = meas[M_I_Q]
        out[S_I_A_MEAS, k] = meas[M_I_A]
        out[S_U_APPLIED, k] = u_applied
        out[S_CURRENT_LIMIT, k] = current_limit
        out[S_I2T_RMS, k] = math.sqrt(thermal)
        out[S_CURRENT_LIMITED, k] = 1.0 if current_limited else 0.0
        out[S_VOLTAGE_LIMITED, k] = 1.0 if voltage_limited else 0.0
        for j in range(n_diag):
            out[N_SIGNALS + j, k] = diagnostics[j]

        # 5. integrate over the control period
        thermal += thermal_gain * (meas[M_I_Q] * meas[M_I_Q] - thermal)
        lag = amplifier - command  # the amplifier's distance from its command, decaying
        qa = qb = qc = command
        for j in range(n_sub):
            if mode == ACTUATOR_PRESCRIBED:
                base = 2 * (k * n_sub + j)
                th0, w0 = prescribed_angle[base], prescribed_speed[base]
                th1, w1 = prescribed_angle[base + 1], prescribed_speed[base + 1]
                th2, w2 = prescribed_angle[base + 2], prescribed_speed[base + 2]
            if lagging:
                qa = command + lag
                lag *= lag_half
                qb = command + lag
                lag *= lag_half
                qc = command + lag
            _rk4_substep(
                x,
                h,
                qa,
                qb,
                qc,
                v_a,
                mode,
                th0,
                w0,
                th1,
                w1,
                th2,
                w2,
                p,
                friction,
                k1,
                k2,
                k3,
                k4,
                xs,
            )
        if lagging:
            amplifier = command + lag

        # 6. health check
        for i in range(N_STATES):
            if not math.isfinite(x[i]):
                return STATUS_NOT_FINITE, k, i
        for i, bound in _BOUNDED_STATES:
            if abs(x[i]) > bound:
                return STATUS_OUT_OF_BOUNDS, k, i
    return STATUS_OK, n_steps, -1
