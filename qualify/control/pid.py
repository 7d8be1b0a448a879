"""PID torque control with feedforward: the industry baseline for electric load simulators.

    u = u_ff + Kp e + Ki int(e) + Kd de_f/dt,     e = T_r - T_L (measured)

The feedforward follows the structure-invariance principle: the surplus
torque is caused by the actuator's motion, so the loading motor is driven to
move with it. From the nominal model (``qualify.control.nominal``), holding
T_L = T_r while theta_m follows theta_a needs

    u_ff = (R / (k_t k_u)) (T_r + J alpha_a + B omega_a) + (k_b / k_u) omega_a

(static reference term, acceleration and velocity feedforward from the
actuator-side encoder), each switchable. Optionally the reference's own
dynamics are inverted as well (``reference_dynamics``):
(R / (k_t k_u)) [(J / K_s) d2T_r + (B / K_s + k_t k_b / (R K_s)) dT_r].
The derivative acts on the measured error through a first-order filter; the
integrator stops while the output is clamped (anti-windup).
"""

from __future__ import annotations

from typing import ClassVar, Literal

import numpy as np
from pydantic import Field

from qualify.control.interface import (
    M_ACCEL_A,
    M_OMEGA_A,
    M_TORQUE,
    M_TORQUE_REF,
    M_TORQUE_REF_ACCEL,
    M_TORQUE_REF_RATE,
    TorqueController,
)
from qualify.control.nominal import NominalRig
from qualify.fields import NonNegative, Positive
from qualify.jit import jit
from qualify.numerics import anti_windup

PID_FF_KIND = 3

(
    _P_KP,
    _P_KI_DT,
    _P_KD,
    _P_FILTER,
    _P_DT,
    _P_STATIC,
    _P_ACCEL,
    _P_VELOCITY,
    _P_REF_RATE,
    _P_REF_ACCEL,
    _P_U_MAX,
) = range(11)
_S_INTEGRAL, _S_ERROR_PREV, _S_DERIVATIVE = range(3)


class PidFeedforward(TorqueController):
    """PID on the torque error plus structure-invariance feedforward of the actuator's motion."""

    type: Literal["pid_ff"] = "pid_ff"
    nominal: NominalRig = Field(default_factory=NominalRig)
    kp_V_per_Nm: NonNegative = Field(0.1, description="Proportional gain [V/Nm].")
    ki_V_per_Nm_s: NonNegative = Field(30.0, description="Integral gain [V/(Nm s)].")
    kd_V_s_per_Nm: NonNegative = Field(1e-3, description="Derivative gain [V s/Nm].")
    derivative_filter_s: Positive = Field(2e-4, description="Derivative filter time constant.")
    reference_feedforward: bool = Field(True, description="Static term R T_r / (k_t k_u).")
    velocity_feedforward: bool = Field(True, description="Compensate the actuator's speed.")
    acceleration_feedforward: bool = Field(True, description="Compensate its acceleration.")
    reference_dynamics: bool = Field(True, description="Also invert the reference dynamics.")
    output_limit_V: Positive = Field(30.0, description="Clamp on u [V].")

    kind: ClassVar[int] = PID_FF_KIND
    diagnostics: ClassVar[tuple[str, ...]] = ("feedforward_V", "torque_error_Nm")

    def parameters(self, control_period_s: float) -> np.ndarray:
        """Flat parameter vector: gains and the nominal-model feedforward coefficients."""
        n = self.nominal
        k_t, k_u, R = n.torque_constant_Nm_per_A, n.amplifier_gain_V_per_V, n.resistance_ohm
        J, B, K_s = n.inertia_kg_m2, n.viscous_damping_Nm_s_per_rad, n.stiffness_Nm_per_rad
        inverse_gain = R / (k_t * k_u)
        velocity = inverse_gain * B + n.back_emf_constant_V_s_per_rad / k_u
        dynamics = float(self.reference_dynamics)
        return np.array(
            [
                self.kp_V_per_Nm,
                self.ki_V_per_Nm_s * control_period_s,
                self.kd_V_s_per_Nm,
                control_period_s / (self.derivative_filter_s + control_period_s),
                control_period_s,
                inverse_gain * float(self.reference_feedforward),
                inverse_gain * J * float(self.acceleration_feedforward),
                velocity * float(self.velocity_feedforward),
                dynamics
                * inverse_gain
                * (B / K_s + k_t * n.back_emf_constant_V_s_per_rad / (R * K_s)),
                dynamics * inverse_gain * J / K_s,
                self.output_limit_V,
            ]
        )

    def initial_state(self) -> np.ndarray:
        """Integral, previous error, filtered derivative."""
        return np.zeros(3)


@jit
def pid_feedforward_step(
    params: np.ndarray, state: np.ndarray, measurement: np.ndarray, diagnostics: np.ndarray
) -> float:
    """One sample of PID + feedforward; returns u [V]."""
    e = measurement[M_TORQUE_REF] - measurement[M_TORQUE]
    raw_derivative = (e - state[_S_ERROR_PREV]) / params[_P_DT] if measurement[0] > 0.0 else 0.0
    state[_S_DERIVATIVE] += params[_P_FILTER] * (raw_derivative - state[_S_DERIVATIVE])
    state[_S_ERROR_PREV] = e
    feedforward = (
        params[_P_STATIC] * measurement[M_TORQUE_REF]
        + params[_P_ACCEL] * measurement[M_ACCEL_A]
        + params[_P_VELOCITY] * measurement[M_OMEGA_A]
        + params[_P_REF_RATE] * measurement[M_TORQUE_REF_RATE]
        + params[_P_REF_ACCEL] * measurement[M_TORQUE_REF_ACCEL]
    )
    raw = (
        feedforward + params[_P_KP] * e + state[_S_INTEGRAL] + params[_P_KD] * state[_S_DERIVATIVE]
    )
    u, integrating = anti_windup(raw, e, params[_P_U_MAX])
    if integrating:
        state[_S_INTEGRAL] += params[_P_KI_DT] * e
    diagnostics[0] = feedforward
    diagnostics[1] = e
    return u
