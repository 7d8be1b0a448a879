"""The time loop that joins rig, torque controller and actuator servo."""

from qualify.sim.simulate import Scenario, SimOptions, SimulationResult, simulate

__all__ = ["Scenario", "SimOptions", "SimulationResult", "simulate"]
