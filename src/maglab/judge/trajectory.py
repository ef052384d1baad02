"""Two-degree-of-freedom steps on the twin: a feedforward of a feasible move plus a feedback loop that corrects it.

Per sample k after the reference step (sample k_step): ``u = u_ff[k - k_step] + C(r[k - k_step] - measured gap)``,
``u_ff`` and ``r`` a :class:`~maglab.bound.trajectory.ReferenceTrajectory` (the move's driver input and the
reading the sensor chain gives along it), C the design's controller as difference equations (Tustin at the loop's
period). Before the step, ``u = u0 + C(z0 - measured gap)``. The feedback loop, and so its PM and Ms, is the
design's own: the feedforward adds no loop, it only moves the reference the loop tracks. The command is clamped
to the driver's input range (the DAC clips the same way).
"""

import warnings
from dataclasses import dataclass

from maglab.bound.minimum_time import minimum_time_bound
from maglab.bound.trajectory import reference_trajectory
from maglab.design.auto import INTEGRAL_KINDS, auto_design
from maglab.design.specs import Specs
from maglab.discrete import DifferenceEquationRunner, discretize
from maglab.discrete.sampling import SamplingRuleWarning
from maglab.judge.twin import TwinLoop, judged_metrics, twin_step, twin_step_scenario
from maglab.plant import linearize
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


def trajectory_step(loop, design, *, input_fraction=0.8, trajectory_band=TRAJECTORY_BAND, trajectory=None):
    """Step metrics (as :func:`maglab.judge.twin_step`) of ``design``'s loop tracking the move of
    :func:`~maglab.bound.trajectory.reference_trajectory` on the twin of ``loop`` (a :class:`TwinLoop`).

    ``input_fraction``: the share of the driver's range the move may use (the rest is the feedback's);
    ``trajectory_band``: the band (fraction of the step) the planned move reaches and holds, tighter than the
    2 % settling band so that the plan ends at the target rather than anywhere in the band; ``trajectory``: a
    :func:`planned_move` of ``loop`` already computed (then the other two are not used).

    Returns
    -------
    dict
        :func:`~maglab.judge.twin_step`'s keys, plus ``move_time_s`` (the planned move's bound) and ``trajectory``.
    """
    rig, period = loop.rig, loop.sample_period_s
    if trajectory is None:
        trajectory = planned_move(loop, input_fraction, trajectory_band)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SamplingRuleWarning)
        deq = discretize(design.controller, period, method="tustin")
        scenario = twin_step_scenario(loop, design.controller)
    u0 = loop.operating_input_V()
    low, high = loop.control_limits_V()
    controller = TrajectoryController(trajectory, deq, u0, (u0 + low, u0 + high))
    step = judged_metrics(loop, simulate_nonlinear(scenario, controller, rig=rig))
    return step | {"move_time_s": trajectory.move_time_s, "trajectory": trajectory}


def planned_move(loop, input_fraction=0.8, trajectory_band=TRAJECTORY_BAND):
    """The :func:`~maglab.bound.trajectory.reference_trajectory` of ``loop``'s step (its rig, gap, period, sensor
    lag and delay) with ``input_fraction`` of the driver's range, held to ``trajectory_band``."""
    return reference_trajectory(loop.rig, loop.step_m, period_s=loop.sample_period_s, input_fraction=input_fraction,
                                band=trajectory_band, z0_m=loop.gap_m, sensor_bandwidth_Hz=_sensor_bandwidth_Hz(loop),
                                delay_samples=loop.delay_samples)


def _sensor_bandwidth_Hz(loop):
    """The reading's first-order bandwidth on the twin of ``loop`` (Hz; None: no lag)."""
    if loop.sensor_bandwidth_Hz is not None:
        return loop.sensor_bandwidth_Hz
    sensor = loop.rig.sensor
    bandwidth = None if sensor is None else getattr(sensor, "bandwidth_Hz", None)
    return bandwidth or None


@dataclass(frozen=True)
class TrackedStep:
    """A 2-DOF step and what it is compared with (SI units): the feedback loop (an AutoDesign on the sampled loop),
    the planned move, the twin step with and without the move fed forward, and the rig's minimum-time bound."""

    rig_name: str
    step_m: float
    period_s: float
    input_fraction: float
    loop: object
    trajectory: object
    tracked: dict
    loop_alone: dict
    bound_s: float

    @property
    def ratio_to_bound(self):
        settling = self.tracked["settling_time_s"]
        return None if settling is None else settling / self.bound_s

    def to_dict(self):
        def metrics(step):
            return {key: value for key, value in step.items() if key not in ("result", "trajectory")}
        return {"rig": self.rig_name, "step_m": self.step_m, "period_s": self.period_s,
                "input_fraction": self.input_fraction, "loop": self.loop.to_dict(),
                "planned_move": self.trajectory.to_dict(), "tracked": metrics(self.tracked),
                "loop_alone": metrics(self.loop_alone), "bound_minimum_time_s": self.bound_s,
                "ratio_to_bound": self.ratio_to_bound}


def track_step(rig, step_m, *, kind="bmethod-i", input_fraction=0.8, sensor_bandwidth_Hz=None, pm_min_deg=35.0,
               ms_max_db=6.0, seed=0):
    """Design ``kind``'s loop on the sampled loop of ``rig`` (PM >= ``pm_min_deg``, Ms <= ``ms_max_db``, no static
    error for a kind with integral action, the driver's headroom, the sensor's lag: ``sensor_bandwidth_Hz`` or the
    rig sensor's), then run a ``step_m`` (m) step on the twin
    with and without the planned move fed forward, beside the rig's minimum-time bound (all at its period)."""
    plant = linearize(rig, rig.z0_m).tf
    loop = TwinLoop(rig, step_m, sensor_bandwidth_Hz=sensor_bandwidth_Hz)
    low, high = loop.control_limits_V()
    specs = Specs(pm_min_deg=pm_min_deg, ms_max_db=ms_max_db, period_s=rig.sample_period_s,
                  sensor_bandwidth_Hz=_sensor_bandwidth_Hz(loop), peak_voltage_per_mm_V=min(-low, high),
                  steady_state_error=0.0 if kind in INTEGRAL_KINDS else None)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SamplingRuleWarning)
        designed = auto_design(kind, plant, specs, seed=seed)
    tracked = trajectory_step(loop, designed.design, input_fraction=input_fraction)
    alone = twin_step(loop, designed.design.controller)
    bound = minimum_time_bound(rig, step_m, z0_m=loop.gap_m)
    return TrackedStep(rig_name=rig.name, step_m=float(step_m), period_s=rig.sample_period_s,
                       input_fraction=float(input_fraction), loop=designed, trajectory=tracked["trajectory"],
                       tracked=tracked, loop_alone=alone, bound_s=bound.minimum_time_s)
