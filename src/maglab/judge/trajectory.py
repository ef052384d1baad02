"""Two-degree-of-freedom steps on the twin: a feedforward of a feasible move plus a feedback loop that corrects it.

Per sample k after the reference step (sample k_step): ``u = u_ff[k - k_step] + C(r[k - k_step] - measured gap)``,
``u_ff`` and ``r`` a :class:`~maglab.bound.trajectory.ReferenceTrajectory` (the move's driver input and the
reading the sensor chain gives along it), C the design's controller as difference equations (Tustin at the loop's
period). Before the step, ``u = u0 + C(z0 - measured gap)``. The feedback loop, and so its PM and Ms, is the
design's own: the feedforward adds no loop, it only moves the reference the loop tracks. The command is clamped
to the driver's input range (the DAC clips the same way).
"""

import warnings

from maglab.bound.trajectory import reference_trajectory
from maglab.discrete import DifferenceEquationRunner, discretize
from maglab.discrete.sampling import SamplingRuleWarning
from maglab.judge.twin import twin_step_scenario
from maglab.sim.nonlinear_loop import simulate_nonlinear

TRAJECTORY_BAND = 0.002   # the planned move ends within 0.2 % of the step: near the target, little ringing


class TrajectoryController:
    """``update(t_s, measured) -> u_V`` for :func:`maglab.sim.simulate_nonlinear`: the 2-DOF law above.

    The move starts at the first sample whose reference differs from ``z0_m`` (the scenario's step)."""

    def __init__(self, trajectory, difference_equation, u0_V, input_range_V):
        self.trajectory = trajectory
        self.runner = DifferenceEquationRunner(difference_equation)
        self.u0_V = float(u0_V)
        self.low_V, self.high_V = input_range_V
        self.k = 0
        self.k_step = None

    def update(self, t_s, measured):
        if self.k_step is None and measured.reference_m != self.trajectory.z0_m:
            self.k_step = self.k
        planned = None if self.k_step is None else self.trajectory.at(self.k - self.k_step)
        feedforward, reference = (self.u0_V, self.trajectory.z0_m) if planned is None else planned
        self.k += 1
        u = feedforward + self.runner.step(reference - measured.gap_m)
        return min(max(u, self.low_V), self.high_V)


def trajectory_step(loop, design, *, input_fraction=0.8, trajectory_band=TRAJECTORY_BAND):
    """Step metrics (as :func:`maglab.judge.twin_step`) of ``design``'s loop tracking the move of
    :func:`~maglab.bound.trajectory.reference_trajectory` on the twin of ``loop`` (a :class:`TwinLoop`).

    ``input_fraction``: the share of the driver's range the move may use (the rest is the feedback's);
    ``trajectory_band``: the band (fraction of the step) the planned move reaches and holds, tighter than the
    2 % settling band so that the plan ends at the target rather than anywhere in the band.

    Returns
    -------
    dict
        :func:`~maglab.judge.twin_step`'s keys, plus ``move_time_s`` (the planned move's bound) and ``trajectory``.
    """
    rig, period = loop.rig, loop.sample_period_s
    trajectory = reference_trajectory(rig, loop.step_m, period_s=period, input_fraction=input_fraction,
                                      band=trajectory_band,
                                      z0_m=loop.gap_m, sensor_bandwidth_Hz=_sensor_bandwidth_Hz(loop),
                                      delay_samples=loop.delay_samples)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SamplingRuleWarning)
        deq = discretize(design.controller, period, method="tustin")
        scenario = twin_step_scenario(loop, design.controller)
    u0 = loop.operating_input_V()
    low, high = loop.control_limits_V()
    controller = TrajectoryController(trajectory, deq, u0, (u0 + low, u0 + high))
    result = simulate_nonlinear(scenario, controller, rig=rig)
    m = result.metrics
    static = None if m.final_gap_m is None else abs(loop.gap_m + loop.step_m - m.final_gap_m) / abs(loop.step_m)
    return {"settling_time_s": m.settling_time_2pct_s if m.levitated else None,
            "overshoot_pct": m.overshoot_pct if m.levitated else None, "steady_state_error": static,
            "peak_voltage_per_mm_V": m.peak_control_V / abs(loop.step_m * 1e3),
            "peak_coil_voltage_V": m.peak_coil_voltage_V, "driver_saturation_s": m.driver_saturation_s,
            "levitated": m.levitated, "move_time_s": trajectory.move_time_s, "trajectory": trajectory,
            "result": result}


def _sensor_bandwidth_Hz(loop):
    """The reading's first-order bandwidth on the twin of ``loop`` (Hz; None: no lag)."""
    if loop.sensor_bandwidth_Hz is not None:
        return loop.sensor_bandwidth_Hz
    sensor = loop.rig.sensor
    bandwidth = None if sensor is None else getattr(sensor, "bandwidth_Hz", None)
    return bandwidth or None
