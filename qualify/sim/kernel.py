"""The compiled time loop: sample, control, hold, integrate.

At each control instant t_k = k T the loop

1. forms the measurement vector from the plant state (sensor noise and
   quantisation applied, the actuator's acceleration estimated by a filtered
   difference), evaluates the torque reference (:mod:`qualify.loads.reference`)
   and runs the torque controller, whose output u is held until t_{k+1}
   (zero-order hold);
2. turns u into the drive's held input (amplifier voltage, or current command);
3. runs the actuator's servo at its own rate (an integer divisor of 1/T);
4. records the signal row for t_k (state at t_k, inputs applied from t_k);
5. integrates the plant over [t_k, t_{k+1}] with classical RK4 in ``n_sub``
   equal substeps, the held inputs constant; the prescribed actuator motion
   is sampled at every RK4 stage time (half substeps);
6. stops with a status code if the state is no longer finite or beyond
   physical bounds.
"""

from __future__ import annotations

import math

import numpy as np

from qualify.control.dispatch import torque_controller_step
from qualify.control.interface import (
    M_ACCEL_A,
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
from qualify.rig.loading_motor import amplifier_voltage, clamp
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
from qualify.sim.signals import (
    N_SIGNALS,
    S_BRISTLE,
    S_FRICTION,
    S_I_A,
    S_I_D,
    S_I_Q,
    S_OMEGA_A,
    S_OMEGA_M,
    S_THETA_A,
    S_THETA_CMD,
    S_THETA_M,
    S_TIME,
    S_TORQUE_LOAD,
    S_TORQUE_MEAS,
    S_TORQUE_REF,
    S_U,
    S_V_A,
    S_V_D,
    S_V_Q,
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
def quantize(value: float, quantum: float) -> float:
    """value rounded to the nearest multiple of quantum (unchanged for quantum 0)."""
    if quantum > 0.0:
        return quantum * math.floor(value / quantum + 0.5)
    return value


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
    x, h, q_input, v_a, mode, th0, w0, th1, w1, th2, w2, p, k1, k2, k3, k4, xs
) -> None:
    n = x.shape[0]
    derivatives(x, q_input, v_a, mode, th0, w0, p, k1)
    for i in range(n):
        xs[i] = x[i] + 0.5 * h * k1[i]
    derivatives(xs, q_input, v_a, mode, th1, w1, p, k2)
    for i in range(n):
        xs[i] = x[i] + 0.5 * h * k2[i]
    derivatives(xs, q_input, v_a, mode, th1, w1, p, k3)
    for i in range(n):
        xs[i] = x[i] + h * k3[i]
    derivatives(xs, q_input, v_a, mode, th2, w2, p, k4)
    for i in range(n):
        x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


def kernel_workspace(n_diagnostics: int) -> np.ndarray:
    """Scratch for :func:`run_kernel`: diagnostics, measurements, servo, RK4 stages."""
    return np.zeros(n_diagnostics + N_MEASUREMENTS + N_SERVO_STATES + 5 * N_STATES)


@jit
def run_kernel(
    p: PlantConstants,
    s: ServoConstants,
    controller_kind: int,
    controller_params: np.ndarray,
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
    torque_noise: np.ndarray,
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
    at every half substep in prescribed mode (empty otherwise);
    ``torque_noise`` [Nm] is one sample per step or empty. ``workspace``
    (:func:`kernel_workspace`) is the loop's scratch.

    Called from Python, which owns every array for the whole call: the loop
    borrows them.
    """
    # Borrowed views: numba's reference counting of arrays passed around the
    # loop is atomic and cost a third of each step (docs/performance.md).
    controller_params = borrowed(controller_params)
    controller_state = borrowed(controller_state)
    theta_cmd = borrowed(theta_cmd)
    reference_base = borrowed(reference_base)
    reference_gain = borrowed(reference_gain)
    prescribed_angle = borrowed(prescribed_angle)
    prescribed_speed = borrowed(prescribed_speed)
    torque_noise = borrowed(torque_noise)
    x = borrowed(x)
    out = borrowed(out)
    workspace = borrowed(workspace)
    n_steps = out.shape[1]
    n_diag = out.shape[0] - N_SIGNALS
    diagnostics = workspace[:n_diag]
    meas = workspace[n_diag : n_diag + N_MEASUREMENTS]
    at = n_diag + N_MEASUREMENTS
    servo_state = workspace[at : at + N_SERVO_STATES]
    at += N_SERVO_STATES
    k1 = workspace[at : at + N_STATES]
    k2 = workspace[at + N_STATES : at + 2 * N_STATES]
    k3 = workspace[at + 2 * N_STATES : at + 3 * N_STATES]
    k4 = workspace[at + 3 * N_STATES : at + 4 * N_STATES]
    xs = workspace[at + 4 * N_STATES : at + 5 * N_STATES]
    h = dt / n_sub
    two_pi = 2.0 * math.pi
    motor_quantum = two_pi / p.motor_counts if p.motor_counts > 0.0 else 0.0
    actuator_quantum = two_pi / p.actuator_counts if p.actuator_counts > 0.0 else 0.0
    noisy = torque_noise.shape[0] > 0
    measured_load = reference_gain.shape[0] > 0
    accel_gain = dt / (p.accel_filter_tau + dt)
    accel_estimate = 0.0
    w_a_previous = 0.0
    v_a = 0.0
    th0 = w0 = th1 = w1 = th2 = w2 = 0.0

    for k in range(n_steps):
        # 1. measure and control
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
        torque_meas = torque_true + torque_noise[k] if noisy else torque_true
        torque_meas = quantize(torque_meas, p.torque_resolution)
        th_a_meas = quantize(th_a, actuator_quantum)
        if k > 0:
            accel_estimate += accel_gain * ((w_a - w_a_previous) / dt - accel_estimate)
        w_a_previous = w_a
        T_r, dT_r, d2T_r = torque_reference(
            k, reference_base, reference_gain, measured_load, th_a_meas, w_a, accel_estimate
        )
        meas[M_TIME] = k * dt
        meas[M_TORQUE] = torque_meas
        meas[M_THETA_M] = quantize(x[X_THM], motor_quantum)
        meas[M_OMEGA_M] = x[X_WM]
        meas[M_THETA_A] = th_a_meas
        meas[M_OMEGA_A] = w_a
        meas[M_I_Q] = x[X_IQ]
        meas[M_TORQUE_REF] = T_r
        meas[M_TORQUE_REF_RATE] = dT_r
        meas[M_TORQUE_REF_ACCEL] = d2T_r
        meas[M_ACCEL_A] = accel_estimate
        u = torque_controller_step(
            controller_kind, controller_params, controller_state, meas, diagnostics
        )
        if not math.isfinite(u):
            return STATUS_BAD_CONTROL, k, -1

        # 2. drive input, held over the period
        if p.current_loop:
            q_input = clamp(p.k_ci * u, p.I_max)
        else:
            q_input = amplifier_voltage(u, x[X_WM], p.k_u, p.R, p.k_b, p.I_max, p.V_max)

        # 3. actuator servo
        if mode == ACTUATOR_COUPLED and k % servo_every == 0:
            v_a = servo_step(s, servo_state, th_cmd, th_a_meas, w_a, x[X_IA])

        # 4. record
        u_q, u_d, _, _ = drive_voltages(x, q_input, p)
        _, T_f = friction_torque(x, p)
        out[S_TIME, k] = k * dt
        out[S_THETA_CMD, k] = th_cmd
        out[S_THETA_A, k] = th_a
        out[S_OMEGA_A, k] = w_a
        out[S_THETA_M, k] = x[X_THM]
        out[S_OMEGA_M, k] = x[X_WM]
        out[S_TORQUE_REF, k] = T_r
        out[S_TORQUE_LOAD, k] = torque_true
        out[S_TORQUE_MEAS, k] = torque_meas
        out[S_FRICTION, k] = T_f
        out[S_BRISTLE, k] = x[X_Z]
        out[S_U, k] = u
        out[S_V_Q, k] = u_q
        out[S_V_D, k] = u_d
        out[S_I_Q, k] = x[X_IQ]
        out[S_I_D, k] = x[X_ID]
        out[S_I_A, k] = x[X_IA] if mode == ACTUATOR_COUPLED else 0.0
        out[S_V_A, k] = v_a

        for j in range(n_diag):
            out[N_SIGNALS + j, k] = diagnostics[j]

        # 5. integrate over the control period
        for j in range(n_sub):
            if mode == ACTUATOR_PRESCRIBED:
                base = 2 * (k * n_sub + j)
                th0, w0 = prescribed_angle[base], prescribed_speed[base]
                th1, w1 = prescribed_angle[base + 1], prescribed_speed[base + 1]
                th2, w2 = prescribed_angle[base + 2], prescribed_speed[base + 2]
            _rk4_substep(x, h, q_input, v_a, mode, th0, w0, th1, w1, th2, w2, p, k1, k2, k3, k4, xs)

        # 6. health check
        for i in range(N_STATES):
            if not math.isfinite(x[i]):
                return STATUS_NOT_FINITE, k, i
        for i, bound in _BOUNDED_STATES:
            if abs(x[i]) > bound:
                return STATUS_OUT_OF_BOUNDS, k, i
    return STATUS_OK, n_steps, -1
