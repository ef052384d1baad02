"""Discretization of controllers into difference equations: sections with limiters, analysis, export."""

from maglab.discrete.c2d import METHODS, discretize
from maglab.discrete.sampling import SamplingRuleCheck, SamplingRuleWarning, check_sampling_rule
from maglab.discrete.sections import DifferenceEquation, DifferenceEquationRunner, Section
from maglab.discrete.zpk import continuous_zpk

__all__ = ["METHODS", "discretize", "SamplingRuleCheck", "SamplingRuleWarning", "check_sampling_rule",
           "DifferenceEquation", "DifferenceEquationRunner", "Section", "continuous_zpk"]
