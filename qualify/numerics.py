"""Compiled numerical building blocks shared by the plant, the drive, the servo and controllers.

One definition each of the saturation and of the PI with conditional-integration
anti-windup, so the drive's analog current PIs (:mod:`qualify.rig.loading_motor`),
the actuator's servo (:mod:`qualify.control.servo`) and the PID baseline
(:mod:`qualify.control.pid`) cannot drift apart.
"""

from __future__ import annotations

from qualify.jit import jit


@jit
def clamp(x: float, limit: float) -> float:
    """x limited to [-limit, limit]."""
    if x > limit:
        return limit
    if x < -limit:
        return -limit
    return x


@jit
def anti_windup(raw: float, error: float, limit: float) -> tuple[float, bool]:
    """A PI's output ``raw`` clamped to +-limit, and whether its integrator may integrate.

    Conditional integration: the integrator stops only while the output is
    clamped and the error would drive it further into the limit (raw and error
    of the same sign); otherwise it integrates, also while clamped when the
    error pulls the output back.
    """
    out = clamp(raw, limit)
    return out, out == raw or raw * error < 0.0


@jit
def pi_step(
    error: float, integral: float, kp: float, ki: float, period: float, limit: float
) -> tuple[float, float]:
    """One sample of a discrete PI, u = clamp(kp e + I), I advanced by forward Euler
    (``I + ki period e``) unless winding up; returns u and the new I."""
    out, integrating = anti_windup(kp * error + integral, error, limit)
    if integrating:
        integral += ki * period * error
    return out, integral
