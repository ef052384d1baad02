"""Unit-step metrics of a closed loop, computed from the exact (modal or matrix-exponential) step response.

Definitions (docs/architecture.md, "Metric definitions"): ``final_value = T(0)``; settling time: the last time
``|y - y_final|`` exceeds ``band * |y_final|``; rise time: first 10 % to first 90 % of ``y_final``; overshoot
``100 (y_peak - y_final)/|y_final|`` (0 if never exceeded); peak time: time of the largest ``y sign(y_final)``;
steady-state error ``1 - y_final``. Band crossings are refined with Brent's method, not read off a grid.
"""

from dataclasses import asdict, dataclass

import numpy as np
import scipy  # its submodules load on first use (start-up time)

from maglab.errors import AnalysisError
from maglab.lti.norms import _on_axis
from maglab.lti.zpk import as_zpk, to_ss_arrays
from maglab.validate import check_real

# The neglected tail of every mode beyond the horizon stays below this fraction of the settling band.
TAIL_FRACTION = 1e-4
POINTS_PER_TIME_CONSTANT = 40
NEAR_BAND = 0.2  # sampled local maxima of |y - y_final| within 20 % of the band are refined for hidden excursions
MAX_POINTS_PER_MODE = 200000
MAX_EIGENVECTOR_CONDITION = 1e6


@dataclass(frozen=True)
class StepMetrics:
    """Unit-step metrics. When ``stable`` is False (or the final value is 0) the numbers are None and
    ``note`` says why."""

    stable: bool
    settling_band: float
    final_value: float | None = None
    steady_state_error: float | None = None
    overshoot_pct: float | None = None
    undershoot_pct: float | None = None
    settling_time_s: float | None = None
    rise_time_s: float | None = None
    peak_time_s: float | None = None
    peak_value: float | None = None
    horizon_s: float | None = None
    note: str | None = None

    def to_dict(self):
        return asdict(self)


class _StepResponse:
    """y(t) of the unit step response of a stable (A, B, C, D), modal when well conditioned."""

    def __init__(self, A, B, C, D):
        self.A, self.B, self.C, self.D = A, B, C, D
        self.x_gap = np.linalg.solve(A, B)[:, 0]  # x(t) - x_ss = e^{At} A^{-1} B
        self.final = float(D[0, 0] - (C @ self.x_gap)[0])
        lam, V = np.linalg.eig(A)
        self.lam = lam
        self.modal = np.linalg.cond(V) < MAX_EIGENVECTOR_CONDITION
        if self.modal:
            self.coef = (C @ V)[0] * np.linalg.solve(V, self.x_gap.astype(complex))
            self.amplitude = np.abs(self.coef)
        else:
            # No eigenbasis (repeated poles): a norm bound; the horizon is extended until the tail is verified.
            self.amplitude = np.full(len(lam), np.linalg.norm(C) * np.linalg.norm(self.x_gap))

    def deviation(self, t):
        """y(t) - y_final at the times ``t`` (array)."""
        t = np.asarray(t, dtype=float)
        if self.modal:
            return np.real(np.exp(np.outer(t, self.lam)) @ self.coef)
        return np.array([(self.C @ scipy.linalg.expm(self.A * ti) @ self.x_gap)[0] for ti in t])

    def horizon_and_grid(self, band, stretch=1.0):
        """Time grid resolving every mode over its lifetime (times ``stretch``), and its end (the horizon)."""
        tol = TAIL_FRACTION * band * abs(self.final) if self.final != 0 else 1e-12
        pieces = [np.array([0.0])]
        horizon = 0.0
        multiplicity = 1 if self.modal else len(self.lam)
        for lam, amp in zip(self.lam, self.amplitude):
            sigma = -lam.real
            life = stretch * (np.log(max(amp, tol) / tol) + 3.0 * multiplicity) / sigma
            step = 1.0 / sigma
            if lam.imag != 0:
                step = min(step, 2 * np.pi / abs(lam.imag))
            step /= POINTS_PER_TIME_CONSTANT
            count = int(min(np.ceil(life / step), MAX_POINTS_PER_MODE)) + 1
            pieces.append(np.linspace(0.0, life, count))
            horizon = max(horizon, life)
        t = np.unique(np.concatenate(pieces))
        keep = np.concatenate([[True], np.diff(t) > 1e-9 * horizon])  # merge near-duplicates of two pieces
        return horizon, t[keep]

    def deviation_on_grid(self, t):
        if self.modal:
            return self.deviation(t)
        return self._propagate(t)

    def _propagate(self, t):
        """Deviation on a uniform grid without an eigenbasis: exact transition matrix, applied by blocks."""
        dt = t[1] - t[0] if len(t) > 1 else 0.0
        phi = scipy.linalg.expm(self.A * dt)
        block = 256
        states = np.empty((len(self.x_gap), block))
        x = self.x_gap.copy()
        for k in range(block):
            states[:, k] = x
            x = phi @ x
        jump = np.linalg.matrix_power(phi, block)
        chunks = [states]
        while block * len(chunks) < len(t):
            chunks.append(jump @ chunks[-1])
        return (self.C @ np.hstack(chunks))[0, :len(t)]


def _uniformize(t, horizon):
    """For the non-modal path: the grid spacing made piecewise uniform so transition matrices are reused."""
    steps = np.diff(t)
    step = max(np.min(steps[steps > 0]), horizon / 200000) if len(steps) else horizon
    return np.linspace(0.0, horizon, int(np.ceil(horizon / step)) + 1)


def step_metrics(sys, band=0.02):
    """Unit-step metrics of the closed-loop system ``sys`` (TransferFunction, StateSpace or internal Zpk).

    ``band`` is the settling band as a fraction of |y_final| (0.02 as MATLAB's stepinfo, 0.05 as the thesis).
    """
    band = check_real(band, "band", "step_metrics", AnalysisError, minimum=0.0, maximum=1.0,
                      strict_min=True, strict_max=True)
    zpk_ = as_zpk(sys)
    if not zpk_.is_proper:
        raise AnalysisError("The step response of an improper system (more zeros than poles) contains impulses; "
                            "give a proper closed loop.")
    poles = zpk_.poles
    if np.any(_on_axis(poles)):
        return StepMetrics(False, band, note=f"pole on the imaginary axis at {poles[_on_axis(poles)][0]:.6g}: "
                                             "the step response does not converge")
    if np.any(poles.real > 0):
        worst = poles[np.argmax(poles.real)]
        return StepMetrics(False, band, note=f"unstable: pole at {worst:.6g}")
    if zpk_.gain == 0 or len(poles) == 0:
        return _static_metrics(zpk_.gain, band)
    A, B, C, D = to_ss_arrays(zpk_)
    response = _StepResponse(A, B, C, D)
    final = response.final
    scale = max(abs(final), float(np.max(response.amplitude)))
    if abs(final) <= 1e-12 * scale:
        return StepMetrics(True, band, final_value=0.0, steady_state_error=1.0,
                           note="final value 0: relative step metrics are undefined")
    horizon, t, dev = _sampled(response, band)
    return _metrics_from_samples(response, t, dev, final, band, horizon)


def _sampled(response, band):
    """(horizon, grid, y - y_final on the grid), the horizon doubled until the last tenth of it is verified
    to stay well inside the band."""
    tol = 0.1 * band * abs(response.final)
    for attempt in range(12):
        horizon, t = response.horizon_and_grid(band, stretch=2.0**attempt)
        if not response.modal:
            t = _uniformize(t, horizon)
        dev = response.deviation_on_grid(t)
        if np.max(np.abs(dev[t >= 0.9 * horizon])) < tol:
            return horizon, t, dev
    raise AnalysisError(f"The step response did not settle within {horizon:.6g} s; the closed loop is too "
                        "close to instability to measure.")


@dataclass(frozen=True)
class StepPeak:
    """Largest |y(t)| of a unit-step response (e.g. the controller output), its time and the final value."""

    stable: bool
    peak_abs: float | None = None
    peak_time_s: float | None = None
    final_value: float | None = None

    def to_dict(self):
        return asdict(self)


def step_peak_abs(sys):
    """Largest |y(t)| over t >= 0 of the unit-step response of a stable ``sys``, refined between grid points."""
    zpk_ = as_zpk(sys)
    if not zpk_.is_proper:
        raise AnalysisError("The step response of an improper system contains impulses; its peak is infinite.")
    if np.any(_on_axis(zpk_.poles)) or np.any(zpk_.poles.real > 0):
        return StepPeak(False)
    if zpk_.gain == 0 or len(zpk_.poles) == 0:
        return StepPeak(True, abs(float(zpk_.gain)), 0.0, float(zpk_.gain))
    response = _StepResponse(*to_ss_arrays(zpk_))
    _, t, dev = _sampled(response, 0.02) if response.final != 0 else (None, *_zero_final_grid(response))
    peak, at = _refined_max(lambda x: abs(float(response.deviation(np.array([x]))[0]) + response.final), t,
                            np.abs(dev + response.final))
    return StepPeak(True, peak, at, response.final)


def step_response(sys, t_end_s=None, points=2001):
    """(t in s, y) of the exact unit-step response of a stable ``sys`` on a uniform grid up to ``t_end_s``
    (default: the horizon that resolves every mode). Raises AnalysisError when it does not converge."""
    zpk_ = as_zpk(sys)
    if not zpk_.is_proper:
        raise AnalysisError("The step response of an improper system contains impulses.")
    if np.any(_on_axis(zpk_.poles)) or np.any(zpk_.poles.real > 0):
        raise AnalysisError("The step response of an unstable system does not converge; there is nothing to plot.")
    if len(zpk_.poles) == 0 or zpk_.gain == 0:
        t = np.linspace(0.0, 1.0 if t_end_s is None else t_end_s, points)
        return t, np.full(points, float(zpk_.gain))
    response = _StepResponse(*to_ss_arrays(zpk_))
    if t_end_s is None:
        t_end_s = response.horizon_and_grid(0.02)[0]
    t = np.linspace(0.0, float(t_end_s), points)
    dev = response.deviation(t) if response.modal else response.deviation_on_grid(t)
    return t, dev + response.final


def _zero_final_grid(response):
    horizon, t = response.horizon_and_grid(0.02)
    if not response.modal:
        t = _uniformize(t, horizon)
    return t, response.deviation_on_grid(t)


def _static_metrics(gain, band):
    if gain == 0:
        return StepMetrics(True, band, final_value=0.0, steady_state_error=1.0,
                           note="final value 0: relative step metrics are undefined")
    return StepMetrics(True, band, final_value=float(gain), steady_state_error=1.0 - gain, overshoot_pct=0.0,
                       undershoot_pct=0.0, settling_time_s=0.0, rise_time_s=0.0, peak_time_s=None,
                       peak_value=float(gain), horizon_s=0.0, note="static gain")


def _refine(func, a, b):
    return scipy.optimize.brentq(func, a, b, xtol=1e-15 * max(b, 1e-300), rtol=4 * np.finfo(float).eps,
                                 maxiter=300)


def _refined_max(func, t, values):
    """(max, argmax) of ``func`` near the grid maximum of ``values``, refined by bounded Brent."""
    k = int(np.argmax(values))
    best, at = float(values[k]), float(t[k])
    if 0 < k < len(t) - 1:
        res = scipy.optimize.minimize_scalar(lambda x: -func(x), bounds=(t[k - 1], t[k + 1]), method="bounded",
                                             options={"xatol": 1e-14 * t[k + 1]})
        if -res.fun > best:
            best, at = float(-res.fun), float(res.x)
    return best, at


def _last_excursion(excess_at, t, excess, k_last, band_abs):
    """(t_out, t_in) bracketing the last exit from the band: after the last sample outside it (index
    ``k_last``, -1 if none), every local maximum of the sampled excess that comes near the band is refined
    between its neighbours, so a short excursion between two samples is not missed. None if never outside."""
    bracket = (t[k_last], t[k_last + 1]) if k_last >= 0 else None
    j = np.arange(max(k_last + 1, 1), len(t) - 1)
    peaks = j[(excess[j] >= excess[j - 1]) & (excess[j] >= excess[j + 1]) & (excess[j] > -NEAR_BAND * band_abs)]
    for p in peaks[::-1]:
        res = scipy.optimize.minimize_scalar(lambda x: -excess_at(x), bounds=(t[p - 1], t[p + 1]), method="bounded",
                                             options={"xatol": 1e-14 * t[p + 1]})
        if -res.fun > 0:
            return float(res.x), float(t[p + 1])
    return bracket


def _metrics_from_samples(response, t, dev, final, band, horizon):
    sign = np.sign(final)
    mag = abs(final)

    def dev_at(x):
        return float(response.deviation(np.array([x]))[0])

    # Settling: last time |y - y_final| exceeds band |y_final|, including a short excursion between samples.
    excess = np.abs(dev) - band * mag
    above = np.nonzero(excess > 0)[0]
    if len(above) and above[-1] == len(t) - 1:
        raise AnalysisError("The step response did not settle within the computed horizon "
                            f"({horizon:.6g} s); the closed loop is too close to instability.")
    last_out = _last_excursion(lambda x: abs(dev_at(x)) - band * mag, t, excess, above[-1] if len(above) else -1,
                               band * mag)
    if last_out is None:
        settling = 0.0
    else:
        start, end = last_out
        settling = _refine(lambda x: abs(dev_at(x)) - band * mag, start, end)

    # Rise time: first crossing of 10 % to first crossing of 90 % of y_final.
    level = sign * (dev + final)  # y sign(y_final)

    def first_crossing(fraction):
        k = int(np.argmax(level >= fraction * mag))
        if k == 0:
            return 0.0
        return _refine(lambda x: sign * (dev_at(x) + final) - fraction * mag, t[k - 1], t[k])

    rise = first_crossing(0.9) - first_crossing(0.1)

    # Peak: largest y sign(y_final); undershoot: smallest. Both refined between the grid neighbours.
    def level_at(x):
        return sign * (dev_at(x) + final)

    peak_value, peak_time = _refined_max(level_at, t, level)
    overshoot = 100.0 * (peak_value - mag) / mag
    if overshoot <= 1e-9:
        overshoot, peak_time, peak_value = 0.0, None, mag
    lowest, _ = _refined_max(lambda x: -level_at(x), t, -level)
    undershoot = max(0.0, 100.0 * lowest / mag)
    return StepMetrics(True, band, final_value=final, steady_state_error=1.0 - final, overshoot_pct=overshoot,
                       undershoot_pct=undershoot, settling_time_s=settling, rise_time_s=rise, peak_time_s=peak_time,
                       peak_value=float(sign * peak_value), horizon_s=float(horizon))
