"""A reference trajectory for two-degree-of-freedom control: the minimum-time move of a rig whose driver keeps a
share of its range in reserve for the feedback.

The trajectory is :func:`maglab.bound.minimum_time_bound` on a copy of the rig whose driver output range is
shrunk around the starting equilibrium's output to ``input_fraction`` of its distance to each limit: a feasible
move of the nonlinear model (its input per sample and its gap), which a feedforward applies while a feedback
controller only corrects what the model gets wrong, with ``1 - input_fraction`` of the range left to do it.
"""

import dataclasses
from dataclasses import dataclass

import numpy as np

from maglab.bound.minimum_time import minimum_time_bound
from maglab.bound.ocp import BoundError
from maglab.plant import MaglevPlant
from maglab.validate import check_int, check_real

OWNER = "the reference trajectory"


@dataclass(frozen=True)
class ReferenceTrajectory:
    """A feasible move, per sample of ``period_s`` from the move's start (SI units): ``bound`` is the minimum-time
    bound of the shrunk rig the move comes from (its input per sample, start, target and time).

    ``input_V[k]``: the driver input (V, absolute) held over sample k; ``measured_gap_m[k]``: the gap the sensor
    chain reads at sample k along the move (the true gap through the sensor's first-order lag and delay); after
    the last sample the input stays at ``final_input_V`` and the reading at ``target_m``.
    """

    bound: object
    measured_gap_m: np.ndarray
    final_input_V: float
    input_fraction: float

    @property
    def period_s(self):
        return self.bound.period_s

    @property
    def input_V(self):
        return self.bound.input_V

    @property
    def z0_m(self):
        return self.bound.z0_m

    @property
    def target_m(self):
        return self.bound.target_m

    @property
    def move_time_s(self):
        return self.bound.minimum_time_s

    def at(self, k):
        """(driver input V, measured gap m) at sample ``k`` of the move (k < 0: before it)."""
        if k < 0:
            return None
        if k < self.input_V.size:
            return float(self.input_V[k]), float(self.measured_gap_m[k])
        return self.final_input_V, self.target_m

    def to_dict(self):
        return {"period_s": self.period_s, "input_V": self.input_V, "measured_gap_m": self.measured_gap_m,
                "z0_m": self.z0_m, "target_m": self.target_m, "final_input_V": self.final_input_V,
                "move_time_s": self.move_time_s, "input_fraction": self.input_fraction}


def shrunk_driver_rig(rig, z0_m, input_fraction):
    """A copy of ``rig`` whose driver output range is ``[w0 - f (w0 - w_min), w0 + f (w_max - w0)]``, w0 the
    driver output holding the ball at ``z0_m`` (coil volts, or amperes for a current driver)."""
    driver = rig.driver
    op = MaglevPlant(rig).equilibrium(z0_m)
    unit = "A" if driver.mode == "current" else "V"
    w0 = op.i0_A if driver.mode == "current" else op.coil_voltage_V
    low, high = getattr(driver, f"output_min_{unit}"), getattr(driver, f"output_max_{unit}")
    shrunk = dataclasses.replace(driver, **{f"output_min_{unit}": w0 - input_fraction * (w0 - low),
                                            f"output_max_{unit}": w0 + input_fraction * (high - w0)})
    return dataclasses.replace(rig, driver=shrunk)


def _lagged_at_samples(t_s, z_m, period_s, n_samples, bandwidth_Hz):
    """The first-order lag (``bandwidth_Hz``, None: none) of the piecewise-linear z(t), at t = k period_s."""
    times = period_s * np.arange(n_samples)
    if bandwidth_Hz is None:
        return np.interp(times, t_s, z_m)
    w = 2.0 * np.pi * bandwidth_Hz
    fine_t = np.union1d(t_s, times)
    fine_z = np.interp(fine_t, t_s, z_m)
    y = np.empty_like(fine_z)
    y[0] = fine_z[0]
    for j in range(1, fine_t.size):  # exact for z linear over each interval: y' = w (z - y)
        h = fine_t[j] - fine_t[j - 1]
        a = np.exp(-w * h)
        slope = (fine_z[j] - fine_z[j - 1]) / h
        y[j] = a * (y[j - 1] - fine_z[j - 1]) + fine_z[j] - slope * (1.0 - a) / w
    return np.interp(times, fine_t, y)


def reference_trajectory(rig, step_m, *, period_s=None, input_fraction=0.8, band=0.02, z0_m=None,
                         sensor_bandwidth_Hz=None, delay_samples=0):
    """The minimum-time move of ``step_m`` (m) with ``input_fraction`` of the driver's range, as a trajectory.

    Parameters
    ----------
    rig : maglab.rig.Rig
    step_m : float
        Gap step (m, positive = away from the magnet).
    period_s : float or None
        The input's sample period (s); None: the rig's.
    input_fraction : float
        Share (0, 1] of the distance from the starting equilibrium's driver output to each limit the move may use.
    band : float
        The settling band (fraction of the step) the move must reach and hold.
    z0_m : float or None
        Starting gap (m); None: the rig's z0.
    sensor_bandwidth_Hz : float or None
        The sensor's first-order bandwidth (Hz) the reading goes through; None: the true gap is read.
    delay_samples : int
        Whole samples of measurement delay.

    Returns
    -------
    ReferenceTrajectory
    """
    fraction = check_real(input_fraction, "input_fraction", OWNER, BoundError, minimum=0.0, maximum=1.0,
                          strict_min=True)
    delay = check_int(delay_samples, "delay_samples", OWNER, BoundError, minimum=0)
    if sensor_bandwidth_Hz is not None:
        check_real(sensor_bandwidth_Hz, "sensor_bandwidth_Hz", OWNER, BoundError, minimum=0.0, strict_min=True)
    z0 = rig.z0_m if z0_m is None else z0_m
    period = rig.sample_period_s if period_s is None else period_s
    bound = minimum_time_bound(shrunk_driver_rig(rig, z0, fraction), step_m, period_s=period, z0_m=z0, band=band)
    n = bound.input_V.size
    lagged = _lagged_at_samples(bound.t_s, bound.z_m, period, n + delay, sensor_bandwidth_Hz)
    measured = np.concatenate([np.full(delay, z0), lagged])[:n]
    final_input = float(rig.driver.input_for(bound.driver_output[-1]))
    return ReferenceTrajectory(bound=bound, measured_gap_m=measured, final_input_V=final_input,
                               input_fraction=fraction)
