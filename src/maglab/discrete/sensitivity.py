"""Coefficient sensitivity: how far the poles move when the coefficients are stored in float32.

Poles near z = 1 (slow poles sampled fast, e.g. the lag pole p1 = 0.019 rad/s at T = 10 ms, z = 0.99981)
are the fragile ones: a float32 coefficient has a relative rounding of 6e-8, so ``a1 = -z`` moves the pole
by up to ~6e-8 in z, i.e. by ~6e-8/T rad/s in s, and the section's DC gain (b0 + b1)/(1 + a1) by
~6e-8/(1 - z) relative. For contrast, the same poles computed from the expanded single polynomial (direct
form) in float32 are reported too: that is why the controller is implemented as sections.
"""

from dataclasses import asdict, dataclass

import numpy as np

from maglab.discrete.sections import DifferenceEquation
from maglab.errors import DiscretizationError


@dataclass(frozen=True)
class PoleShift:
    """One pole in float64 and with float32-rounded coefficients, in z and as s = ln(z)/T (rad/s)."""

    section: int
    z: complex
    z_float32: complex
    shift_z: float
    s_rad_s: complex
    s_float32_rad_s: complex
    relative_shift_s: float  # |s32 - s64| / |s64|

    def to_dict(self):
        return asdict(self)


@dataclass(frozen=True)
class CoefficientSensitivity:
    """Pole and DC-gain displacement when the coefficients are rounded to float32."""

    period_s: float
    poles: tuple  # PoleShift per pole, sections form
    worst_relative_shift_s: float
    dc_gain: float
    dc_gain_float32: float
    dc_gain_relative_change: float
    direct_form_worst_relative_shift_s: float  # the same poles from one expanded polynomial in float32

    def to_dict(self):
        out = asdict(self)
        out["poles"] = [p.to_dict() for p in self.poles]
        return out


def _s(z, period_s):
    return complex(np.log(complex(z)) / period_s) if z != 0 else complex(-np.inf)


def _match(reference, perturbed):
    """Perturbed roots reordered to sit next to their reference roots (greedy nearest)."""
    left = list(perturbed)
    out = []
    for r in reference:
        k = int(np.argmin([abs(r - p) for p in left]))
        out.append(left.pop(k))
    return out


def _relative(a, b):
    if not np.isfinite(abs(a)) or a == 0:
        return 0.0 if a == b else float("inf")
    return float(abs(b - a) / abs(a))


def _rounded(values):
    return np.asarray(np.asarray(values, dtype=float).astype(np.float32), dtype=float)


def coefficient_sensitivity(deq):
    """:class:`CoefficientSensitivity` of a DifferenceEquation (float32 vs float64 coefficients)."""
    if not isinstance(deq, DifferenceEquation):
        raise DiscretizationError(f"coefficient_sensitivity needs a DifferenceEquation. Got {deq!r}.")
    T = deq.period_s
    shifts = []
    for k, section in enumerate(deq.sections):
        a = np.array(section.a[: section.order + 1])
        p64 = np.roots(a)
        p32 = _match(p64, np.roots(_rounded(a)))
        for z64, z32 in zip(p64, p32):
            s64, s32 = _s(z64, T), _s(z32, T)
            shifts.append(PoleShift(k, complex(z64), complex(z32), float(abs(z32 - z64)), s64, s32,
                                    _relative(s64, s32)))
    rounded = DifferenceEquation(T, float(np.float32(deq.gain)), tuple(
        type(s)(tuple(_rounded(s.b)), tuple(_rounded(s.a)), s.output_min, s.output_max) for s in deq.sections))
    dc64, dc32 = deq.dc_gain(), rounded.dc_gain()
    # direct form: one denominator polynomial, rounded to float32
    den = np.array([1.0])
    for section in deq.sections:
        den = np.polymul(den, section.a[: section.order + 1])
    p64 = np.array([s.z for s in shifts])
    direct = 0.0
    if p64.size:
        p32 = _match(p64, np.roots(_rounded(den)))
        direct = max(_relative(_s(a, T), _s(b, T)) for a, b in zip(p64, p32))
    return CoefficientSensitivity(
        period_s=T, poles=tuple(shifts),
        worst_relative_shift_s=max((s.relative_shift_s for s in shifts), default=0.0),
        dc_gain=dc64, dc_gain_float32=dc32, dc_gain_relative_change=_relative(dc64, dc32),
        direct_form_worst_relative_shift_s=direct)
