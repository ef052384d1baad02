"""Position-sensor calibrations: a continuous piecewise-linear curve volts = f(gap) and its inverse."""

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SensorCalibration:
    """Piecewise-linear sensor curve: zone k covers gaps between breakpoints k-1 and k (m).

    ``voltage_V(z) = slopes_V_per_m[k] * z + intercepts_V[k]`` in zone k (thesis eq. 2.1-2.3 has three zones).
    The curve must be strictly monotonic so that :meth:`gap_m` inverts it.
    """

    kind: str
    breakpoints_m: tuple
    slopes_V_per_m: tuple
    intercepts_V: tuple
    bandwidth_Hz: float

    def zone(self, z):
        """Index of the zone each gap ``z`` (m) falls in."""
        return np.searchsorted(np.asarray(self.breakpoints_m), z, side="right")

    def voltage_V(self, z):
        """Sensor output (V) at gap ``z`` (m)."""
        k = self.zone(z)
        return np.asarray(self.slopes_V_per_m)[k] * z + np.asarray(self.intercepts_V)[k]

    def slope_V_per_m(self, z):
        """Local sensitivity dV/dz (V/m) at gap ``z`` (m)."""
        return np.asarray(self.slopes_V_per_m)[self.zone(z)]

    def gap_m(self, volts):
        """Inverse calibration: the gap (m) that reads ``volts`` (V); extrapolates the end zones linearly."""
        breakpoint_volts = self.voltage_V(np.asarray(self.breakpoints_m))
        slopes = np.asarray(self.slopes_V_per_m)
        if slopes[0] < 0:
            k = np.searchsorted(-breakpoint_volts, -np.asarray(volts), side="right")
        else:
            k = np.searchsorted(breakpoint_volts, volts, side="right")
        return (volts - np.asarray(self.intercepts_V)[k]) / slopes[k]
