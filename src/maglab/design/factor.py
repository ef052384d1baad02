"""Factorization P = P1 P2 of a rational plant (thesis eq. 4.2-4.6, 4.21-4.22) and Nyquist gain ranges.

P1 holds the gain, the stable poles and the minimum-phase zeros (it is stable, minimum-phase, invertible);
P2 holds the poles and zeros with Re >= 0 (thesis 4.5-4.6), monic as in 4.22 (``P2 = 1/(s - a1)``).
The Method B loops use the unit-DC-gain form of P2 (``1/(1 - s/a1)``, the ``P22`` of annex III program 1).
"""

from dataclasses import dataclass

import numpy as np

from maglab.design.base import as_tf
from maglab.errors import DesignError
from maglab.lti.grid import frequency_grid_rad_s, sign_change_roots
from maglab.lti.memo import BoundedMemo, zpk_key
from maglab.lti.zpk import Zpk, as_zpk, to_ss_arrays, zpk

# A root with Re(r) >= -RHP_RTOL |r| counts as unstable / non-minimum-phase (imaginary-axis roots included).
RHP_RTOL = 1e-9


def _is_rhp(roots):
    roots = np.asarray(roots, dtype=complex)
    return roots.real >= -RHP_RTOL * np.maximum(np.abs(roots), 1e-300)


def unit_dc_factor(zeros, poles):
    """prod(1 - s/z)/prod(1 - s/p), with ``s`` (not 1 - s/0) for roots at the origin: a Zpk of unit 'DC' gain."""
    zeros, poles = np.asarray(zeros, dtype=complex), np.asarray(poles, dtype=complex)
    gain = np.prod(-1.0 / zeros[zeros != 0]) / np.prod(-1.0 / poles[poles != 0])
    return zpk(zeros, poles, float(np.real(gain)))


@dataclass(frozen=True, eq=False)
class PlantFactors:
    """P = p1 * p2 = gain * p1_unit * p2_unit (Zpk objects; ``*_unit`` have unit DC gain)."""

    p1: Zpk
    p2: Zpk
    p1_unit: Zpk
    p2_unit: Zpk
    gain: float

    @property
    def unstable_poles(self):
        return self.p2.poles

    @property
    def nonminimum_phase_zeros(self):
        return self.p2.zeros

    def to_dict(self):
        """Plain-data view: roots of each part and the gains."""
        return {"p1_zeros": list(self.p1.zeros), "p1_poles": list(self.p1.poles), "p1_gain": self.p1.gain,
                "p2_zeros": list(self.p2.zeros), "p2_poles": list(self.p2.poles), "gain": self.gain}


def factor_plant(plant):
    """Split a rational plant into P1 (stable, minimum-phase, with the gain) and P2 (RHP/axis poles and zeros)."""
    p = plant if isinstance(plant, Zpk) else as_zpk(as_tf(plant))
    if not p.is_proper:
        raise DesignError(f"The plant is improper (relative degree {p.relative_degree}); Method B needs a proper P(s).")
    rz, rp = _is_rhp(p.zeros), _is_rhp(p.poles)
    p2 = zpk(p.zeros[rz], p.poles[rp], 1.0)
    p1 = zpk(p.zeros[~rz], p.poles[~rp], p.gain)
    p1_unit, p2_unit = unit_dc_factor(p1.zeros, p1.poles), unit_dc_factor(p2.zeros, p2.poles)
    gain = p.gain / (p1_unit.gain * p2_unit.gain)
    return PlantFactors(p1=p1, p2=p2, p1_unit=p1_unit, p2_unit=p2_unit, gain=float(gain))


def _closed_loop_stable(loop, gain):
    """Is the unity negative-feedback loop of ``gain * loop`` (a proper Zpk) stable?"""
    A, B, C, D = to_ss_arrays(loop)
    if A.shape[0] == 0:
        return True
    denom = 1.0 + gain * D[0, 0]
    if denom == 0:
        return False
    closed = A - gain * (B @ C) / denom
    return bool(np.max(np.linalg.eigvals(closed).real) < 0)


@dataclass(frozen=True)
class GainRange:
    """Open intervals (lo, hi) of gains K > 0 for which ``K * J0`` is closed-loop stable (hi may be inf), and
    the real-axis crossings ``(w_rad_s, Re J0(jw))`` of ``J0``'s Nyquist plot that bound them (4.31-4.34)."""

    intervals: tuple
    crossings: tuple

    def contains(self, gain):
        return any(lo < gain < hi for lo, hi in self.intervals)

    def to_dict(self):
        return {"intervals": [list(i) for i in self.intervals],
                "crossings": [{"omega_rad_s": w, "real": x} for w, x in self.crossings]}


def stabilizing_gain_range(loop_shape):
    """Every interval of K > 0 that stabilizes ``K * loop_shape`` under unity negative feedback.

    Critical gains are ``K = -1/x`` for each crossing ``x < 0`` of the negative real axis by ``J0(jw)``
    (w = 0 and w -> inf included); stability is constant between critical gains and is checked once per
    interval from the closed-loop eigenvalues. Computed, not read off a plot.
    """
    j0 = as_zpk(loop_shape) if not isinstance(loop_shape, Zpk) else loop_shape
    if not j0.is_proper:
        raise DesignError("The loop shape is improper; no Nyquist gain range can be computed.")
    return _GAIN_RANGES.get(zpk_key(j0), lambda: _gain_range(j0))


_GAIN_RANGES = BoundedMemo(256)   # loop shape -> GainRange: a Ks slider keeps the shape, so its range


def _gain_range(j0):
    w = frequency_grid_rad_s(j0, decades_beyond=4.0)
    roots = np.concatenate([j0.poles, j0.zeros])
    on_axis = np.abs(roots[np.abs(roots.real) <= RHP_RTOL * np.maximum(np.abs(roots), 1e-300)].imag)
    imag = lambda x: np.imag(j0.freqresp(x))  # noqa: E731
    crossings = [(float(x), float(np.real(j0.freqresp(np.array([x]))[0]))) for x in sign_change_roots(imag, w)
                 if not np.any(np.isclose(x, on_axis, rtol=1e-9))]
    if not np.any(np.abs(j0.poles) == 0):
        crossings.insert(0, (0.0, float(j0.dc_gain())))
    critical = sorted({-1.0 / x for _, x in crossings if x < 0 and np.isfinite(x)})
    edges = [0.0] + critical + [np.inf]
    intervals = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        probe = 2.0 * lo if not np.isfinite(hi) else (np.sqrt(lo * hi) if lo > 0 else hi / 2.0)
        probe = probe if probe > 0 else 1.0
        if _closed_loop_stable(j0, probe):
            if intervals and intervals[-1][1] == lo:
                intervals[-1] = (intervals[-1][0], hi)
            else:
                intervals.append((lo, hi))
    return GainRange(intervals=tuple(intervals), crossings=tuple(crossings))
