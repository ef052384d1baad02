"""A run of a scenario on a backend: from a :class:`~maglab.sim.scenario.Scenario` to the loop's parts, the run,
and its result (the ``maglab run --json`` object).

The scenario is resolved by :func:`maglab.sim.setup.prepare` (controller discretized with the scenario's method,
reference, sensor calibration, ADC/DAC, disturbances, noise), so the run follows the offline twin's conventions:
the controller acts on e = r - z_measured (m) and its output is added to the equilibrium driver input u0.
"""

import dataclasses
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from maglab.discrete import DifferenceEquationRunner
from maglab.rt.backends import DryBackend
from maglab.rt.clock import FakeClock, MonotonicClock
from maglab.rt.emulator import EmulatorBackend
from maglab.rt.errors import RealTimeError
from maglab.rt.faults import HOST_KINDS, parse_fault
from maglab.rt.log import COLUMN, RunLog, read_log
from maglab.rt.runner import ControlLaw, Loop, RunOptions, stop_on_signals, timing_statistics
from maglab.rt.serial_backend import serial_parts
from maglab.rt.softstart import SoftStart, run_reference, support_hold_input_V
from maglab.rt.supervisor import SafetyLimits, Supervisor
from maglab.rt.twin import TwinConfig
from maglab.sim import kernel as K
from maglab.sim.metrics import compute_metrics
from maglab.sim.setup import prepare

BACKENDS = ("dry", "emulator", "serial")
SUPPORT_SOFT_START = SoftStart(lift_off_s=2.0, landing_s=2.0)   # a run that starts on the support, by default
GAP_MARGIN_M = 0.001          # the measured gap may lie this far outside the travel before 'range' trips
TRACKING_MARGIN_M = 0.003     # beyond the largest reference change
STUCK_ADC_CODES = 1.5         # a reading within this many ADC codes of where it was has not moved
STUCK_EXPECTED_M = 1e-4       # ... although the commands should have moved the ball this far (see the docs)


@dataclass(frozen=True)
class RunPlan:
    """The parts of one run, built from a scenario (see :func:`plan_run`)."""

    setup: object             # maglab.sim.setup.TwinSetup
    twin: TwinConfig
    limits: SafetyLimits
    options: RunOptions
    soft_start: SoftStart
    reference_m: np.ndarray   # per cycle: the scenario's, with the lift-off blend and the landing appended
    preload_V: float | None   # the controller's pre-load (its output at the first cycle), None: from rest


def safe_command_V(rig, dac):
    """The driver input that gives zero coil voltage (or current), inside the DAC range ``dac`` (low, high)."""
    return min(max(float(rig.driver.input_for(0.0)), dac[0]), dac[1])


def adc_code_m(setup):
    """The gap (m) one ADC code spans at the operating point (0 without quantization)."""
    low, high, bits = (float(setup.digital[j]) for j in (K.D_ADC_LO, K.D_ADC_HI, K.D_ADC_BITS))
    if bits <= 0:
        return 0.0
    lsb = (high - low) / (2.0 ** bits - 1.0)
    if setup.sensor_unit != "V":
        return lsb
    curve = setup.curve
    segment = int(np.searchsorted(curve.breakpoints_m, setup.operating_point.z0_m))
    return lsb / abs(float(curve.slopes_V_per_m[segment]))


def command_response(setup):
    """(|ball acceleration per volt of command| m/s^2/V at steady current, the command-to-current lag s) at the
    operating point, from the plant's Jacobian (no lag with a static current driver)."""
    op = setup.operating_point
    A, B = setup.plant.jacobian(np.array([op.z0_m, 0.0, op.i0_A]), op.driver_input_V)
    if A.shape[0] == 2:
        return abs(float(B[1, 0])), 0.0
    rate = -float(A[2, 2])
    return abs(float(A[1, 2] * B[2, 0]) / rate), 1.0 / rate


def default_limits(setup):
    """SafetyLimits for a prepared scenario (docs/real-time.md lists each default)."""
    rig, period = setup.rig, setup.period_s
    dac = (float(setup.digital[K.D_DAC_LO]), float(setup.digital[K.D_DAC_HI]))
    i0 = setup.operating_point.i0_A
    excursion = float(np.max(np.abs(setup.reference_m - setup.reference_m[0])))
    accel, lag = command_response(setup)
    return SafetyLimits(
        gap_min_m=-GAP_MARGIN_M, gap_max_m=rig.z_max_m + GAP_MARGIN_M, command_min_V=dac[0], command_max_V=dac[1],
        safe_command_V=safe_command_V(rig, dac), max_slew_V_per_s=(dac[1] - dac[0]) / (2.0 * period),
        max_rate_m_per_s=0.5, stuck_cycles=max(20, math.ceil(0.1 / period)),
        stuck_tolerance_m=STUCK_ADC_CODES * adc_code_m(setup),
        stuck_accel_m_per_s2_per_V=accel, stuck_lag_s=lag, stuck_expected_m=STUCK_EXPECTED_M,
        stops_m=(0.0, float(rig.z_max_m)), stale_max_cycles=3, max_age_s=3.0 * period,
        max_tracking_error_m=TRACKING_MARGIN_M + excursion, tracking_cycles=max(5, math.ceil(0.05 / period)),
        continuous_current_A=2.0 * i0, i2t_limit_A2s=2.0 * i0 * i0)


def starts_on_support(setup):
    """True when the scenario's ball starts resting on the support (operating_point.start = "support")."""
    return setup.scenario.operating_point.get("start", "equilibrium") == "support"


def plan_run(scenario, duration_s=None, faults=(), warmup_cycles=100, soft_start=None, limits=None,
             controller=None, twin_clock_ppm=0.0, **loop_options):
    """Resolve ``scenario`` (a Scenario) for a run of ``duration_s`` (default: the scenario's) with ``faults``
    (FaultSpec or 'KIND@TIME_S[:VALUE]' strings). ``soft_start``: a SoftStart (default: SUPPORT_SOFT_START when
    the ball starts on the support, none otherwise); ``limits``: SafetyLimits fields replacing the defaults;
    ``controller``: replaces the scenario's (see :func:`maglab.sim.setup.prepare`); ``twin_clock_ppm``: the twin's
    sample clock error (ppm), a board's crystal rehearsed; ``loop_options`` go to :class:`RunOptions`."""
    if duration_s is not None:
        duration = float(duration_s)
        if not math.isfinite(duration) or duration <= 0.0:
            raise RealTimeError(f"The '--duration' parameter of maglab run must be a float > 0 (s). "
                                f"Got {duration_s!r} instead.")
        scenario = scenario.replace(scenario={"duration_s": duration})
    setup = prepare(scenario, controller=controller)
    if soft_start is None:
        soft_start = SUPPORT_SOFT_START if starts_on_support(setup) else SoftStart()
    specs = tuple(parse_fault(f) if isinstance(f, str) else f for f in faults)
    safety = default_limits(setup)
    if limits:
        known = [f.name for f in dataclasses.fields(SafetyLimits)]
        for name in limits:
            if name not in known:
                raise RealTimeError(f"The 'supervisor.{name}' parameter is not a safety limit; known: "
                                    f"{', '.join(known)}.")
        safety = dataclasses.replace(safety, **limits)
    reference = run_reference(setup.reference_m, setup.period_s, setup.rig.z_max_m, soft_start)
    preload = None if soft_start.lift_off_s == 0.0 else \
        support_hold_input_V(setup.plant, setup.rig) - setup.operating_point.driver_input_V
    options = RunOptions(period_s=setup.period_s, n_cycles=reference.size, warmup_cycles=warmup_cycles,
                         host_faults=tuple(s for s in specs if s.kind in HOST_KINDS), **loop_options)
    twin = TwinConfig.from_setup(setup, safety.safe_command_V, faults=tuple(s for s in specs
                                                                          if s.kind not in HOST_KINDS),
                                 silence_timeout_s=options.watchdog_s, clock_ppm=twin_clock_ppm)
    return RunPlan(setup=setup, twin=twin, limits=safety, options=options, soft_start=soft_start,
                   reference_m=reference, preload_V=preload)


def _record(rows, setup):
    """The offline twin's record layout (maglab.sim.kernel R_*) from the logged rows, for compute_metrics."""
    c = COLUMN
    record = np.zeros((rows.shape[0], K.N_RECORD))
    record[:, K.R_T] = rows[:, c["cycle"]] * setup.period_s
    record[:, K.R_REF] = rows[:, c["reference_m"]]
    truth = rows[:, c["true_gap_m"]]
    record[:, K.R_Z] = np.where(np.isfinite(truth), truth, rows[:, c["measured_gap_m"]])
    record[:, K.R_I] = rows[:, c["current_A"]]
    record[:, K.R_DRV_OUT] = rows[:, c["driver_output"]]
    record[:, K.R_U_IN] = rows[:, c["command_V"]]
    record[:, K.R_UCTRL] = np.nan_to_num(rows[:, c["control_V"]])
    record[:, K.R_CONTACT] = rows[:, c["contact"]]
    status = rows[:, c["twin_status"]].astype(int)
    record[:, K.R_SAT_DAC] = (status & 2) > 0
    record[:, K.R_SAT_ADC] = (status & 4) > 0
    drv = setup.rig.driver
    low, high = (drv.output_min_A, drv.output_max_A) if drv.mode == "current" else (drv.output_min_V,
                                                                                     drv.output_max_V)
    out = record[:, K.R_DRV_OUT]
    record[:, K.R_SAT_DRIVER] = (out <= low) | (out >= high)
    record[:, K.R_SUBSTEPS] = setup.n_substeps
    record[:, K.R_ERR_EST] = -1.0
    return record


def execute(plan, backend="dry", log_dir=None, log_format="parquet", clock=None, serial=None):
    """Run ``plan`` on ``backend`` ('dry': fake clock, simulated time; 'emulator': real time, UDP, another
    process; 'serial': a microcontroller, ``serial`` a SerialOptions), logging into ``log_dir`` (default: a new
    folder under ./maglab-runs). Returns the result dict."""
    if backend not in BACKENDS:
        raise RealTimeError(f"The '--backend' parameter of maglab run must be one of {', '.join(BACKENDS)}. "
                            f"Got {backend!r} instead.")
    setup = plan.setup
    if log_dir is None:
        log_dir = Path("maglab-runs") / f"{setup.scenario.name}-{backend}-{time.strftime('%Y%m%d-%H%M%S')}"
    law = ControlLaw(runner=DifferenceEquationRunner(setup.difference_equation), reference_m=plan.reference_m,
                     u0_V=setup.operating_point.driver_input_V,
                     curve=(setup.curve.breakpoints_m, setup.curve.slopes_V_per_m, setup.curve.intercepts_V))
    if plan.preload_V is not None:
        law.runner.preload(plan.preload_V)
    supervisor = Supervisor(plan.limits, setup.period_s)
    if backend == "dry":   # simulated time by default; a MonotonicClock runs the in-process twin in real time
        io, clock = DryBackend(plan.twin), clock or FakeClock()
    elif backend == "serial":
        io, law = serial_parts(plan, serial, law, supervisor)
        clock = clock or MonotonicClock(int(plan.options.spin_us * 1e3))
    else:
        io = EmulatorBackend(plan.twin, plan.options.cpu, plan.options.fifo_priority)
        clock = clock or MonotonicClock(int(plan.options.spin_us * 1e3))
    log = RunLog(log_dir, log_format, process=not clock.simulated)   # real time: the writer off the loop's GIL
    loop = Loop(io, law, supervisor, clock, plan.options, log)
    try:
        with stop_on_signals(loop):
            result = loop.run()
    finally:
        io.close()
        log.close(supervisor.events)
    rows = read_log(log.folder)
    scenario_rows = rows[rows[:, COLUMN["cycle"]] < setup.n_samples]   # the landing is not the scenario's
    metrics = compute_metrics(_record(scenario_rows, setup), setup.period_s, setup.rig.driver.mode == "voltage",
                              setup.step_time_s, setup.step_m) if scenario_rows.shape[0] >= 2 else None
    return {
        "scenario": setup.scenario.name, "rig": setup.rig.name, "backend": backend,
        "duration_s": setup.scenario.duration_s, "timing": timing_statistics(result),
        "faults": [e.to_dict() for e in result.faults], "safe_state": result.safe_state,
        "stopped_by": result.stopped_by, "soft_start": plan.soft_start.to_dict(),
        "cycles_held": result.cycles_held, "log_path": str(log.path), "log_format": log_format,
        "samples_logged": int(rows.shape[0]), "samples_lost": log.lost, "log_error": log.error,
        "backend_health": io.health(), "limits": plan.limits.to_dict(),
        "injected_faults": [f.to_dict() for f in plan.twin.faults + plan.options.host_faults],
        "metrics": None if metrics is None else metrics.to_dict(),
    }
