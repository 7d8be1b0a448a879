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

from typing import ClassVar, Literal, NamedTuple

import numpy as np
from pydantic import Field

from qualify.control.interface import (
    M_ACCEL_A,
    M_OMEGA_A,
    M_TIME,
    M_TORQUE,
    M_TORQUE_REF,
    M_TORQUE_REF_ACCEL,
    M_TORQUE_REF_RATE,
    TorqueController,
)
from qualify.control.nominal import NOMINAL, NominalRig
from qualify.fields import NonNegative, Positive
from qualify.jit import jit
from qualify.kinds import make_record
from qualify.numerics import anti_windup

PID_FF_KIND = 3
_S_INTEGRAL, _S_ERROR_PREV, _S_DERIVATIVE = range(3)  # the state vector


class PidRecord(NamedTuple):
    """What the compiled PID + feedforward reads (gains per sample, feedforward coefficients)."""

    kp: float  # [V/Nm]
    ki_dt: float  # Ki T [V/Nm]
    kd: float  # [V s/Nm]
    filter_gain: float  # T / (tau_d + T) of the derivative filter
    dt: float  # control period [s]
    static: float  # R / (k_t k_u) on T_r, or 0
    accel: float  # on alpha_a, or 0
    velocity: float  # on omega_a, or 0
    ref_rate: float  # on dT_r/dt, or 0
    ref_accel: float  # on d2T_r/dt2, or 0
    u_max: float  # [V]


class PidFeedforward(TorqueController):
    """PID on the torque error plus structure-invariance feedforward of the actuator's motion."""

    type: Literal["pid_ff"] = Field("pid_ff", description="`pid_ff`: selects this controller.")
    nominal: NominalRig = Field(default_factory=NominalRig, description=NOMINAL)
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
    record: ClassVar[type] = PidRecord
    diagnostics: ClassVar[tuple[str, ...]] = ("feedforward_V", "torque_error_Nm")

    def parameters(self, control_period_s: float) -> PidRecord:
        """Gains and the nominal-model feedforward coefficients."""
        n = self.nominal
        k_t, k_u, R = n.torque_constant_Nm_per_A, n.amplifier_gain_V_per_V, n.resistance_ohm
        J, B, K_s = n.inertia_kg_m2, n.viscous_damping_Nm_s_per_rad, n.stiffness_Nm_per_rad
        inverse_gain = R / (k_t * k_u)
        velocity = inverse_gain * B + n.back_emf_constant_V_s_per_rad / k_u
        dynamics = float(self.reference_dynamics)
        return make_record(
            PidRecord,
            kp=self.kp_V_per_Nm,
            ki_dt=self.ki_V_per_Nm_s * control_period_s,
            kd=self.kd_V_s_per_Nm,
            filter_gain=control_period_s / (self.derivative_filter_s + control_period_s),
            dt=control_period_s,
            static=inverse_gain * float(self.reference_feedforward),
            accel=inverse_gain * J * float(self.acceleration_feedforward),
            velocity=velocity * float(self.velocity_feedforward),
            ref_rate=dynamics
            * inverse_gain
            * (B / K_s + k_t * n.back_emf_constant_V_s_per_rad / (R * K_s)),
            ref_accel=dynamics * inverse_gain * J / K_s,
            u_max=self.output_limit_V,
        )

    def initial_state(self) -> np.ndarray:
        """Integral, previous error, filtered derivative."""
        return np.zeros(3)


@jit
def pid_feedforward_step(
    p: PidRecord, state: np.ndarray, measurement: np.ndarray, diagnostics: np.ndarray
) -> float:
    """One sample of PID + feedforward; returns u [V]."""
    e = measurement[M_TORQUE_REF] - measurement[M_TORQUE]
    raw_derivative = (e - state[_S_ERROR_PREV]) / p.dt if measurement[M_TIME] > 0.0 else 0.0
    state[_S_DERIVATIVE] += p.filter_gain * (raw_derivative - state[_S_DERIVATIVE])
    state[_S_ERROR_PREV] = e
    feedforward = (
        p.static * measurement[M_TORQUE_REF]
        + p.accel * measurement[M_ACCEL_A]
        + p.velocity * measurement[M_OMEGA_A]
        + p.ref_rate * measurement[M_TORQUE_REF_RATE]
        + p.ref_accel * measurement[M_TORQUE_REF_ACCEL]
    )
    raw = feedforward + p.kp * e + state[_S_INTEGRAL] + p.kd * state[_S_DERIVATIVE]
    u, integrating = anti_windup(raw, e, p.u_max)
    if integrating:
        state[_S_INTEGRAL] += p.ki_dt * e
    diagnostics[0] = feedforward
    diagnostics[1] = e
    return u
