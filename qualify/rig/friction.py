"""LuGre friction (Canudas de Wit, Olsson, Astrom and Lischinsky, 1995).

    g(v)  = F_c + (F_s - F_c) exp(-(v / v_s)^2)          Stribeck curve
    dz/dt = v - sigma0 |v| z / g(v)                      mean bristle deflection
    T_f   = sigma0 z + sigma1 dz/dt + sigma2 v           friction torque

At constant velocity z settles to g(v) sgn(v) / sigma0, so
T_f = g(v) sgn(v) + sigma2 v. For small motions about rest, T_f ~ sigma0 z with
z ~ displacement: the bristles act as a spring of stiffness sigma0.
"""

from __future__ import annotations

import math

from qualify.jit import jit

# (v / v_s)^2 above which exp(-(v / v_s)^2) < 2e-22 no longer changes g(v) in
# double precision; skipping it avoids libm's slow path for tiny results.
_STRIBECK_EXPONENT_CUTOFF = 50.0


@jit
def stribeck(v: float, F_c: float, F_s: float, v_s: float) -> float:
    """Stribeck curve g(v) [Nm]: F_s at rest, F_c at speed."""
    x = (v / v_s) ** 2
    if x > _STRIBECK_EXPONENT_CUTOFF:
        return F_c
    return F_c + (F_s - F_c) * math.exp(-x)


@jit
def lugre(
    v: float,
    z: float,
    F_c: float,
    F_s: float,
    v_s: float,
    sigma0: float,
    sigma1: float,
    sigma2: float,
) -> tuple[float, float]:
    """Bristle rate dz/dt [rad/s] and friction torque T_f [Nm] at velocity v and state z."""
    g = stribeck(v, F_c, F_s, v_s)
    dz = v - sigma0 * abs(v) * z / g
    return dz, sigma0 * z + sigma1 * dz + sigma2 * v
