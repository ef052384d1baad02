"""Check made before a run: the linear sampled-data loop must be stable (an error if not). The sampling rule
itself is checked, with a warning carrying the numbers, by :func:`maglab.discrete.discretize`.

The loop checked: the plant linearized at the operating point, the sensor's first-order lag and its delay of
whole samples (the measurement the controller sees), sampled with a ZOH, closed by the discrete controller.
"""

import control
import numpy as np

from maglab.discrete.loop import closed_loop_statespace
from maglab.errors import ScenarioError
from maglab.plant import linearize


def sensed_plant(rig, z0_m, sensor_bandwidth_Hz=0.0):
    """The linear plant from driver input (V) to the measured gap (m): P(s), times the sensor's first-order
    lag wb/(s + wb) when ``sensor_bandwidth_Hz`` > 0."""
    plant = linearize(rig, z0_m).tf
    if sensor_bandwidth_Hz > 0.0:
        wb = 2.0 * np.pi * sensor_bandwidth_Hz
        plant = plant * control.tf([wb], [1.0, wb])
    return plant


def discrete_loop_poles(rig, z0_m, difference_equation, sensor_bandwidth_Hz=0.0, delay_samples=0):
    """Closed-loop poles (z-plane) of the unity negative-feedback sampled-data loop (see module docstring)."""
    A, _, _, _ = closed_loop_statespace(difference_equation, sensed_plant(rig, z0_m, sensor_bandwidth_Hz),
                                        delay_samples)
    return np.linalg.eigvals(A)


def check_discrete_loop(rig, z0_m, difference_equation, sensor_bandwidth_Hz=0.0, delay_samples=0):
    """Raise ScenarioError if the linear sampled-data loop is unstable (naming the period and the worst pole);
    return its spectral radius otherwise."""
    poles = discrete_loop_poles(rig, z0_m, difference_equation, sensor_bandwidth_Hz, delay_samples)
    radius = float(np.max(np.abs(poles)))
    if radius >= 1.0:
        worst = poles[np.argmax(np.abs(poles))]
        raise ScenarioError(
            f"The 'sampling.period_s' parameter of Scenario ({difference_equation.period_s:g} s) gives an unstable "
            f"discrete loop at z0 = {z0_m:g} m (linearized plant, sensor lag and delay, ZOH): closed-loop pole "
            f"z = {worst.real:.4g}{worst.imag:+.4g}j with |z| = {radius:.4g} >= 1.")
    return radius
