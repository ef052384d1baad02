"""The twin with a controller written in Python: any object ``update(t_s, measured) -> u_V`` (nonlinear,
scheduled, ...) in place of the compiled linear sections.

Everything but the controller is the twin's own: :func:`maglab.sim.setup.prepare` builds the scenario's arrays
(reference, disturbances, sensor curve and ADC, DAC, noise, the kernel's parameter vector and substeps), each
sample interval is integrated by the kernel's compiled :func:`maglab.sim.kernel.controlled_interval` (the plant's
physics of :mod:`maglab.plant.physics`, RK4, stops), and the record has the kernel's columns, so
:func:`maglab.sim.simulator.result_from_record` gives the same metrics and series as :func:`maglab.sim.simulate`.

Per sample k: the measurement is the twin's (sensor lag, noise, ADC, delay line, inverse calibration; the coil
current ``x[2]`` is read ideally); the controller returns the driver input (V, absolute, not a deviation from
u0), the DAC quantizes and clips it, the driver limits and stops act in the physics. The scenario's own
[controller] is still prepared (and must give a stable linear loop, as for any twin run); it is not used.
"""

from dataclasses import dataclass

import numpy as np

from maglab.discrete import DifferenceEquationRunner
from maglab.errors import ScenarioError
from maglab.sim import kernel as K
from maglab.sim.scenario import Scenario, load_scenario
from maglab.sim.sensors import coaxial_centre_m, curve_gap_m, curve_output, quantize
from maglab.sim.setup import MAX_SAMPLES, prepare
from maglab.sim.simulator import result_from_record


@dataclass(frozen=True)
class Measurement:
    """What a controller sees at a sample: the reference (m), the measured gap (m, after the sensor chain),
    the coil current (A, ideal) and the sensor's raw output (V or m)."""

    reference_m: float
    gap_m: float
    current_A: float
    sensor_output: float


class _Sensor:
    """The twin's measurement chain of a prepared setup (as in :func:`maglab.sim.kernel.digital_step`)."""

    def __init__(self, setup):
        self.setup = setup
        self.delay_buf = np.zeros(setup.delay_samples + 1)

    def read(self, k, x):
        """(sensor output, measured gap m, ADC clipped) at sample ``k`` for the continuous state ``x``."""
        s, dig, c = self.setup, self.setup.digital, self.setup.curve
        bits = int(dig[K.D_ADC_BITS])
        noise = s.noise[k]
        if dig[K.D_COAXIAL] > 0.5:
            x1, c1 = quantize(x[4] + noise[0], dig[K.D_ADC_LO], dig[K.D_ADC_HI], bits)
            x2, c2 = quantize(dig[K.D_COAX_D] - x[4] - dig[K.D_BALL_D] + noise[1], dig[K.D_ADC_LO],
                              dig[K.D_ADC_HI], bits)
            output, clipped = x1, c1 or c2
            z_now = coaxial_centre_m(dig[K.D_COAX_D], x1, x2) - 0.5 * dig[K.D_BALL_D]
        else:
            output, clipped = quantize(x[4] + noise[0], dig[K.D_ADC_LO], dig[K.D_ADC_HI], bits)
            z_now = curve_gap_m(output, c.breakpoints_m, c.slopes_V_per_m, c.intercepts_V)
        n_buf = self.delay_buf.size
        if k == 0:
            self.delay_buf[:] = z_now
        self.delay_buf[k % n_buf] = z_now
        return output, self.delay_buf[(k + 1) % n_buf], clipped


def run_controller(setup, controller):
    """Run a prepared twin (:class:`~maglab.sim.setup.TwinSetup`) with ``controller`` in the loop; returns the
    record (n, ``maglab.sim.kernel.N_RECORD``) in the kernel's columns (``R_UCTRL`` = u - u0)."""
    n, T, p, dig, c = setup.n_samples, setup.period_s, setup.params, setup.digital, setup.curve
    record = np.zeros((n, K.N_RECORD))
    x = setup.x0.copy()
    sensor = _Sensor(setup)
    coarse, fine = np.zeros(x.size), np.zeros(x.size)
    u0 = dig[K.D_U0]
    for k in range(n):
        t = k * T
        rec = record[k]
        if p[K.P_SENS_WB] <= 0.0:
            x[4] = curve_output(x[0], c.breakpoints_m, c.slopes_V_per_m, c.intercepts_V)
        output, z_meas, clipped = sensor.read(k, x)
        reference = setup.reference_m[k]
        u = float(controller.update(t, Measurement(reference, float(z_meas), float(x[2]), float(output))))
        if not np.isfinite(u):
            raise ScenarioError(f"The controller of the nonlinear loop returned u = {u!r} V at t = {t:g} s.")
        u_held, dac_clipped = quantize(u, dig[K.D_DAC_LO], dig[K.D_DAC_HI], int(dig[K.D_DAC_BITS]))
        out, saturated = K.driver_output(x, u_held, t, p)
        if setup.plant.static_current:
            x[2] = out
        rec[K.R_SENSOR], rec[K.R_ZMEAS], rec[K.R_ERR], rec[K.R_UCTRL] = output, z_meas, reference - z_meas, u - u0
        rec[K.R_U_IN], rec[K.R_SAT_DAC], rec[K.R_SAT_ADC] = u_held, float(dac_clipped), float(clipped)
        rec[K.R_T], rec[K.R_REF], rec[K.R_Z], rec[K.R_V], rec[K.R_I] = t, reference, x[0], x[1], x[2]
        rec[K.R_U_FILT], rec[K.R_SENSOR_ANALOG] = x[3], x[4]
        rec[K.R_DRV_OUT], rec[K.R_FDIST], rec[K.R_MASS] = out, setup.force_N[k], setup.mass_kg[k]
        rec[K.R_SAT_DRIVER] = 1.0 if saturated else 0.0
        at_stop = -1 if x[0] <= 0.0 else (1 if x[0] >= p[K.P_ZMAX] else 0)
        touched, used, estimate = K.controlled_interval(
            t, x, u_held, setup.force_N[k], setup.mass_kg[k], T, setup.n_substeps, setup.tolerance_m, p,
            c.breakpoints_m, c.slopes_V_per_m, c.intercepts_V, coarse, fine)
        rec[K.R_CONTACT] = touched if touched != 0 else at_stop
        rec[K.R_SUBSTEPS], rec[K.R_ERR_EST] = used, estimate
    return record


def simulate_nonlinear(scenario, controller, rig=None, max_samples=MAX_SAMPLES):
    """Run ``scenario`` on the twin with a Python ``controller`` (``update(t_s, measured) -> u_V``).

    Parameters
    ----------
    scenario : Scenario, str or path-like
        The scenario (its [controller] is prepared and checked but replaced by ``controller``).
    controller : object
        ``update(t_s, measured) -> u_V``: ``measured`` is a :class:`Measurement`; ``u_V`` the driver input (V).
        The controller is used as it is (reset it before a new run).
    rig : maglab.rig.Rig, optional
        A rig that replaces the scenario's.
    max_samples : int
        The longest run accepted.

    Returns
    -------
    SimulationResult
        As :func:`maglab.sim.simulate` (its ``difference_equation`` entry is the unused scenario controller's).
    """
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    if not callable(getattr(controller, "update", None)):
        raise ScenarioError(f"The 'controller' argument of simulate_nonlinear must have a method "
                            f"update(t_s, measured) -> u_V. Got {type(controller).__name__} instead.")
    setup = prepare(scenario, rig=rig, max_samples=max_samples)
    return result_from_record(setup, run_controller(setup, controller))


class DifferenceEquationController:
    """A linear :class:`~maglab.discrete.DifferenceEquation` as a controller object: ``u = u0 + C(e)`` with
    ``e = reference - measured gap`` (the compiled twin's loop with anti-windup, to check this path against it)."""

    def __init__(self, difference_equation, u0_V):
        self.runner = DifferenceEquationRunner(difference_equation)
        self.u0_V = float(u0_V)

    def update(self, t_s, measured):
        return self.u0_V + self.runner.step(measured.reference_m - measured.gap_m)
