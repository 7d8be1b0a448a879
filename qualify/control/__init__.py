"""Control: the loading motor's torque controllers and the actuator's servo."""

from qualify.control.fuzzy import FuzzyInput, FuzzySystem
from qualify.control.interface import TorqueController
from qualify.control.nominal import NominalRig
from qualify.control.open_loop import OpenLoop
from qualify.control.pid import PidFeedforward
from qualify.control.sliding_mode import AdaptiveFuzzySlidingMode, SlidingMode

__all__ = [
    "AdaptiveFuzzySlidingMode",
    "FuzzyInput",
    "FuzzySystem",
    "NominalRig",
    "OpenLoop",
    "PidFeedforward",
    "SlidingMode",
    "TorqueController",
]
