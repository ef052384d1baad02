"""Rig description: the frozen values a rig file holds, in SI units."""

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class VoltageDriver:
    """Power amplifier driving the coil voltage: U = clip(gain * u + offset, output_min, output_max) (V)."""

    gain_V_per_V: float
    offset_V: float
    output_min_V: float
    output_max_V: float
    mode = "voltage"

    def output(self, u_V):
        """Coil voltage (V) for driver input ``u_V`` (V), with the output limits."""
        return np.clip(self.gain_V_per_V * u_V + self.offset_V, self.output_min_V, self.output_max_V)

    def input_for(self, coil_voltage_V):
        """Driver input (V) that gives ``coil_voltage_V`` (V) without saturation."""
        return (coil_voltage_V - self.offset_V) / self.gain_V_per_V

    @property
    def gain(self):
        """Small-signal gain (V/V)."""
        return self.gain_V_per_V


CURRENT_LAGS = ("static", "first_order", "gap_exponential")


@dataclass(frozen=True)
class CurrentDriver:
    """Current amplifier: I_cmd = clip(gain * u + offset, output_min, output_max) (A), and the coil current
    follows I_cmd through the amplifier's current loop (the coil's own L and R are hidden by it):

    - ``lag = "static"``: i = I_cmd at once (an ideal current source: no driver pole);
    - ``lag = "first_order"``: di/dt = (I_cmd - i) / tau with tau = 1 / (2 pi bandwidth_Hz);
    - ``lag = "gap_exponential"``: di/dt = (I_cmd - i) / tau(z), tau(z) = (P1/P2) exp(-z/P2) with
      P1 = ``tau_p1_s_m`` (s m) and P2 = ``tau_p2_m`` (m) (INTECO MLS: f_i(x1) = (f_iP1/f_iP2) exp(-x1/f_iP2)).

    The parameters of the lags not chosen are 0.
    """

    gain_A_per_V: float
    offset_A: float
    output_min_A: float
    output_max_A: float
    lag: str = "static"
    bandwidth_Hz: float = 0.0
    tau_p1_s_m: float = 0.0
    tau_p2_m: float = 0.0
    mode = "current"

    def output(self, u_V):
        """Commanded coil current (A) for driver input ``u_V`` (V), with the output limits."""
        return np.clip(self.gain_A_per_V * u_V + self.offset_A, self.output_min_A, self.output_max_A)

    def input_for(self, current_A):
        """Driver input (V) that commands ``current_A`` (A) without saturation."""
        return (current_A - self.offset_A) / self.gain_A_per_V

    def time_constant_s(self, z):
        """The current loop's time constant (s) at gap ``z`` (m); 0 for a static driver."""
        if self.lag == "first_order":
            return 1.0 / (2.0 * np.pi * self.bandwidth_Hz) + 0.0 * z
        if self.lag == "gap_exponential":
            return self.tau_p1_s_m / self.tau_p2_m * np.exp(-z / self.tau_p2_m)
        return 0.0 * z

    @property
    def gain(self):
        """Small-signal gain (A/V)."""
        return self.gain_A_per_V


@dataclass(frozen=True)
class Rig:
    """A maglev rig. ``z`` is the gap below the magnet face (m, grows downward); the support is at ``z_max_m``.

    ``coil_resistance_ohm`` is None for a current-driven rig whose file has no [coil] table; ``uncertainty`` is
    the rig file's checked ``[uncertainty]`` table ({key: {distribution: value}}, :mod:`maglab.rig.uncertainty`),
    empty without one."""

    name: str
    description: str
    mass_kg: float
    gravity_m_per_s2: float
    magnet: object
    coil_resistance_ohm: float
    driver: object
    z_max_m: float
    z0_m: float
    sample_period_s: float
    sensor: object = None
    sources: dict = field(default_factory=dict)
    uncertainty: dict = field(default_factory=dict)

    @property
    def weight_N(self):
        """Weight of the ball m g (N)."""
        return self.mass_kg * self.gravity_m_per_s2
