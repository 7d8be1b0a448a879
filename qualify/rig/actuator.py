"""The actuator under test: a BLDC motor (as its equivalent DC machine) behind a gearbox.

Everything is referred to the output shaft, which the rig's shaft joins:

    L_a di_a/dt = v_a - R_a i_a - k_b,a N w_a
    J_a dw_a/dt = N k_t,a i_a - B_a w_a + T_L          J_a = N^2 J_rotor + J_output

The gear is rigid and lossless apart from the viscous B_a; T_L, the shaft
torque, acts on the actuator with a plus sign (see ``docs/model.md``).
"""

from __future__ import annotations

from qualify.jit import jit


@jit
def actuator_derivatives(
    v_a: float,
    i_a: float,
    w_a: float,
    T_L: float,
    R_a: float,
    inverse_L_a: float,
    k_t_a: float,
    k_b_a: float,
    N: float,
    inverse_J_a: float,
    B_a: float,
) -> tuple[float, float]:
    """di_a/dt [A/s] and dw_a/dt [rad/s^2] of the actuator under test (``inverse_L_a`` =
    1 / L_a, ``inverse_J_a`` = 1 / J_a)."""
    di_a = (v_a - R_a * i_a - k_b_a * N * w_a) * inverse_L_a
    dw_a = (N * k_t_a * i_a - B_a * w_a + T_L) * inverse_J_a
    return di_a, dw_a
