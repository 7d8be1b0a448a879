"""Tuning the PI baseline on the nominal model: maximum integral gain under a robustness bound.

The method is Astrom and Hagglund's MIGO (M-constrained integral gain
optimisation): among the PI gains that keep the loop stable with a maximum
sensitivity |1 / (1 + L)| <= M_s, take the one with the largest integral
gain (the best rejection of load disturbances such as friction). The loop is
the sampled one the rig runs: the plant with the actuator locked (the
controller's nominal model, ``qualify.control.nominal``, friction and stator
inductance included as in the rig), the amplifier lag before it and the
torque read-out after it, discretised with the zero-order hold, the
computation delay of d periods, and the controller's own difference
equation u = Kp e + I, I += Ki T e.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.signal import cont2discrete

from qualify.control.nominal import NominalRig
from qualify.rig.params import Rig

MAX_SENSITIVITY = (
    2.0  # the usual range is 1.4 (robust) to 2 (gain margin >= 2, phase margin >= 29 deg)
)


@dataclass(frozen=True)
class PiTuning:
    """The chosen PI gains and the robustness they give on the nominal loop."""

    kp_V_per_Nm: float
    ki_V_per_Nm_s: float
    max_sensitivity: float
    crossover_Hz: float


def _plant(nominal: NominalRig, rig: Rig) -> tuple[np.ndarray, np.ndarray]:
    """Numerator and denominator (in s) of torque reading per volt of u, before the hold."""
    n, lm = nominal, rig.loading_motor
    R, L, J = n.resistance_ohm, lm.inductance_q_H, n.inertia_kg_m2
    k_t, k_b = n.torque_constant_Nm_per_A, n.back_emf_constant_V_s_per_rad
    K_s = n.stiffness_Nm_per_rad
    num = np.array([K_s * k_t * n.amplifier_gain_V_per_V])
    den = np.polyadd(np.polymul([L, R], [J, n.viscous_damping_Nm_s_per_rad, K_s]), [k_t * k_b, 0])
    if lm.amplifier_bandwidth_Hz > 0:
        den = np.polymul(den, [1.0 / (2 * math.pi * lm.amplifier_bandwidth_Hz), 1.0])
    torque = rig.sensors.torque
    if torque.bandwidth_Hz > 0:
        w = 2 * math.pi * torque.bandwidth_Hz
        num = num * w * w
        den = np.polymul(den, [1.0, 2 * torque.damping_ratio * w, w * w])
    return num, den


def tune_pi(
    nominal: NominalRig, rig: Rig, control_rate_Hz: float, max_sensitivity: float = MAX_SENSITIVITY
) -> PiTuning:
    """MIGO PI gains [V/Nm, V/(Nm s)] for the sampled torque loop of ``rig``'s chain."""
    T = 1.0 / control_rate_Hz
    num, den = _plant(nominal, rig)
    num_d, den_d, _ = cont2discrete((num, den), T, method="zoh")
    num_d = np.trim_zeros(np.atleast_1d(np.squeeze(num_d)), "f")
    delay = rig.timing.computation_delay_samples
    den_d = np.polymul(den_d, np.r_[1.0, np.zeros(delay)])  # z^-d
    z = np.exp(1j * np.linspace(1e-4, math.pi, 2000))
    plant = np.polyval(num_d, z) / np.polyval(den_d, z)
    best: PiTuning | None = None
    for kp in np.geomspace(1e-3, 10.0, 70):
        for ki in np.geomspace(1e-1, 1e4, 90):
            # C(z) = Kp + Ki T / (z - 1)
            loop = (kp + ki * T / (z - 1.0)) * plant
            ms = float(np.max(np.abs(1.0 / (1.0 + loop))))
            if ms > max_sensitivity or (best is not None and ki <= best.ki_V_per_Nm_s):
                continue
            # characteristic polynomial (z - 1) den + (Kp (z - 1) + Ki T) num
            controller = np.polymul([kp, ki * T - kp], num_d)
            characteristic = np.polyadd(np.polymul([1.0, -1.0], den_d), controller)
            if np.max(np.abs(np.roots(characteristic))) >= 1.0:
                continue
            crossing = int(np.argmin(np.abs(np.abs(loop) - 1.0)))
            crossover = float(np.angle(z[crossing])) / (2 * math.pi * T)
            best = PiTuning(float(kp), float(ki), ms, crossover)
    if best is None:
        raise ValueError("no stable PI gains meet the sensitivity bound on this model")
    return best
