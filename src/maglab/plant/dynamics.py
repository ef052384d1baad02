"""Nonlinear maglev dynamics: state x = (z, v, i) = (gap m, downward velocity m/s, coil current A).

Voltage driver:  z' = v;  v' = g - F(i, z)/m;  L(z) i' = U - R i - i L'(z) v  (the last term only for
energy-consistent force laws: the motional EMF), with U = driver.output(u) the limited coil voltage.
Current driver:  i' = 2 pi f_d (I_cmd - i) with I_cmd = driver.output(u) (the amplifier's current loop).
Mechanical stops (magnet face z = 0, support z = z_max) are applied by :meth:`MaglevPlant.constrained_derivatives`.
"""

from dataclasses import dataclass

import numpy as np

from maglab.errors import OperatingPointError
from maglab.validate import check_real


@dataclass(frozen=True)
class OperatingPoint:
    """An equilibrium: gap (m), coil current (A), coil voltage (V) and driver input (V)."""

    z0_m: float
    i0_A: float
    coil_voltage_V: float
    driver_input_V: float

    def to_dict(self):
        return {"z0_m": self.z0_m, "i0_A": self.i0_A, "coil_voltage_V": self.coil_voltage_V,
                "driver_input_V": self.driver_input_V}


class MaglevPlant:
    """The rig's nonlinear model. Pure functions of (x, u); the state lives with the caller."""

    def __init__(self, rig):
        self.rig = rig
        self.law = rig.magnet
        self.driver = rig.driver
        self.current_mode = rig.driver.mode == "current"

    def check_gap(self, z0_m):
        """Return ``z0_m`` if it lies strictly inside (0, z_max), else raise OperatingPointError."""
        z0 = check_real(z0_m, "z0_m", "the operating point", OperatingPointError)
        if not 0.0 < z0 < self.rig.z_max_m:
            raise OperatingPointError(
                f"The 'z0_m' parameter of the operating point must lie in (0, z_max_m = {self.rig.z_max_m:g}) "
                f"for rig '{self.rig.name}'. Got {z0!r} instead.")
        return z0

    def equilibrium(self, z0_m):
        """The equilibrium at gap ``z0_m`` (m): current that holds the ball, coil voltage, driver input."""
        z0 = self.check_gap(z0_m)
        i0 = float(self.law.current_for_force(self.rig.weight_N, z0))
        voltage = i0 * self.rig.coil_resistance_ohm
        command = i0 if self.current_mode else voltage
        u0 = float(self.driver.input_for(command))
        if self.current_mode:
            low, high, unit = self.driver.output_min_A, self.driver.output_max_A, "A"
        else:
            low, high, unit = self.driver.output_min_V, self.driver.output_max_V, "V"
        if not low <= command <= high:
            raise OperatingPointError(
                f"No equilibrium at z0_m = {z0:g} for rig '{self.rig.name}': it needs {command:.4g} {unit}, "
                f"outside the driver's output range [{low:g}, {high:g}] {unit}.")
        return OperatingPoint(z0_m=z0, i0_A=i0, coil_voltage_V=voltage, driver_input_V=u0)

    def derivatives(self, x, u_V, force_disturbance_N=0.0):
        """dx/dt (no stops) for state ``x`` = (z, v, i) and driver input ``u_V``; an extra downward force (N)."""
        z, v, i = x
        rig = self.rig
        acceleration = rig.gravity_m_per_s2 + (force_disturbance_N - self.law.force_N(i, z)) / rig.mass_kg
        if self.current_mode:
            di = 2.0 * np.pi * self.driver.bandwidth_Hz * (self.driver.output(u_V) - i)
        else:
            emf = i * self.law.dinductance_dz(z) * v if self.law.motional_emf else 0.0
            di = (self.driver.output(u_V) - rig.coil_resistance_ohm * i - emf) / self.law.inductance_H(z)
        return np.array([v, acceleration, di], dtype=float)

    def constrained_derivatives(self, x, u_V, force_disturbance_N=0.0):
        """dx/dt with the mechanical stops: at the face (z <= 0) or on the support (z >= z_max) the ball stays
        put while the net force presses it against the stop (velocity into the stop is the caller's to zero)."""
        dx = self.derivatives(x, u_V, force_disturbance_N)
        z, v = x[0], x[1]
        if (z >= self.rig.z_max_m and v >= 0.0 and dx[1] >= 0.0) or (z <= 0.0 and v <= 0.0 and dx[1] <= 0.0):
            dx[0] = 0.0
            dx[1] = 0.0
        return dx

    def jacobian(self, x, u_V):
        """Analytic Jacobians (A, B) of :meth:`derivatives` at (x, u), inside the driver's linear range."""
        z, v, i = x
        rig, law = self.rig, self.law
        A = np.zeros((3, 3))
        B = np.zeros((3, 1))
        A[0, 1] = 1.0
        A[1, 0] = -law.dforce_dz(i, z) / rig.mass_kg
        A[1, 2] = -law.dforce_di(i, z) / rig.mass_kg
        if self.current_mode:
            wd = 2.0 * np.pi * self.driver.bandwidth_Hz
            A[2, 2] = -wd
            B[2, 0] = wd * self.driver.gain
            return A, B
        L, dL, d2L = law.inductance_H(z), law.dinductance_dz(z), law.d2inductance_dz2(z)
        c = 1.0 if law.motional_emf else 0.0
        numerator = float(self.driver.output(u_V)) - rig.coil_resistance_ohm * i - c * i * dL * v
        A[2, 0] = (-c * i * d2L * v) / L - numerator * dL / L**2
        A[2, 1] = -c * i * dL / L
        A[2, 2] = (-rig.coil_resistance_ohm - c * dL * v) / L
        B[2, 0] = self.driver.gain / L
        return A, B
