"""Load calculators: the torque reference from the flight profile (seed Figure 1)."""

from qualify.loads.calculators import (
    FinGeometry,
    HingeMomentLoad,
    HingeTable,
    LinearHingeCoefficients,
    LoadCalculator,
    LoadError,
    ProportionalLoad,
)
from qualify.loads.reference import LoadReference, load_reference

__all__ = [
    "FinGeometry",
    "HingeMomentLoad",
    "HingeTable",
    "LinearHingeCoefficients",
    "LoadCalculator",
    "LoadError",
    "LoadReference",
    "ProportionalLoad",
    "load_reference",
]
