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

from pydantic import Field

from qualify.fields import NonNegative, Positive, StrictModel

NOMINAL = "The rig as the controller's design model knows it (default: the seed's values)."


class NominalRig(StrictModel):
    """Nominal loading-motor and shaft parameters the controller is designed with."""

    inertia_kg_m2: Positive = Field(0.04, description="Loading-motor inertia J [kg m^2].")
    resistance_ohm: Positive = Field(7.5, description="Stator resistance R [ohm].")
    torque_constant_Nm_per_A: Positive = Field(5.7325, description="Torque constant k_t [Nm/A].")
    back_emf_constant_V_s_per_rad: Positive = Field(
        5.7325, description="Back-EMF constant k_b [V s/rad]."
    )
    viscous_damping_Nm_s_per_rad: NonNegative = Field(
        0.244, description="Viscous damping B [Nm s/rad]."
    )
    stiffness_Nm_per_rad: Positive = Field(950.0, description="Shaft stiffness K_s [Nm/rad].")
    amplifier_gain_V_per_V: Positive = Field(
        10.0, description="Amplifier gain k_u [V/V]: motor volts per volt of u."
    )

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
