"""Loop analysis: transfer functions from text, loops, step and frequency metrics, Nyquist, norms, plots.

Internally systems are kept as zeros/poles/gain (:class:`Zpk`) and cascade state-space realizations;
python-control objects are accepted and returned at the API boundary.
"""

from maglab.lti.frequency import FrequencyMetrics, GainMargin, PhaseMargin, frequency_metrics
from maglab.lti.norms import h2_energy, h2_norm, hinf_norm
from maglab.lti.step import StepMetrics, step_metrics
from maglab.lti.zpk import Zpk, as_zpk, closed_loop, zpk

__all__ = [
    "FrequencyMetrics", "GainMargin", "PhaseMargin", "StepMetrics", "Zpk",
    "as_zpk", "closed_loop", "frequency_metrics", "h2_energy", "h2_norm", "hinf_norm", "step_metrics", "zpk",
]
