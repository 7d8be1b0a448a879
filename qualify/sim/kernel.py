"""The compiled time loop: measure, control, actuate, record, integrate.

Each stage is a compiled function that numba inlines into :func:`run_kernel`
(``qualify.jit.jit``), so the loop reads as its stages and runs as one. At
each control instant t_k = k T the loop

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
4. **records** the signal row for t_k (true state, readings, inputs applied),
   or only the tracking signals' row (``record_tracking_stage``): the
   recording's type picks one, each in a loop compiled for it;
5. **integrates** the plant over [t_k, t_{k+1}] with classical RK4 in
   ``n_sub`` equal substeps; the amplifier's output and a prescribed
   actuator motion are evaluated exactly at every RK4 stage time;
6. stops with a status code if the state is no longer finite or beyond
   physical bounds (:func:`check_state`).

The parts that come in kinds reach the loop as compiled arguments: the
torque controller (:func:`qualify.control.dispatch.controller_argument`) and
the friction model (:func:`qualify.rig.friction.friction_argument`), each
the bundle of the built-in kinds or a plug-in's record; :func:`kernel_for`
picks the compiled loop for them (``docs/extending.md``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba.extending import overload

from qualify.control.dispatch import builtin_controller_step as torque_controller_step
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
from qualify.jit import borrowed, jit, rebound, uncached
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
    T_THETA_A,
    T_THETA_A_MEAS,
    T_THETA_CMD,
    T_TIME,
    T_TORQUE_LOAD,
    T_TORQUE_MEAS,
    T_TORQUE_REF,
    T_U,
)

STATUS_OK = 0
STATUS_NOT_FINITE = 1  # a state became NaN or infinite
STATUS_OUT_OF_BOUNDS = 2  # a speed or current beyond what any rig could reach
STATUS_BAD_CONTROL = 3  # the torque controller returned NaN or infinity

MAX_SPEED_RAD_S = 1.0e4
MAX_CURRENT_A = 1.0e4
_BOUNDED_STATES = ((X_WM, MAX_SPEED_RAD_S), (X_WA, MAX_SPEED_RAD_S))
_BOUNDED_STATES += ((X_IQ, MAX_CURRENT_A), (X_ID, MAX_CURRENT_A), (X_IA, MAX_CURRENT_A))


class LoopSettings(NamedTuple):
    """How the loop runs: actuator mode, control period, RK4 substeps, servo divisor, the
    controller's diagnostics."""

    mode: int  # ACTUATOR_COUPLED, _LOCKED or _PRESCRIBED
    dt: float  # control period [s]
    n_sub: int  # RK4 substeps per control period
    servo_every: int  # control periods per servo sample
    n_diagnostics: int  # the controller's diagnostics (its scratch at the workspace's start)


class AllSignals(NamedTuple):
    """The loop records every signal and the controller's diagnostics (its type says so)."""


class TrackingSignals(NamedTuple):
    """The loop records the TRACKING_SIGNALS alone (its type says so)."""


def records_all(recording: AllSignals | TrackingSignals) -> bool:
    """Whether the loop records every signal (compiled code: a constant of its type)."""
    return isinstance(recording, AllSignals)


@overload(records_all)
def _records_all(recording):
    # The answer is the argument's type, so each recording has its own compiled loop with the
    # other record stage gone: a branch on a value at run time cost 4 % of every step.
    value = getattr(recording, "instance_class", None) is AllSignals

    def implementation(recording):
        return value

    return implementation


class LoopInputs(NamedTuple):
    """The tables that drive a run (the loop borrows them; the caller keeps them alive)."""

    theta_cmd: np.ndarray  # actuator command on the control grid [rad]
    reference_base: np.ndarray  # (steps or 1) x 3: A, dA/dt, d2A/dt2 of T_r = A + G theta
    reference_gain: np.ndarray  # the same for G, or no rows: T_r does not use the angle
    prescribed_angle: np.ndarray  # at every half substep in prescribed mode, else empty
    prescribed_speed: np.ndarray
    noise: np.ndarray  # the sensors' (channels x steps) noise, or no columns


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
def measure_stage(
    k: int,
    settings: LoopSettings,
    p: PlantConstants,
    c: SensorConstants,
    x: np.ndarray,
    theta_cmd: np.ndarray,
    reference_base: np.ndarray,
    reference_gain: np.ndarray,
    prescribed_angle: np.ndarray,
    prescribed_speed: np.ndarray,
    noise: np.ndarray,
    chain: np.ndarray,
    meas: np.ndarray,
) -> tuple[float, float, float, float, float, float]:
    """1. The sensors read the plant into ``meas``, the torque reference on those readings.

    Returns the true actuator angle and speed, its command, the true shaft
    torque, the actuator current and T_r.
    """
    mode = settings.mode
    if mode == ACTUATOR_COUPLED:
        th_a = x[X_THA]
        w_a = x[X_WA]
        th_cmd = theta_cmd[k]
    elif mode == ACTUATOR_PRESCRIBED:
        th_a = prescribed_angle[2 * k * settings.n_sub]
        w_a = prescribed_speed[2 * k * settings.n_sub]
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
        reference_gain.shape[0] > 0,
        meas[M_THETA_A],
        meas[M_OMEGA_A],
        meas[M_ACCEL_A],
    )
    meas[M_TIME] = k * settings.dt
    meas[M_TORQUE_REF] = T_r
    meas[M_TORQUE_REF_RATE] = dT_r
    meas[M_TORQUE_REF_ACCEL] = d2T_r
    return th_a, w_a, th_cmd, torque_true, i_a, T_r


@jit
def actuate_stage(
    k: int,
    u: float,
    settings: LoopSettings,
    p: PlantConstants,
    s: ServoConstants,
    delay_line: np.ndarray,
    thermal: float,
    meas: np.ndarray,
    th_cmd: float,
    servo_state: np.ndarray,
    v_a: float,
) -> tuple[float, float, float, bool, bool, float]:
    """3. The controller's output through the computation delay and the drive's limit in
    force to the drive's held input; the actuator's servo at its own rate.

    Returns the output reaching the drive, the current limit in force, the
    drive's command, which limits clip it, and the servo's motor voltage.
    """
    u_applied = u
    delay = delay_line.shape[0]
    if delay > 0:
        slot = k % delay
        u_applied = delay_line[slot]
        delay_line[slot] = u
    current_limit = p.I_max if thermal < p.I_cont * p.I_cont else p.I_cont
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
    if settings.mode == ACTUATOR_COUPLED and k % settings.servo_every == 0:
        v_a = servo_step(s, servo_state, th_cmd, meas[M_THETA_A], meas[M_OMEGA_A], meas[M_I_A])
    return u_applied, current_limit, command, current_limited, voltage_limited, v_a


@jit
def record_stage(
    out: np.ndarray,
    k: int,
    dt: float,
    x: np.ndarray,
    p: PlantConstants,
    friction,
    amplifier: float,
    meas: np.ndarray,
    diagnostics: np.ndarray,
    th_cmd: float,
    th_a: float,
    w_a: float,
    T_r: float,
    torque_true: float,
    i_a: float,
    u: float,
    u_applied: float,
    v_a: float,
    current_limit: float,
    thermal: float,
    current_limited: bool,
    voltage_limited: bool,
) -> None:
    """4. The signal row for t_k: true state, readings, inputs applied, diagnostics."""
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
    for j in range(diagnostics.shape[0]):
        out[N_SIGNALS + j, k] = diagnostics[j]


@jit
def record_tracking_stage(
    out: np.ndarray,
    k: int,
    dt: float,
    meas: np.ndarray,
    th_cmd: float,
    th_a: float,
    T_r: float,
    torque_true: float,
    u: float,
) -> None:
    """4. (without all signals) The row of the TRACKING_SIGNALS for t_k."""
    out[T_TIME, k] = k * dt
    out[T_THETA_CMD, k] = th_cmd
    out[T_THETA_A, k] = th_a
    out[T_THETA_A_MEAS, k] = meas[M_THETA_A]
    out[T_TORQUE_REF, k] = T_r
    out[T_TORQUE_LOAD, k] = torque_true
    out[T_TORQUE_MEAS, k] = meas[M_TORQUE]
    out[T_U, k] = u


@jit
def _rk4_substep(
    x, h, qa, qb, qc, v_a, mode, th0, w0, th1, w1, th2, w2, p, f, k1, k2, k3, k4, xs
) -> None:
    """One RK4 step; q-axis input qa, qb, qc at its start, middle and end."""
    n = N_STATES  # a compile-time constant: LLVM unrolls the loops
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


@jit
def integrate_stage(
    k: int,
    settings: LoopSettings,
    p: PlantConstants,
    friction,
    x: np.ndarray,
    command: float,
    amplifier: float,
    lag_half: float,
    v_a: float,
    prescribed_angle: np.ndarray,
    prescribed_speed: np.ndarray,
    rk4: np.ndarray,
) -> float:
    """5. The plant over [t_k, t_k+1]: RK4 in ``n_sub`` substeps with the held inputs, the
    amplifier's lag and a prescribed motion exact at every stage time.

    ``rk4`` is the stages' scratch (5 x N_STATES); returns the amplifier's
    output at t_k+1.
    """
    mode, n_sub = settings.mode, settings.n_sub
    h = settings.dt / n_sub
    lagging = p.amplifier_tau > 0.0 and not p.current_loop
    k1 = rk4[:N_STATES]
    k2 = rk4[N_STATES : 2 * N_STATES]
    k3 = rk4[2 * N_STATES : 3 * N_STATES]
    k4 = rk4[3 * N_STATES : 4 * N_STATES]
    xs = rk4[4 * N_STATES : 5 * N_STATES]
    th0 = w0 = th1 = w1 = th2 = w2 = 0.0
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
            x, h, qa, qb, qc, v_a, mode, th0, w0, th1, w1, th2, w2, p, friction, k1, k2, k3, k4, xs
        )
    if lagging:
        return command + lag
    return amplifier


@jit
def check_state(x: np.ndarray) -> tuple[int, int]:
    """6. (status, state index): STATUS_OK, or the first state not finite or out of bounds."""
    for i in range(N_STATES):
        if not math.isfinite(x[i]):
            return STATUS_NOT_FINITE, i
    for i, bound in _BOUNDED_STATES:
        if abs(x[i]) > bound:
            return STATUS_OUT_OF_BOUNDS, i
    return STATUS_OK, -1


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
    settings: LoopSettings,
    inputs: LoopInputs,
    controller_state: np.ndarray,
    x: np.ndarray,
    out: np.ndarray,
    workspace: np.ndarray,
    recording: AllSignals | TrackingSignals,
) -> tuple[int, int, int]:
    """Simulate ``out.shape[1]`` control periods; returns (status, step reached, state index).

    ``friction`` and ``controller`` are the compiled arguments of the rig's
    friction model and the torque controller (their bundle or a plug-in's
    record); ``controller_state`` is the controller's state vector, advanced
    in place. ``out`` is (signals + controller diagnostics) x steps: row
    ``S_*`` holds that signal over time, the rows after ``N_SIGNALS`` the
    diagnostics (``recording`` :class:`AllSignals`); with :class:`TrackingSignals`
    it is N_TRACKING x steps, row ``T_*`` a tracking signal.
    ``x`` holds the initial state and is advanced in place.
    ``workspace`` (:func:`kernel_workspace`) is the loop's scratch.

    Called from Python, which owns every array for the whole call: the loop
    borrows them.
    """
    # Borrowed views: numba's reference counting of arrays passed around the
    # loop is atomic and cost a third of each step (docs/performance.md).
    controller_state = borrowed(controller_state)
    theta_cmd = borrowed(inputs.theta_cmd)
    reference_base = borrowed(inputs.reference_base)
    reference_gain = borrowed(inputs.reference_gain)
    prescribed_angle = borrowed(inputs.prescribed_angle)
    prescribed_speed = borrowed(inputs.prescribed_speed)
    noise = borrowed(inputs.noise)
    x = borrowed(x)
    out = borrowed(out)
    workspace = borrowed(workspace)
    n_steps = out.shape[1]
    n_diag = settings.n_diagnostics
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
    rk4 = workspace[at : at + 5 * N_STATES]
    dt = settings.dt
    h = dt / settings.n_sub
    lagging = p.amplifier_tau > 0.0 and not p.current_loop
    lag_half = math.exp(-0.5 * h / p.amplifier_tau) if lagging else 0.0
    thermal_gain = -math.expm1(-dt / p.thermal_tau)
    thermal = 0.0  # the drive's I^2 t state: i^2 low-passed with the thermal time constant
    amplifier = 0.0  # the amplifier's output voltage (voltage mode with a lag)
    v_a = 0.0

    for k in range(n_steps):
        th_a, w_a, th_cmd, torque_true, i_a, T_r = measure_stage(
            k,
            settings,
            p,
            c,
            x,
            theta_cmd,
            reference_base,
            reference_gain,
            prescribed_angle,
            prescribed_speed,
            noise,
            chain,
            meas,
        )

        # 2. control
        u = torque_controller_step(controller, controller_state, meas, diagnostics)
        if not math.isfinite(u):
            return STATUS_BAD_CONTROL, k, -1

        u_applied, current_limit, command, current_limited, voltage_limited, v_a = actuate_stage(
            k, u, settings, p, s, delay_line, thermal, meas, th_cmd, servo_state, v_a
        )
        if not lagging:
            amplifier = command

        if records_all(recording):
            record_stage(
                out,
                k,
                dt,
                x,
                p,
                friction,
                amplifier,
                meas,
                diagnostics,
                th_cmd,
                th_a,
                w_a,
                T_r,
                torque_true,
                i_a,
                u,
                u_applied,
                v_a,
                current_limit,
                thermal,
                current_limited,
                voltage_limited,
            )
        else:
            record_tracking_stage(out, k, dt, meas, th_cmd, th_a, T_r, torque_true, u)

        thermal += thermal_gain * (meas[M_I_Q] * meas[M_I_Q] - thermal)
        amplifier = integrate_stage(
            k,
            settings,
            p,
            friction,
            x,
            command,
            amplifier,
            lag_half,
            v_a,
            prescribed_angle,
            prescribed_speed,
            rk4,
        )

        status, index = check_state(x)
        if status != STATUS_OK:
            return status, k, index
    return STATUS_OK, n_steps, -1


def kernel_for(controller, friction):
    """The compiled loop for these compiled arguments of controller and friction model.

    Built-in kinds (their bundles): :func:`run_kernel`, cached on disk. A
    plug-in friction model: the same loop compiled in this process, not
    cached (``qualify.jit.uncached``; its step is found from its record's
    type). A plug-in controller: the loop compiled with its step in place of
    the built-in switch (``qualify.jit.rebound``), inlined like the built-in
    ones (a type dispatch that numba inlines made the first compile 40 %
    longer; one it does not inline cost 15-18 ns a step).
    """
    from qualify.control.dispatch import ControllerBundle, plugin_step
    from qualify.rig.friction import FrictionBundle

    if not isinstance(controller, ControllerBundle):
        return rebound(run_kernel, torque_controller_step=plugin_step(controller))
    if not isinstance(friction, FrictionBundle):
        return uncached(run_kernel)
    return run_kernel
