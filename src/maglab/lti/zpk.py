"""Internal well-conditioned form of SISO continuous-time systems: zeros, poles and gain.

Products, quotients and frequency responses are computed on the factors (never on expanded polynomials,
which lose precision for high-order, high-gain loops: python-control issues 860, 935, 1102). A state-space
realization, when needed (closed-loop poles, step responses, norms), is a cascade of first- and
second-order sections in modal form, which stays well conditioned. python-control is imported only where its
objects are made or read (the API boundary), so the internal algebra loads without it (start-up time).
"""

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy  # scipy.linalg is loaded on first use (scipy's lazy submodules)

from maglab.errors import AnalysisError
from maglab.lti.memo import BoundedMemo, zpk_key

# Two roots closer than this (relative) are the same root when cancelling a pole against a zero.
CANCEL_RTOL = 1e-8


@dataclass(frozen=True, eq=False)
class Zpk:
    """G(s) = gain * prod(s - zeros) / prod(s - poles); complex roots come in conjugate pairs."""

    zeros: np.ndarray
    poles: np.ndarray
    gain: float

    @property
    def relative_degree(self):
        """Number of poles minus number of zeros (>= 0 for a proper system)."""
        return len(self.poles) - len(self.zeros)

    @property
    def is_proper(self):
        return self.relative_degree >= 0

    @property
    def is_strictly_proper(self):
        return self.relative_degree > 0

    @cached_property
    def _factors(self):
        """(gain, zeros, poles) as Python complex numbers, for the one-point path of :meth:`__call__`."""
        return complex(self.gain), [complex(z) for z in self.zeros], [complex(p) for p in self.poles]

    def _at(self, x):
        """G(x) at one complex point in Python arithmetic (the root finders call G point by point); None at a
        pole."""
        value, zeros, poles = self._factors
        for z in zeros:
            value *= x - z
        for p in poles:
            if x == p:
                return None
            value /= x - p
        return value

    def __call__(self, s):
        """Evaluate G at complex points ``s`` (array), from the factors; infinite at a pole."""
        s = np.asarray(s, dtype=complex)
        if s.size == 1:
            value = self._at(complex(s.flat[0]))
            if value is not None:
                return np.full(s.shape, value)
        num = np.ones_like(s) * self.gain
        for z in self.zeros:
            num = num * (s - z)
        with np.errstate(divide="ignore", invalid="ignore"):
            for p in self.poles:
                num = num / (s - p)
        return num

    def freqresp(self, w_rad_s):
        """G(j w) at the angular frequencies ``w_rad_s``."""
        return self(1j * np.asarray(w_rad_s, dtype=float))

    def phase_rad(self, w_rad_s):
        """Unwrapped phase of G(j w) in rad, summed factor by factor (continuous in w > 0)."""
        s = 1j * np.asarray(w_rad_s, dtype=float)
        phase = np.full(s.shape, 0.0 if self.gain > 0 else -np.pi)
        for z in self.zeros:
            phase = phase + _factor_angle(s, z)
        for p in self.poles:
            phase = phase - _factor_angle(s, p)
        return phase

    def dc_gain(self):
        """G(0) (inf for a pole at the origin, complex-free float)."""
        if np.any(np.abs(self.poles) == 0):
            return np.inf if not np.any(np.abs(self.zeros) == 0) else float(np.real(_limit_at_zero(self)))
        return float(np.real(self(np.array([0.0]))[0]))

    def high_frequency_gain(self):
        """lim G(s) as s -> inf: 0 if strictly proper, the gain if biproper, inf if improper."""
        if self.relative_degree > 0:
            return 0.0
        if self.relative_degree == 0:
            return float(self.gain)
        return np.inf

    def __mul__(self, other):
        other = as_zpk(other)
        return _cancel(np.concatenate([self.zeros, other.zeros]),
                       np.concatenate([self.poles, other.poles]), self.gain * other.gain)

    __rmul__ = __mul__

    def __truediv__(self, other):
        other = as_zpk(other)
        if other.gain == 0:
            raise AnalysisError("Cannot divide by a transfer function that is identically 0.")
        return _cancel(np.concatenate([self.zeros, other.poles]),
                       np.concatenate([self.poles, other.zeros]), self.gain / other.gain)

    def inverse(self):
        return as_zpk(1.0) / self

    def scaled(self, factor):
        return Zpk(self.zeros, self.poles, self.gain * float(factor))

    def __add__(self, other):
        """Sum of two systems; the numerator roots are found from a cascade realization (no polynomials)."""
        other = as_zpk(other)
        if self.gain == 0:
            return other
        if other.gain == 0:
            return self
        sys = _ss_parallel(to_ss_arrays(self), to_ss_arrays(other))
        return zpk_from_ss(*sys)

    def polynomials(self):
        """(numerator, denominator) coefficients, highest power first (expanded: for the API boundary only)."""
        num = self.gain * np.real(np.poly(self.zeros)) if len(self.zeros) else np.array([self.gain])
        den = np.real(np.poly(self.poles)) if len(self.poles) else np.array([1.0])
        return num, den

    def to_tf(self):
        """python-control TransferFunction (expanded polynomials: for the API boundary only)."""
        import control

        return control.tf(*self.polynomials())

    def to_ss(self):
        """python-control StateSpace, a cascade realization of well-conditioned sections."""
        import control

        return control.ss(*to_ss_arrays(self))


def _factor_angle(s, root):
    """arg(s - root) made continuous along the positive imaginary axis (jumps only at roots on the axis)."""
    if root.imag == 0 and root.real == 0:
        return np.full(s.shape, np.pi / 2)
    if root.real > 0:
        return np.angle(root - s) + np.pi
    return np.angle(s - root)


def _limit_at_zero(zpk):
    z = zpk.zeros[np.abs(zpk.zeros) != 0]
    p = zpk.poles[np.abs(zpk.poles) != 0]
    return Zpk(z, p, zpk.gain)(np.array([0.0]))[0]


def _clean_roots(roots, what):
    roots = np.asarray(roots, dtype=complex).ravel()
    if not np.all(np.isfinite(roots)):
        raise AnalysisError(f"The {what} must be finite numbers. Got {roots.tolist()} instead.")
    _check_conjugate(roots, what)
    return _conjugate_sorted(roots)


def _conjugate_sorted(roots):
    """Roots with conjugate pairs made exact: real roots real, each complex root followed by its conjugate."""
    roots = np.asarray(roots, dtype=complex)
    scale = np.abs(roots)
    real = roots[np.abs(roots.imag) <= 1e-12 * scale].real
    upper = roots[roots.imag > 1e-12 * scale]
    out = [complex(r) for r in np.sort(real)]
    for r in sorted(upper, key=lambda x: (x.real, x.imag)):
        out.extend([complex(r), complex(r).conjugate()])
    return np.array(out, dtype=complex)


def _cancel(zeros, poles, gain):
    """Remove pole-zero pairs equal to CANCEL_RTOL (they come from J/P with the same P)."""
    zeros = list(np.asarray(zeros, dtype=complex))
    poles = list(np.asarray(poles, dtype=complex))
    kept = []
    for z in zeros:
        match = None
        for i, p in enumerate(poles):
            if abs(z - p) <= CANCEL_RTOL * max(abs(z), abs(p), 1e-300) or (z == 0 and p == 0):
                match = i
                break
        if match is None:
            kept.append(z)
        else:
            poles.pop(match)
    return Zpk(_conjugate_sorted(np.array(kept)), _conjugate_sorted(np.array(poles)), float(gain))


def zpk(zeros, poles, gain):
    """Build a Zpk from roots and gain (checked finite, conjugate pairs completed)."""
    gain = float(np.real(gain))
    if not np.isfinite(gain):
        raise AnalysisError(f"The 'gain' of a transfer function must be a finite number. Got {gain!r} instead.")
    z = _clean_roots(zeros, "zeros")
    p = _clean_roots(poles, "poles")
    if gain == 0:
        return Zpk(np.array([], dtype=complex), np.array([], dtype=complex), 0.0)
    return _cancel(z, p, gain)


def _check_conjugate(roots, what):
    tiny = np.abs(roots.imag) <= 1e-12 * np.abs(roots)
    upper = np.sort_complex(roots[(roots.imag > 0) & ~tiny])
    lower = np.sort_complex(np.conj(roots[(roots.imag < 0) & ~tiny]))
    if len(upper) != len(lower) or not np.allclose(upper, lower, rtol=1e-9, atol=0):
        raise AnalysisError(f"The complex {what} must come in conjugate pairs. Got {roots.tolist()} instead.")


def as_zpk(sys):
    """Convert a python-control TransferFunction/StateSpace, a number or a Zpk to a Zpk (SISO, continuous)."""
    if isinstance(sys, Zpk):
        return sys
    if isinstance(sys, (int, float, np.integer, np.floating)) and not isinstance(sys, bool):
        value = float(sys)
        if not np.isfinite(value):
            raise AnalysisError(f"A constant transfer function must be finite. Got {value!r} instead.")
        return Zpk(np.array([], dtype=complex), np.array([], dtype=complex), value)
    import control

    if isinstance(sys, control.TransferFunction):
        _check_siso_continuous(sys)
        num = np.atleast_1d(np.asarray(sys.num[0][0], dtype=float))
        den = np.atleast_1d(np.asarray(sys.den[0][0], dtype=float))
        if not (np.all(np.isfinite(num)) and np.all(np.isfinite(den))):
            raise AnalysisError(f"Transfer function coefficients must be finite. Got num={num.tolist()}, "
                                f"den={den.tolist()} instead.")
        num = np.trim_zeros(num, "f")
        den = np.trim_zeros(den, "f")
        if len(den) == 0:
            raise AnalysisError("A transfer function denominator must not be identically 0.")
        if len(num) == 0:
            return zpk([], [], 0.0)
        return zpk(np.roots(num), np.roots(den), num[0] / den[0])
    if isinstance(sys, control.StateSpace):
        _check_siso_continuous(sys)
        arrays = [np.asarray(m, dtype=float) for m in (sys.A, sys.B, sys.C, sys.D)]
        if not all(np.all(np.isfinite(m)) for m in arrays):
            raise AnalysisError("State-space matrices must be finite.")
        return zpk_from_ss(*arrays)
    raise AnalysisError(f"Expected a transfer function (python-control TransferFunction or StateSpace). "
                        f"Got {type(sys).__name__} instead.")


def _check_siso_continuous(sys):
    if sys.ninputs != 1 or sys.noutputs != 1:
        raise AnalysisError(f"Only single-input single-output systems are supported. "
                            f"Got {sys.noutputs}x{sys.ninputs} instead.")
    if sys.dt not in (0, None):
        raise AnalysisError(f"Only continuous-time systems are analysed here. Got dt={sys.dt!r} instead.")


def invariant_zeros(A, B, C, D):
    """Finite invariant zeros of a SISO (A, B, C, D): the finite generalized eigenvalues of the Rosenbrock pencil
    [[A, B], [C, D]] - z [[I, 0], [0, 0]] (B and C scaled to unit norm, which leaves the zeros unchanged)."""
    n = A.shape[0]
    b_norm = np.linalg.norm(B) or 1.0
    c_norm = np.linalg.norm(C) or 1.0
    pencil_a = np.block([[A, B / b_norm], [C / c_norm, D / (b_norm * c_norm)]])
    pencil_b = np.block([[np.eye(n), np.zeros((n, 1))], [np.zeros((1, n)), np.zeros((1, 1))]])
    alpha, beta = scipy.linalg.eigvals(pencil_a, pencil_b, homogeneous_eigvals=True)
    finite = np.abs(beta) > 1e-9 * np.abs(alpha)
    return alpha[finite] / beta[finite]


def zpk_from_ss(A, B, C, D):
    """Zeros (Rosenbrock pencil), poles (eigenvalues) and gain of a SISO state-space system."""
    A, B, C, D = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (A, B, C, D))
    n = A.shape[0]
    if n == 0:
        return zpk([], [], float(D[0, 0]))
    A, T = _balance(A)
    B = np.linalg.solve(T, B)
    C = C @ T
    poles = np.linalg.eigvals(A)
    zeros = invariant_zeros(A, B, C, D)
    # Gain from one evaluation away from the roots.
    radius = 1.0 + np.max(np.abs(np.concatenate([poles, zeros, [0.0]])))
    s0 = 2.0 * radius * np.exp(0.3j)
    value = (C @ np.linalg.solve(s0 * np.eye(n) - A, B) + D)[0, 0]
    if value == 0:
        return zpk([], [], 0.0)
    shape = np.prod(s0 - zeros) / np.prod(s0 - poles)
    return zpk(zeros, poles, float(np.real(value / shape)))


def _balance(A):
    balanced, T = scipy.linalg.matrix_balance(A, permute=False)
    return balanced, T


def _groups(roots):
    """Real roots alone, complex roots with their conjugate (roots as ordered by _conjugate_sorted)."""
    groups, i = [], 0
    roots = list(roots)
    while i < len(roots):
        if roots[i].imag != 0:
            groups.append([roots[i], roots[i + 1]])
            i += 2
        else:
            groups.append([roots[i]])
            i += 1
    return groups


def _sections(zpk_):
    """Split into proper sections (zeros, poles) of <= 2 poles, complex pairs kept together, each zero group
    paired with the nearest free poles so that every section stays close to unit gain (well conditioned)."""
    pole_groups = _groups(zpk_.poles)
    zero_groups = sorted(_groups(zpk_.zeros), key=len, reverse=True)  # complex pairs first
    improper = AnalysisError("An improper transfer function (more zeros than poles) has no state-space "
                             "realization.")
    sections = [([], g) for g in pole_groups]
    for zg in zero_groups:
        centre = zg[0]
        free = [i for i, (zs, ps) in enumerate(sections) if len(ps) - len(zs) >= len(zg)]
        if not free and len(zg) == 2:
            # Merge the two nearest zero-free real poles into one two-pole section for the complex pair.
            singles = [i for i, (zs, ps) in enumerate(sections) if len(ps) == 1 and not zs]
            if len(singles) < 2:
                raise improper
            singles.sort(key=lambda i: abs(sections[i][1][0] - centre))
            i, j = singles[:2]
            merged = ([], sections[i][1] + sections[j][1])
            sections = [sec for k, sec in enumerate(sections) if k not in (i, j)] + [merged]
            free = [len(sections) - 1]
        if not free:
            raise improper
        best = min(free, key=lambda i: min(abs(p - centre) for p in sections[i][1]))
        sections[best] = (sections[best][0] + list(zg), sections[best][1])
    return sections


def _section_ss(zeros, poles):
    """Modal-form realization of prod(s - zeros)/prod(s - poles), scaled to unit gain near |pole|."""
    num = np.real(np.poly(zeros)) if len(zeros) else np.array([1.0])
    if len(poles) == 1:
        p = poles[0].real
        A = np.array([[p]])
        if len(zeros) == 1:
            Bv, Cv, Dv = np.array([[1.0]]), np.array([[p - zeros[0].real]]), np.array([[1.0]])
        else:
            Bv, Cv, Dv = np.array([[1.0]]), np.array([[1.0]]), np.array([[0.0]])
    else:
        den = np.real(np.poly(poles))
        if len(num) == 3:
            d = num[0]
            rem = num - d * den
            b1, b0 = rem[1], rem[2]
        else:
            d = 0.0
            padded = np.concatenate([np.zeros(3 - len(num)), num])
            b1, b0 = padded[1], padded[2]
        p = poles[0]
        if p.imag != 0:
            sigma, omega = p.real, abs(p.imag)
            A = np.array([[sigma, omega], [-omega, sigma]])
            Bv = np.array([[0.0], [1.0]])
            Cv = np.array([[(b0 + b1 * sigma) / omega, b1]])
        else:
            p1, p2 = poles[0].real, poles[1].real
            A = np.array([[p1, 0.0], [1.0, p2]])
            # y = c1 x1 + c2 x2 with x1 = u/(s-p1), x2 = u/((s-p1)(s-p2)).
            Bv = np.array([[1.0], [0.0]])
            c1 = b1
            c2 = b0 + b1 * p2
            Cv = np.array([[c1, c2]])
        Dv = np.array([[d]])
    return A, Bv, Cv, Dv


def to_ss_arrays(zpk_):
    """(A, B, C, D) of a proper Zpk: a series cascade of scaled modal sections."""
    if not zpk_.is_proper:
        raise AnalysisError("An improper transfer function (more zeros than poles) has no state-space realization.")
    if zpk_.gain == 0 or len(zpk_.poles) == 0:
        return (np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.array([[zpk_.gain]]))
    blocks = []
    total_log = np.log(abs(zpk_.gain))
    for zeros, poles in _sections(zpk_):
        A, B, C, D = _section_ss(zeros, poles)
        ref = np.max(np.abs(np.concatenate([poles, np.array(zeros, dtype=complex), [1.0]])))
        with np.errstate(all="ignore"):
            section = Zpk(np.array(zeros, dtype=complex), np.array(poles, dtype=complex), 1.0)
            g = abs(section(np.array([ref * np.exp(1.0j)]))[0])
        g = g if g > 0 and np.isfinite(g) else 1.0
        C, D = C / g, D / g
        total_log += np.log(g)
        blocks.append([A, B, C, D])
    share = np.exp(total_log / len(blocks))
    sign = np.sign(zpk_.gain)
    for block in blocks:
        block[2] = block[2] * share
        block[3] = block[3] * share
    blocks[0][2] = blocks[0][2] * sign
    blocks[0][3] = blocks[0][3] * sign
    sys = tuple(blocks[0])
    for block in blocks[1:]:
        sys = _ss_series(sys, tuple(block))
    return _balance_io(*sys)


def _balance_io(A, B, C, D):
    """Diagonal state scaling balancing the augmented matrix [[A, B], [C, D]] (keeps the transfer function)."""
    n = A.shape[0]
    M = np.block([[A, B], [C, D]])
    _, (scale, _) = scipy.linalg.matrix_balance(M, permute=False, separate=True)
    t = scale[:n] / scale[n]
    return A / t[:, None] * t[None, :], B / t[:, None], C * t[None, :], D


def _ss_series(first, second):
    """u -> first -> second -> y."""
    A1, B1, C1, D1 = first
    A2, B2, C2, D2 = second
    n1, n2 = A1.shape[0], A2.shape[0]
    A = np.block([[A1, np.zeros((n1, n2))], [B2 @ C1, A2]])
    B = np.vstack([B1, B2 @ D1])
    C = np.hstack([D2 @ C1, C2])
    return A, B, C, D2 @ D1


def _ss_parallel(first, second):
    A1, B1, C1, D1 = first
    A2, B2, C2, D2 = second
    A = scipy.linalg.block_diag(A1, A2)
    return A, np.vstack([B1, B2]), np.hstack([C1, C2]), D1 + D2


_FEEDBACK_POLES = BoundedMemo(256)   # one analysis asks for the poles of the same loop many times


def feedback_poles(loop):
    """Closed-loop poles of unity negative feedback around ``loop`` (eigenvalues of A - B C/(1+D)), polished;
    remembered by the loop's zeros, poles and gain (a copy is returned)."""
    return _FEEDBACK_POLES.get(zpk_key(loop), lambda: _feedback_poles(loop)).copy()


def _feedback_poles(loop):
    A, B, C, D = to_ss_arrays(loop)
    d = 1.0 + D[0, 0]
    if d == 0:
        raise AnalysisError("The loop J has J(inf) = -1: the closed loop 1/(1+J) is improper.")
    if A.shape[0] == 0:
        return np.array([], dtype=complex)
    return _polish_roots(loop, _conjugate_sorted(np.linalg.eigvals(A - B @ C / d)))


def _polish_roots(loop, roots, iterations=100):
    """Refine the roots of 1 + J(s) by Aberth-Ehrlich iterations, J evaluated in product form.

    The eigenvalues of a high-gain closed loop lose the poles that sit next to the loop's zeros; the roots of
    D(s) + K N(s), evaluated factor by factor as D (1 + J), are as well conditioned as the zpk data allow.
    All roots are refined together (no deflation), starting from the eigenvalues.
    """
    x = np.array(roots, dtype=complex)
    n = len(x)
    if n == 0:
        return x
    scale = max(np.max(np.abs(x)), 1.0)
    x = x + 1e-13 * scale * np.exp(1j * np.arange(n))  # off the exact eigenvalues, poles and zeros

    def newton_ratio(s):
        with np.errstate(all="ignore"):
            j = loop(s)
            sum_d = np.sum(1.0 / (s[:, None] - loop.poles[None, :]), axis=1)
            sum_n = np.sum(1.0 / (s[:, None] - loop.zeros[None, :]), axis=1)
            return (1.0 + j) / (sum_d + j * sum_n)

    for _ in range(iterations):
        ratio = newton_ratio(x)
        with np.errstate(all="ignore"):
            diff = x[:, None] - x[None, :]
            np.fill_diagonal(diff, np.inf)
            repulsion = np.sum(1.0 / diff, axis=1)
            step = ratio / (1.0 - ratio * repulsion)
        step = np.where(np.isfinite(step), step, 0.0)
        x = x - step
        if np.all(np.abs(step) <= 1e-15 * np.maximum(np.abs(x), 1e-300)):
            break
    if not np.all(np.isfinite(x)):
        return _conjugate_sorted(roots)
    return _symmetrize(x)


def _symmetrize(x):
    """Make a root set that is conjugate-symmetric up to rounding exactly symmetric, keeping the count.

    A complex root left without a partner (a multiple real root splits into a near-real pair plus a real root
    at the sqrt(eps) level) is taken as real.
    """
    x = np.asarray(x, dtype=complex)
    scale = np.maximum(np.abs(x), 1e-300)
    real_like = np.abs(x.imag) <= 1e-9 * scale
    out = list(x[real_like].real.astype(complex))
    upper = sorted(x[(~real_like) & (x.imag > 0)], key=lambda r: r.imag)
    lower = list(x[(~real_like) & (x.imag < 0)])
    for u in upper[::-1]:   # the clearest pairs first
        if lower:
            k = int(np.argmin([abs(u.conjugate() - v) for v in lower]))
            v = lower.pop(k)
            u = 0.5 * (u + v.conjugate())
            out.extend([u, u.conjugate()])
        else:
            out.append(complex(u.real))
    out.extend(complex(v.real) for v in lower)
    return _conjugate_sorted(np.array(out, dtype=complex))


def closed_loop(loop):
    """(T, S) as Zpk for unity negative feedback around ``loop``: T = J/(1+J), S = 1/(1+J)."""
    if not loop.is_proper:
        raise AnalysisError("The loop J must be proper (no more zeros than poles) to close it.")
    poles = feedback_poles(loop)
    d = 1.0 + loop.high_frequency_gain()
    if loop.gain == 0:
        return zpk([], [], 0.0), zpk([], [], 1.0)
    T = Zpk(loop.zeros, poles, loop.gain / d)
    S = Zpk(loop.poles, poles, 1.0 / d)
    return _cancel(T.zeros, T.poles, T.gain), _cancel(S.zeros, S.poles, S.gain)
