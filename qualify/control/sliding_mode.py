"""Sliding-mode torque control, with and without an adaptive fuzzy estimate (seed section 3.1).

On the reduced model d2T_L = -a dT_L + b u - f (``qualify.control.nominal``),
with e = T_L - T_r and the sliding variable s = de/dt + lambda e:

    u = [a dT_L + f_hat + d2T_r - lambda de - K_d s - w sat(s / phi)] / b

gives ds/dt = (f_hat - f) - K_d s - w sat(s / phi) (seed Eq. 12 with its sign
of the switching term corrected). f_hat is the measurable part of f,

    f_meas = (K_s / J) T_L + K_s (alpha_a + a omega_a)

(torque sensor, actuator-side encoder speed and its filtered acceleration),
plus, for the adaptive fuzzy controller, a fuzzy estimate theta^T xi(x) of
what is left (friction, model error). With V = s^2 / 2 + |theta - theta*|^2
/ (2 gamma) the adaptive law

    d theta / dt = -gamma s xi(x)  (- gamma sigma theta with leakage)

makes dV/dt = -K_d s^2 - w s sat(s / phi) - s e_f, negative once w exceeds
the approximation error e_f outside the boundary layer. The weights are
advanced by forward Euler at the control rate and projected onto
|theta_i| <= bound. dT_L is measured as K_s (omega_m - omega_a) from the two
encoders' speeds. The full derivation is in ``docs/control.md``.
"""

from __future__ import annotations

from typing import ClassVar, Literal, NamedTuple

import numpy as np
from pydantic import Field, model_validator

from qualify.control.fuzzy import (
    MAX_INPUTS,
    MAX_SETS,
    FuzzyLayout,
    FuzzySystem,
    adapt_weights,
    fuzzy_basis,
    fuzzy_estimate,
)
from qualify.control.interface import (
    M_ACCEL_A,
    M_OMEGA_A,
    M_OMEGA_M,
    M_TORQUE,
    M_TORQUE_REF,
    M_TORQUE_REF_ACCEL,
    M_TORQUE_REF_RATE,
    TorqueController,
)
from qualify.control.nominal import NOMINAL, NominalRig
from qualify.fields import NonNegative, Positive
from qualify.jit import jit
from qualify.kinds import make_record, zero_record
from qualify.numerics import clamp

AFSMC_KIND = 1
SMC_KIND = 2
_SCRATCH = MAX_INPUTS * MAX_SETS


class SlidingModeRecord(NamedTuple):
    """What the compiled (adaptive fuzzy) sliding-mode law reads; SMC and AFSMC share it."""

    a: float  # [1/s]
    inverse_b: float  # 1 / b [V s^2/Nm] (the law multiplies: no division in the loop)
    ks_over_j: float  # K_s / J [Nm/(rad kg m^2)]
    ks: float  # K_s [Nm/rad]
    lam: float  # lambda [1/s]
    kd: float  # K_d [1/s]
    w: float  # switching gain [Nm/s^2]
    inverse_phi: float  # 1 / phi, phi the boundary layer [Nm/s]
    gamma_dt: float  # gamma T
    leak_dt: float  # sigma gamma T
    bound: float  # |theta_i| bound [Nm/s^2]
    u_max: float  # [V]
    fuzzy: bool  # the fuzzy term is on (AFSMC)
    adapt: bool  # its weights adapt
    compensate: bool  # the measurable part of f is fed forward
    rules: int  # number of fuzzy rules (weights)
    reference: float  # 1: the reference's derivatives are used, 0: not
    fuzzy_layout: FuzzyLayout


DIAGNOSTICS = ("sliding_Nm_s", "fuzzy_estimate_Nm_s2", "measured_term_Nm_s2", "torque_error_Nm")


class SlidingMode(TorqueController):
    """Sliding-mode control with the measurable part of f compensated (no fuzzy term)."""

    type: Literal["smc"] = Field("smc", description="`smc`: selects this controller.")
    nominal: NominalRig = Field(default_factory=NominalRig, description=NOMINAL)
    lambda_1_per_s: Positive = Field(500.0, description="Sliding-surface slope lambda [1/s].")
    K_d_1_per_s: Positive = Field(1000.0, description="Reaching gain K_d [1/s].")
    switching_gain_Nm_s2: NonNegative = Field(2.0e4, description="Switching gain w [Nm/s^2].")
    boundary_layer_Nm_s: Positive = Field(
        50.0, description="Boundary layer phi of sat(s/phi) [Nm/s]; inside it the law is linear."
    )
    compensate_measured: bool = Field(
        True, description="Feed the measurable part of f forward (off: the seed's plain law)."
    )
    reference_feedforward: bool = Field(
        True,
        description="Use the reference's derivatives (model inversion); off: feedback on the "
        "torque error alone (dT_r and d2T_r taken as 0), to measure the feedback bandwidth.",
    )
    output_limit_V: Positive = Field(30.0, description="Clamp on u [V] (k_u u = 300 V).")

    kind: ClassVar[int] = SMC_KIND
    record: ClassVar[type] = SlidingModeRecord
    diagnostics: ClassVar[tuple[str, ...]] = DIAGNOSTICS

    def _record(self, **fuzzy: object) -> SlidingModeRecord:
        n = self.nominal
        return make_record(
            SlidingModeRecord,
            a=n.a,
            inverse_b=1.0 / n.b,
            ks_over_j=n.stiffness_Nm_per_rad / n.inertia_kg_m2,
            ks=n.stiffness_Nm_per_rad,
            lam=self.lambda_1_per_s,
            kd=self.K_d_1_per_s,
            w=self.switching_gain_Nm_s2,
            inverse_phi=1.0 / self.boundary_layer_Nm_s,
            u_max=self.output_limit_V,
            compensate=self.compensate_measured,
            reference=float(self.reference_feedforward),
            **fuzzy,
        )

    def parameters(self, control_period_s: float) -> SlidingModeRecord:
        """The compiled law's record, without the fuzzy term."""
        return self._record(
            gamma_dt=0.0,
            leak_dt=0.0,
            bound=0.0,
            fuzzy=False,
            adapt=False,
            rules=0,
            fuzzy_layout=zero_record(FuzzyLayout),
        )


class AdaptiveFuzzySlidingMode(SlidingMode):
    """The seed's adaptive fuzzy sliding-mode controller (AFSMC), signs corrected.

    The adaptation gain is scaled to the size of what it learns: the unknown
    part of f is (K_s/J) T_f ~ 6e4 Nm/s^2 here (f itself reaches ~1e6), and
    |s| in tracking is tens of Nm/s, so to move an estimate by its own size
    within ~10 ms the gain must be of order 6e4 / (0.01 x 10) ~ 1e6 1/s^2,
    ten orders above the seed's 1e-4.
    """

    type: Literal["afsmc"] = Field("afsmc", description="`afsmc`: selects this controller.")
    fuzzy: FuzzySystem = Field(
        default_factory=FuzzySystem,
        description="The fuzzy system whose adaptive weights estimate the unknown part of f; "
        "default: motor speed (9 sets) x measured torque (5 sets).",
    )
    adaptation_gain_1_per_s2: NonNegative = Field(
        2.0e6, description="gamma of d theta/dt = -gamma s xi [1/s^2]."
    )
    adaptation: bool = Field(True, description="False freezes the weights at 0 (ablation).")
    leakage_1_per_s: NonNegative = Field(0.0, description="sigma-modification leakage [1/s].")
    weight_bound_Nm_s2: Positive = Field(
        5.0e5, description="Projection bound on each fuzzy weight [Nm/s^2]."
    )
    initial_weights_Nm_s2: list[float] | None = Field(
        None,
        description="Fuzzy weights at t = 0, one per rule (default 0); with adaptation off, "
        "weights learned in another run replayed frozen.",
    )

    @model_validator(mode="after")
    def _one_weight_per_rule(self) -> AdaptiveFuzzySlidingMode:
        given = self.initial_weights_Nm_s2
        if given is not None and len(given) != self.fuzzy.rules:
            raise ValueError(
                f"initial_weights_Nm_s2: expected {self.fuzzy.rules} weights (one per rule), "
                f"got {len(given)}"
            )
        return self

    kind: ClassVar[int] = AFSMC_KIND

    def parameters(self, control_period_s: float) -> SlidingModeRecord:
        """The compiled law's record, with the fuzzy system's."""
        return self._record(
            gamma_dt=self.adaptation_gain_1_per_s2 * control_period_s,
            leak_dt=self.leakage_1_per_s * self.adaptation_gain_1_per_s2 * control_period_s,
            bound=self.weight_bound_Nm_s2,
            fuzzy=True,
            adapt=self.adaptation,
            rules=self.fuzzy.rules,
            fuzzy_layout=self.fuzzy.layout(),
        )

    def initial_state(self) -> np.ndarray:
        """Fuzzy weights (zero unless given), the basis, and scratch memberships."""
        state = np.zeros(2 * self.fuzzy.rules + _SCRATCH)
        if self.initial_weights_Nm_s2 is not None:
            state[: self.fuzzy.rules] = self.initial_weights_Nm_s2
        return state

    def learned_weights(self, final_state: np.ndarray) -> list[float]:
        """The fuzzy weights in a run's final controller state."""
        return final_state[: self.fuzzy.rules].tolist()


@jit
def sliding_mode_step(
    p: SlidingModeRecord, state: np.ndarray, measurement: np.ndarray, diagnostics: np.ndarray
) -> float:
    """One sample of (adaptive fuzzy) sliding-mode control; returns u [V]."""
    a = p.a
    K_s = p.ks
    lam = p.lam
    torque = measurement[M_TORQUE]
    omega_a = measurement[M_OMEGA_A]
    torque_rate = K_s * (measurement[M_OMEGA_M] - omega_a)
    reference = p.reference
    e = torque - measurement[M_TORQUE_REF]
    de = torque_rate - reference * measurement[M_TORQUE_REF_RATE]
    s = de + lam * e

    f_measured = 0.0
    if p.compensate:
        f_measured = p.ks_over_j * torque + K_s * (measurement[M_ACCEL_A] + a * omega_a)
    f_fuzzy = 0.0
    rules = p.rules
    if p.fuzzy:
        # state: weights [0, rules), basis [rules, 2 rules), then the memberships
        fuzzy_basis(p.fuzzy_layout, measurement, e, s, state, 2 * rules, rules)
        weights = state[:rules]
        basis = state[rules : 2 * rules]
        f_fuzzy = fuzzy_estimate(weights, basis)
        if p.adapt:
            adapt_weights(weights, basis, p.gamma_dt * s, p.leak_dt, p.bound)

    sat = clamp(s * p.inverse_phi, 1.0)
    u = (
        a * torque_rate
        + f_measured
        + f_fuzzy
        + reference * measurement[M_TORQUE_REF_ACCEL]
        - lam * de
        - p.kd * s
        - p.w * sat
    ) * p.inverse_b
    u = clamp(u, p.u_max)

    diagnostics[0] = s
    diagnostics[1] = f_fuzzy
    diagnostics[2] = f_measured
    diagnostics[3] = e
    return u
