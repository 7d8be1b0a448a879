"""Parameters of the simulated load-simulator rig, in SI units.

The defaults are the seed's case-study rig (section 3.1.2 of the seed chapter,
as corrected in ``docs/model.md``). Every parameter can be overridden; names
carry their unit. Values the seed does not give (limits, pole pairs, the whole
actuator under test) are assumptions, documented field by field and in
``docs/model.md``.

These models are the user-facing, validated description. The compiled
simulation kernel reads the flat :class:`~qualify.rig.plant.PlantConstants`
built from them by :func:`~qualify.rig.plant.plant_constants`.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    ValidatorFunctionWrapHandler,
    field_validator,
)
from pydantic_core import InitErrorDetails, PydanticCustomError

from qualify.errors import ParameterError
from qualify.fields import NonNegative, Positive, StrictModel
from qualify.rig.friction import FRICTION_MODELS, FrictionSpec
from qualify.rig.friction import CoulombViscousFriction as CoulombViscousFriction  # re-exported
from qualify.rig.friction import LuGreFriction as LuGreFriction  # re-exported
from qualify.validation import error_lines, set_parameter


class CurrentLoop(StrictModel):
    """Optional inner PI loop on the loading motor's q-axis current.

    With it enabled the amplifier input ``u`` (V) is a current command
    ``i_q* = gain_A_per_V * u`` (clamped to the current limit) and an analog PI
    drives the q-axis voltage. The PI zero cancels the electrical pole, so the
    closed current loop is first order with the given bandwidth.
    """

    enabled: bool = Field(False, description="Use the current loop instead of voltage mode.")
    bandwidth_Hz: Positive = Field(1000.0, description="Closed current-loop bandwidth [Hz].")
    gain_A_per_V: Positive | None = Field(
        None,
        description=(
            "Current command per volt of amplifier input [A/V]; default k_u/R, the "
            "voltage mode's stall-current gain, so both modes have the same static gain."
        ),
    )


class LoadingMotor(StrictModel):
    """PMSM loading motor with its drive, in the power-invariant d-q frame (k_t = k_b)."""

    resistance_ohm: Positive = Field(7.5, description="Stator resistance R [ohm] (seed).")
    inductance_d_H: Positive = Field(1e-3, description="d-axis inductance L_d [H] (seed L).")
    inductance_q_H: Positive = Field(1e-3, description="q-axis inductance L_q [H] (seed L).")
    torque_constant_Nm_per_A: Positive = Field(5.7325, description="k_t [Nm/A] (seed).")
    back_emf_constant_V_s_per_rad: Positive = Field(5.7325, description="k_b [V s/rad] (seed).")
    pole_pairs: Annotated[int, Field(ge=1, le=64)] = Field(
        4, description="Pole pairs P; only the d-q cross-coupling uses it (assumed)."
    )
    inertia_kg_m2: Positive = Field(0.04, description="Rotor and coupling inertia J [kg m^2].")
    viscous_damping_Nm_s_per_rad: NonNegative = Field(0.244, description="B [Nm s/rad] (seed).")
    amplifier_gain_V_per_V: Positive = Field(
        10.0, description="k_u: q-axis volts per volt of controller output u (seed)."
    )
    voltage_limit_V: Positive = Field(
        300.0, description="Per-axis voltage limit of the drive [V] (assumed, ~220 VAC bus)."
    )
    current_limit_A: Positive = Field(
        30.0, description="Drive peak current [A] (172 Nm; 2.5 x the continuous rating)."
    )
    continuous_current_A: Positive = Field(
        12.0, description="Drive continuous current [A] (69 Nm), the I^2 t foldback level."
    )
    thermal_time_constant_s: Positive = Field(
        12.0,
        description="Time constant of the drive's I^2 t model [s]: from cold the peak current "
        "lasts 2.1 s before the limit folds back to the continuous current.",
    )
    amplifier_bandwidth_Hz: NonNegative = Field(
        5000.0,
        description="First-order bandwidth of the voltage amplifier [Hz] (half a 16 kHz PWM "
        "period, 31 us); 0 ideal. Voltage mode only.",
    )
    d_axis_bandwidth_Hz: Positive = Field(
        1000.0, description="Bandwidth of the analog PI holding i_d at 0 [Hz] (assumed)."
    )
    current_loop: CurrentLoop = Field(default_factory=CurrentLoop)


class Shaft(StrictModel):
    """The shaft and torque sensor joining loading motor and actuator (seed Eq. 2)."""

    stiffness_Nm_per_rad: NonNegative = Field(
        950.0,
        description="Total stiffness K_s of sensor and shaft [Nm/rad] (seed); 0 decouples.",
    )


class TorqueSensor(StrictModel):
    """The torque flange and its read-out: gain and offset error, a second-order low-pass
    (the flange's own bandwidth and the anti-alias filter as one), noise, the converter's step.

    reading = quantise(H(s) [(1 + gain error) T_L + offset] + noise), H(s) = w^2 / (s^2 + 2 zeta w s
    + w^2), sampled at the control rate. Bandwidth 0 leaves the filter out.
    """

    bandwidth_Hz: NonNegative = Field(
        2000.0,
        description="Natural frequency of the second-order read-out filter [Hz]; 0 no filter "
        "(the 2 kHz anti-alias filter, fs/5, dominates a flange's 1-6 kHz).",
    )
    damping_ratio: Positive = Field(0.7071, description="Damping of that filter (Butterworth).")
    noise_std_Nm: NonNegative = Field(
        0.02, description="White noise on the reading [Nm] (0.01 % of a 200 Nm flange's range)."
    )
    resolution_Nm: NonNegative = Field(
        400.0 / 2**16, description="Converter step [Nm]; 0 ideal (16 bits over +-200 Nm)."
    )
    gain_error_pct: Annotated[float, Field(ge=-10.0, le=10.0)] = Field(
        0.05, description="Scale error of the reading [% of the torque] (accuracy class 0.05)."
    )
    offset_Nm: Annotated[float, Field(ge=-10.0, le=10.0)] = Field(
        0.02, description="Zero error left after taring [Nm] (0.01 % of 200 Nm)."
    )


class Encoder(StrictModel):
    """An incremental or absolute angle encoder: the angle truncated to whole counts."""

    counts_per_rev: NonNegative = Field(
        2.0**20, description="Counts per revolution; 0 ideal (the exact angle)."
    )


class SpeedEstimation(StrictModel):
    """How speed is estimated from an encoder's counts (the same method on both shafts).

    ``observer``: a tracking observer (alpha-beta filter, the loop of a resolver-to-digital
    converter) with both poles at exp(-2 pi f T); ``difference``: the backward difference of
    the counts through a first-order low-pass of corner f; ``ideal``: the exact speed (an
    idealisation, named on the report).
    """

    method: Literal["observer", "difference", "ideal"] = Field(
        "observer", description="observer, difference or ideal."
    )
    bandwidth_Hz: Positive = Field(
        1000.0, description="Observer pole frequency, or the difference filter's corner [Hz]."
    )


class CurrentSensor(StrictModel):
    """The drives' phase-current converters (loading drive and actuator servo alike)."""

    noise_std_A: NonNegative = Field(0.01, description="White noise on the reading [A].")
    resolution_A: NonNegative = Field(
        100.0 / 2**12, description="Converter step [A]; 0 ideal (12 bits over +-50 A)."
    )


class Sensors(StrictModel):
    """The measurement chain: every controller and servo input comes from these (seeded)."""

    torque: TorqueSensor = Field(default_factory=TorqueSensor)
    motor_encoder: Encoder = Field(
        default_factory=Encoder, description="Loading-motor encoder (20-bit optical, absolute)."
    )
    actuator_encoder: Encoder = Field(
        default_factory=Encoder, description="Actuator-side encoder on the rig's output shaft."
    )
    speed_estimation: SpeedEstimation = Field(default_factory=SpeedEstimation)
    acceleration_filter_time_constant_s: Positive = Field(
        5e-4,
        description=(
            "First-order low-pass on the differenced actuator speed estimate that estimates "
            "its acceleration [s] (318 Hz)."
        ),
    )
    current: CurrentSensor = Field(default_factory=CurrentSensor)


class ControlTiming(StrictModel):
    """When a command computed from the samples at t_k reaches the drive."""

    computation_delay_samples: Annotated[int, Field(ge=0, le=100)] = Field(
        1,
        description="Control periods between sampling and applying the torque controller's "
        "output (1: written at the next interrupt).",
    )


class BldcMotor(StrictModel):
    """The actuator's BLDC motor as its equivalent DC machine (assumed values)."""

    resistance_ohm: Positive = Field(0.3, description="Line-to-line resistance R_a [ohm].")
    inductance_H: Positive = Field(1.5e-4, description="Line-to-line inductance L_a [H].")
    torque_constant_Nm_per_A: Positive = Field(0.075, description="k_t,a [Nm/A].")
    back_emf_constant_V_s_per_rad: Positive = Field(0.075, description="k_b,a [V s/rad].")
    rotor_inertia_kg_m2: Positive = Field(1e-5, description="Rotor inertia [kg m^2].")


class Servo(StrictModel):
    """The actuator's digital position autopilot: a P-PI cascade with an inner current loop.

    Position P (optional I) gives a rate command, clamped by the rate limit; a
    velocity PI gives a current command, clamped by the current limit; a
    current PI gives the motor voltage, clamped by the supply. Each integrator
    stops while its output is clamped (conditional-integration anti-windup).
    The defaults give the small-signal response in :data:`ACTUATOR_DATASHEET`.
    """

    sample_rate_Hz: Positive = Field(
        10_000.0, description="Rate of the servo [Hz]; must divide the control rate."
    )
    position_kp_1_per_s: Positive = Field(81.7, description="Rate command per rad of error.")
    position_ki_1_per_s2: NonNegative = Field(0.0, description="Position integral gain.")
    rate_limit_rad_s: Positive = Field(5.236, description="Output rate limit [rad/s] (300 deg/s).")
    velocity_kp_A_s_per_rad: Positive = Field(3.92, description="Current per rad/s of error.")
    velocity_ki_A_per_rad: NonNegative = Field(222.0, description="Velocity integral gain.")
    current_kp_V_per_A: Positive = Field(0.471, description="Volts per ampere of current error.")
    current_ki_V_per_A_s: NonNegative = Field(942.0, description="Current integral gain.")


class ActuatorUnderTest(StrictModel):
    """A fin electromechanical actuator: BLDC motor, gearbox, output shaft and servo.

    The seed gives no values; these are a plausible tactical-missile fin EMA
    (150 Nm stall torque at the output, 300 deg/s rate, 60 V supply), see
    ``docs/model.md`` for the reasoning.
    """

    motor: BldcMotor = Field(default_factory=BldcMotor)
    gear_ratio: Positive = Field(100.0, description="Motor turns per output turn N.")
    output_inertia_kg_m2: Positive = Field(
        0.004, description="Output shaft, linkage and fin inertia [kg m^2]."
    )
    output_damping_Nm_s_per_rad: NonNegative = Field(
        0.5, description="Gear and bearing viscous losses at the output [Nm s/rad]."
    )
    supply_voltage_V: Positive = Field(60.0, description="Supply voltage [V].")
    current_limit_A: Positive = Field(20.0, description="Motor current limit [A].")
    servo: Servo = Field(default_factory=Servo)

    @property
    def stall_torque_Nm(self) -> float:
        """Output torque at the current limit [Nm]."""
        return self.gear_ratio * self.motor.torque_constant_Nm_per_A * self.current_limit_A

    @property
    def output_inertia_total_kg_m2(self) -> float:
        """Rotor inertia reflected through the gear plus the output inertia [kg m^2]."""
        return self.motor.rotor_inertia_kg_m2 * self.gear_ratio**2 + self.output_inertia_kg_m2


class Rig(StrictModel):
    """The whole simulated rig: loading motor, shaft and sensors, friction, actuator."""

    loading_motor: LoadingMotor = Field(default_factory=LoadingMotor)
    shaft: Shaft = Field(default_factory=Shaft)
    sensors: Sensors = Field(default_factory=Sensors)
    timing: ControlTiming = Field(default_factory=ControlTiming)
    friction: FrictionSpec = Field(
        default_factory=LuGreFriction,
        description="Friction on the loading motor; `model` chooses it: lugre (the default) or "
        "coulomb_viscous (qualify/rig/friction.py).",
    )
    actuator: ActuatorUnderTest = Field(default_factory=ActuatorUnderTest)

    @field_validator("friction", mode="wrap")
    @classmethod
    def _friction_paths(cls, value: Any, handler: ValidatorFunctionWrapHandler) -> Any:
        """Errors inside the chosen model at ``friction.<key>``, without pydantic's union tag
        (``friction.lugre.<key>``), so paths are those of the file."""
        try:
            return handler(value)
        except ValidationError as exc:
            details = []
            for err in exc.errors():
                loc = err["loc"]
                if loc and loc[0] in FRICTION_MODELS:
                    loc = loc[1:]
                detail = InitErrorDetails(type=err["type"], loc=loc, input=err["input"])
                if err["type"] == "union_tag_invalid" and isinstance(value, dict):
                    detail = InitErrorDetails(
                        type=PydanticCustomError(
                            "friction_model",
                            "unknown friction model, expected one of {models}",
                            {"models": ", ".join(FRICTION_MODELS)},
                        ),
                        loc=("model",),
                        input=value.get("model"),
                    )
                    details.append(detail)
                    continue
                if "ctx" in err:
                    detail["ctx"] = err["ctx"]
                details.append(detail)
            raise ValidationError.from_exception_data(exc.title, details) from None

    @classmethod
    def ideal(cls) -> Rig:
        """The rig with ideal sensing, no delay and an ideal amplifier (``rigs/ideal_rig.yaml``):
        for characterising the plant against analysis, never for a verdict on a controller."""
        return cls().with_overrides(IDEAL_SENSING)

    def with_overrides(self, overrides: dict[str, Any]) -> Rig:
        """A copy with dotted-path overrides applied, e.g. ``{"friction.enabled": False}``
        (the rules of :func:`~qualify.validation.set_parameter`)."""
        data = self.model_dump()
        for path, value in overrides.items():
            try:
                set_parameter(data, path, value)
            except ParameterError as exc:
                raise ParameterError(f"rig override {path!r}: {exc}") from None
        return build_rig(data, source=f"rig override {'/'.join(overrides)}")


IDEAL_SENSING: dict[str, Any] = {
    "sensors.torque": {
        "bandwidth_Hz": 0.0,
        "noise_std_Nm": 0.0,
        "resolution_Nm": 0.0,
        "gain_error_pct": 0.0,
        "offset_Nm": 0.0,
    },
    "sensors.motor_encoder.counts_per_rev": 0.0,
    "sensors.actuator_encoder.counts_per_rev": 0.0,
    "sensors.speed_estimation.method": "ideal",
    "sensors.current": {"noise_std_A": 0.0, "resolution_A": 0.0},
    "timing.computation_delay_samples": 0,
    "loading_motor.amplifier_bandwidth_Hz": 0.0,
}


def idealisations(rig: Rig) -> list[str]:
    """What of the measurement chain and the drive is idealised in this rig, in words."""
    s, found = rig.sensors, []
    if s.torque.bandwidth_Hz == 0.0:
        found.append("torque read-out without bandwidth limit")
    if s.torque.noise_std_Nm == 0.0 and s.torque.resolution_Nm == 0.0:
        found.append("torque reading without noise or quantisation")
    for name, encoder in (("motor", s.motor_encoder), ("actuator", s.actuator_encoder)):
        if encoder.counts_per_rev == 0.0:
            found.append(f"exact {name} angle (no encoder counts)")
    if s.speed_estimation.method == "ideal":
        found.append("exact shaft speeds (no speed estimation)")
    if s.current.noise_std_A == 0.0 and s.current.resolution_A == 0.0:
        found.append("exact current readings")
    if rig.timing.computation_delay_samples == 0:
        found.append("no computation delay")
    if rig.loading_motor.amplifier_bandwidth_Hz == 0.0:
        found.append("amplifier without bandwidth limit")
    return found


def override_problem(exc: ParameterError) -> str:
    """The part of an override error after its ``rig override 'path':`` prefix."""
    text = str(exc)
    return text.split(": ", 1)[1] if text.startswith("rig override") else text


def build_rig(data: Any, source: str = "rig", lines: bool = False) -> Rig:
    """Validate a nested mapping of rig parameters, raising :class:`ParameterError` on bad
    input, one line per problem: ``source: dotted.path: what is wrong``; ``lines``:
    ``source:line: ...``, data being the YAML document read from source."""
    try:
        return Rig.model_validate(data)
    except ValidationError as exc:
        raise ParameterError("\n".join(error_lines(exc, Rig, data, source, lines=lines))) from None


class ActuatorDatasheet(BaseModel):
    """What the default actuator under test claims, checked by the test suite.

    The small-signal figures come from the discrete-time linear analysis of the
    servo with the default gains (``docs/model.md``, "The actuator under test").
    """

    model_config = ConfigDict(frozen=True)

    bandwidth_Hz: float = 24.17
    step_overshoot_pct: float = 3.72
    static_error_rad: float = math.radians(0.01)
    stall_torque_Nm: float = 150.0
    rate_limit_rad_s: float = 5.236


ACTUATOR_DATASHEET = ActuatorDatasheet()


def servo_period(rig: Rig, control_rate_Hz: float) -> int:
    """Control periods per period of the actuator's servo; its rate must divide the
    control rate."""
    ratio = control_rate_Hz / rig.actuator.servo.sample_rate_Hz
    every = round(ratio)
    if every < 1 or not math.isclose(every, ratio, rel_tol=1e-9):
        raise ParameterError(
            "actuator.servo.sample_rate_Hz: expected an integer divisor of the control rate "
            f"{control_rate_Hz:g} Hz, got {rig.actuator.servo.sample_rate_Hz:g}"
        )
    return every
