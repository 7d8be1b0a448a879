"""The signal table a run records on the control-rate grid: names carry their units."""

from __future__ import annotations

SIGNALS: tuple[tuple[str, str], ...] = (
    ("time_s", "sample time"),
    ("theta_cmd_rad", "actuator command (prescribed angle in prescribed mode)"),
    ("theta_a_rad", "actuator output angle"),
    ("omega_a_rad_s", "actuator output speed"),
    ("theta_m_rad", "loading-motor angle"),
    ("omega_m_rad_s", "loading-motor speed"),
    ("torque_ref_Nm", "torque reference T_r"),
    ("torque_load_Nm", "shaft torque T_L = K_s (theta_m - theta_a), true value"),
    ("torque_meas_Nm", "torque sensor reading seen by the controller"),
    ("friction_Nm", "LuGre friction torque on the loading motor"),
    ("bristle_z_rad", "LuGre bristle deflection z"),
    ("u_V", "torque controller output (amplifier input)"),
    ("v_q_V", "loading-motor q-axis voltage"),
    ("v_d_V", "loading-motor d-axis voltage"),
    ("i_q_A", "loading-motor q-axis current"),
    ("i_d_A", "loading-motor d-axis current"),
    ("i_a_A", "actuator motor current"),
    ("v_a_V", "actuator motor voltage"),
)
SIGNAL_NAMES = tuple(name for name, _ in SIGNALS)
(
    S_TIME,
    S_THETA_CMD,
    S_THETA_A,
    S_OMEGA_A,
    S_THETA_M,
    S_OMEGA_M,
    S_TORQUE_REF,
    S_TORQUE_LOAD,
    S_TORQUE_MEAS,
    S_FRICTION,
    S_BRISTLE,
    S_U,
    S_V_Q,
    S_V_D,
    S_I_Q,
    S_I_D,
    S_I_A,
    S_V_A,
) = range(len(SIGNALS))
N_SIGNALS = len(SIGNALS)
