"""Analytic small-signal responses of the rig (derived in docs/model.md).

Used by the rig-characterisation campaign to check a run against analysis;
the test suite derives the same formulas independently.
"""

from __future__ import annotations

import cmath
import math

from qualify.rig.params import Rig


def locked_torque_per_volt(rig: Rig, frequency_Hz: float) -> complex:
    """T_L/u with the actuator locked, voltage mode, friction off and i_d = 0 [Nm/V].

    K_s k_t k_u / ((L s + R)(J s^2 + B s + K_s) + k_t k_b s)
    """
    lm = rig.loading_motor
    s = 2j * math.pi * frequency_Hz
    R, L, J = lm.resistance_ohm, lm.inductance_q_H, lm.inertia_kg_m2
    k_t, k_b = lm.torque_constant_Nm_per_A, lm.back_emf_constant_V_s_per_rad
    K_s, B = rig.shaft.stiffness_Nm_per_rad, lm.viscous_damping_Nm_s_per_rad
    numerator = K_s * k_t * lm.amplifier_gain_V_per_V
    return numerator / ((L * s + R) * (J * s * s + B * s + K_s) + k_t * k_b * s)


def zero_order_hold(frequency_Hz: float, period_s: float) -> complex:
    """Fundamental of a sampled-and-held sine relative to the sine: (1 - e^{-sT}) / (sT)."""
    sT = 2j * math.pi * frequency_Hz * period_s
    return (1 - cmath.exp(-sT)) / sT


def amplifier_response(rig: Rig, frequency_Hz: float) -> complex:
    """The voltage amplifier's first-order lag 1 / (1 + s / w_a) (1 without a bandwidth limit)."""
    bandwidth = rig.loading_motor.amplifier_bandwidth_Hz
    if bandwidth == 0.0 or rig.loading_motor.current_loop.enabled:
        return 1.0 + 0j
    return 1.0 / (1.0 + 1j * frequency_Hz / bandwidth)


def torque_readout_response(rig: Rig, frequency_Hz: float) -> complex:
    """The torque reading over the true torque: (1 + gain error) w^2 / (s^2 + 2 zeta w s + w^2)."""
    torque = rig.sensors.torque
    scale = 1.0 + torque.gain_error_pct / 100.0
    if torque.bandwidth_Hz == 0.0:
        return scale + 0j
    r = 1j * frequency_Hz / torque.bandwidth_Hz
    return scale / (1.0 + 2.0 * torque.damping_ratio * r + r * r)
