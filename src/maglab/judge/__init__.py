"""The twin as the judge of designs: a design's reference step on the nonlinear twin with the rig's driver limits
and anti-windup, as metrics :func:`maglab.design.auto.auto_design` can choose on (docs/design.md).

A layer after ``sim`` (it runs the twin) and before ``report``/``cli``.
"""

from maglab.judge.reference import judged_model_following
from maglab.judge.trajectory import TrajectoryController, trajectory_step
from maglab.judge.twin import TwinLoop, twin_judge, twin_step, twin_step_scenario

__all__ = ["TrajectoryController", "TwinLoop", "judged_model_following", "trajectory_step", "twin_judge", "twin_step",
           "twin_step_scenario"]
