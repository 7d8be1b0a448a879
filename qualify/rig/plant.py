"""The coupled rig as one continuous-time system: state layout and right-hand side.

State vector ``x`` (SI units), indices below:

    i_q, i_d        loading-motor d-q currents [A]
    xi_d, xi_q      integrals of the drive's current errors (analog PIs) [A s]
    w_m, th_m       loading-motor speed [rad/s] and angle [rad]
    z               the friction model's state (LuGre: bristle deflection) [rad]
    i_a, w_a, th_a  actuator current [A], output speed [rad/s], angle [rad]
    E_in ... E_fric energy integrals [J] (bookkeeping, see ``energy terms``)

Inputs held by the sample-and-hold over a control period: the loading motor's
q-axis voltage (voltage mode) or current command (current-loop mode), and the
actuator's motor voltage. In the ``locked`` and ``prescribed`` actuator modes
the actuator states are not integrated: its angle and speed are inputs.

Sign convention: ``T_L = K_s (th_m - th_a)`` acts as -T_L on the loading motor
and +T_L on the actuator. A load opposing a positive deflection is negative.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from qualify.jit import jit
from qualify.rig.actuator import actuator_derivatives
from qualify.rig.friction import friction_step
from qualify.rig.loading_motor import (
    current_derivatives,
    electromagnetic_torque,
    pi_with_clamp,
)
from qualify.rig.params import Rig

# --- state layout -------------------------------------------------------------
X_IQ, X_ID, X_XID, X_XIQ, X_WM, X_THM, X_Z, X_IA, X_WA, X_THA = range(10)
X_E_IN, X_E_RES, X_E_VISC, X_E_FRIC = range(10, 14)
N_STATES = 14
STATE_NAMES = (
    "i_q_A",
    "i_d_A",
    "xi_d_A_s",
    "xi_q_A_s",
    "omega_m_rad_s",
    "theta_m_rad",
    "bristle_z_rad",
    "i_a_A",
    "omega_a_rad_s",
    "theta_a_rad",
    "energy_in_J",
    "energy_resistive_J",
    "energy_viscous_J",
    "energy_friction_J",
)

# --- actuator modes -----------------------------------------------------------
ACTUATOR_COUPLED = 0  # the actuator under test, driven by its servo
ACTUATOR_LOCKED = 1  # th_a = 0 always
ACTUATOR_PRESCRIBED = 2  # th_a(t) given exactly: an ideal actuator
ACTUATOR_MODES = {
    "coupled": ACTUATOR_COUPLED,
    "locked": ACTUATOR_LOCKED,
    "prescribed": ACTUATOR_PRESCRIBED,
}


class PlantConstants(NamedTuple):
    """Flat SI constants of the rig, as the compiled kernel reads them."""

    # loading motor and drive
    R: float
    L_d: float
    L_q: float
    k_t: float
    k_b: float
    P: float
    J: float
    B: float
    k_u: float
    V_max: float
    I_max: float
    I_cont: float
    thermal_tau: float
    amplifier_tau: float  # [s], 0: no lag
    current_loop: bool
    k_ci: float
    Kp_q: float
    Ki_q: float
    Kp_d: float
    Ki_d: float
    # shaft
    K_s: float
    # actuator under test (referred to the output)
    R_a: float
    L_a: float
    k_t_a: float
    k_b_a: float
    N: float
    J_a: float
    B_a: float
    # reciprocals: the loop multiplies by them (a division takes about four multiplications'
    # time, and the plant's five were 4.5 % of the loop)
    inverse_L_d: float
    inverse_L_q: float
    inverse_J: float
    inverse_L_a: float
    inverse_J_a: float


def plant_constants(rig: Rig) -> PlantConstants:
    """Flatten validated rig parameters into the kernel's constants (friction apart:
    :func:`qualify.rig.friction.friction_argument`)."""
    lm, act = rig.loading_motor, rig.actuator
    w_d = 2.0 * math.pi * lm.d_axis_bandwidth_Hz
    w_q = 2.0 * math.pi * lm.current_loop.bandwidth_Hz
    k_ci = lm.current_loop.gain_A_per_V
    if k_ci is None:
        k_ci = lm.amplifier_gain_V_per_V / lm.resistance_ohm
    return PlantConstants(
        R=lm.resistance_ohm,
        L_d=lm.inductance_d_H,
        L_q=lm.inductance_q_H,
        k_t=lm.torque_constant_Nm_per_A,
        k_b=lm.back_emf_constant_V_s_per_rad,
        P=float(lm.pole_pairs),
        J=lm.inertia_kg_m2,
        B=lm.viscous_damping_Nm_s_per_rad,
        k_u=lm.amplifier_gain_V_per_V,
        V_max=lm.voltage_limit_V,
        I_max=lm.current_limit_A,
        I_cont=lm.continuous_current_A,
        thermal_tau=lm.thermal_time_constant_s,
        amplifier_tau=(
            1.0 / (2.0 * math.pi * lm.amplifier_bandwidth_Hz) if lm.amplifier_bandwidth_Hz else 0.0
        ),
        current_loop=lm.current_loop.enabled,
        k_ci=k_ci,
        # PI zeros cancel the electrical pole R/L: first-order loops of bandwidth w
        Kp_q=lm.inductance_q_H * w_q,
        Ki_q=lm.resistance_ohm * w_q,
        Kp_d=lm.inductance_d_H * w_d,
        Ki_d=lm.resistance_ohm * w_d,
        K_s=rig.shaft.stiffness_Nm_per_rad,
        R_a=act.motor.resistance_ohm,
        L_a=act.motor.inductance_H,
        k_t_a=act.motor.torque_constant_Nm_per_A,
        k_b_a=act.motor.back_emf_constant_V_s_per_rad,
        N=act.gear_ratio,
        J_a=act.output_inertia_total_kg_m2,
        B_a=act.output_damping_Nm_s_per_rad,
        inverse_L_d=1.0 / lm.inductance_d_H,
        inverse_L_q=1.0 / lm.inductance_q_H,
        inverse_J=1.0 / lm.inertia_kg_m2,
        inverse_L_a=1.0 / act.motor.inductance_H,
        inverse_J_a=1.0 / act.output_inertia_total_kg_m2,
    )


@jit
def friction_torque(x: np.ndarray, friction) -> tuple[float, float]:
    """dz/dt and the friction torque T_f [Nm] at state x (both 0 with friction off).

    ``friction`` is what :func:`qualify.rig.friction.friction_argument` gives.
    """
    return friction_step(friction, x[X_WM], x[X_Z])


@jit
def drive_voltages(x: np.ndarray, q_input: float, p: PlantConstants) -> tuple[float, float]:
    """Applied (u_q, u_d) [V] and the PI integrators' rates (dxi_q, dxi_d) at state x.

    ``q_input`` is the held q-axis voltage (voltage mode) or current command.
    Returns u_q, u_d, dxi_q, dxi_d.
    """
    u_d, dxi_d = pi_with_clamp(-x[X_ID], x[X_XID], p.Kp_d, p.Ki_d, p.V_max)
    if p.current_loop:
        u_q, dxi_q = pi_with_clamp(q_input - x[X_IQ], x[X_XIQ], p.Kp_q, p.Ki_q, p.V_max)
    else:
        u_q, dxi_q = q_input, 0.0
    return u_q, u_d, dxi_q, dxi_d


@jit
def derivatives(
    x: np.ndarray,
    q_input: float,
    v_a: float,
    mode: int,
    th_a_in: float,
    w_a_in: float,
    p: PlantConstants,
    friction,
    dx: np.ndarray,
) -> None:
    """Write dx/dt of the coupled rig into ``dx``.

    ``q_input`` and ``v_a`` are the held drive inputs; ``th_a_in`` and ``w_a_in``
    are the actuator's angle and speed in the locked and prescribed modes;
    ``friction`` is the friction model's compiled argument.
    """
    i_q = x[X_IQ]
    i_d = x[X_ID]
    w_m = x[X_WM]
    if mode == ACTUATOR_COUPLED:
        th_a = x[X_THA]
        w_a = x[X_WA]
    else:
        th_a = th_a_in
        w_a = w_a_in
    T_L = p.K_s * (x[X_THM] - th_a)

    u_q, u_d, dxi_q, dxi_d = drive_voltages(x, q_input, p)
    di_q, di_d = current_derivatives(
        u_q, u_d, i_q, i_d, w_m, p.R, p.L_d, p.L_q, p.k_b, p.P, p.inverse_L_d, p.inverse_L_q
    )
    T_e = electromagnetic_torque(i_q, i_d, p.k_t, p.P, p.L_d, p.L_q)
    dz, T_f = friction_torque(x, friction)

    dx[X_IQ] = di_q
    dx[X_ID] = di_d
    dx[X_XID] = dxi_d
    dx[X_XIQ] = dxi_q
    dx[X_WM] = (T_e - p.B * w_m - T_f - T_L) * p.inverse_J
    dx[X_THM] = w_m
    dx[X_Z] = dz

    power_in = u_q * i_q + u_d * i_d
    power_res = p.R * (i_q * i_q + i_d * i_d)
    power_visc = p.B * w_m * w_m
    if mode == ACTUATOR_COUPLED:
        i_a = x[X_IA]
        di_a, dw_a = actuator_derivatives(
            v_a, i_a, w_a, T_L, p.R_a, p.inverse_L_a, p.k_t_a, p.k_b_a, p.N, p.inverse_J_a, p.B_a
        )
        dx[X_IA] = di_a
        dx[X_WA] = dw_a
        dx[X_THA] = w_a
        power_in += v_a * i_a
        power_res += p.R_a * i_a * i_a
        power_visc += p.B_a * w_a * w_a
    else:
        dx[X_IA] = 0.0
        dx[X_WA] = 0.0
        dx[X_THA] = 0.0
        power_in -= T_L * w_a  # work done by the imposed motion on the shaft
    dx[X_E_IN] = power_in
    dx[X_E_RES] = power_res
    dx[X_E_VISC] = power_visc
    dx[X_E_FRIC] = T_f * w_m


def stored_energy(x: np.ndarray, mode: int, th_a: float, p: PlantConstants) -> float:
    """Kinetic, spring and magnetic energy [J] stored in the rig at state x.

    In the locked and prescribed modes the actuator is outside the system (its
    motion is imposed) and ``th_a`` gives its angle; in coupled mode it is read
    from x and the actuator's kinetic and magnetic energy count too.
    """
    if mode == ACTUATOR_COUPLED:
        th_a = x[X_THA]
        actuator = 0.5 * p.J_a * x[X_WA] ** 2 + 0.5 * p.L_a * x[X_IA] ** 2
    else:
        actuator = 0.0
    kinetic = 0.5 * p.J * x[X_WM] ** 2
    spring = 0.5 * p.K_s * (x[X_THM] - th_a) ** 2
    magnetic = 0.5 * (p.L_q * x[X_IQ] ** 2 + p.L_d * x[X_ID] ** 2)
    return kinetic + spring + magnetic + actuator
