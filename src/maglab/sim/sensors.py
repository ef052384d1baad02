"""Sensor blocks: calibration curves, quantizing converters and the sphere-centre estimates of thesis section 2.6.

The scalar functions are compiled with numba (they also run from Python) so that the fast twin and the
reference loop share them. Units: gaps in m, sensor outputs in the sensor's unit (V for a capacitive sensor).
"""

from dataclasses import dataclass

import numpy as np
from numba import njit

from maglab.errors import ScenarioError


@dataclass(frozen=True)
class CurveArrays:
    """A calibration curve as arrays for the compiled blocks (breakpoints m, slopes V/m, intercepts V)."""

    breakpoints_m: np.ndarray
    slopes_V_per_m: np.ndarray
    intercepts_V: np.ndarray

    @classmethod
    def from_calibration(cls, calibration):
        return cls(np.asarray(calibration.breakpoints_m, float), np.asarray(calibration.slopes_V_per_m, float),
                   np.asarray(calibration.intercepts_V, float))

    @classmethod
    def identity(cls):
        """The curve of a sensor that reads the gap itself (output in m)."""
        return cls(np.zeros(0), np.ones(1), np.zeros(1))


@njit(cache=True, error_model="numpy", inline="always")
def curve_output(z_m, breakpoints_m, slopes, intercepts):
    """Sensor output at gap ``z_m`` on a piecewise-linear curve (zone k between breakpoints k-1 and k)."""
    k = 0
    while k < breakpoints_m.size and z_m >= breakpoints_m[k]:
        k += 1
    return slopes[k] * z_m + intercepts[k]


@njit(cache=True, error_model="numpy", inline="always")
def curve_gap_m(y, breakpoints_m, slopes, intercepts):
    """Inverse calibration: the gap (m) whose output is ``y``; the end zones extrapolate linearly."""
    increasing = slopes[0] > 0.0
    k = 0
    while k < breakpoints_m.size:
        yb = slopes[k] * breakpoints_m[k] + intercepts[k]
        if (increasing and y < yb) or ((not increasing) and y > yb):
            break
        k += 1
    return (y - intercepts[k]) / slopes[k]


@njit(cache=True, error_model="numpy", inline="always")
def quantize(x, low, high, bits):
    """Clip ``x`` to [low, high] and round it to the nearest of 2**bits levels spanning the range
    (bits = 0: clip only). Returns (value, clipped) where clipped is True if x was outside the range."""
    clipped = x < low or x > high
    x = min(max(x, low), high)
    if bits > 0:
        lsb = (high - low) / (2.0**bits - 1.0)
        x = low + np.round((x - low) / lsb) * lsb
    return x, clipped


@njit(cache=True, error_model="numpy")
def coaxial_centre_m(distance_m, x1_m, x2_m):
    """Thesis eq. 2.31: centre height z_c = (d + x1 - x2)/2 of a ball between two coaxial lasers ``distance_m``
    apart, the upper one reading ``x1_m`` down to the ball's top, the lower one ``x2_m`` up to its bottom."""
    return 0.5 * (distance_m + x1_m - x2_m)


def sphere_centre_from_points(points_m, radius_m, below=True):
    """Centre (x, y, z) (m) of the sphere of radius ``radius_m`` through three points (thesis 2.6.1, eq. 2.8-2.30).

    Two such spheres exist, mirror images through the points' plane; ``below=True`` returns the one whose centre
    has the larger z (z grows downward, lasers looking up at the ball's underside see a centre beyond the points).
    Raises ScenarioError if the points are aligned or no sphere of that radius passes through them.
    """
    p = np.asarray(points_m, float)
    if p.shape != (3, 3):
        raise ScenarioError(f"sphere_centre_from_points needs three (x, y, z) points. Got shape {p.shape}.")
    normal = np.cross(p[1] - p[0], p[2] - p[0])
    area2 = float(np.dot(normal, normal))
    if area2 < 1e-30:
        raise ScenarioError("The three laser points are aligned: no unique sphere passes through them.")
    # Circumcentre of the triangle (the foot of the line of centres, Omega in thesis fig. 2.11).
    a, b = p[1] - p[0], p[2] - p[0]
    omega = p[0] + (np.dot(b, b) * np.cross(np.cross(a, b), a) + np.dot(a, a) * np.cross(b, np.cross(a, b))) / (
        2.0 * area2)
    r_circle2 = float(np.dot(omega - p[0], omega - p[0]))
    h2 = radius_m**2 - r_circle2
    if h2 < 0.0:
        raise ScenarioError(f"No sphere of radius {radius_m!r} m passes through the three points "
                            f"(their circle has radius {np.sqrt(r_circle2)!r} m).")
    n = normal / np.sqrt(area2)
    if n[2] < 0.0:
        n = -n
    return omega + (1.0 if below else -1.0) * np.sqrt(h2) * n
