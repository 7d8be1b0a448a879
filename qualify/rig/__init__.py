"""Physics of the simulated rig: loading motor, shaft, friction, actuator under test."""

from qualify.rig.params import (
    ACTUATOR_DATASHEET,
    ActuatorUnderTest,
    CoulombViscousFriction,
    LoadingMotor,
    LuGreFriction,
    Rig,
    Sensors,
    Shaft,
    build_rig,
)

__all__ = [
    "ACTUATOR_DATASHEET",
    "ActuatorUnderTest",
    "CoulombViscousFriction",
    "LoadingMotor",
    "LuGreFriction",
    "Rig",
    "Sensors",
    "Shaft",
    "build_rig",
]
