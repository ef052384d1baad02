"""The sampling rule of the thesis (7.67)-(7.70): T < 2 pi / (5 w_max).

w_max is the thesis' choice: the highest corner frequency of the controller, max |r| over its finite
non-zero poles and zeros (in 7.67, w2 = max(w1, w2, s0, a, b)). When a loop is given, the rule is also
reported against the closed-loop bandwidth w_BT by :func:`check_sampling_rule_bandwidth` (a less
conservative reading: the 3000 rad/s roll-off poles of
the thesis' controller alone force T < 0.42 ms, while the thesis ran it at 6.6-10 ms).
"""

import math
from dataclasses import dataclass

import numpy as np

from maglab.discrete.zpk import continuous_zpk
from maglab.errors import AnalysisError, DiscretizationError
from maglab.lti import frequency_metrics
from maglab.lti.zpk import as_zpk
from maglab.validate import check_positive

RULE_FACTOR = 5.0  # sampling frequency must exceed 5 times w_max


@dataclass(frozen=True)
class SamplingRuleCheck:
    """Outcome of the sampling rule for one period."""

    period_s: float
    omega_max_rad_s: float  # highest controller corner frequency (0 for a pure gain)
    max_period_s: float  # 2 pi / (5 omega_max); inf for a pure gain
    nyquist_rad_s: float  # pi / T
    ok: bool
    basis: str = "the controller's highest corner frequency"

    @property
    def message(self):
        """One line with the numbers."""
        if self.ok:
            return (f"sampling rule met: T = {self.period_s:g} s < 2 pi/(5 w_max) = {self.max_period_s:g} s "
                    f"(w_max = {self.omega_max_rad_s:g} rad/s, {self.basis})")
        return (f"sampling rule broken: T = {self.period_s:g} s >= 2 pi/(5 w_max) = {self.max_period_s:g} s "
                f"with w_max = {self.omega_max_rad_s:g} rad/s ({self.basis}; "
                f"Nyquist frequency pi/T = {self.nyquist_rad_s:g} rad/s)")

    def to_dict(self):
        """Plain dict with the numbers and the message."""
        return {"period_s": self.period_s, "omega_max_rad_s": self.omega_max_rad_s,
                "max_period_s": self.max_period_s, "nyquist_rad_s": self.nyquist_rad_s, "ok": self.ok,
                "basis": self.basis, "message": self.message}


class SamplingRuleWarning(UserWarning):
    """Warning issued by ``discretize`` when T breaks the sampling rule; ``.check`` has the numbers."""

    def __init__(self, check):
        super().__init__(check.message)
        self.check = check


def max_period_for(omega_rad_s):
    """The longest period the rule allows for a highest frequency ``omega_rad_s`` (inf when 0)."""
    return 2.0 * math.pi / (RULE_FACTOR * omega_rad_s) if omega_rad_s > 0 else math.inf


def sampling_rule_from_roots(zeros, poles, period_s):
    """The rule for a controller given by its continuous zeros and poles (rad/s)."""
    roots = np.concatenate([np.asarray(zeros, complex), np.asarray(poles, complex)])
    roots = roots[np.abs(roots) > 0]
    omega_max = float(np.max(np.abs(roots))) if roots.size else 0.0
    limit = max_period_for(omega_max)
    return SamplingRuleCheck(period_s=float(period_s), omega_max_rad_s=omega_max, max_period_s=limit,
                             nyquist_rad_s=math.pi / period_s, ok=bool(period_s < limit))


def check_sampling_rule(controller, period_s):
    """:class:`SamplingRuleCheck` of a continuous controller at ``period_s`` seconds."""
    period_s = check_positive(period_s, "period_s", "check_sampling_rule", DiscretizationError)
    zeros, poles, _ = continuous_zpk(controller)
    return sampling_rule_from_roots(zeros, poles, period_s)


def check_sampling_rule_bandwidth(controller, plant, period_s):
    """The rule with w_max = the closed-loop bandwidth w_BT (|T(jw)| = 1/sqrt(2)) of the continuous loop C P."""
    period_s = check_positive(period_s, "period_s", "check_sampling_rule_bandwidth", DiscretizationError)
    try:
        metrics = frequency_metrics(as_zpk(controller) * as_zpk(plant))
    except AnalysisError as error:
        raise DiscretizationError(f"The continuous loop cannot be analysed: {error}") from None
    omega = metrics.w_BT_rad_s or 0.0
    limit = max_period_for(omega)
    return SamplingRuleCheck(period_s=period_s, omega_max_rad_s=float(omega), max_period_s=limit,
                             nyquist_rad_s=math.pi / period_s, ok=bool(period_s < limit),
                             basis="the continuous closed loop's bandwidth w_BT")
