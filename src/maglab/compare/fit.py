"""The few rig parameters that best explain a log: least squares on the twin (scipy.optimize.least_squares).

The model is the twin without noise and without the converters' rounding (``twin_setup(quantized=False)``: the
expected response of a loop whose converters are dithered by noise, smooth in the parameters). Residuals: the
log's gap and control minus the model's measured gap and control at the log's times, each channel divided by its
RMS (first at the nominal rig, then at the first optimum, from where the fit is repeated), so that both channels
weigh alike whatever their units.

Uncertainty: the linearized covariance ``(J^T J)^-1 J^T E[e e^T] J (J^T J)^-1`` at the optimum, with J the
Jacobian there (forward differences of DIFF_STEP) and e the error the log's noise makes. The sensor's
noise goes round the closed loop, so e is neither white nor only additive: its second moment is taken from
NOISE_REALIZATIONS runs of the fitted twin with the scenario's converters and white sensor noise of the level
estimated from the log (:func:`sensor_noise_estimate`), minus the model's run.
"""

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from maglab.compare.twin import PARAMETERS, run_with_offsets, with_noise
from maglab.sim import kernel as K

DIFF_STEP = 1e-3          # finite-difference step, relative to max(1, |x|) (samples for the delay, else ratios)
MAX_DELAY_SAMPLES = 20.0
RATIO_BOUNDS = (0.5, 2.0)
NOISE_REALIZATIONS = 16
MAD_TO_SIGMA = 1.4826     # sigma of a normal variable per median absolute deviation


@dataclass(frozen=True)
class FittedParameter:
    """One fitted parameter: ``name`` (a RigOffsets field), its value, its 1-sigma uncertainty, the nominal value
    it started from; ``unit``."""

    name: str
    value: float
    sigma: float
    nominal: float
    unit: str

    def to_dict(self):
        return {"name": self.name, "value": self.value, "sigma": self.sigma, "nominal": self.nominal,
                "unit": self.unit}


@dataclass(frozen=True)
class RigFit:
    """The fit: parameters, the offsets they make, the residual RMS per channel, the sensor noise estimated from
    the log (the sensor's unit), how it went."""

    parameters: tuple
    offsets: object
    residual_rms_gap_m: float
    residual_rms_control_V: float
    sensor_noise_rms: float
    evaluations: int
    converged: bool
    message: str

    def to_dict(self):
        return {"parameters": [p.to_dict() for p in self.parameters],
                "residual_rms": {"gap_m": self.residual_rms_gap_m, "control_V": self.residual_rms_control_V},
                "sensor_noise_rms": self.sensor_noise_rms, "evaluations": self.evaluations,
                "converged": self.converged, "message": self.message}


def twin_signals(setup, offsets, time_s):
    """(measured gap m, control V, reference m) of the twin changed by ``offsets`` at the times ``time_s``."""
    record = run_with_offsets(setup, offsets)
    t = record[:, K.R_T]
    return (np.interp(time_s, t, record[:, K.R_ZMEAS]), np.interp(time_s, t, record[:, K.R_UCTRL]),
            np.interp(time_s, t, record[:, K.R_REF]))


def residuals(setup, log, offsets):
    """(gap residual m, control residual V): the log minus the twin changed by ``offsets``."""
    gap, control, _ = twin_signals(setup, offsets, log.time_s)
    return log.gap_m - gap, log.control_V - control


def sensor_noise_estimate(log, setup):
    """The RMS of the log's sensor noise (the sensor's unit): the robust spread of the measured gap's second
    differences (white noise of RMS s gives differences of RMS s sqrt(6); the ball moves smoothly between
    samples), times the sensor's slope at the operating gap; at least the ADC's rounding noise, LSB / sqrt(12)."""
    second = np.diff(log.gap_m, 2)
    gap_rms = MAD_TO_SIGMA * float(np.median(np.abs(second - np.median(second)))) / math.sqrt(6.0)
    c = setup.curve
    zone = int(np.searchsorted(c.breakpoints_m, setup.operating_point.z0_m, side="right"))
    d = setup.digital
    bits = int(d[K.D_ADC_BITS])
    rounding = 0.0 if bits == 0 else (d[K.D_ADC_HI] - d[K.D_ADC_LO]) / (2.0**bits - 1.0) / math.sqrt(12.0)
    return max(gap_rms * abs(float(c.slopes_V_per_m[zone])), rounding)


def _rms(x):
    return float(np.sqrt(np.mean(x * x)))


def _sigma(jac, scale, model, noisy, offsets, log, noise_rms):
    """1-sigma uncertainties: the noise's error propagated through the Jacobian (see the module's docstring)."""
    try:
        gain = np.linalg.solve(jac.T @ jac, jac.T)
    except np.linalg.LinAlgError:
        return np.full(jac.shape[1], math.inf)
    gap0, control0, _ = twin_signals(model, offsets, log.time_s)
    second = np.zeros((jac.shape[1], jac.shape[1]))
    for seed in range(NOISE_REALIZATIONS):
        gap, control, _ = twin_signals(with_noise(noisy, noise_rms, seed), offsets, log.time_s)
        shift = gain @ np.concatenate([(gap - gap0) / scale[0], (control - control0) / scale[1]])
        second += np.outer(shift, shift) / NOISE_REALIZATIONS
    return np.sqrt(np.diag(second))


def fit_rig(model, noisy, log, names, start):
    """Fit the RigOffsets fields ``names`` (a subset of PARAMETERS) from ``start`` (RigOffsets) to ``log``.

    ``model``: the smooth twin (``twin_setup(..., noise_rms=0, quantized=False)``); ``noisy``: the twin with the
    scenario's converters, into which the estimated sensor noise is put for the uncertainty.

    Returns
    -------
    RigFit
        Parameter values with 1-sigma uncertainties (see the module's docstring); a parameter whose uncertainty
        cannot be computed (singular Jacobian) has sigma = inf.
    """
    names = [n for n in PARAMETERS if n in names]
    low = [0.0 if n == "delay_samples" else RATIO_BOUNDS[0] for n in names]
    high = [MAX_DELAY_SAMPLES if n == "delay_samples" else RATIO_BOUNDS[1] for n in names]
    evaluations = 0

    def offsets_of(x):
        return start.replace(**dict(zip(names, (float(v) for v in x))))

    def weighted(x, scale):
        nonlocal evaluations
        evaluations += 1
        gap, control = residuals(model, log, offsets_of(x))
        return np.concatenate([gap / scale[0], control / scale[1]])

    def jacobian(x, scale):
        """Forward differences of DIFF_STEP * max(1, |x|), backward at an upper bound."""
        f0 = weighted(x, scale)
        columns = []
        for j in range(x.size):
            h = DIFF_STEP * max(1.0, abs(x[j]))
            h = -h if x[j] + h > high[j] else h
            shifted = x.copy()
            shifted[j] += h
            columns.append((weighted(shifted, scale) - f0) / h)
        return np.column_stack(columns)

    x = np.array([getattr(start, n) for n in names], float)
    gap, control = residuals(model, log, start)
    result = scale = None
    for _ in range(2):     # weights from the nominal residual, then from the first optimum's
        scale = (max(_rms(gap), 1e-12), max(_rms(control), 1e-12))
        result = least_squares(weighted, x, jac=jacobian, bounds=(low, high), args=(scale,),
                               xtol=1e-10, ftol=1e-10, gtol=1e-10, max_nfev=200)
        x = result.x
        gap, control = residuals(model, log, offsets_of(x))
    noise_rms = sensor_noise_estimate(log, noisy)
    sigma = _sigma(result.jac, scale, model, noisy, offsets_of(x), log, noise_rms)
    parameters = tuple(FittedParameter(n, float(v), float(s), float(getattr(start, n)),
                                       "samples" if n == "delay_samples" else "1")
                       for n, v, s in zip(names, x, sigma))
    return RigFit(parameters=parameters, offsets=offsets_of(x), residual_rms_gap_m=_rms(gap),
                  residual_rms_control_V=_rms(control), sensor_noise_rms=noise_rms, evaluations=evaluations,
                  converged=bool(result.success), message=str(result.message))
