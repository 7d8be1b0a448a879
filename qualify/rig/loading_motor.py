"""The PMSM loading motor and its drive, in the power-invariant d-q frame.

    L_q di_q/dt = u_q - R i_q - P w L_d i_d - k_b w
    L_d di_d/dt = u_d - R i_d + P w L_q i_q
    T_e         = k_t i_q + P (L_d - L_q) i_d i_q

(seed Eq. 1 with its stray "=" removed, and with k_t = k_b = P psi_m for the
power-invariant transform, which is what the seed's equal k_t and k_b mean.)
The drive holds i_d at 0 with an analog PI. On the q axis it is either a
voltage amplifier, u_q = k_u u (the seed), or, with the current loop enabled,
an analog PI on i_q following the command k_ci u. In voltage mode the
current limit is a back-emf-compensated voltage window, k_b w +- R I_lim,
set at each sample, so the settled current never exceeds I_lim (the
current may overshoot by its L/R transient); then the supply clamps.
"""

from __future__ import annotations

from qualify.jit import jit
from qualify.numerics import anti_windup, clamp


@jit
def drive_command(
    u: float,
    w_m: float,
    k_u: float,
    R: float,
    k_b: float,
    current_limit: float,
    V_max: float,
    current_loop: bool,
    k_ci: float,
) -> tuple[float, bool, bool]:
    """The drive's held q-axis input for controller output u, and which limit acts.

    Returns the voltage (voltage mode, :func:`amplifier_voltage`) or current
    command (current-loop mode), whether the current limit clips it and
    whether the voltage limit does.
    """
    if current_loop:
        wanted = k_ci * u
        command = clamp(wanted, current_limit)
        return command, command != wanted, False
    windowed = k_u * u
    back_emf = k_b * w_m
    highest, lowest = back_emf + R * current_limit, back_emf - R * current_limit
    limited = windowed > highest or windowed < lowest
    if windowed > highest:
        windowed = highest
    elif windowed < lowest:
        windowed = lowest
    command = clamp(windowed, V_max)
    return command, limited, command != windowed


@jit
def pi_with_clamp(error: float, integral: float, kp: float, ki: float, limit: float):
    """Output of an analog PI clamped to +-limit, and d(integral)/dt (0 while winding up)."""
    out, integrating = anti_windup(kp * error + ki * integral, error, limit)
    return out, error if integrating else 0.0


@jit
def current_derivatives(
    u_q: float,
    u_d: float,
    i_q: float,
    i_d: float,
    w_m: float,
    R: float,
    L_d: float,
    L_q: float,
    k_b: float,
    P: float,
    inverse_L_d: float,
    inverse_L_q: float,
) -> tuple[float, float]:
    """di_q/dt and di_d/dt [A/s] of the d-q stator equations (``inverse_L_*`` = 1 / L_*)."""
    di_q = (u_q - R * i_q - P * w_m * L_d * i_d - k_b * w_m) * inverse_L_q
    di_d = (u_d - R * i_d + P * w_m * L_q * i_q) * inverse_L_d
    return di_q, di_d


@jit
def electromagnetic_torque(i_q: float, i_d: float, k_t: float, P: float, L_d: float, L_q: float):
    """T_e [Nm]: magnet torque plus reluctance torque (zero when L_d = L_q)."""
    return k_t * i_q + P * (L_d - L_q) * i_d * i_q
