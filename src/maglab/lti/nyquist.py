"""Nyquist stability: encirclements of -1 by J(s) along the Nyquist contour, checked against the poles.

The contour runs up the imaginary axis (indented to the right around imaginary-axis poles of J, which are
therefore not counted as right-half-plane poles) and closes through the right half-plane. With P open-loop
RHP poles and N counter-clockwise encirclements of -1, the closed loop has Z = P - N RHP poles. Z is also
counted from the closed-loop eigenvalues; a disagreement raises AnalysisError (a numerical failure on an
ill-conditioned loop, never silently ignored).
"""

from dataclasses import asdict, dataclass

import numpy as np

from maglab.errors import AnalysisError
from maglab.lti.grid import frequency_grid_rad_s
from maglab.lti.norms import _on_axis
from maglab.lti.zpk import Zpk, as_zpk, feedback_poles

MAX_ANGLE_STEP_RAD = 0.05
MAX_REFINEMENTS = 40


@dataclass(frozen=True)
class NyquistStability:
    """Encirclement bookkeeping. ``encirclements_ccw`` is None when a closed-loop pole lies on the axis."""

    open_loop_rhp_poles: int
    open_loop_axis_poles: int
    encirclements_ccw: int | None
    closed_loop_rhp_poles: int
    closed_loop_axis_poles: int
    stable: bool

    def to_dict(self):
        return asdict(self)


def _winding_along(f, path, u):
    """Accumulated arg f(path(u)) over u (sorted), refined until consecutive samples differ < MAX_ANGLE_STEP."""
    u = np.asarray(u, dtype=float)
    values = f(path(u))
    for _ in range(MAX_REFINEMENTS):
        ratio = values[1:] / values[:-1]
        bad = (np.abs(np.angle(ratio)) > MAX_ANGLE_STEP_RAD) | (np.abs(np.log(np.abs(ratio))) > 0.5)
        bad &= np.diff(u) > 1e-15 * np.maximum(np.abs(u[1:]), 1e-300)
        if not np.any(bad):
            break
        mid = 0.5 * (u[:-1][bad] + u[1:][bad])
        u_new = np.concatenate([u, mid])
        order = np.argsort(u_new)
        u = u_new[order]
        values = np.concatenate([values, f(path(mid))])[order]
    else:
        raise AnalysisError("The Nyquist plot could not be resolved (it passes too close to -1 for the "
                            "encirclement count to be reliable).")
    return float(np.sum(np.angle(values[1:] / values[:-1])))


def encirclements_ccw(J, closed_loop_poles=None):
    """Number of counter-clockwise encirclements of -1 by J along the (indented) Nyquist contour."""
    J = as_zpk(J)
    cl = feedback_poles(J) if closed_loop_poles is None else closed_loop_poles
    roots = np.concatenate([J.poles, J.zeros, cl])
    axis = J.poles[_on_axis(J.poles)]
    axis_w = np.unique(np.round(np.abs(axis.imag), 12))
    nonzero = np.abs(roots[np.abs(roots) > 0])
    big = 1e4 * (np.max(nonzero) if len(nonzero) else 1.0)

    def radius_at(w0):
        others = roots[np.abs(roots - 1j * w0) > 1e-12 * max(w0, 1.0)]
        nearest = np.min(np.abs(others - 1j * w0)) if len(others) else max(w0, 1.0)
        return min(1e-3 * nearest, 1e-6 * max(w0, nearest))

    def f(s):
        return 1.0 + J(s)

    total = 0.0
    grid = frequency_grid_rad_s(J, Zpk(np.array([], dtype=complex), cl, 1.0))
    grid = grid[grid < big]
    start = 0.0
    if len(axis_w) and axis_w[0] == 0:
        eps = radius_at(0.0)
        total += _winding_along(f, lambda th: eps * np.exp(1j * th), np.linspace(0.0, np.pi / 2, 33))
        start = eps
        axis_w = axis_w[1:]
    stops = [(w0, radius_at(w0)) for w0 in axis_w]
    lo = start
    for w0, eps in stops + [(big, 0.0)]:
        hi = w0 - eps
        inner = grid[(grid > lo) & (grid < hi)]
        total += _winding_along(f, lambda w: 1j * w, np.concatenate([[lo], inner, [hi]]))
        if eps > 0:
            total += _winding_along(f, lambda th, w0=w0, eps=eps: 1j * w0 + eps * np.exp(1j * th),
                                    np.linspace(-np.pi / 2, np.pi / 2, 65))
            lo = w0 + eps
    total += _winding_along(f, lambda th: big * np.exp(1j * th), np.linspace(np.pi / 2, 0.0, 65))
    # The lower half of the contour mirrors the upper half and adds the same angle.
    turns = 2.0 * total / (2.0 * np.pi)
    count = int(np.round(turns))
    if abs(turns - count) > 1e-3:
        raise AnalysisError(f"The Nyquist encirclement count is not an integer ({turns:.6f}); the loop is "
                            "too close to the critical point for a reliable count.")
    return count


def nyquist_stability(J):
    """Closed-loop stability of unity negative feedback around ``J`` by the Nyquist criterion, cross-checked
    with the closed-loop poles (AnalysisError on disagreement)."""
    J = as_zpk(J)
    if not J.is_proper:
        raise AnalysisError("The loop J must be proper for the Nyquist criterion.")
    cl = feedback_poles(J)
    ol_axis = _on_axis(J.poles)
    P = int(np.sum((J.poles.real > 0) & ~ol_axis))
    cl_axis = _on_axis(cl)
    Z_poles = int(np.sum((cl.real > 0) & ~cl_axis))
    n_cl_axis = int(np.sum(cl_axis))
    if n_cl_axis:
        return NyquistStability(P, int(np.sum(ol_axis)), None, Z_poles, n_cl_axis, False)
    N = encirclements_ccw(J, cl)
    if P - N != Z_poles:
        raise AnalysisError(f"Nyquist criterion and closed-loop poles disagree: {P} open-loop RHP poles and "
                            f"{N} counter-clockwise encirclements of -1 give {P - N} closed-loop RHP poles, "
                            f"the eigenvalues give {Z_poles}. The loop is numerically ill-conditioned.")
    return NyquistStability(P, int(np.sum(ol_axis)), N, Z_poles, 0, Z_poles == 0)
