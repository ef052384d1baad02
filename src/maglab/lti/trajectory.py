"""Step metrics of a sampled trajectory y(t) (a simulation, a measured record, a staircase reference's response).

Same definitions as :func:`maglab.lti.step_metrics`, measured on samples: the reference changes by ``step`` at
``start_s``; the settling time is the last exit from the band ``band * |step|`` around ``target`` (interpolated
linearly between the samples around it), counted from ``start_s``; the overshoot is the largest excursion
beyond ``target`` in the direction of the step, in % of ``|step|``.
"""

from dataclasses import asdict, dataclass

import numpy as np

from maglab.errors import AnalysisError
from maglab.validate import check_real


@dataclass(frozen=True)
class TrajectoryMetrics:
    """Metrics of a sampled response; ``settling_time_s`` is None when the record ends outside the band."""

    settling_band: float
    target: float
    step: float
    settling_time_s: float | None
    overshoot_pct: float

    def to_dict(self):
        return asdict(self)


def trajectory_metrics(t_s, y, step, target, band=0.02, start_s=0.0):
    """Settling time (s, from ``start_s``) and overshoot (%) of samples ``y`` at times ``t_s`` after a reference
    change ``step`` at ``start_s``, around the value ``target`` (e.g. the final value, or the reference)."""
    t, y = np.asarray(t_s, dtype=float), np.asarray(y, dtype=float)
    if t.ndim != 1 or t.shape != y.shape or t.size < 2 or np.any(np.diff(t) <= 0):
        raise AnalysisError(f"A trajectory needs increasing times and as many values (got {t.size} times, "
                            f"{y.size} values).")
    step = check_real(step, "step", "trajectory_metrics", AnalysisError)
    if step == 0.0:
        raise AnalysisError("The 'step' parameter of trajectory_metrics must be non-zero: relative metrics need it.")
    band = check_real(band, "band", "trajectory_metrics", AnalysisError, minimum=0.0, maximum=1.0, strict_min=True)
    after = t >= start_s - 1e-12 * max(abs(start_s), 1.0)
    excess = np.abs(y - target) - band * abs(step)
    outside = np.flatnonzero(after & (excess > 0))
    if outside.size == 0:
        settling = 0.0
    elif outside[-1] == t.size - 1:
        settling = None
    else:
        k = outside[-1]
        fraction = excess[k] / (excess[k] - excess[k + 1])      # the exit, linearly between samples k and k+1
        settling = float(t[k] + fraction * (t[k + 1] - t[k]) - start_s)
    beyond = (y[after] - target) * np.sign(step)
    overshoot = max(0.0, float(np.max(beyond))) * 100.0 / abs(step) if beyond.size else 0.0
    return TrajectoryMetrics(settling_band=band, target=float(target), step=step, settling_time_s=settling,
                             overshoot_pct=overshoot)
