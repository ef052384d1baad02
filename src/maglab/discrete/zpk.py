"""Poles, zeros and gain of SISO python-control systems, robust to multiple and widely spread roots."""

import control
import numpy as np

from maglab.discrete.pairing import clean_roots
from maglab.errors import AnalysisError, DiscretizationError
from maglab.lti.zpk import Zpk, as_zpk, invariant_zeros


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


def sampled_zeros(A, B, C, D):
    """Zeros of a SISO discrete state space (e.g. the ZOH equivalent), polished by Newton steps on H(z)."""
    A, B, C, D = (np.atleast_2d(np.asarray(m, float)) for m in (A, B, C, D))
    if A.shape[0] == 0:
        return np.zeros(0, complex)
    return clean_roots(_polish_zeros(A, B, C, D, invariant_zeros(A, B, C, D)))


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
