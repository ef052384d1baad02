"""Loop analysis: transfer functions from text, loops, step and frequency metrics, Nyquist, norms, plots.

Internally systems are kept as zeros/poles/gain (:class:`Zpk`) and cascade state-space realizations;
python-control objects are accepted and returned at the API boundary.
"""

# ruff: noqa: F401  (the TYPE_CHECKING imports are the exports, for type checkers)
from typing import TYPE_CHECKING

from maglab.lazy_exports import lazy_namespace

# submodule -> the names it exports; each is imported when first used (maglab.lazy_exports)
_SOURCES = {
    "analysis": ("ControllerNorms", "LoopAnalysis", "analyze", "controller_norms"),
    "expr": ("parse_lti", "parse_zpk"),
    "frequency": ("FrequencyMetrics", "GainMargin", "PhaseMargin", "frequency_metrics"),
    "loop": ("Loop",),
    "norms": ("h2_energy", "h2_norm", "hinf_norm"),
    "nyquist": ("NyquistStability", "encirclements_ccw", "nyquist_stability"),
    "step": ("StepMetrics", "step_metrics"),
    "system": ("as_system",),
    "trajectory": ("TrajectoryMetrics", "trajectory_metrics"),
    "zpk": ("Zpk", "as_zpk", "closed_loop", "zpk"),
}
__getattr__, __dir__, __all__ = lazy_namespace(__name__, _SOURCES)

if TYPE_CHECKING:
    from maglab.lti.analysis import (
        ControllerNorms,
        LoopAnalysis,
        analyze,
        controller_norms,
    )
    from maglab.lti.expr import parse_lti, parse_zpk
    from maglab.lti.frequency import (
        FrequencyMetrics,
        GainMargin,
        PhaseMargin,
        frequency_metrics,
    )
    from maglab.lti.loop import Loop
    from maglab.lti.norms import h2_energy, h2_norm, hinf_norm
    from maglab.lti.nyquist import (
        NyquistStability,
        encirclements_ccw,
        nyquist_stability,
    )
    from maglab.lti.step import StepMetrics, step_metrics
    from maglab.lti.system import as_system
    from maglab.lti.trajectory import TrajectoryMetrics, trajectory_metrics
    from maglab.lti.zpk import Zpk, as_zpk, closed_loop, zpk
