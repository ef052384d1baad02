"""Poles, zeros and gain of SISO python-control systems, robust to multiple and widely spread roots."""

import control
import numpy as np
import scipy.linalg

from maglab.discrete.pairing import clean_roots
from maglab.errors import AnalysisError, DiscretizationError
from maglab.lti.zpk import Zpk, as_zpk


def continuous_zpk(controller):
    """(zeros, poles, gain) of a proper continuous SISO controller (TransferFunction, StateSpace, Zpk, number).

    The gain is the high-frequency coefficient k in C(s) = k prod(s - z)/prod(s - p); multiple roots split
    by the polynomial root finder are merged back (:func:`clean_roots`).
    """
    if isinstance(controller, bool) or not isinstance(
            controller, (int, float, control.TransferFunction, control.StateSpace, Zpk)):
        raise DiscretizationError(
            f"The 'controller' parameter of discretize must be a python-control TransferFunction or "
            f"StateSpace (or a maglab.lti Zpk). Got {type(controller).__name__} instead.")
    if isinstance(controller, (control.TransferFunction, control.StateSpace)):
        if controller.ninputs != 1 or controller.noutputs != 1:
            raise DiscretizationError(
                f"The 'controller' parameter of discretize must be SISO. Got {controller.noutputs}x"
                f"{controller.ninputs} instead.")
        if controller.dt not in (0, None):
            raise DiscretizationError(
                f"The 'controller' parameter of discretize must be continuous-time. Got dt={controller.dt!r}.")
    try:
        G = as_zpk(controller)
    except AnalysisError as error:
        raise DiscretizationError(str(error)) from None
    if not G.is_proper:
        raise DiscretizationError(
            f"The controller is improper ({len(G.zeros)} zeros > {len(G.poles)} poles); it cannot be "
            f"implemented as a difference equation. Add roll-off poles.")
    return clean_roots(G.zeros), clean_roots(G.poles), float(G.gain)


def statespace_zpk(A, B, C, D, discrete):
    """(zeros, poles, gain) of a SISO state space: poles = eig(A), zeros = finite invariant zeros."""
    A, B, C, D = (np.atleast_2d(np.asarray(m, float)) for m in (A, B, C, D))
    n = A.shape[0]
    poles = clean_roots(np.linalg.eigvals(A)) if n else np.zeros(0, complex)
    if n == 0:
        return np.zeros(0, complex), poles, float(D[0, 0])
    # zeros are invariant under input/output scaling: unit-norm B and C make the pencil accurate
    b_norm = np.linalg.norm(B) or 1.0
    c_norm = np.linalg.norm(C) or 1.0
    pencil_a = np.block([[A, B / b_norm], [C / c_norm, D / (b_norm * c_norm)]])
    pencil_b = np.zeros_like(pencil_a)
    pencil_b[:n, :n] = np.eye(n)
    with np.errstate(all="ignore"):
        values = scipy.linalg.eigvals(pencil_a, pencil_b)
    scale = max(1.0, np.max(np.abs(poles)))
    zeros = values[np.isfinite(values) & (np.abs(values) < 1e10 * scale)]
    zeros = clean_roots(_polish_zeros(A, B, C, D, zeros))
    # gain from one evaluation at a point away from every root
    point = (1.3 + 0.7j) * scale if not discrete else np.exp(0.9j)
    response = (C @ np.linalg.solve(point * np.eye(n) - A, B) + D)[0, 0]
    shape = np.prod(point - zeros) / np.prod(point - poles)
    return zeros, poles, float(np.real(response / shape))


def _polish_zeros(A, B, C, D, zeros, iterations=4):
    """Newton steps on H(z) = C (zI - A)^-1 B + D from each pencil zero, kept only while |H| decreases."""
    eye = np.eye(A.shape[0])

    def h_and_x(z):
        x = np.linalg.solve(z * eye - A, B)
        return (C @ x + D)[0, 0], x

    polished = []
    for z in zeros:
        try:
            h, x = h_and_x(z)
            for _ in range(iterations):
                dh = -(C @ np.linalg.solve(z * eye - A, x))[0, 0]
                if dh == 0 or h == 0:
                    break
                candidate = z - h / dh
                if abs(candidate - z) > 1e-3 * max(abs(z), 1.0):  # not near a simple zero: keep the pencil value
                    break
                h_new, x_new = h_and_x(candidate)
                if abs(h_new) >= abs(h):
                    break
                z, h, x = candidate, h_new, x_new
        except np.linalg.LinAlgError:
            pass
        polished.append(z)
    return np.array(polished, dtype=complex)
