"""The rig's physics: nonlinear 3-state dynamics with driver and stops, equilibria, linearization."""

from maglab.plant.dynamics import MaglevPlant, OperatingPoint
from maglab.plant.linearize import LinearModel, linearize, mudry_reduced_model
from maglab.rig.magnet import ConstantInductanceLaw, ExponentialLaw, FittedLaw, ReluctanceLaw

__all__ = ["MaglevPlant", "OperatingPoint", "LinearModel", "linearize", "mudry_reduced_model",
           "ReluctanceLaw", "ConstantInductanceLaw", "ExponentialLaw", "FittedLaw"]
