"""The curves the page draws, evaluated with the library's own systems (no algorithm of its own):

Nyquist of J with the S and T vectors at a marker frequency and the Ms/Mt circles, Bode of J, C, S and T on a log
grid, the continuous step of T and the sampled step of the loop the DifferenceEquation closes, and the control
voltage u for a reference step (continuous, and on the samples). Frequencies in rad/s, times in s, gaps in m,
voltages in V.
"""

import numpy as np
import scipy.signal

from maglab.discrete import DifferenceEquationRunner
from maglab.discrete.loop import closed_loop_statespace
from maglab.lti.grid import frequency_grid_rad_s
from maglab.lti.step import step_response

DISPLAY_DECADES_BEYOND = 1.5


def display_grid_rad_s(loop, points):
    """``points`` log-spaced frequencies (rad/s) spanning every pole and zero of J +- 1.5 decades."""
    w = frequency_grid_rad_s(loop.J_zpk, decades_beyond=DISPLAY_DECADES_BEYOND)
    return np.logspace(np.log10(w[0]), np.log10(w[-1]), int(points))


def _bode(values, phase_rad):
    return {"mag_db": 20.0 * np.log10(np.maximum(np.abs(values), 1e-300)), "phase_deg": np.degrees(phase_rad)}


def _unwrapped_phase(values):
    return np.unwrap(np.angle(values))


def marker(loop, w_rad_s):
    """J(jw), the vector 1 + J (from -1 to J: its length is 1/|S|), |S| and |T| at ``w_rad_s``."""
    j = complex(loop.J_zpk.freqresp(np.array([float(w_rad_s)]))[0])
    return {"w_rad_s": float(w_rad_s), "J": j, "one_plus_J": 1.0 + j, "S_abs": abs(1.0 / (1.0 + j)),
            "T_abs": abs(j / (1.0 + j))}


def circles(Ms, Mt):
    """The Ms circle (centre -1, radius 1/Ms: |S| = Ms on it) and the Mt circle (|T| = Mt on it) in the J plane."""
    out = {}
    if Ms is not None and np.isfinite(Ms) and Ms > 0:
        out["Ms"] = {"center_re": -1.0, "radius": 1.0 / Ms}
    if Mt is not None and np.isfinite(Mt) and Mt > 0 and abs(Mt - 1.0) > 1e-9:
        out["Mt"] = {"center_re": -Mt**2 / (Mt**2 - 1.0), "radius": Mt / abs(Mt**2 - 1.0)}
    return out


def frequency_curves(loop, points):
    """Nyquist points of J and Bode magnitude (dB) and phase (deg) of J, C, S, T on :func:`display_grid_rad_s`."""
    w = display_grid_rad_s(loop, points)
    J = loop.J_zpk.freqresp(w)
    C = loop.controller_zpk.freqresp(w)
    S = 1.0 / (1.0 + J)
    T = J * S
    phase_j = loop.J_zpk.phase_rad(w)
    return {"w_rad_s": w, "nyquist": {"re": J.real, "im": J.imag},
            "bode": {"J": _bode(J, phase_j), "C": _bode(C, loop.controller_zpk.phase_rad(w)),
                     "S": _bode(S, _unwrapped_phase(S)), "T": _bode(T, _unwrapped_phase(T))}}


def step_curves(loop, samples, horizon_s, points, step_m):
    """The continuous unit step y(t) of T and the control voltage u(t) for a ``step_m`` reference step on
    ``points`` times up to ``horizon_s``, with ``samples`` (:func:`sampled_step`, None when the sampled loop is
    unstable) and their u(kT)."""
    t, y = step_response(loop.T_zpk, horizon_s, points)
    _, u = step_response(loop.reference_to_control_zpk(), horizon_s, points)
    out = {"t_s": t, "y": y, "control_t_s": t, "control_V": u * step_m, "step_m": step_m, "sampled": None}
    if samples is not None:
        out["sampled"] = {**samples, "control_V": samples["u_per_unit"] * step_m}
    return out


def sampled_step(deq, plant, delay_samples, horizon_s):
    """The sampled loop's unit step on the samples up to ``horizon_s``: ``{t_s, y, u_per_unit}`` (u = the
    controller's output for the error 1 - y, by :class:`~maglab.discrete.DifferenceEquationRunner`, limiters as
    the DifferenceEquation has them, before the delay); None when the sampled loop is unstable."""
    A, B, C, D = closed_loop_statespace(deq, plant, delay_samples)
    if A.size and np.max(np.abs(np.linalg.eigvals(A))) >= 1.0:
        return None
    n = int(np.floor(horizon_s / deq.period_s)) + 1
    _, ys, _ = scipy.signal.dlsim((A, B, C, D, deq.period_s), np.ones(n))
    y = ys[:, 0]
    return {"t_s": np.arange(n) * deq.period_s, "y": y, "u_per_unit": DifferenceEquationRunner(deq).run(1.0 - y)}


def until(samples, horizon_s):
    """The samples of :func:`sampled_step` up to ``horizon_s`` (both are causal: a shorter run is a prefix)."""
    if samples is None:
        return None
    n = int(np.floor(horizon_s / (samples["t_s"][1] - samples["t_s"][0]))) + 1 if len(samples["t_s"]) > 1 else 1
    return {key: value[:n] for key, value in samples.items()}
