"""Least-squares fits with parameter covariances, and first-order propagation of covariances to derived values.

Covariances are ``s^2 (J^T J)^-1`` with ``s^2 = SSE / (N - p)`` (unknown noise level estimated from the
residuals); with no degrees of freedom left they are NaN (reported as ``null``).
"""

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares


@dataclass(frozen=True)
class Fit:
    """Parameters, their covariance and the residuals (data - model) of a least-squares fit."""

    params: np.ndarray
    cov: np.ndarray
    residuals: np.ndarray

    @property
    def std(self):
        """One-sigma standard errors of the parameters."""
        return np.sqrt(np.diag(self.cov))

    @property
    def rms(self):
        """Root-mean-square residual (unit of the data)."""
        return float(np.sqrt(np.mean(self.residuals**2)))

    @property
    def dof(self):
        """Degrees of freedom left: points minus parameters."""
        return len(self.residuals) - len(self.params)


def _covariance(jacobian, residuals):
    n, p = jacobian.shape
    if n <= p:
        return np.full((p, p), np.nan)
    s2 = float(residuals @ residuals) / (n - p)
    return s2 * np.linalg.pinv(jacobian.T @ jacobian)


def linear_fit(design, data):
    """Ordinary least squares ``data ~ design @ params``; returns a :class:`Fit` (residuals = data - model)."""
    design = np.asarray(design, dtype=float)
    data = np.asarray(data, dtype=float)
    params = np.linalg.lstsq(design, data, rcond=None)[0]
    residuals = data - design @ params
    return Fit(params, _covariance(design, residuals), residuals)


def line_fit(x, y):
    """Straight line ``y = slope x + intercept``; params are ``(slope, intercept)``."""
    x = np.asarray(x, dtype=float)
    return linear_fit(np.column_stack([x, np.ones_like(x)]), y)


def nonlinear_fit(model, jacobian, data, p0):
    """Nonlinear least squares ``data ~ model(params)`` from ``p0`` (trust-region, analytic Jacobian).

    ``model(p)`` returns the model values, ``jacobian(p)`` their derivatives (N x P).
    """
    data = np.asarray(data, dtype=float)
    solution = least_squares(lambda p: model(p) - data, np.asarray(p0, dtype=float), jac=jacobian,
                             x_scale="jac", xtol=1e-14, ftol=1e-14, gtol=1e-14, max_nfev=2000)
    return fit_at(model, jacobian, data, solution.x)


def fit_at(model, jacobian, data, params):
    """The :class:`Fit` (residuals, covariance) of ``model`` at the given ``params``."""
    params = np.asarray(params, dtype=float)
    residuals = np.asarray(data, dtype=float) - model(params)
    return Fit(params, _covariance(np.asarray(jacobian(params)), residuals), residuals)


def propagate(function, params, cov):
    """Values ``function(params)`` (a 1-D array) and their covariance ``G cov G^T`` (G by central differences)."""
    params = np.asarray(params, dtype=float)
    values = np.atleast_1d(np.asarray(function(params), dtype=float))
    if not np.all(np.isfinite(cov)):
        return values, np.full((values.size, values.size), np.nan)
    scale = np.maximum(np.abs(params), np.sqrt(np.abs(np.diag(cov))))
    steps = 1e-6 * np.where(scale > 0, scale, 1.0)
    gradient = np.empty((values.size, params.size))
    for j, step in enumerate(steps):
        delta = np.zeros_like(params)
        delta[j] = step
        gradient[:, j] = (np.atleast_1d(function(params + delta)) - np.atleast_1d(function(params - delta))) / (
            2.0 * step)
    return values, gradient @ cov @ gradient.T
