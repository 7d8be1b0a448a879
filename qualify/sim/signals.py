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
    ("torque_meas_Nm", "torque flange reading, as the controllers see it"),
    ("friction_Nm", "friction torque on the loading motor (the rig's friction model)"),
    ("bristle_z_rad", "friction state z: LuGre's bristle deflection (0 for a stateless model)"),
    ("u_V", "torque controller output (amplifier input)"),
    ("v_q_V", "loading-motor q-axis voltage"),
    ("v_d_V", "loading-motor d-axis voltage"),
    ("i_q_A", "loading-motor q-axis current"),
    ("i_d_A", "loading-motor d-axis current"),
    ("i_a_A", "actuator motor current"),
    ("v_a_V", "actuator motor voltage"),
    ("theta_a_meas_rad", "actuator-side encoder reading (whole counts)"),
    ("omega_a_est_rad_s", "actuator speed estimated from its encoder"),
    ("theta_m_meas_rad", "loading-motor encoder reading (whole counts)"),
    ("omega_m_est_rad_s", "loading-motor speed estimated from its encoder"),
    ("accel_a_est_rad_s2", "actuator acceleration estimate"),
    ("i_q_meas_A", "loading drive's q-axis current reading"),
    ("i_a_meas_A", "actuator current reading (read by its servo)"),
    ("u_applied_V", "controller output reaching the drive, after the computation delay"),
    ("current_limit_A", "drive current limit in force (peak, or continuous after I^2 t foldback)"),
    ("i2t_rms_A", "drive's I^2 t state as an RMS current (sqrt of i_q^2 low-passed)"),
    ("current_limited", "1 while the drive's current limit clips its command"),
    ("voltage_limited", "1 while the amplifier's voltage limit clips its command"),
)
SIGNAL_NAMES = tuple(name for name, _ in SIGNALS)
# The flight conditions stored beside the rig's signals (computed from the profile outside the
# time loop, qualify/loads/flight.py): NaN where a run has none (see docs/outputs.md).
FLIGHT_SIGNALS: tuple[tuple[str, str], ...] = (
    ("mach", "flight Mach number"),
    ("airspeed_m_s", "true air speed"),
    ("altitude_m", "geopotential altitude"),
    ("alpha_rad", "angle of attack of the vehicle"),
    ("dynamic_pressure_Pa", "dynamic pressure q"),
    ("hinge_moment_coeff", "hinge-moment coefficient C_h of M_h = q S c C_h"),
)
FLIGHT_NAMES = tuple(name for name, _ in FLIGHT_SIGNALS)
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
    S_THETA_A_MEAS,
    S_OMEGA_A_EST,
    S_THETA_M_MEAS,
    S_OMEGA_M_EST,
    S_ACCEL_A_EST,
    S_I_Q_MEAS,
    S_I_A_MEAS,
    S_U_APPLIED,
    S_CURRENT_LIMIT,
    S_I2T_RMS,
    S_CURRENT_LIMITED,
    S_VOLTAGE_LIMITED,
) = range(len(SIGNALS))
N_SIGNALS = len(SIGNALS)

# The signals a run records when it needs no more (``SimOptions.signals = "tracking"``): what
# the tracking criteria, the frequency response, the envelopes and the flight conditions
# read. A run that keeps no detail and whose criteria read only these records them alone (a
# loop about a tenth faster), in this order; its table has no other column.
TRACKING_SIGNALS = (
    "time_s",
    "theta_cmd_rad",
    "theta_a_rad",
    "theta_a_meas_rad",
    "torque_ref_Nm",
    "torque_load_Nm",
    "torque_meas_Nm",
    "u_V",
)
(
    T_TIME,
    T_THETA_CMD,
    T_THETA_A,
    T_THETA_A_MEAS,
    T_TORQUE_REF,
    T_TORQUE_LOAD,
    T_TORQUE_MEAS,
    T_U,
) = range(len(TRACKING_SIGNALS))
N_TRACKING = len(TRACKING_SIGNALS)
