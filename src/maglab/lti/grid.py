"""Frequency grids placed from the poles and zeros, and refined root/peak finding on them."""

import math

import numpy as np
import scipy  # its submodules load on first use (start-up time)

POINTS_PER_DECADE = 200


def frequency_grid_rad_s(*systems, decades_beyond=3.0):
    """Log grid covering every pole/zero magnitude +- ``decades_beyond`` decades, plus points around each
    root's imaginary part (where lightly damped peaks sit). Sorted, unique, > 0."""
    roots = np.concatenate([np.concatenate([s.poles, s.zeros]) for s in systems] + [np.array([], dtype=complex)])
    mags = np.abs(roots[np.abs(roots) > 0])
    lo = np.min(mags) if len(mags) else 1.0
    hi = np.max(mags) if len(mags) else 1.0
    lo_exp = np.floor(np.log10(lo) - decades_beyond)
    hi_exp = np.ceil(np.log10(hi) + decades_beyond)
    grid = [np.logspace(lo_exp, hi_exp, int((hi_exp - lo_exp) * POINTS_PER_DECADE) + 1)]
    for r in roots:
        w0, sigma = abs(r.imag), abs(r.real)
        if w0 > 0:
            width = max(sigma, 1e-12 * w0)
            offsets = np.concatenate([-np.logspace(-3, 1, 40)[::-1], [0.0], np.logspace(-3, 1, 40)])
            grid.append(w0 + width * offsets)
        if abs(r) > 0:
            grid.append(abs(r) * np.array([0.5, 1.0, 2.0]))
    w = np.concatenate(grid)
    w = w[np.isfinite(w) & (w > 0)]
    return np.unique(w)


def with_point(func, point):
    """``func`` (vectorised) carrying ``point``, the same function of one float in plain Python: the root and peak
    finders below call it point by point, where NumPy's per-call overhead dominates."""
    func.point = point
    return func


def _point(func):
    point = getattr(func, "point", None)
    return point if point is not None else (lambda x: float(func(np.array([x]))[0]))


def sign_change_roots(func, w, values=None):
    """All roots of the real function ``func`` bracketed by sign changes of its samples on grid ``w``,
    refined with Brent's method to machine precision."""
    values = func(w) if values is None else values
    roots = []
    for i in np.nonzero(values == 0)[0]:
        roots.append(float(w[i]))
    sign = np.sign(values)
    idx = np.nonzero(sign[:-1] * sign[1:] < 0)[0]
    at = _point(func)
    for i in idx:
        a, b = w[i], w[i + 1]
        roots.append(scipy.optimize.brentq(at, a, b,
                                           xtol=1e-14 * b, rtol=4 * np.finfo(float).eps, maxiter=200))
    return sorted(roots)


def refine_maximum(func, w, values):
    """Global maximum of ``func`` (vectorised, real) on w > 0: grid maximum, refined by bounded Brent
    searches around the best few grid candidates. Returns (value, w)."""
    order = np.argsort(values)[::-1]
    candidates = []
    for i in order:
        if all(abs(i - j) > 2 for j in candidates):
            candidates.append(i)
        if len(candidates) >= 5:
            break
    best_val, best_w = float(values[order[0]]), float(w[order[0]])
    at = _point(func)
    for i in candidates:
        lo = w[max(i - 1, 0)]
        hi = w[min(i + 1, len(w) - 1)]
        if hi <= lo:
            continue
        # Search in log-frequency for scale-free tolerances.
        res = scipy.optimize.minimize_scalar(lambda x: -at(math.exp(x)),
                                             bounds=(np.log(lo), np.log(hi)), method="bounded",
                                             options={"xatol": 1e-12})
        val = -float(res.fun)
        if val > best_val:
            best_val, best_w = val, float(np.exp(res.x))
    return best_val, best_w
