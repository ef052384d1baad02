"""Frequency-domain metrics of a loop J (unity negative feedback): every gain and phase margin, the delay
margin, sensitivity/transmittance peaks and the characteristic frequencies of thesis Table 1.1.

Definitions (docs/architecture.md): gain margins at every crossing of the negative real axis by J(jw),
``-20 log10 |J|`` in dB (w = 0 counts when J(0) < 0); "the" gain margin is the one nearest 0 dB (MATLAB's
``margin``); phase margins ``180 + arg J`` (wrapped to (-180, 180]) at every |J| = 1; "the" phase margin is the
smallest in magnitude and its frequency is omega_c.
"""

import cmath
import math
from dataclasses import asdict, dataclass

import numpy as np

from maglab.errors import AnalysisError
from maglab.lti.grid import (
    frequency_grid_rad_s,
    refine_maximum,
    sign_change_roots,
    with_point,
)
from maglab.lti.norms import _on_axis
from maglab.lti.zpk import Zpk, as_zpk, feedback_poles

INV_SQRT2 = 1.0 / np.sqrt(2.0)


@dataclass(frozen=True)
class GainMargin:
    """A gain margin: ``db`` = -20 log10 |J(j w)| at a crossing of the negative real axis; ``kind`` is
    "lower" (the loop gain may be reduced by that much) or "upper" (increased)."""

    db: float
    w_rad_s: float
    kind: str

    def to_dict(self):
        return asdict(self)


@dataclass(frozen=True)
class PhaseMargin:
    """A phase margin ``deg`` = 180 + arg J(j w) (in (-180, 180]) at a gain crossover |J(j w)| = 1."""

    deg: float
    w_rad_s: float

    def to_dict(self):
        return asdict(self)


@dataclass(frozen=True)
class FrequencyMetrics:
    """Margins, peaks and characteristic frequencies of a loop J (absolute values and dB, rad/s)."""

    closed_loop_stable: bool
    gain_margins: tuple
    phase_margins: tuple
    gain_margin_db: float | None
    gain_margin_w_rad_s: float | None
    phase_margin_deg: float | None
    w_c_rad_s: float | None
    delay_margin_s: float
    Ms: float
    Ms_db: float
    Ms_w_rad_s: float
    Mt: float
    Mt_db: float
    Mt_w_rad_s: float
    w_B_rad_s: float | None
    w_BS_rad_s: float | None
    w_BT_rad_s: float | None
    table_1_1_rad_s: dict

    def to_dict(self):
        out = asdict(self)
        out["table_1_1_rad_s"] = {k: list(v) for k, v in self.table_1_1_rad_s.items()}
        out["gain_margins"] = [m.to_dict() for m in self.gain_margins]
        out["phase_margins"] = [m.to_dict() for m in self.phase_margins]
        return out


def _db(x):
    return float(20.0 * np.log10(x)) if x > 0 else -np.inf


def _not_near_axis_poles(zpk_, w):
    """True where w is not (numerically) at an imaginary-axis pole of the loop."""
    axis = zpk_.poles[_on_axis(zpk_.poles)]
    if len(axis) == 0:
        return True
    return bool(np.all(np.abs(w - np.abs(axis.imag)) > 1e-9 * max(w, 1.0)))


def gain_margins(J):
    """Every gain margin of the loop J (a Zpk), sorted by frequency."""
    w = frequency_grid_rad_s(J)

    def sin_phase(x):
        return np.sin(J.phase_rad(x))

    margins = []
    for root in sign_change_roots(sin_phase, w):
        if not _not_near_axis_poles(J, root):
            continue
        value = J.freqresp(np.array([root]))[0]
        if abs(np.sin(np.angle(value))) > 1e-6 or value.real >= 0:
            continue
        margins.append((root, abs(value)))
    dc = J.dc_gain()
    if np.isfinite(dc) and dc < 0:
        margins.insert(0, (0.0, abs(dc)))
    hf = J.high_frequency_gain()
    if J.relative_degree == 0 and hf < 0:
        margins.append((np.inf, abs(hf)))
    out = []
    for w_c, mag in margins:
        db = -_db(mag)
        out.append(GainMargin(float(db), float(w_c), "lower" if db < 0 else "upper"))
    return tuple(out)


def phase_margins(J):
    """Every phase margin of the loop J (a Zpk) at its gain crossovers, sorted by frequency."""
    w = frequency_grid_rad_s(J)

    def log_gain(x):
        with np.errstate(divide="ignore"):   # -inf at a zero on the axis: no crossover there
            return np.log(np.abs(J.freqresp(x)))

    def log_gain_at(x):
        gain = abs(_loop_at(J, x))
        return math.log(gain) if gain else -math.inf

    with_point(log_gain, log_gain_at)

    out = []
    for root in sign_change_roots(log_gain, w):
        phase_deg = np.degrees(J.phase_rad(np.array([root]))[0])
        pm = (phase_deg + 180.0 + 180.0) % 360.0 - 180.0
        if pm == -180.0:
            pm = 180.0
        out.append(PhaseMargin(float(pm), float(root)))
    return tuple(out)


def _delay_margin_s(pms, stable):
    """Smallest delay that destabilizes: min over crossovers of (PM mod 360) / w_c; 0 if unstable."""
    if not stable:
        return 0.0
    delays = [np.radians(pm.deg % 360.0) / pm.w_rad_s for pm in pms if pm.w_rad_s > 0]
    return float(min(delays)) if delays else float("inf")


def sensitivity_magnitude(j):
    """|S| = |1/(1 + J)| from loop values ``j``: 0 where J is infinite (a loop pole on the axis), inf where
    J = -1 (a closed-loop pole on the axis)."""
    j = np.asarray(j, dtype=complex)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = 1.0 / np.abs(1.0 + j)
    return np.where(np.isfinite(j), out, 0.0)


def complementary_magnitude(j):
    """|T| = |J/(1 + J)| from loop values ``j``: 1 where J is infinite, inf where J = -1."""
    j = np.asarray(j, dtype=complex)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.abs(j) / np.abs(1.0 + j)
    return np.where(np.isfinite(j), out, 1.0)


def _level_crossings(func, w, level):
    point = func.point
    return sign_change_roots(with_point(lambda x: func(x) - level, lambda x: point(x) - level), w)


def _loop_at(J, x):
    """J(j x) at one frequency x (rad/s), a Python complex (inf at a pole on the axis)."""
    j = J._at(1j * x)
    return complex(J.freqresp(np.array([x]))[0]) if j is None else j


def _s_at(j):
    """|S| of one loop value, as :func:`sensitivity_magnitude`."""
    if not cmath.isfinite(j):
        return 0.0
    d = abs(1.0 + j)
    return 1.0 / d if d else math.inf


def _t_at(j):
    """|T| of one loop value, as :func:`complementary_magnitude`."""
    if not cmath.isfinite(j):
        return 1.0
    d = abs(1.0 + j)
    return abs(j) / d if d else math.inf


def frequency_metrics(J):
    """Frequency metrics of the loop ``J`` (TransferFunction, StateSpace or Zpk), closed with unity negative
    feedback. J must be proper."""
    J = as_zpk(J)
    if not J.is_proper:
        raise AnalysisError("The loop J must be proper (no more zeros than poles) for its margins and "
                            f"closed-loop functions; it has {len(J.zeros)} zeros and {len(J.poles)} poles.")
    if J.gain == 0:
        raise AnalysisError("The loop J is identically 0: there is no feedback to analyse.")
    cl_poles = feedback_poles(J)
    stable = bool(np.all(cl_poles.real < 0) and not np.any(_on_axis(cl_poles)))
    gms = gain_margins(J)
    pms = phase_margins(J)
    # Grid for S and T: the loop's roots and the closed-loop poles (where |S|, |T| peak).
    cl = Zpk(np.array([], dtype=complex), cl_poles, 1.0)
    w = frequency_grid_rad_s(J, cl)

    j_w = J.freqresp(w)   # J on the grid once: every crossing and peak search below starts from it
    s_w, t_w = sensitivity_magnitude(j_w), complementary_magnitude(j_w)

    def mag_s(x):
        return s_w if x is w else sensitivity_magnitude(J.freqresp(x))

    def mag_t(x):
        return t_w if x is w else complementary_magnitude(J.freqresp(x))

    with_point(mag_s, lambda x: _s_at(_loop_at(J, x)))
    with_point(mag_t, lambda x: _t_at(_loop_at(J, x)))

    Ms, w_s = _peak(mag_s, w, J, cl_poles, lambda v: float(sensitivity_magnitude(v)))
    Mt, w_t = _peak(mag_t, w, J, cl_poles, lambda v: float(complementary_magnitude(v)))
    w_b = _level_crossings(mag_s, w, 1.0)
    w_bs = _level_crossings(mag_s, w, INV_SQRT2)
    w_bt = _level_crossings(mag_t, w, INV_SQRT2)
    points = _table_1_1(J, w, j_w, mag_s, mag_t, w_s, w_t)
    gm = min(gms, key=lambda m: abs(m.db)) if gms else None
    pm = min(pms, key=lambda m: abs(m.deg)) if pms else None
    return FrequencyMetrics(
        closed_loop_stable=stable, gain_margins=gms, phase_margins=pms,
        gain_margin_db=gm.db if gm else None, gain_margin_w_rad_s=gm.w_rad_s if gm else None,
        phase_margin_deg=pm.deg if pm else None, w_c_rad_s=pm.w_rad_s if pm else None,
        delay_margin_s=_delay_margin_s(pms, stable),
        Ms=Ms, Ms_db=_db(Ms), Ms_w_rad_s=w_s, Mt=Mt, Mt_db=_db(Mt), Mt_w_rad_s=w_t,
        w_B_rad_s=w_b[0] if w_b else None, w_BS_rad_s=w_bs[0] if w_bs else None,
        w_BT_rad_s=w_bt[-1] if w_bt else None, table_1_1_rad_s=points)


def _table_1_1(J, w, j_w, mag_s, mag_t, w_s, w_t):
    """Every frequency of thesis Table 1.1 (all crossings, rad/s): w_t, w_BT (|T| = 1/sqrt2), w_C (|J| = 1),
    w_C+ (|T| = 1/2), w_C- (|S| = 1/2), w_B (|S| = 1), w_LS (|S| = |J|), w_BS (|S| = 1/sqrt2), w_S, w_A (|T| = 1).
    ``j_w`` is J on the grid ``w``."""
    abs_j_w = np.abs(j_w)

    def mag_j(x):
        return abs_j_w if x is w else np.abs(J.freqresp(x))

    with_point(mag_j, lambda x: abs(_loop_at(J, x)))

    def crossings(func, level):
        return tuple(float(r) for r in _level_crossings(func, w, level))

    return {
        "w_t": (w_t,), "w_BT": crossings(mag_t, INV_SQRT2), "w_C": crossings(mag_j, 1.0),
        "w_C_plus": crossings(mag_t, 0.5), "w_C_minus": crossings(mag_s, 0.5), "w_B": crossings(mag_s, 1.0),
        "w_LS": tuple(float(r) for r in sign_change_roots(lambda x: _log_ratio(mag_s(x), mag_j(x)), w)),
        "w_BS": crossings(mag_s, INV_SQRT2), "w_S": (w_s,), "w_A": crossings(mag_t, 1.0),
    }


def _log_ratio(a, b):
    """log(a/b) for magnitudes, +-inf where one of them is 0 or infinite (no warning)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.log(a) - np.log(b)


def _peak(func, w, J, cl_poles, at_limit):
    """sup over w >= 0 of a closed-loop gain: inf at a closed-loop pole on the axis, else refined."""
    axis = cl_poles[_on_axis(cl_poles)]
    if len(axis):
        return float("inf"), float(np.min(np.abs(axis.imag)))
    best, w_best = refine_maximum(func, w, func(w))
    dc = J.dc_gain()
    limits = [(0.0, at_limit(dc if np.isfinite(dc) else 1e300)),
              (np.inf, at_limit(J.high_frequency_gain()))]
    for w_lim, value in limits:
        if value > best:
            best, w_best = value, w_lim
    return float(best), float(w_best)
