"""Discretization of controllers into difference equations: sections with limiters, analysis, export.

``discretize`` -> ``DifferenceEquation`` (gain, sections with limiters), evaluated by
``DifferenceEquationRunner``; ``maglab.discrete.loop.analyze_discrete_loop`` (sampled-loop metrics),
``maglab.discrete.sensitivity.coefficient_sensitivity`` (float32 vs float64), ``maglab.discrete.export``
(JSON, C, text). See docs/discretization.md.
"""

from maglab.discrete.c2d import METHODS, discretize
from maglab.discrete.sampling import (SamplingRuleCheck, SamplingRuleWarning, check_sampling_rule,
                                     check_sampling_rule_bandwidth)
from maglab.discrete.sections import DifferenceEquation, DifferenceEquationRunner, Section
from maglab.discrete.summary import DiscretizationResult, discretize_and_analyze
from maglab.discrete.zpk import continuous_zpk

__all__ = ["METHODS", "discretize", "SamplingRuleCheck", "SamplingRuleWarning", "check_sampling_rule",
           "check_sampling_rule_bandwidth",
           "DifferenceEquation", "DifferenceEquationRunner", "Section", "continuous_zpk",
           "DiscretizationResult", "discretize_and_analyze"]
