"""The reference closed loop in plain Python: seed rig, prescribed actuator, AFSMC at 10 kHz.

Written independently of qualify's compiled kernel (same equations, see
docs/model.md and docs/control.md), with the seed's parameters and the AFSMC's
default gains, so that its torque-tracking metrics can be compared with ours.
"""

from __future__ import annotations

import bisect
import math

import numpy as np

from qualify.control import AdaptiveFuzzySlidingMode
from qualify.profiles.synthetic import DEFAULT_MANOEUVRE

# seed rig (docs/model.md)
R, L, KT, KB, J, B, KU = 7.5, 1e-3, 5.7325, 5.7325, 0.04, 0.244, 10.0
P_POLES, V_MAX, I_MAX, KS = 4.0, 300.0, 30.0, 950.0
FC, FS, VS, S0, S1, S2 = 2.7, 3.0, 0.001, 260.0, 2.5, 0.022
W_D = 2 * math.pi * 1000.0  # d-axis current loop bandwidth
KP_D, KI_D = L * W_D, R * W_D
GRADIENT = 10.0 * 180.0 / math.pi  # 10 Nm/deg, opposing
DT = 1e-4
ACCEL_TAU = 5e-4
CONTROLLER = AdaptiveFuzzySlidingMode()
WAYPOINT_TIMES = [t for t, _ in DEFAULT_MANOEUVRE]  # the manoeuvre's waypoints [s], [rad]
WAYPOINT_ANGLES = [math.radians(a) for _, a in DEFAULT_MANOEUVRE]


def command(t: float) -> tuple[float, float, float]:
    """The manoeuvre (docs/profiles_and_loads.md): a quintic smoothstep between waypoints;
    angle [rad], rate, acceleration at t."""
    times, angles = WAYPOINT_TIMES, WAYPOINT_ANGLES
    i = min(max(bisect.bisect_right(times, t) - 1, 0), len(times) - 2)
    span = times[i + 1] - times[i]
    x = min(max((t - times[i]) / span, 0.0), 1.0)
    rise = angles[i + 1] - angles[i]
    angle = angles[i] + rise * x**3 * (10 - 15 * x + 6 * x * x)
    if not times[0] <= t <= times[-1]:
        return angle, 0.0, 0.0
    rate = rise * 30 * x * x * (1 - x) ** 2 / span
    accel = rise * 60 * x * (1 - x) * (1 - 2 * x) / span**2
    return angle, rate, accel


def motion(t: float) -> tuple[float, float]:
    """The prescribed actuator angle and rate at t."""
    angle, rate, _ = command(t)
    return angle, rate


def clamp(x: float, limit: float) -> float:
    return max(-limit, min(limit, x))


def rhs(x: list[float], v_q: float, th_a: float) -> list[float]:
    """d/dt of [i_q, i_d, xi_d, w_m, th_m, z] with the held q voltage and the actuator angle."""
    i_q, i_d, xi_d, w, th_m, z = x
    raw = KP_D * (-i_d) + KI_D * xi_d
    u_d = clamp(raw, V_MAX)
    dxi_d = 0.0 if (u_d != raw and raw * (-i_d) > 0) else -i_d
    di_q = (v_q - R * i_q - P_POLES * w * L * i_d - KB * w) / L
    di_d = (u_d - R * i_d + P_POLES * w * L * i_q) / L
    g = FC + (FS - FC) * math.exp(-((w / VS) ** 2))
    dz = w - S0 * abs(w) * z / g
    friction = S0 * z + S1 * dz + S2 * w
    t_load = KS * (th_m - th_a)
    dw = (KT * i_q - B * w - friction - t_load) / J
    return [di_q, di_d, dxi_d, dw, w, dz]


class Afsmc:
    """The AFSMC of docs/control.md, default gains, fuzzy system on (omega_m, torque)."""

    def __init__(self) -> None:
        c = CONTROLLER
        n = c.nominal
        self.a, self.b = n.a, n.b
        self.lam, self.kd, self.w, self.phi = (
            c.lambda_1_per_s,
            c.K_d_1_per_s,
            c.switching_gain_Nm_s2,
            c.boundary_layer_Nm_s,
        )
        self.gamma_dt, self.bound, self.u_max = (
            c.adaptation_gain_1_per_s2 * DT,
            c.weight_bound_Nm_s2,
            c.output_limit_V,
        )
        self.inputs = [
            (i.minimum, (i.maximum - i.minimum) / (i.sets - 1), i.sets, i.width_factor)
            for i in c.fuzzy.inputs
        ]
        self.weights = [0.0] * c.fuzzy.rules

    def memberships(
        self, x: float, c0: float, spacing: float, sets: int, width: float
    ) -> list[float]:
        sigma = width * spacing
        mu = [math.exp(-0.5 * ((x - (c0 + j * spacing)) / sigma) ** 2) for j in range(sets)]
        total = sum(mu)
        return [m / total for m in mu]

    def step(
        self,
        torque: float,
        w_m: float,
        w_a: float,
        accel_a: float,
        t_r: float,
        dt_r: float,
        d2t_r: float,
    ) -> float:
        e = torque - t_r
        torque_rate = KS * (w_m - w_a)
        de = torque_rate - dt_r
        s = de + self.lam * e
        f_measured = (KS / J) * torque + KS * (accel_a + self.a * w_a)
        first = self.memberships(w_m, *self.inputs[0])
        second = self.memberships(torque, *self.inputs[1])
        xi = [m1 * m2 for m2 in second for m1 in first]
        f_fuzzy = sum(w * x for w, x in zip(self.weights, xi, strict=True))
        self.weights = [
            clamp(w - self.gamma_dt * s * x, self.bound)
            for w, x in zip(self.weights, xi, strict=True)
        ]
        sat = clamp(s / self.phi, 1.0)
        u = (
            self.a * torque_rate
            + f_measured
            + f_fuzzy
            + d2t_r
            - self.lam * de
            - self.kd * s
            - self.w * sat
        ) / self.b
        return clamp(u, self.u_max)


def amplifier(u: float, w_m: float) -> float:
    """The voltage-mode amplifier with its back-emf-compensated current window."""
    v = KU * u
    v = min(max(v, KB * w_m - R * I_MAX), KB * w_m + R * I_MAX)
    return clamp(v, V_MAX)


def reference(t: float) -> tuple[float, float, float]:
    """T_r = -C theta_cmd and its derivatives (the prescribed actuator follows the command)."""
    angle, rate, accel = command(t)
    return -GRADIENT * angle, -GRADIENT * rate, -GRADIENT * accel


def run(advance, duration_s: float = 10.0) -> dict[str, np.ndarray]:
    """The sampled loop; ``advance(x, v_q, t0, t1)`` integrates the plant over one period."""
    n = round(duration_s / DT)
    x = [0.0] * 6
    controller = Afsmc()
    accel_estimate, w_previous = 0.0, 0.0
    gain = DT / (ACCEL_TAU + DT)
    torque_out, reference_out = np.zeros(n), np.zeros(n)
    for k in range(n):
        t = k * DT
        th_a, w_a = motion(t)
        if k > 0:
            accel_estimate += gain * ((w_a - w_previous) / DT - accel_estimate)
        w_previous = w_a
        torque = KS * (x[4] - th_a)
        t_r, dt_r, d2t_r = reference(t)
        u = controller.step(torque, x[3], w_a, accel_estimate, t_r, dt_r, d2t_r)
        v_q = amplifier(u, x[3])
        torque_out[k], reference_out[k] = torque, t_r
        x = advance(x, v_q, t, t + DT)
    return {
        "time_s": np.arange(n) * DT,
        "torque_load_Nm": torque_out,
        "torque_ref_Nm": reference_out,
    }


def rk4_advance(x: list[float], v_q: float, t0: float, t1: float) -> list[float]:
    """One classical RK4 step (the prescribed motion at the stage times)."""
    h = t1 - t0
    th0, _ = motion(t0)
    th1, _ = motion(t0 + h / 2)
    th2, _ = motion(t1)
    k1 = rhs(x, v_q, th0)
    k2 = rhs([a + h / 2 * b for a, b in zip(x, k1, strict=True)], v_q, th1)
    k3 = rhs([a + h / 2 * b for a, b in zip(x, k2, strict=True)], v_q, th1)
    k4 = rhs([a + h * b for a, b in zip(x, k3, strict=True)], v_q, th2)
    return [
        a + h / 6 * (p + 2 * q + 2 * r + s) for a, p, q, r, s in zip(x, k1, k2, k3, k4, strict=True)
    ]
