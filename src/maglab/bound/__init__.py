"""Minimum-time bounds: the shortest settling time any controller can reach on a rig (CasADi + IPOPT).

A layer beside ``design``: it uses rig and plant; only the CLI and the report use it.
"""

from maglab.bound.minimum_time import MinimumTimeBound, minimum_time_bound
from maglab.bound.model import law_expressions, rig_dynamics, rig_model
from maglab.bound.ocp import BoundError
from maglab.bound.plots import bound_figure
from maglab.bound.trajectory import ReferenceTrajectory, reference_trajectory

__all__ = [
           "BoundError",
           "MinimumTimeBound",
           "ReferenceTrajectory",
           "bound_figure",
           "law_expressions",
           "minimum_time_bound",
           "reference_trajectory",
           "rig_dynamics",
           "rig_model",
]
