"""Difference equations as a gain times a cascade of first/second-order sections with limiters.

A :class:`Section` is ``H(z) = (b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2)``, evaluated in
direct form II transposed; its output is clipped to ``[output_min, output_max]`` and the clipped value is
what the recursion feeds back (see :class:`DifferenceEquationRunner`). A :class:`DifferenceEquation` is
``u = gain * (section_N o ... o section_1)(e)``, sampled every ``period_s`` seconds.
"""

import math
from dataclasses import dataclass

import numpy as np

from maglab.errors import DiscretizationError
from maglab.validate import check_positive, check_real

_OWNER = "Section"


def _coefficients(values, name):
    """Three finite floats from ``values`` (a section's b or a), or a DiscretizationError naming ``name``."""
    try:
        values = tuple(values)
    except TypeError:
        values = (values,)
    if len(values) != 3:
        raise DiscretizationError(
            f"The '{name}' parameter of Section must be 3 coefficients. Got {values!r} instead.")
    return tuple(check_real(v, f"{name}[{k}]", _OWNER, DiscretizationError) for k, v in enumerate(values))


def _bound(value, name):
    """A limiter bound: a float, +-inf allowed (None means unlimited on that side)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise DiscretizationError(
            f"The '{name}' parameter of Section must be a float (+-inf for no limit). Got {value!r} instead.")
    value = float(value)
    if math.isnan(value):
        raise DiscretizationError(f"The '{name}' parameter of Section must not be NaN. Got {value!r} instead.")
    return value


@dataclass(frozen=True)
class Section:
    """One first- or second-order section with a limiter on its output.

    ``b = (b0, b1, b2)``, ``a = (1, a1, a2)``; first-order sections have ``b2 = a2 = 0``.
    ``output_min``/``output_max`` are in the section's output units (``-inf``/``+inf`` when unlimited).
    """

    b: tuple
    a: tuple
    output_min: float = -math.inf
    output_max: float = math.inf

    def __post_init__(self):
        b = _coefficients(self.b, "b")
        a = _coefficients(self.a, "a")
        if a[0] != 1.0:
            raise DiscretizationError(f"The 'a[0]' parameter of Section must be 1.0. Got {a[0]!r} instead.")
        lo = _bound(self.output_min, "output_min")
        hi = _bound(self.output_max, "output_max")
        if lo > hi:
            raise DiscretizationError(
                f"The 'output_min' parameter of Section must be <= output_max ({hi!r}). Got {lo!r} instead.")
        object.__setattr__(self, "b", b)
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "output_min", lo)
        object.__setattr__(self, "output_max", hi)

    @property
    def order(self):
        """1 for a first-order section (b2 = a2 = 0), else 2."""
        return 1 if self.a[2] == 0.0 and self.b[2] == 0.0 else 2

    @property
    def limited(self):
        """True when either limiter bound is finite."""
        return math.isfinite(self.output_min) or math.isfinite(self.output_max)

    def poles(self):
        """Poles in z (roots of z^2 + a1 z + a2, or of z + a1 for a first-order section)."""
        return np.roots(self.a[: self.order + 1])

    def zeros(self):
        """Finite zeros in z (b0 = 0 means a one-sample delay, not a zero)."""
        b = np.trim_zeros(np.array(self.b[: self.order + 1]), "f")
        return np.roots(b) if b.size > 1 else np.zeros(0)

    def response(self, z):
        """H(z) at the complex points ``z`` (no limiter)."""
        z = np.asarray(z, dtype=complex)
        w = 1.0 / z
        return (self.b[0] + w * (self.b[1] + w * self.b[2])) / (1.0 + w * (self.a[1] + w * self.a[2]))

    def to_dict(self):
        """Plain dict; unlimited bounds become None."""
        return {"b": list(self.b), "a": list(self.a),
                "output_min": self.output_min if math.isfinite(self.output_min) else None,
                "output_max": self.output_max if math.isfinite(self.output_max) else None}

    @classmethod
    def from_dict(cls, data):
        """Inverse of :meth:`to_dict` (None bounds mean unlimited)."""
        if not isinstance(data, dict):
            raise DiscretizationError(f"A section must be a JSON object. Got {data!r} instead.")
        unknown = set(data) - {"b", "a", "output_min", "output_max"}
        if unknown or "b" not in data or "a" not in data:
            raise DiscretizationError(
                f"A section needs keys 'b', 'a' (and optionally 'output_min', 'output_max'). Got {sorted(data)!r}.")
        lo, hi = data.get("output_min"), data.get("output_max")
        return cls(b=data["b"], a=data["a"], output_min=-math.inf if lo is None else lo,
                   output_max=math.inf if hi is None else hi)


@dataclass(frozen=True)
class DifferenceEquation:
    """A discrete controller ``u = gain * cascade(sections)(e)`` sampled every ``period_s`` seconds."""

    period_s: float
    gain: float
    sections: tuple

    def __post_init__(self):
        object.__setattr__(self, "period_s",
                           check_positive(self.period_s, "period_s", "DifferenceEquation", DiscretizationError))
        object.__setattr__(self, "gain", check_real(self.gain, "gain", "DifferenceEquation", DiscretizationError))
        sections = tuple(self.sections)
        for k, section in enumerate(sections):
            if not isinstance(section, Section):
                raise DiscretizationError(
                    f"The 'sections[{k}]' parameter of DifferenceEquation must be a Section. Got {section!r}.")
        object.__setattr__(self, "sections", sections)

    @property
    def order(self):
        """Total order (number of delay states)."""
        return sum(s.order for s in self.sections)

    def poles(self):
        """All poles in z."""
        return np.concatenate([s.poles() for s in self.sections]) if self.sections else np.zeros(0)

    def zeros(self):
        """All finite zeros in z."""
        return np.concatenate([s.zeros() for s in self.sections]) if self.sections else np.zeros(0)

    def response(self, z):
        """C(z) at complex points (linear, limiters ignored), evaluated section by section."""
        value = np.full(np.shape(z), self.gain, dtype=complex)
        for section in self.sections:
            value = value * section.response(z)
        return value

    def frequency_response(self, omega_rad_s):
        """C(e^{j w T}) at angular frequencies ``omega_rad_s``."""
        return self.response(np.exp(1j * np.asarray(omega_rad_s, dtype=float) * self.period_s))

    def dc_gain(self):
        """C(z = 1) (inf when a section has a pole at z = 1)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return float(np.real(self.response(np.array(1.0 + 0j))))

    def to_statespace(self):
        """Real state space (A, B, C, D) of the linear cascade (limiters ignored), see :func:`cascade_statespace`."""
        return cascade_statespace(self.gain, [(s.b, s.a, s.order) for s in self.sections])

    def to_tf(self):
        """python-control TransferFunction with ``dt = period_s`` (polynomial form: for display and checks)."""
        import control

        num = np.array([self.gain])
        den = np.array([1.0])
        for section in self.sections:
            m = section.order
            num = np.polymul(num, section.b[: m + 1])
            den = np.polymul(den, section.a[: m + 1])
        return control.TransferFunction(num, den, self.period_s)

    def with_limits(self, limits):
        """A copy whose sections carry ``limits``: one ``(min, max)`` pair or None per section."""
        limits = list(limits)
        if len(limits) != len(self.sections):
            raise DiscretizationError(
                f"The 'limits' parameter must give one (min, max) pair or None per section "
                f"({len(self.sections)}). Got {len(limits)} entries instead.")
        sections = []
        for k, (section, pair) in enumerate(zip(self.sections, limits)):
            lo, hi = (-math.inf, math.inf) if pair is None else _limit_pair(pair, f"limits[{k}]")
            sections.append(Section(section.b, section.a, lo, hi))
        return DifferenceEquation(self.period_s, self.gain, tuple(sections))

    def with_output_limits(self, u_min, u_max):
        """A copy whose last section limits the controller output u to ``[u_min, u_max]`` (u = gain * y)."""
        if not self.sections or self.gain == 0.0:
            raise DiscretizationError("Output limits need at least one section and a non-zero gain.")
        lo, hi = _limit_pair((u_min, u_max), "limits")
        y_lo, y_hi = sorted((lo / self.gain, hi / self.gain))
        pairs = [(s.output_min, s.output_max) for s in self.sections]
        pairs[-1] = (max(pairs[-1][0], y_lo), min(pairs[-1][1], y_hi))
        return self.with_limits(pairs)

    def to_dict(self):
        """Plain dict (the JSON coefficient file): period, gain, sections."""
        return {"period_s": self.period_s, "gain": self.gain, "sections": [s.to_dict() for s in self.sections]}

    @classmethod
    def from_dict(cls, data):
        """Inverse of :meth:`to_dict`."""
        if not isinstance(data, dict) or not {"period_s", "gain", "sections"} <= set(data):
            raise DiscretizationError(
                "A difference equation must be a JSON object with keys 'period_s', 'gain', 'sections'.")
        unknown = set(data) - {"period_s", "gain", "sections", "method", "prewarp_rad_s"}
        if unknown:
            raise DiscretizationError(f"Unknown difference-equation keys: {sorted(unknown)!r}.")
        if not isinstance(data["sections"], list):
            raise DiscretizationError(f"'sections' must be a list. Got {data['sections']!r} instead.")
        return cls(data["period_s"], data["gain"], tuple(Section.from_dict(s) for s in data["sections"]))


def cascade_statespace(gain, sections):
    """State space (A, B, C, D) of ``gain * cascade`` of sections given as ``(b, a, order)`` tuples.

    Each section ``(b0 + b1 w + b2 w^2)/(1 + a1 w + a2 w^2)`` with w = 1/z (or 1/s: the algebra is the same
    for a continuous section in powers of 1/s) is realised in direct form II transposed and the sections are
    chained in series, so A is block lower-triangular and no high-order polynomial is ever formed.
    """
    n = sum(order for _, _, order in sections)
    A = np.zeros((n, n))
    B = np.zeros((n, 1))
    Cm = np.zeros((1, n))  # the signal entering the current section = Cm X + D e
    D = 1.0
    k = 0
    for (b0, b1, b2), (_, a1, a2), m in sections:
        # DF2T: y = b0 x + s1; s1' = b1 x - a1 y + s2; s2' = b2 x - a2 y.
        rows = slice(k, k + m)
        gin = np.array([b1 - a1 * b0, b2 - a2 * b0][:m])
        A[rows, :] += np.outer(gin, Cm[0])
        B[rows, 0] += gin * D
        A[k, k] += -a1
        if m == 2:
            A[k, k + 1] += 1.0
            A[k + 1, k] += -a2
        Cm = b0 * Cm
        Cm[0, k] += 1.0
        D = b0 * D
        k += m
    return A, B, gain * Cm, np.array([[gain * D]])


def _limit_pair(pair, name):
    """(lo, hi) floats from a pair, lo <= hi; None on a side means unlimited."""
    try:
        lo, hi = pair
    except (TypeError, ValueError):
        raise DiscretizationError(f"The '{name}' parameter must be a (min, max) pair. Got {pair!r} instead.")
    lo = -math.inf if lo is None else _bound(lo, f"{name} min")
    hi = math.inf if hi is None else _bound(hi, f"{name} max")
    if lo > hi:
        raise DiscretizationError(f"The '{name}' parameter must have min <= max. Got {pair!r} instead.")
    return lo, hi


class DifferenceEquationRunner:
    """Mutable evaluator of a :class:`DifferenceEquation` (the state lives here, not in the frozen value).

    Per sample and per section (direct form II transposed, input x, states s1, s2):
    ``y = clip(b0 x + s1)``, ``s1 = b1 x - a1 y + s2``, ``s2 = b2 x - a2 y``; the next section's input is y;
    ``u = gain * y_last``. Anti-windup: the recursion feeds back the *limited* output, so every section
    behaves as if its past outputs were the limited ones (a saturated lag/integrator section does not wind up).
    """

    def __init__(self, deq):
        if not isinstance(deq, DifferenceEquation):
            raise DiscretizationError(f"DifferenceEquationRunner needs a DifferenceEquation. Got {deq!r}.")
        self.deq = deq
        self._coef = [(s.b[0], s.b[1], s.b[2], s.a[1], s.a[2], s.output_min, s.output_max) for s in deq.sections]
        self.reset()

    def reset(self):
        """Zero every section state."""
        self._state = [[0.0, 0.0] for _ in self._coef]

    @property
    def state(self):
        """The section states ((s1, s2) per section), a copy."""
        return tuple(tuple(s) for s in self._state)

    def preload(self, output):
        """Pre-load the controller so that its output is ``output`` (u's units) for a zero input (a bumpless start).

        The section nearest to an integrator (its pole closest to z = 1) holds the output, the sections before
        it are at rest, the ones after it in their steady state; with an exact integrator the output then stays,
        with a slow lag it relaxes at the lag's pace. Section limits clip it."""
        if not self._coef:
            raise DiscretizationError("A controller without sections cannot be pre-loaded.")
        distance = [abs(1.0 + a1 + a2) for _, _, _, a1, a2, _, _ in self._coef]
        held = max(j for j, d in enumerate(distance) if d == min(distance))
        dc = [(b0 + b1 + b2) / (1.0 + a1 + a2) for b0, b1, b2, a1, a2, _, _ in self._coef[held + 1:]]
        downstream = self.deq.gain * math.prod(dc)
        if downstream == 0.0 or not math.isfinite(downstream):
            raise DiscretizationError(f"The controller's gain after its slowest section is {downstream!r}: no "
                                      f"state gives the output {output!r}.")
        self.reset()
        x = 0.0
        for j, ((b0, _, b2, _, a2, lo, hi), st) in enumerate(zip(self._coef, self._state)):
            y = 0.0 if j < held else (float(output) / downstream if j == held else dc[j - held - 1] * x)
            y = lo if y < lo else (hi if y > hi else y)
            st[0] = y - b0 * x
            st[1] = b2 * x - a2 * y
            x = y

    def step(self, e):
        """Advance one sample with input ``e``; return the controller output u."""
        x = float(e)
        for (b0, b1, b2, a1, a2, lo, hi), st in zip(self._coef, self._state):
            y = b0 * x + st[0]
            y = lo if y < lo else (hi if y > hi else y)
            st[0] = b1 * x - a1 * y + st[1]
            st[1] = b2 * x - a2 * y
            x = y
        return self.deq.gain * x

    def run(self, e_array):
        """Outputs for the input sequence ``e_array`` (continuing from the current state)."""
        e_array = np.asarray(e_array, dtype=float).ravel()
        return np.array([self.step(e) for e in e_array.tolist()])
