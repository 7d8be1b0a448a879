"""Flight profiles: the actuator command and flight conditions that drive a run."""

from qualify.profiles.base import FlightConditions, Profile
from qualify.profiles.recorded import ProfileError, RecordedProfile
from qualify.profiles.synthetic import (
    ChirpProfile,
    ConstantFlight,
    FunctionProfile,
    ManoeuvreProfile,
    MultiSineProfile,
    SineComponent,
    SineProfile,
    StepProfile,
    StepSequenceProfile,
    TrapezoidProfile,
    Waypoint,
)

__all__ = [
    "ChirpProfile",
    "ConstantFlight",
    "FlightConditions",
    "FunctionProfile",
    "ManoeuvreProfile",
    "MultiSineProfile",
    "Profile",
    "ProfileError",
    "RecordedProfile",
    "SineComponent",
    "SineProfile",
    "StepProfile",
    "StepSequenceProfile",
    "TrapezoidProfile",
    "Waypoint",
]
