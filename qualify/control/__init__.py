"""Control: the loading motor's torque controllers and the actuator's servo."""

from qualify.control.interface import TorqueController
from qualify.control.open_loop import OpenLoop

__all__ = ["OpenLoop", "TorqueController"]
