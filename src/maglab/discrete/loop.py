"""The sampled loop: a DifferenceEquation driving a ZOH-sampled plant, analysed with maglab.lti's metrics.

maglab.lti works on continuous-time systems only. This thin adapter maps the discrete loop J(z) to the
w-plane with the exact bilinear change of variable z = (1 + wT/2)/(1 - wT/2): the unit circle becomes the
imaginary axis (z = e^{j w T} <-> w = j (2/T) tan(w T/2)), the inside of the unit circle the left half
plane, so stability, the Nyquist encirclement count (around the unit circle), every gain and phase margin,
Ms and Mt are *the same numbers* as for J(z); only the
frequencies are warped back with w = (2/T) atan(nu T/2). The delay margin is recomputed in seconds from
the unwarped crossover frequencies. Step metrics are computed on the samples of the closed-loop step
response (y at the sampling instants; the inter-sample ripple is the simulator's job), with the same
definitions as ``maglab.lti.step_metrics``.

The loop that runs (:func:`sample_plant`): the plant may be seen through a sensor's first-order lag
``wb/(s + wb)`` (``sensor_bandwidth_Hz``) and behind a computation delay of ``delay_samples`` (a whole number, or a
fraction: the exact ZOH of ``P(s) e^{-s d T}``, the modified z-transform: the input changes at ``lambda T`` into
each period, ``d = n + lambda``). The loop's margins are those of C(z) times the *measured* output; the step
metrics are those of the *true gap* at the samples (what the twin reports).
"""

import dataclasses
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from maglab.discrete.c2d import check_sampleable, zoh_zpk
from maglab.discrete.zpk import sampled_zeros
from maglab.discrete.pairing import clean_roots
from maglab.discrete.sampling import SamplingRuleCheck
from maglab.discrete.sections import DifferenceEquation
from maglab.errors import AnalysisError, DiscretizationError
from maglab.lti import StepMetrics, frequency_metrics
from maglab.lti.memo import BoundedMemo, zpk_key
from maglab.lti.nyquist import nyquist_stability
from maglab.lti.zpk import as_zpk, to_ss_arrays, zpk
from maglab.validate import check_real

MAX_STEP_SAMPLES = 200000
TAIL_FRACTION = 1e-4


@dataclass(frozen=True)
class DiscreteLoopAnalysis:
    """Analysis of the sampled loop J(z) = C(z) P_zoh(z) z^-d under unity negative feedback."""

    period_s: float
    delay_samples: float
    closed_loop_poles_z: tuple
    max_pole_magnitude: float
    stable: bool
    frequency: object  # maglab.lti.FrequencyMetrics with frequencies in rad/s of the sampled loop
    nyquist: object  # maglab.lti NyquistStability: poles outside the unit circle, encirclements of -1
    step: StepMetrics
    sampling: SamplingRuleCheck | None = None
    sensor_bandwidth_Hz: float | None = None

    def to_dict(self):
        return {"period_s": self.period_s, "delay_samples": self.delay_samples,
                "sensor_bandwidth_Hz": self.sensor_bandwidth_Hz,
                "closed_loop_poles_z": [complex(p) for p in self.closed_loop_poles_z],
                "max_pole_magnitude": self.max_pole_magnitude, "stable": self.stable,
                "frequency": self.frequency.to_dict(), "nyquist": self.nyquist.to_dict(),
                "step": self.step.to_dict(),
                "sampling": self.sampling.to_dict() if self.sampling else None}


def controller_zpk_z(deq):
    """(zeros, poles, gain) in z of a DifferenceEquation: C(z) = gain prod(z - zeros)/prod(z - poles)."""
    gain = deq.gain
    for section in deq.sections:
        b = [c for c in section.b[: section.order + 1] if c != 0.0]
        gain *= b[0] if b else 0.0
    return clean_roots(deq.zeros()), clean_roots(deq.poles()), float(gain)


def plant_zpk_z(plant, period_s):
    """ZOH-sampled plant (DAC hold + sampler) as (zeros, poles, gain) in z."""
    try:
        P = as_zpk(plant)
    except AnalysisError as error:
        raise DiscretizationError(f"The 'plant' cannot be sampled: {error}") from None
    if not P.is_proper:
        raise DiscretizationError("The 'plant' must be proper to be sampled.")
    check_sampleable(P.poles, period_s, "plant")
    return zoh_zpk(clean_roots(P.zeros), clean_roots(P.poles), float(P.gain), period_s)


DELAY_FRACTION_TOL = 1e-9   # a delay within this of a whole number of samples is that whole number
_SAMPLED_PLANTS = BoundedMemo(64)   # by (plant, period, delay, sensor): a slider moving the controller samples the
#                                     same plant again and again (one expm each time)


@dataclass(frozen=True)
class SampledPlant:
    """The plant as the sampled controller drives it: its output v (V) -> ZOH -> delay -> P(s) -> sensor lag.

    ``poles`` (z) are common to both outputs: ``measured`` (zeros, gain) is v -> the sensor's reading (the loop's
    feedback), ``gap`` (zeros, gain) is v -> the true gap at the samples. ``statespace`` is
    ``(A, B, C_measured, D_measured, C_gap, D_gap)`` of the same discrete system (plant, sensor, delay line)."""

    period_s: float
    delay_samples: float
    sensor_bandwidth_Hz: float | None
    poles: np.ndarray
    measured: tuple
    gap: tuple
    statespace: tuple


def _hold_integral(A, B, t):
    """(e^{A t}, int_0^t e^{A s} ds B) by one matrix exponential."""
    n = A.shape[0]
    block = np.zeros((n + 1, n + 1))
    block[:n, :n] = A * t
    block[:n, n:] = B * t
    phi = scipy.linalg.expm(block)
    return phi[:n, :n], phi[:n, n:]


def _gain_at(A, B, C, D, zeros, poles, point=np.exp(0.9j)):
    response = (C @ np.linalg.solve(point * np.eye(A.shape[0]) - A, B) + D)[0, 0] if A.size else D[0, 0]
    return float(np.real(response / (np.prod(point - zeros) / np.prod(point - poles))))


def sample_plant(plant, period_s, delay_samples=0, sensor_bandwidth_Hz=None):
    """The :class:`SampledPlant` of ``plant`` (continuous, proper) at ``period_s`` (s).

    Parameters
    ----------
    plant : control.TransferFunction or Zpk
        P(s), driver input (V) -> gap (m).
    period_s : float
        Sample period (s).
    delay_samples : float
        Computation delay (samples, >= 0): whole samples are poles at z = 0; a fraction is the exact ZOH of the
        delayed plant (modified z-transform).
    sensor_bandwidth_Hz : float or None
        The sensor's first-order bandwidth (Hz) on the measured output; None: an ideal sensor.
    """
    owner = "sample_plant"
    delay = check_real(delay_samples, "delay_samples", owner, DiscretizationError, minimum=0.0, maximum=100.0)
    if sensor_bandwidth_Hz is not None:
        sensor_bandwidth_Hz = check_real(sensor_bandwidth_Hz, "sensor_bandwidth_Hz", owner, DiscretizationError,
                                         minimum=0.0, strict_min=True)
    try:
        P = as_zpk(plant)
    except AnalysisError as error:
        raise DiscretizationError(f"The 'plant' cannot be sampled: {error}") from None
    return _SAMPLED_PLANTS.get((zpk_key(P), float(period_s), float(delay), sensor_bandwidth_Hz),
                               lambda: _sample(P, plant_zpk_z(P, period_s), float(period_s), delay,
                                               sensor_bandwidth_Hz))


def _read_only(value):
    if isinstance(value, np.ndarray):
        value.flags.writeable = False
    elif isinstance(value, tuple):
        for item in value:
            _read_only(item)
    return value


def _sample(P, sampled_zpk, period_s, delay, sensor_bandwidth_Hz):
    """The body of :func:`sample_plant` for a checked Zpk ``P`` and its ZOH (zeros, poles, gain); its arrays read-only
    (the result is shared through the cache)."""
    whole = int(round(delay)) if abs(delay - round(delay)) < DELAY_FRACTION_TOL else int(np.floor(delay))
    fraction = 0.0 if abs(delay - round(delay)) < DELAY_FRACTION_TOL else delay - whole
    T = period_s
    pz, pp, pk = sampled_zpk
    Ap, Bp, Cp, Dp = to_ss_arrays(P)
    n = Ap.shape[0]
    if sensor_bandwidth_Hz is None:
        A, B, Cm, Dm, Cg, Dg = Ap, Bp, Cp, Dp, Cp, Dp
        sensor_pole = np.zeros(0, complex)
    else:
        wb = 2.0 * np.pi * sensor_bandwidth_Hz
        A = np.block([[Ap, np.zeros((n, 1))], [wb * Cp, -wb * np.ones((1, 1))]])
        B = np.vstack([Bp, wb * Dp])
        Cm = np.hstack([np.zeros((1, n)), np.ones((1, 1))])
        Dm = np.zeros((1, 1))
        Cg, Dg = np.hstack([Cp, np.zeros((1, 1))]), Dp
        sensor_pole = np.array([np.exp(-wb * T) + 0j])
    line = whole + (1 if fraction else 0)
    if fraction:
        Phi_late, Gamma_late = _hold_integral(A, B, (1.0 - fraction) * T)
        _, Gamma_early = _hold_integral(A, B, fraction * T)
        Phi, inputs = Phi_late @ _hold_integral(A, B, fraction * T)[0], (Gamma_late, Phi_late @ Gamma_early)
    else:
        Phi, Gamma = _hold_integral(A, B, T)
        inputs = (Gamma, np.zeros_like(Gamma))
    nx = A.shape[0]
    # state [x; v_{k-1}; ...; v_{k-line}]; the plant sees v_{k-whole} late in the period, v_{k-whole-1} early
    Ad = np.zeros((nx + line, nx + line))
    Bd = np.zeros((nx + line, 1))
    Ad[:nx, :nx] = Phi
    select = lambda lag: (np.zeros((1, nx + line)), np.ones((1, 1))) if lag == 0 else (  # noqa: E731
        np.eye(1, nx + line, nx + lag - 1), np.zeros((1, 1)))
    for gamma, lag in zip(inputs, (whole, whole + 1)):
        if not gamma.any():
            continue
        row, direct = select(lag)
        Ad[:nx] += gamma @ row
        Bd[:nx] += gamma @ direct
    if line:
        Bd[nx, 0] = 1.0
        Ad[nx + 1:, nx:nx + line - 1] = np.eye(line - 1)
    feed_row, feed_direct = select(whole + (1 if fraction else 0))
    outputs = ((Cm, Dm), (Cg, Dg))
    Cs = [np.hstack([c, np.zeros((1, line))]) + d @ feed_row for c, d in outputs]
    Ds = [d @ feed_direct for _, d in outputs]
    poles = np.concatenate([pp, sensor_pole, np.zeros(line, complex)])
    if not fraction:
        if sensor_bandwidth_Hz is None:
            measured = (pz, pk)
        else:
            H = zpk(np.array([]), np.array([-wb]), wb)
            mz, _, mk = zoh_zpk(clean_roots((P * H).zeros), clean_roots((P * H).poles), float((P * H).gain), T)
            measured = (mz, mk)
        gap = (np.concatenate([pz, sensor_pole]), pk)
    else:
        measured, gap = ((z := sampled_zeros(Ad, Bd, c, d), _gain_at(Ad, Bd, c, d, z, poles))
                         for c, d in zip(Cs, Ds))
    return SampledPlant(period_s=float(T), delay_samples=float(delay), sensor_bandwidth_Hz=sensor_bandwidth_Hz,
                        poles=_read_only(poles), measured=_read_only(tuple(measured)), gap=_read_only(tuple(gap)),
                        statespace=_read_only((Ad, Bd, Cs[0], Ds[0], Cs[1], Ds[1])))


def w_plane_zpk(zeros, poles, gain, period_s):
    """The Zpk of J(w) = J_z((1 + wT/2)/(1 - wT/2)) (maglab.lti form)."""
    c = 2.0 / period_s
    k = gain
    wz, wp = [], []
    for roots, target, sign in ((zeros, wz, 1), (poles, wp, -1)):
        for r in roots:
            if abs(r + 1.0) < 1e-12:
                k *= (2.0 * c) ** sign
            else:
                k *= (1.0 + r) ** sign
                target.append(c * (r - 1.0) / (r + 1.0))
    excess = len(poles) - len(zeros)  # factors (c - w)^excess = (-1)^excess (w - c)^excess
    k *= (-1.0) ** excess
    wz.extend([c] * excess)
    return zpk(np.array(wz), np.array(wp), float(np.real(k)))


def _unwarp(nu, period_s):
    """Frequency of the sampled loop (rad/s) for a w-plane frequency nu."""
    if nu is None:
        return None
    if not np.isfinite(nu):
        return np.pi / period_s
    return float(2.0 / period_s * np.arctan(nu * period_s / 2.0))


def _frequency_metrics(J_w, period_s):
    fm = frequency_metrics(J_w)

    def u(nu):
        return _unwarp(nu, period_s)

    gms = tuple(dataclasses.replace(m, w_rad_s=u(m.w_rad_s)) for m in fm.gain_margins)
    pms = tuple(dataclasses.replace(m, w_rad_s=u(m.w_rad_s)) for m in fm.phase_margins)
    delays = [np.radians(m.deg % 360.0) / m.w_rad_s for m in pms if m.w_rad_s > 0]
    delay = (float(min(delays)) if delays else float("inf")) if fm.closed_loop_stable else 0.0
    return dataclasses.replace(
        fm, gain_margins=gms, phase_margins=pms, gain_margin_w_rad_s=u(fm.gain_margin_w_rad_s),
        w_c_rad_s=u(fm.w_c_rad_s), delay_margin_s=delay, Ms_w_rad_s=u(fm.Ms_w_rad_s),
        Mt_w_rad_s=u(fm.Mt_w_rad_s), w_B_rad_s=u(fm.w_B_rad_s), w_BS_rad_s=u(fm.w_BS_rad_s),
        w_BT_rad_s=u(fm.w_BT_rad_s))


def closed_loop_statespace(deq, plant, delay_samples=0, sensor_bandwidth_Hz=None):
    """Discrete state space (A, B, C, D) from the reference r to the true gap y at the samples.

    e = r - m (m the sensor's reading of y); u = C(z) e delayed by ``delay_samples`` (whole or fractional,
    :func:`sample_plant`); the plant is ZOH-sampled; limiters ignored.
    """
    Ac, Bc, Cc, Dc = deq.to_statespace()
    Ap, Bp, Cm, Dm, Cy, Dy = sample_plant(plant, deq.period_s, delay_samples, sensor_bandwidth_Hz).statespace
    m = 1.0 + (Dc @ Dm)[0, 0]
    if m == 0:
        raise DiscretizationError("The sampled loop has J(inf) = -1: the closed loop is not causal.")
    nc = Ac.shape[0]
    # controller output v = Kv [xc; xp] + Lv r; error e = Ke [xc; xp] + Le r
    Kv = np.hstack([Cc, -Dc @ Cm]) / m
    Lv = Dc / m
    Ke = np.hstack([np.zeros((1, nc)), -Cm]) - Dm @ Kv
    Le = np.eye(1) - Dm @ Lv
    A = scipy.linalg.block_diag(Ac, Ap) + np.vstack([Bc @ Ke, Bp @ Kv])
    B = np.vstack([Bc @ Le, Bp @ Lv])
    C = np.hstack([np.zeros((1, nc)), Cy]) + Dy @ Kv
    return A, B, C, Dy @ Lv


def _step_samples_metrics(A, B, C, D, period_s, band, stable, poles):
    if not stable:
        worst = poles[np.argmax(np.abs(poles))]
        return StepMetrics(False, band, note=f"unstable: pole at z = {worst:.6g} (|z| = {abs(worst):.6g})")
    n = A.shape[0]
    final = float((C @ np.linalg.solve(np.eye(n) - A, B) + D)[0, 0])
    if final == 0.0:
        return StepMetrics(True, band, final_value=0.0, steady_state_error=1.0,
                           note="final value 0: relative step metrics are undefined")
    rho = float(np.max(np.abs(poles))) if poles.size else 0.0
    tol = TAIL_FRACTION * band
    # enough samples for the slowest mode to decay to tol (three times over), at most MAX_STEP_SAMPLES
    decay = 3 * np.log(tol) / np.log(max(rho, 1e-300)) if rho < 1.0 - 1e-12 else np.inf
    count = int(min(MAX_STEP_SAMPLES, 50 + decay))
    x = np.zeros(n)
    y = np.empty(count)
    for k in range(count):
        y[k] = (C @ x)[0] + D[0, 0]
        x = A @ x + B[:, 0]
    t = np.arange(count) * period_s
    dev = y - final
    mag = abs(final)
    sign = np.sign(final)
    outside = np.nonzero(np.abs(dev) > band * mag)[0]
    if outside.size and outside[-1] == count - 1:
        raise DiscretizationError(f"The sampled step response did not settle within {count} samples.")
    settling = float(t[outside[-1] + 1]) if outside.size else 0.0
    level = sign * y

    def first(fraction):
        return float(t[int(np.argmax(level >= fraction * mag))])

    k = int(np.argmax(level))
    overshoot = 100.0 * (level[k] - mag) / mag
    peak_time, peak_value = float(t[k]), float(y[k])
    if overshoot <= 1e-9:
        overshoot, peak_time, peak_value = 0.0, None, final
    return StepMetrics(True, band, final_value=final, steady_state_error=1.0 - final, overshoot_pct=float(overshoot),
                       undershoot_pct=max(0.0, -100.0 * float(np.min(level)) / mag), settling_time_s=settling,
                       rise_time_s=first(0.9) - first(0.1), peak_time_s=peak_time, peak_value=peak_value,
                       horizon_s=float(t[-1]), note="metrics on the samples y(kT)")


def _series(first, second):
    """State space of ``second`` after ``first`` (SISO, discrete): u -> first -> second -> y."""
    A1, B1, C1, D1 = first
    A2, B2, C2, D2 = second
    A = np.block([[A1, np.zeros((A1.shape[0], A2.shape[0]))], [B2 @ C1, A2]])
    return A, np.vstack([B1, B2 @ D1]), np.hstack([D2 @ C1, C2]), D2 @ D1


def step_response_samples(deq, plant, count, delay_samples=0, sensor_bandwidth_Hz=None, prefilter=None):
    """The true gap's unit-step response at the samples k = 0 .. count-1 (the reference steps at k = 0) of the
    sampled loop of :func:`analyze_discrete_loop` (same arguments), as an array of ``count`` values."""
    A, B, C, D = closed_loop_statespace(deq, plant, delay_samples, sensor_bandwidth_Hz)
    if prefilter is not None:
        A, B, C, D = _series(prefilter.to_statespace(), (A, B, C, D))
    x = np.zeros(A.shape[0])
    y = np.empty(int(count))
    for k in range(y.size):
        y[k] = (C @ x)[0] + D[0, 0]
        x = A @ x + B[:, 0]
    return y


def analyze_discrete_loop(deq, plant, delay_samples=0, band=0.02, sampling=None, prefilter=None,
                          sensor_bandwidth_Hz=None):
    """Stability, margins (every gain/phase margin, Ms, Mt) and sampled step metrics of C(z) with the
    ZOH-sampled ``plant`` (python-control TF/SS, continuous), unity negative feedback, limiters ignored.

    ``delay_samples``: computation delay (samples; a fraction is the exact ZOH of the delayed plant);
    ``sensor_bandwidth_Hz``: the sensor's first-order lag in the feedback (None: ideal). The margins are the
    loop's through the sensor; the step metrics are the true gap's at the samples.

    ``prefilter``: an optional DifferenceEquation on the reference (same period); the step metrics are then those
    of the prefiltered reference, as the twin runs it (stability and margins are the loop's)."""
    if not isinstance(deq, DifferenceEquation):
        raise DiscretizationError(f"analyze_discrete_loop needs a DifferenceEquation. Got {deq!r}.")
    delay_samples = check_real(delay_samples, "delay_samples", "analyze_discrete_loop", DiscretizationError,
                               minimum=0.0, maximum=100.0)
    if delay_samples == round(delay_samples):
        delay_samples = int(round(delay_samples))
    band = check_real(band, "band", "analyze_discrete_loop", DiscretizationError, minimum=0.0, maximum=1.0,
                      strict_min=True, strict_max=True)
    T = deq.period_s
    cz, cp, ck = controller_zpk_z(deq)
    seen = sample_plant(plant, T, delay_samples, sensor_bandwidth_Hz)
    (pz, pk), pp = seen.measured, seen.poles
    zeros = np.concatenate([cz, pz])
    poles = np.concatenate([cp, pp])
    A, B, C, D = closed_loop_statespace(deq, plant, delay_samples, sensor_bandwidth_Hz)
    cl_poles = clean_roots(np.linalg.eigvals(A)) if A.size else np.zeros(0, complex)
    rho = float(np.max(np.abs(cl_poles))) if cl_poles.size else 0.0
    stable = rho < 1.0
    J_w = w_plane_zpk(clean_roots(zeros), clean_roots(poles), ck * pk, T)
    freq = _frequency_metrics(J_w, T)
    nyquist = nyquist_stability(J_w)
    if prefilter is not None:
        if not isinstance(prefilter, DifferenceEquation) or prefilter.period_s != T:
            raise DiscretizationError(f"The 'prefilter' of analyze_discrete_loop must be a DifferenceEquation with "
                                      f"the loop's period {T:g} s. Got {prefilter!r}.")
        A, B, C, D = _series(prefilter.to_statespace(), (A, B, C, D))
        cl_poles_and_prefilter = clean_roots(np.linalg.eigvals(A))
        step = _step_samples_metrics(A, B, C, D, T, band, stable, cl_poles_and_prefilter)
    else:
        step = _step_samples_metrics(A, B, C, D, T, band, stable, cl_poles)
    return DiscreteLoopAnalysis(period_s=T, delay_samples=delay_samples, closed_loop_poles_z=tuple(cl_poles),
                                max_pole_magnitude=rho, stable=stable, frequency=freq, nyquist=nyquist,
                                step=step, sampling=sampling, sensor_bandwidth_Hz=sensor_bandwidth_Hz)
