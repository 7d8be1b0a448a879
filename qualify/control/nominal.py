"""The torque controllers' model of the rig (nominal parameters, seed values by default).

A controller designs with these, never with the plant's true (possibly
dispersed) parameters. The reduced torque-loop model (seed Eq. 7, derived in
``docs/control.md``) neglects the stator inductance:

    d2T_L/dt2 = -a dT_L/dt + b u - f
    a = k_t k_b / (J R) + B / J
    b = K_s k_t k_u / (J R)
    f = (K_s / J)(T_L + T_f) + K_s (d2theta_a/dt2 + a dtheta_a/dt)
"""

from __future__ import annotations

from qualify.fields import NonNegative, Positive, StrictModel


class NominalRig(StrictModel):
    """Nominal loading-motor and shaft parameters the controller is designed with."""

    inertia_kg_m2: Positive = 0.04
    resistance_ohm: Positive = 7.5
    torque_constant_Nm_per_A: Positive = 5.7325
    back_emf_constant_V_s_per_rad: Positive = 5.7325
    viscous_damping_Nm_s_per_rad: NonNegative = 0.244
    stiffness_Nm_per_rad: Positive = 950.0
    amplifier_gain_V_per_V: Positive = 10.0

    @property
    def a(self) -> float:
        """a = k_t k_b / (J R) + B / J [1/s]."""
        J, R = self.inertia_kg_m2, self.resistance_ohm
        k_t, k_b = self.torque_constant_Nm_per_A, self.back_emf_constant_V_s_per_rad
        return k_t * k_b / (J * R) + self.viscous_damping_Nm_s_per_rad / J

    @property
    def b(self) -> float:
        """b = K_s k_t k_u / (J R) [Nm/(V s^2)]."""
        J, R = self.inertia_kg_m2, self.resistance_ohm
        return (
            self.stiffness_Nm_per_rad
            * self.torque_constant_Nm_per_A
            * (self.amplifier_gain_V_per_V)
            / (J * R)
        )
