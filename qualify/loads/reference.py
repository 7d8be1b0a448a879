"""The torque reference and its derivatives, as the control loop consumes them.

The loop forms, at each sample k, from the measured actuator angle theta,
speed omega and filtered acceleration alpha (measured-angle loads) or from
the tables alone (commanded-angle loads):

    T_r     = base0 + gain0 theta
    dT_r    = base1 + gain1 theta + gain0 omega
    d2T_r   = base2 + gain2 theta + 2 gain1 omega + gain0 alpha

(the product rule on T_r = A(t) + G(t) theta). For commanded-angle loads the
whole reference is in ``base``, computed here from the profile's analytic
command derivatives; for a nonlinear (table) load,

    dT_r  = F_t + F_d delta'
    d2T_r = F_tt + 2 F_td delta' + F_dd delta'^2 + F_d delta''

with the delta-partials F_d, F_dd from the load model and the explicit time
dependence through the flight conditions (F_t, F_tt, F_td) by central
differences over one control period. Constant flight conditions make those
exactly zero.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from qualify.jit import jit
from qualify.loads.calculators import (
    HingeMomentLoad,
    LinearHingeCoefficients,
    LoadCalculator,
    LoadError,
)
from qualify.profiles import ConstantFlight, RecordedProfile
from qualify.profiles.base import Command, FlightConditions, Profile


@dataclass(frozen=True)
class LoadReference:
    """Per-sample tables of the torque reference: ``base`` (n, 3) and ``gain`` (n, 3) or empty."""

    base: np.ndarray
    gain: np.ndarray


def _constant_conditions(profile: Profile) -> bool:
    """Synthetic and function profiles fly at constant conditions; recorded ones may not."""
    return isinstance(getattr(profile, "flight", None), ConstantFlight) and not isinstance(
        profile, RecordedProfile
    )


def _broadcast(conditions: FlightConditions, n: int) -> FlightConditions:
    def full(values: np.ndarray | None) -> np.ndarray | None:
        return None if values is None else np.full(n, values[0])

    return FlightConditions(
        altitude_m=full(conditions.altitude_m),
        alpha_rad=full(conditions.alpha_rad),
        mach=full(conditions.mach),
        airspeed_m_s=full(conditions.airspeed_m_s),
    )


def _derivatives(before: np.ndarray, now: np.ndarray, after: np.ndarray, dt: float) -> np.ndarray:
    """(value, first, second derivative) by central differences over dt."""
    return np.column_stack([now, (after - before) / (2 * dt), (after - 2 * now + before) / dt**2])


@jit
def _commanded_linear(
    A: np.ndarray, G: np.ndarray, delta: np.ndarray, rate: np.ndarray, accel: np.ndarray
) -> np.ndarray:
    """(T_r, dT_r, d2T_r) of T_r = A(t) + G(t) delta(t) at each sample, by the product rule.

    A and G are (value, first, second derivative) rows: one row (constant
    flight conditions) or one a sample. In one pass: the same operations in
    the same order as the array expressions they replace, without their ten
    temporaries of the profile's length.
    """
    n = delta.shape[0]
    base = np.empty((n, 3))
    for k in range(n):
        j = k if A.shape[0] > 1 else 0
        base[k, 0] = A[j, 0] + G[j, 0] * delta[k]
        base[k, 1] = A[j, 1] + G[j, 1] * delta[k] + G[j, 0] * rate[k]
        base[k, 2] = A[j, 2] + G[j, 2] * delta[k] + 2 * G[j, 1] * rate[k] + G[j, 0] * accel[k]
    return base


def load_reference(
    load: LoadCalculator,
    profile: Profile,
    t: np.ndarray,
    dt: float,
    command: Command | None = None,
) -> LoadReference:
    """Tables of the torque reference of ``load`` driven by ``profile`` on the grid t.

    ``command`` is the profile's command on t, if the caller has it already.
    """
    delta, rate, accel = command if command is not None else profile.command(t)
    linear = not isinstance(load, HingeMomentLoad) or isinstance(
        load.coefficients, LinearHingeCoefficients
    )
    constant = _constant_conditions(profile)
    if constant:  # one evaluation, exactly zero time derivatives
        now = profile.conditions(t[:1])
        shifted = [now] * 3 if linear else [_broadcast(now, t.size)] * 3
    else:
        shifted = [profile.conditions(t - dt), profile.conditions(t), profile.conditions(t + dt)]
    if linear:
        (A0, G0), (A1, G1), (A2, G2) = (load.linear_terms(c) for c in shifted)
        A, G = _derivatives(A0, A1, A2, dt), _derivatives(G0, G1, G2, dt)  # one row if constant
        if load.angle_source == "measured":
            if constant:  # the one row holds at every sample
                A, G = np.repeat(A, t.size, axis=0), np.repeat(G, t.size, axis=0)
            return LoadReference(base=A, gain=G)
        base = _commanded_linear(A, G, delta, rate, accel)
        return LoadReference(base=base, gain=np.zeros((0, 3)))
    if load.angle_source == "measured":
        raise LoadError(
            "load.angle_source: a hinge-moment table needs the commanded angle "
            "(the table is not linear in the fin angle)"
        )
    (F0, Fd0, _), (F1, Fd1, Fdd1), (F2, Fd2, _) = (load.moment(c, delta) for c in shifted)
    F = _derivatives(F0, F1, F2, dt)
    F_td = (Fd2 - Fd0) / (2 * dt)
    base = np.column_stack(
        [
            F[:, 0],
            F[:, 1] + Fd1 * rate,
            F[:, 2] + 2 * F_td * rate + Fdd1 * rate**2 + Fd1 * accel,
        ]
    )
    return LoadReference(base=base, gain=np.zeros((0, 3)))
