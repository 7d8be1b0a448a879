"""Run one simulation: validated inputs in, a signal table and an energy balance out.

This is the object-shaped side of the time loop: it checks the scenario,
chooses the integration step, samples the inputs onto the grids the compiled
kernel wants, runs it and turns its arrays into a named table.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import pandas as pd

from qualify.control.dispatch import controller_argument
from qualify.control.interface import TorqueController
from qualify.control.servo import servo_constants
from qualify.errors import ParameterError, SimulationDiverged
from qualify.jit import jit, uncached
from qualify.loads import LoadCalculator, LoadReference, load_reference
from qualify.profiles import Profile
from qualify.rig.friction import FrictionBundle, FrictionModel, friction_argument
from qualify.rig.params import Rig, servo_period
from qualify.rig.plant import (
    ACTUATOR_COUPLED,
    ACTUATOR_MODES,
    ACTUATOR_PRESCRIBED,
    N_STATES,
    STATE_NAMES,
    X_E_FRIC,
    X_E_IN,
    X_E_RES,
    X_E_VISC,
    X_THM,
    PlantConstants,
    derivatives,
    plant_constants,
    stored_energy,
)
from qualify.rig.sensors import sensor_constants
from qualify.sim.kernel import (
    STATUS_BAD_CONTROL,
    STATUS_OK,
    STATUS_OUT_OF_BOUNDS,
    AllSignals,
    LoopInputs,
    LoopSettings,
    TrackingSignals,
    kernel_for,
    kernel_workspace,
)
from qualify.sim.measure import (
    N_NOISE,
    NOISE_ACTUATOR_CURRENT,
    NOISE_MOTOR_CURRENT,
    NOISE_TORQUE,
)
from qualify.sim.noise import standard_normal_table
from qualify.sim.signals import SIGNAL_NAMES, TRACKING_SIGNALS

# RK4 substep rule: h * (spectral radius of the linearised plant) <= this.
# RK4's stability limit on the negative real axis is 2.785; 1.0 keeps the
# fastest (electrical) mode accurate to about 0.3 % per step.
RK4_STEP_RADIUS = 1.0
RK4_STABILITY_RADIUS = 2.785

TorqueReference = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


def sine_torque_reference(
    amplitude_Nm: float, frequency_Hz: float, offset_Nm: float = 0.0
) -> TorqueReference:
    """T_r = offset + A sin(w t) with its analytic derivatives, for ``Scenario.torque_ref``."""
    w = 2 * math.pi * frequency_Hz

    def reference(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s, c = np.sin(w * t), np.cos(w * t)
        return offset_Nm + amplitude_Nm * s, amplitude_Nm * w * c, -amplitude_Nm * w * w * s

    return reference


@dataclass(frozen=True)
class SimOptions:
    """How to integrate: control rate, RK4 substeps per control period, noise seed; and
    what to record: every signal, or (``tracking``) only ``TRACKING_SIGNALS``, a loop
    about a tenth faster for a run whose criteria read no other."""

    control_rate_Hz: float = 10_000.0
    substeps: int | None = None  # None: chosen from the plant's fastest mode
    seed: int = 0
    signals: Literal["all", "tracking"] = "all"  # every signal, or TRACKING_SIGNALS alone


@dataclass(frozen=True)
class Scenario:
    """What drives one run (all SI).

    ``actuator`` is ``coupled`` (the actuator under test follows the
    profile's command with its servo), ``locked`` (theta_a = 0) or
    ``prescribed`` (theta_a is the profile's command exactly: an ideal
    actuator). The torque reference comes from ``load`` applied to the
    profile, or directly from ``torque_ref`` (T_r and its first two
    derivatives as functions of time); with neither it is zero.
    ``duration_s`` defaults to the whole control periods of the profile.
    """

    duration_s: float | None = None
    actuator: str = "coupled"
    profile: Profile | None = None
    load: LoadCalculator | None = None
    torque_ref: TorqueReference | None = None


@dataclass(frozen=True)
class EnergyBalance:
    """Energy flows over a run [J]: what went in, where it went, what is stored."""

    electrical_in_J: float
    resistive_J: float
    viscous_J: float
    friction_J: float
    stored_change_J: float

    @property
    def residual_J(self) -> float:
        """Energy in minus energy accounted for (0 for a conservative model)."""
        accounted = self.resistive_J + self.viscous_J + self.friction_J + self.stored_change_J
        return self.electrical_in_J - accounted


@dataclass
class SimulationResult:
    """Signals on the control grid, the energy balance, how the run was integrated, and the
    torque controller's internal state at the end (e.g. learned fuzzy weights)."""

    signals: pd.DataFrame
    energy: EnergyBalance
    control_period_s: float
    substeps: int
    controller_state: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def step_s(self) -> float:
        """The RK4 integration step [s]."""
        return self.control_period_s / self.substeps


def spectral_radius(p: PlantConstants, friction, mode: int) -> float:
    """Largest |eigenvalue| [1/s] of the plant linearised at rest (central differences).

    ``friction`` is the friction model's compiled argument.
    """
    jacobian = (
        _jacobian_at_rest if isinstance(friction, FrictionBundle) else uncached(_jacobian_at_rest)
    )
    return float(np.max(np.abs(np.linalg.eigvals(jacobian(p, friction, mode)))))


@jit
def _jacobian_at_rest(p: PlantConstants, friction, mode: int) -> np.ndarray:
    """d(rates)/d(state) of the 10 dynamic states at rest, central differences of 1e-6
    (one compiled call: twenty calls from Python cost more than the differences)."""
    n = 10  # the dynamic states; the energy integrals feed nothing back
    eps = 1e-6
    jac = np.zeros((n, n))
    d_plus, d_minus = np.zeros(N_STATES), np.zeros(N_STATES)
    for j in range(n):
        xp, xm = np.zeros(N_STATES), np.zeros(N_STATES)
        xp[j] += eps
        xm[j] -= eps
        derivatives(xp, 0.0, 0.0, mode, 0.0, 0.0, p, friction, d_plus)
        derivatives(xm, 0.0, 0.0, mode, 0.0, 0.0, p, friction, d_minus)
        for i in range(n):
            jac[i, j] = (d_plus[i] - d_minus[i]) / (2 * eps)
    return jac


def choose_substeps(
    p: PlantConstants,
    friction: FrictionModel,
    mode: int,
    dt: float,
    max_speed_rad_s: float,
) -> int:
    """RK4 substeps per control period so that h times the fastest mode stays <= 1.

    The fastest mode is the larger of the linearised plant's spectral radius
    and the friction model's own fastest mode at the largest possible speed
    (LuGre: the bristle mode sigma0 |v| / F_c).
    """
    rho = spectral_radius(p, friction_argument(friction), mode)
    if friction.enabled:
        rho = max(rho, friction.fastest_mode_1_per_s(max_speed_rad_s))
    return max(1, math.ceil(rho * dt / RK4_STEP_RADIUS))


def check_substeps(
    p: PlantConstants, friction: FrictionModel, mode: int, dt: float, substeps: int
) -> None:
    """Reject a substep count that puts the linearised plant outside RK4's stability region."""
    rho = spectral_radius(p, friction_argument(friction), mode)
    needed = math.ceil(rho * dt / RK4_STABILITY_RADIUS)
    if substeps < max(1, needed):
        raise ParameterError(
            f"options.substeps: {substeps} per control period is outside RK4's stability "
            f"region for this rig (fastest mode {rho:.3g} 1/s needs at least {needed}); "
            "leave it unset to choose automatically"
        )


def _control_grid(duration_s: float, dt: float) -> int:
    n_steps = round(duration_s / dt)
    if n_steps < 1 or not math.isclose(n_steps * dt, duration_s, rel_tol=1e-9, abs_tol=1e-12):
        raise ParameterError(
            f"scenario.duration_s: expected a positive whole number of control periods "
            f"({dt:g} s), got {duration_s!r}"
        )
    return n_steps


def _profile_grid(duration_s: float, dt: float) -> int:
    """The control periods a profile of this length holds: all of them, a recorded profile's
    last partial period left out (its jittered time stamps end anywhere)."""
    n_steps = round(duration_s / dt)
    if not math.isclose(n_steps * dt, duration_s, rel_tol=1e-9, abs_tol=1e-12):
        n_steps = math.floor(duration_s / dt)
    return _control_grid(n_steps * dt, dt) if n_steps >= 1 else _control_grid(duration_s, dt)


def _sampled(name: str, values: object, n: int) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    if array.shape != (n,):
        raise ParameterError(f"scenario.{name}: expected {n} samples, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ParameterError(f"scenario.{name}: contains non-finite values")
    return array


def simulate(
    rig: Rig,
    controller: TorqueController,
    scenario: Scenario,
    options: SimOptions | None = None,
) -> SimulationResult:
    """Simulate the rig under ``controller`` for ``scenario``; raises on bad input or divergence."""
    options = options or SimOptions()
    if scenario.actuator not in ACTUATOR_MODES:
        raise ParameterError(
            f"scenario.actuator: expected one of {sorted(ACTUATOR_MODES)}, "
            f"got {scenario.actuator!r}"
        )
    mode = ACTUATOR_MODES[scenario.actuator]
    profile = scenario.profile
    if mode == ACTUATOR_PRESCRIBED and profile is None:
        raise ParameterError("scenario.profile: the prescribed mode needs the actuator motion")
    if scenario.load is not None and profile is None:
        raise ParameterError("scenario.profile: a load calculator needs a profile")
    if scenario.load is not None and scenario.torque_ref is not None:
        raise ParameterError("scenario: give a load calculator or a torque_ref, not both")
    if options.control_rate_Hz <= 0:
        raise ParameterError(
            f"options.control_rate_Hz: expected > 0, got {options.control_rate_Hz}"
        )
    if options.signals not in ("all", "tracking"):
        raise ParameterError(f"options.signals: expected all or tracking, got {options.signals!r}")
    dt = 1.0 / options.control_rate_Hz
    duration_s = scenario.duration_s
    if duration_s is None:
        if profile is None:
            raise ParameterError("scenario.duration_s: needed when there is no profile")
        n_steps = _profile_grid(profile.duration_s, dt)
    else:
        n_steps = _control_grid(duration_s, dt)
    t = np.arange(n_steps) * dt

    servo_every = servo_period(rig, options.control_rate_Hz)

    p = plant_constants(rig)
    command = None
    if profile is not None:  # a synthetic profile's from its cache (the same values)
        on_grid = getattr(profile, "command_on_grid", None)
        command = on_grid(n_steps, dt) if on_grid is not None else profile.command(t)
    theta_cmd = np.zeros(n_steps)
    if mode == ACTUATOR_COUPLED and command is not None:
        theta_cmd = _sampled("profile command", command[0], n_steps)
    reference = _torque_reference(scenario, t, dt, command)

    # the drive's voltage limit bounds the loading motor's speed; an imposed motion may exceed it
    max_speed = p.V_max / p.k_b
    prescribed_angle = prescribed_speed = np.zeros(0)
    if mode == ACTUATOR_PRESCRIBED:
        coarse_speed = _sampled("profile rate", command[1], n_steps)
        max_speed += float(np.max(np.abs(coarse_speed)))
    if options.substeps is None:
        n_sub = choose_substeps(p, rig.friction, mode, dt, max_speed)
    else:
        n_sub = options.substeps
        check_substeps(p, rig.friction, mode, dt, n_sub)
    if mode == ACTUATOR_PRESCRIBED:
        stage_t = np.arange(2 * n_steps * n_sub + 1) * (dt / (2 * n_sub))
        angle, speed, _ = profile.command(stage_t)
        prescribed_angle = _sampled("profile command", angle, stage_t.size)
        prescribed_speed = _sampled("profile rate", speed, stage_t.size)

    noise = sensor_noise(rig, n_steps, options.seed)

    x = np.zeros(N_STATES)
    th_a_start = prescribed_angle[0] if mode == ACTUATOR_PRESCRIBED else 0.0
    x[X_THM] = th_a_start  # the rig starts at rest with the shaft untwisted
    stored_start = stored_energy(x, mode, th_a_start, p)
    # every element is written by the kernel before it is read (a diverged run raises instead)
    all_signals = options.signals == "all"
    if all_signals:
        columns = [*SIGNAL_NAMES, *(f"ctrl_{name}" for name in controller.diagnostics)]
    else:
        columns = list(TRACKING_SIGNALS)
    out = np.empty((len(columns), n_steps))
    controller_state = controller.initial_state()
    if not (
        isinstance(controller_state, np.ndarray)
        and controller_state.dtype == np.float64
        and controller_state.ndim == 1
        and controller_state.flags.c_contiguous
    ):
        raise ParameterError(
            f"controller {type(controller).__name__}: initial_state() must return a 1-D "
            f"float64 array, got {controller_state!r:.60}"
        )
    friction = friction_argument(rig.friction)
    controller_record = controller_argument(controller, dt)
    kernel = kernel_for(controller_record, friction)  # cached, unless a plug-in
    status, k_stop, state_index = kernel(
        p,
        friction,
        sensor_constants(rig, dt),
        servo_constants(rig.actuator),
        controller_record,
        LoopSettings(
            mode=mode,
            dt=dt,
            n_sub=n_sub,
            servo_every=servo_every,
            n_diagnostics=len(controller.diagnostics),
        ),
        LoopInputs(
            theta_cmd=_loop_table(theta_cmd),
            reference_base=_loop_table(reference.base),
            reference_gain=_loop_table(reference.gain),
            prescribed_angle=_loop_table(prescribed_angle),
            prescribed_speed=_loop_table(prescribed_speed),
            noise=_loop_table(noise),
        ),
        controller_state,
        x,
        out,
        kernel_workspace(len(controller.diagnostics), rig.timing.computation_delay_samples),
        AllSignals() if all_signals else TrackingSignals(),
    )
    if status != STATUS_OK:
        raise _divergence(status, k_stop, state_index, dt)

    signals = pd.DataFrame(out.T, columns=columns, copy=False)  # a view: no copy of the table
    th_a_end = prescribed_angle[-1] if mode == ACTUATOR_PRESCRIBED else 0.0
    energy = EnergyBalance(
        electrical_in_J=float(x[X_E_IN]),
        resistive_J=float(x[X_E_RES]),
        viscous_J=float(x[X_E_VISC]),
        friction_J=float(x[X_E_FRIC]),
        stored_change_J=stored_energy(x, mode, th_a_end, p) - stored_start,
    )
    return SimulationResult(
        signals=signals,
        energy=energy,
        control_period_s=dt,
        substeps=n_sub,
        controller_state=controller_state,
    )


def _loop_table(table: np.ndarray) -> np.ndarray:
    """``table`` as the one array type the compiled loop is built for: float64, C-ordered,
    writeable (copied only if it is not). A read-only or strided table (a broadcast
    constant, a column of a frame) would be a new signature, compiled for 20-40 s."""
    return np.require(table, np.float64, ["C_CONTIGUOUS", "WRITEABLE"])


def sensor_noise(rig: Rig, n_steps: int, seed: int) -> np.ndarray:
    """The sensors' noise table (channels x steps) drawn from ``seed``; no columns if noiseless."""
    stds = np.zeros(N_NOISE)
    stds[NOISE_TORQUE] = rig.sensors.torque.noise_std_Nm
    stds[NOISE_MOTOR_CURRENT] = stds[NOISE_ACTUATOR_CURRENT] = rig.sensors.current.noise_std_A
    if not np.any(stds > 0.0):
        return np.zeros((N_NOISE, 0))
    table = standard_normal_table(seed, N_NOISE, n_steps)  # compiled: twice numpy's speed
    table *= stds[:, None]  # in place: a second table of this size cost as much as the draws
    return table


def _torque_reference(
    scenario: Scenario, t: np.ndarray, dt: float, command: tuple | None
) -> LoadReference:
    n = t.size
    if scenario.load is not None:
        reference = load_reference(scenario.load, scenario.profile, t, dt, command)
        for name, table in (("base", reference.base), ("gain", reference.gain)):
            if not np.all(np.isfinite(table)):
                raise ParameterError(f"load: the torque reference ({name}) is not finite")
        return reference
    base = np.zeros((n, 3))
    if scenario.torque_ref is not None:
        for i, values in enumerate(scenario.torque_ref(t)):
            base[:, i] = _sampled("torque_ref", values, n)
    return LoadReference(base=base, gain=np.zeros((0, 3)))


def _divergence(status: int, k: int, state_index: int, dt: float) -> SimulationDiverged:
    time_s = k * dt
    if status == STATUS_BAD_CONTROL:
        what = "the torque controller's output"
        why = "is not finite"
    else:
        what = STATE_NAMES[state_index]
        why = "is not finite" if status != STATUS_OUT_OF_BOUNDS else "left its physical bounds"
    return SimulationDiverged(
        f"simulation diverged at t = {time_s:.6f} s: {what} {why} "
        "(numerically unstable: check the controller gains and the integration step)",
        time_s=time_s,
        state=what,
    )
