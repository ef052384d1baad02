"""One call for the whole discretization study: difference equation, sampling rule (both readings), the sampled
loop's metrics, float32 sensitivity; the ``maglab discretize --json`` contract is its ``to_dict()``."""

import warnings
from dataclasses import dataclass

from maglab.discrete.c2d import discretize
from maglab.discrete.export import difference_equations_text
from maglab.discrete.loop import DiscreteLoopAnalysis, analyze_discrete_loop
from maglab.discrete.sampling import (SamplingRuleCheck, SamplingRuleWarning, check_sampling_rule,
                                      check_sampling_rule_bandwidth)
from maglab.discrete.sections import DifferenceEquation
from maglab.discrete.sensitivity import CoefficientSensitivity, coefficient_sensitivity
from maglab.errors import DiscretizationError


@dataclass(frozen=True)
class DiscretizationResult:
    """A discretized controller with its checks. ``loop`` and ``sampling_bandwidth`` need a plant."""

    method: str
    prewarp_rad_s: float | None
    difference_equation: DifferenceEquation
    sampling: SamplingRuleCheck
    sensitivity: CoefficientSensitivity
    sampling_bandwidth: SamplingRuleCheck | None = None
    loop: DiscreteLoopAnalysis | None = None

    def to_dict(self):
        return {"method": self.method, "prewarp_rad_s": self.prewarp_rad_s,
                "difference_equation": self.difference_equation.to_dict(),
                "difference_equations": difference_equations_text(self.difference_equation),
                "sampling": self.sampling.to_dict(),
                "sampling_bandwidth": self.sampling_bandwidth.to_dict() if self.sampling_bandwidth else None,
                "sensitivity": self.sensitivity.to_dict(),
                "loop": self.loop.to_dict() if self.loop else None}


def _controller_of(controller):
    """A maglab Design gives its (well-conditioned) controller and its plant; anything else is the controller."""
    if hasattr(controller, "controller") and hasattr(controller, "plant"):
        zpk_form = getattr(controller, "controller_zpk", None)
        return (zpk_form if zpk_form is not None else controller.controller), controller.plant
    return controller, None


def discretize_and_analyze(controller, period_s, method="tustin", prewarp_rad_s=None, sections=True, limits=None,
                           plant=None, delay_samples=0, band=0.02, require_stable=False):
    """Discretize ``controller`` (a TF/SS/Zpk or a maglab Design) and check it.

    With a ``plant`` (or a Design's plant): the sampled loop is analysed and the sampling rule is also read
    against the closed-loop bandwidth; ``require_stable=True`` then raises DiscretizationError, naming the worst
    closed-loop pole and the sampling rule's numbers, when the sampled loop is unstable. The sampling-rule
    warning of :func:`discretize` is not re-issued: it is in ``sampling``.
    """
    controller, design_plant = _controller_of(controller)
    plant = design_plant if plant is None else plant
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SamplingRuleWarning)
        deq = discretize(controller, period_s, method=method, prewarp_rad_s=prewarp_rad_s, sections=sections,
                         limits=limits)
    rule = check_sampling_rule(controller, period_s)
    bandwidth = loop = None
    if plant is not None:
        loop = analyze_discrete_loop(deq, plant, delay_samples=delay_samples, band=band, sampling=rule)
        bandwidth = check_sampling_rule_bandwidth(controller, plant, period_s)
        if require_stable and not loop.stable:
            worst = max(loop.closed_loop_poles_z, key=abs)
            raise DiscretizationError(
                f"The sampled loop is unstable at T = {period_s:g} s with method {method!r}: closed-loop pole at "
                f"z = {worst.real:.6g}{worst.imag:+.6g}j, |z| = {abs(worst):.6g} > 1 ({rule.message}).")
    return DiscretizationResult(method=method, prewarp_rad_s=prewarp_rad_s, difference_equation=deq, sampling=rule,
                                sensitivity=coefficient_sensitivity(deq), sampling_bandwidth=bandwidth, loop=loop)
