"""System norms: the peak gain (H-infinity / L-infinity) and the H2 norm and "energy" of eq. (1.33)."""

import numpy as np
import scipy  # its submodules load on first use (start-up time)

from maglab.lti.grid import frequency_grid_rad_s, refine_maximum, with_point
from maglab.lti.zpk import as_zpk, to_ss_arrays

# A pole closer than this (relative to its magnitude, or absolutely for poles at the origin) to the
# imaginary axis makes the gain unbounded.
AXIS_RTOL = 1e-12


def _on_axis(poles):
    return np.abs(poles.real) <= AXIS_RTOL * np.maximum(np.abs(poles), 1.0)


def peak_gain(zpk_):
    """(sup_w |G(jw)|, w in rad/s) of a Zpk, the value refined to ~1e-12 relative.

    The supremum over w >= 0 including w = 0 and w -> inf (then w = inf). It is the L-infinity norm,
    which is the H-infinity norm when G is stable (MATLAB's norm(G, inf) reports the same peak).
    """
    if not zpk_.is_proper:
        return np.inf, np.inf
    on_axis = _on_axis(zpk_.poles)
    if np.any(on_axis):
        return np.inf, float(np.min(np.abs(zpk_.poles[on_axis].imag)))
    if zpk_.gain == 0:
        return 0.0, 0.0
    w = frequency_grid_rad_s(zpk_)

    def gain(x):
        return np.abs(zpk_.freqresp(x))

    def gain_at(x):
        value = zpk_._at(1j * x)
        return abs(value) if value is not None else float(gain(np.array([x]))[0])

    with_point(gain, gain_at)

    best, w_best = refine_maximum(gain, w, gain(w))
    for value, at in ((abs(zpk_.dc_gain()), 0.0), (abs(zpk_.high_frequency_gain()), np.inf)):
        if value > best:
            best, w_best = value, at
    return float(best), float(w_best)


def hinf_norm(sys):
    """(peak gain sup_w |G(jw)| (absolute, not dB), frequency of the peak in rad/s) of a SISO system."""
    return peak_gain(as_zpk(sys))


def h2_norm(sys):
    """H2 norm sqrt((1/2pi) int |G(jw)|^2 dw) (the L2 norm for an unstable G without imaginary-axis poles).

    Infinite when G is not strictly proper or has a pole on the imaginary axis.
    """
    zpk_ = as_zpk(sys)
    if zpk_.gain == 0:
        return 0.0
    if not zpk_.is_strictly_proper or np.any(_on_axis(zpk_.poles)):
        return np.inf
    A, B, C, _ = to_ss_arrays(zpk_)
    total = 0.0
    for A_part, B_part, C_part in _stable_antistable_parts(A, B, C):
        gram = scipy.linalg.solve_continuous_lyapunov(A_part, -B_part @ B_part.T)
        total += float((C_part @ gram @ C_part.T)[0, 0])
    return float(np.sqrt(max(total, 0.0)))


def h2_energy(sys):
    """The thesis' controller energy E_c = int_{-inf}^{inf} |C(jw)|^2 dw (eq. 1.33) = 2 pi ||C||_2^2."""
    norm = h2_norm(sys)
    return 2.0 * np.pi * norm**2


def _stable_antistable_parts(A, B, C):
    """Split (A, B, C) into a stable part and the mirror image (-A, B, -C) of its antistable part."""
    T, Z, n_stable = scipy.linalg.schur(A, output="real", sort="lhp")
    B2 = Z.T @ B
    C2 = C @ Z
    n = A.shape[0]
    if n_stable in (0, n):
        parts = [(T, B2, C2)]
    else:
        A11, A12, A22 = T[:n_stable, :n_stable], T[:n_stable, n_stable:], T[n_stable:, n_stable:]
        # Decouple: X with A11 X - X A22 = -A12 gives the block-diagonal form.
        X = scipy.linalg.solve_sylvester(A11, -A22, -A12)
        B_s = B2[:n_stable] - X @ B2[n_stable:]
        C_u = C2[:, n_stable:] + C2[:, :n_stable] @ X
        parts = [(A11, B_s, C2[:, :n_stable]), (A22, B2[n_stable:], C_u)]
    out = []
    for A_part, B_part, C_part in parts:
        if np.all(np.linalg.eigvals(A_part).real < 0):
            out.append((A_part, B_part, C_part))
        else:
            out.append((-A_part, B_part, -C_part))
    return out
