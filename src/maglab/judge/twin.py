"""One design's reference step on the twin of a rig, and a judge for :func:`maglab.design.auto.auto_design`.

The run: the rig at its operating gap ``z0_m`` and sample period, the rig's own sensor (its calibration) with the
given first-order bandwidth and delay (whole samples, on the measurement), the Tustin controller with anti-windup
and its output limited to what the driver can take around the operating point (driver input range minus u0), a
16-bit DAC over the driver's input range, the driver's own output limits (the 0-24 V of the McGill amplifier).
The step is at 0.05 s; metrics from :class:`maglab.sim.SimulationMetrics` (true gap, 2 % band of the step, settling time from the step).
"""

import warnings
from dataclasses import dataclass

from maglab.discrete.sampling import SamplingRuleWarning
from maglab.errors import DesignError, MaglabError
from maglab.lti.text import to_expression
from maglab.plant.dynamics import MaglevPlant
from maglab.sim.scenario import load_scenario, scenario_from_dict
from maglab.sim.simulator import simulate
from maglab.validate import check_real

OWNER = "twin judge"
STEP_TIME_S = 0.05


@dataclass(frozen=True)
class TwinLoop:
    """The twin's loop for a judged step: rig, step (m), sensor bandwidth (Hz, None: the rig's), delay (samples),
    run length (s), operating gap (m, None: the rig's), sample period (s, None: the rig's), ``quantized``: the
    16-bit ADC (+-5 V) and DAC (over the driver input range), or (False) range limits only (for small-signal
    comparisons: the ADC's step, 3.4 um on the McGill sensor, is 3.4 % of a 0.1 mm step)."""

    rig: object
    step_m: float = 0.001
    sensor_bandwidth_Hz: float | None = None
    delay_samples: int = 0
    duration_s: float = 1.0
    z0_m: float | None = None
    period_s: float | None = None
    quantized: bool = True

    def __post_init__(self):
        check_real(self.step_m, "step_m", OWNER, DesignError)
        if self.step_m == 0:
            raise DesignError(f"The 'step_m' parameter of {OWNER} must be nonzero. Got 0 instead.")
        check_real(self.duration_s, "duration_s", OWNER, DesignError, minimum=STEP_TIME_S, strict_min=True)
        if self.sensor_bandwidth_Hz is not None:
            check_real(self.sensor_bandwidth_Hz, "sensor_bandwidth_Hz", OWNER, DesignError, minimum=0.0,
                       strict_min=True)
        if not isinstance(self.delay_samples, int) or self.delay_samples < 0:
            raise DesignError(f"The 'delay_samples' parameter of {OWNER} must be a whole number >= 0 (the twin "
                              f"delays whole samples). Got {self.delay_samples!r} instead.")

    @property
    def gap_m(self):
        return self.rig.z0_m if self.z0_m is None else self.z0_m

    @property
    def sample_period_s(self):
        return self.rig.sample_period_s if self.period_s is None else self.period_s

    def operating_input_V(self):
        """The driver input u0 (V) holding the ball at the loop's gap."""
        return MaglevPlant(self.rig).equilibrium(self.gap_m).driver_input_V

    def control_limits_V(self):
        """(min, max) of the controller's output u (V): the driver's input range minus the operating input u0."""
        driver = self.rig.driver
        u0 = self.operating_input_V()
        unit = "A" if driver.mode == "current" else "V"
        low, high = (driver.input_for(getattr(driver, f"output_{end}_{unit}")) for end in ("min", "max"))
        return float(low - u0), float(high - u0)


def twin_step_scenario(loop, controller, prefilter=None):
    """The :class:`~maglab.sim.Scenario` of ``loop`` with ``controller`` (continuous, a Zpk or TF)."""
    data = load_scenario("default").to_dict()
    data["scenario"] = {"name": "judged-step", "duration_s": float(loop.duration_s), "seed": 0,
                        "description": f"{OWNER}: {loop.step_m * 1e3:g} mm step on {loop.rig.name}"}
    data["operating_point"] = {"z0_m": loop.gap_m, "start": "equilibrium"}
    data["sampling"] = {"period_s": loop.sample_period_s}
    low, high = loop.control_limits_V()
    data["controller"] = {"expression": to_expression(controller), "method": "tustin", "anti_windup": True,
                          "output_min_V": low, "output_max_V": high}
    data["reference"] = {"kind": "step", "step_m": float(loop.step_m), "time_s": STEP_TIME_S}
    if prefilter is not None:
        data["reference"]["prefilter"] = to_expression(prefilter)
    sensor = {"kind": "rig", "delay_samples": loop.delay_samples} if loop.rig.sensor is not None else \
        {"kind": "laser", "delay_samples": loop.delay_samples}
    if loop.sensor_bandwidth_Hz is not None:
        sensor["bandwidth_Hz"] = float(loop.sensor_bandwidth_Hz)
    data["sensor"] = {**data["sensor"], **sensor} if loop.rig.sensor is not None else sensor
    bits = 16 if loop.quantized else 0
    if loop.rig.sensor is not None:
        data["sensor"]["adc_bits"] = bits
    u0 = loop.operating_input_V()
    data["dac"] = {"min_V": u0 + low, "max_V": u0 + high, "bits": bits}
    return scenario_from_dict(data, source=f"{OWNER} ({loop.rig.name})", rig=loop.rig)


def twin_step(loop, controller, prefilter=None):
    """Step metrics of ``controller`` on the twin of ``loop``.

    Returns
    -------
    dict
        ``settling_time_s`` (2 % band of the step, from the step; None if not settled), ``overshoot_pct``,
        ``steady_state_error`` (|z0 + step - final gap| / |step|, the final gap the mean of the run's last 5 %), ``peak_voltage_per_mm_V`` (peak |u| per mm of step),
        ``peak_coil_voltage_V``, ``driver_saturation_s``, ``levitated``, and ``result`` (the SimulationResult).
    """
    with warnings.catch_warnings():  # designs on the sampled loop break the continuous-design sampling rule freely
        warnings.simplefilter("ignore", SamplingRuleWarning)
        result = simulate(twin_step_scenario(loop, controller, prefilter))
    return judged_metrics(loop, result)


def judged_metrics(loop, result):
    """:func:`twin_step`'s dict of a twin run (a SimulationResult) of ``loop``'s step."""
    m = result.metrics
    # against the commanded gap (the twin's own static error is against the reference after the prefilter,
    # which a reference filter with slow modes has not finished shaping)
    static = None if m.static_error_m is None else abs(loop.gap_m + loop.step_m - m.final_gap_m) / abs(loop.step_m)
    return {"settling_time_s": m.settling_time_2pct_s if m.levitated else None,
            "overshoot_pct": m.overshoot_pct if m.levitated else None, "steady_state_error": static,
            "peak_voltage_per_mm_V": m.peak_control_V / abs(loop.step_m * 1e3),
            "peak_coil_voltage_V": m.peak_coil_voltage_V, "driver_saturation_s": m.driver_saturation_s,
            "levitated": m.levitated, "result": result}


def twin_judge(loop):
    """A ``judge`` for :func:`~maglab.design.auto.auto_design`: each design's step on the twin of ``loop``
    (a :class:`TwinLoop`); a design the twin refuses (e.g. its linear loop is unstable there) gets undefined
    metrics."""
    def judge(designs):
        out = []
        for design in designs:
            try:
                metrics = twin_step(loop, design.controller, design.prefilter)
            except MaglabError as error:  # the twin refuses it (e.g. an unstable linear loop there)
                out.append({"settling_time_s": None, "overshoot_pct": None, "steady_state_error": None,
                            "refused": str(error)})
                continue
            metrics.pop("result")
            out.append(metrics)
        return out
    return judge
