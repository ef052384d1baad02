"""``compare_log(log, scenario) -> Comparison``: a rig's step log beside the twin run of the same scenario,
metrics side by side, residuals, and the rig parameters fitted to explain the difference (docs/compare.md)."""

import math
from dataclasses import dataclass

import numpy as np
import tomli_w

from maglab.compare.fit import fit_rig, residuals, twin_signals
from maglab.compare.log import load_step_log
from maglab.compare.metrics import signal_metrics
from maglab.compare.twin import PARAMETERS, nominal_offsets, twin_setup
from maglab.errors import DataError
from maglab.rig import rig_to_dict
from maglab.sim import kernel as K
from maglab.sim.scenario import Scenario, load_scenario

FIT_NAMES = {"delay": "delay_samples", "mass": "mass_ratio", "resistance": "resistance_ratio",
             "sensor_gain": "sensor_gain"}


@dataclass(frozen=True)
class Comparison:
    """The log against the twin: both metric sets (SHARED_KEYS), the residual RMS against the nominal twin and
    against the fitted one, the fit, and the aligned series for the figure (name -> array at the log's times)."""

    scenario_name: str
    rig: object              # the rig the twin ran (maglab.rig.Rig)
    sensor_kind: str         # the scenario's sensor kind ("rig": the rig's own calibration)
    log: object              # maglab.compare.log.StepLog
    period_s: float
    metrics_log: dict
    metrics_twin: dict
    residual_rms_gap_m: float
    residual_rms_control_V: float
    fit: object              # maglab.compare.fit.RigFit
    fitted: dict             # the fitted parameters in rig units: name -> (value, sigma, unit)
    series: dict

    def to_dict(self):
        """Plain data (``maglab compare --json``, without ``fragment``, which the command adds)."""
        return {"scenario": self.scenario_name, "rig": self.rig.name, "log": self.log.source,
                "rows": self.log.n_rows, "gap_column": self.log.gap_column,
                "metrics": {"log": self.metrics_log, "twin": self.metrics_twin},
                "residual_rms": {"gap_m": self.residual_rms_gap_m, "control_V": self.residual_rms_control_V},
                "fitted_residual_rms": {"gap_m": self.fit.residual_rms_gap_m,
                                        "control_V": self.fit.residual_rms_control_V},
                "fitted": [{"name": name, "value": value, "sigma": sigma, "unit": unit}
                           for name, (value, sigma, unit) in self.fitted.items()],
                "fit": self.fit.to_dict()}


def fit_names(requested, setup):
    """The RigOffsets fields to fit: ``requested`` (names of FIT_NAMES; None = every one that applies) less those
    the rig cannot have (a coil resistance without a voltage driver, a sensor gain without a volt sensor)."""
    applicable = ["delay_samples", "mass_ratio"]
    if setup.rig.driver.mode == "voltage":
        applicable.append("resistance_ratio")
    if setup.sensor_unit == "V" and not setup.digital[K.D_COAXIAL]:
        applicable.append("sensor_gain")
    if requested is None:
        return applicable
    names = []
    for name in requested:
        if name not in FIT_NAMES:
            raise DataError(f"The 'fit' parameter of maglab compare must name some of {', '.join(FIT_NAMES)}. "
                            f"Got {name!r} instead.")
        if FIT_NAMES[name] not in applicable:
            raise DataError(f"The 'fit' parameter of maglab compare: '{name}' does not apply to rig "
                            f"'{setup.rig.name}' in this scenario (a coil resistance needs a voltage driver, a "
                            f"sensor gain a sensor in volts).")
        names.append(FIT_NAMES[name])
    return [n for n in PARAMETERS if n in names]


def _in_rig_units(fit, setup):
    """The fitted offsets as rig values: delay (samples and s), mass (kg), coil resistance (ohm), sensor gain."""
    out = {}
    for p in fit.parameters:
        if p.name == "delay_samples":
            out["delay_samples"] = (p.value, p.sigma, "samples")
            out["delay_s"] = (p.value * setup.period_s, p.sigma * setup.period_s, "s")
        elif p.name == "mass_ratio":
            out["mass_kg"] = (p.value * setup.rig.mass_kg, p.sigma * setup.rig.mass_kg, "kg")
        elif p.name == "resistance_ratio":
            R = setup.rig.coil_resistance_ohm
            out["coil_resistance_ohm"] = (p.value * R, p.sigma * R, "ohm")
        else:
            out["sensor_gain"] = (p.value, p.sigma, "1")
    return out


def compare_log(log_path, scenario, rig=None, fit=None):
    """Compare the step log at ``log_path`` with the twin run of ``scenario`` and fit the rig to it.

    Parameters
    ----------
    log_path : path
        A CSV or Parquet step log or a ``maglab run`` log folder (format: :mod:`maglab.compare.log`).
    scenario : Scenario, str or path
        The scenario the rig ran (a bundled name or a TOML path); the twin runs it over the log's span.
    rig : maglab.rig.Rig, optional
        Replaces the scenario's rig.
    fit : list of str, optional
        What to fit, among FIT_NAMES (default: every one that applies).

    Returns
    -------
    Comparison

    Raises
    ------
    DataError
        A log that is malformed or does not fit the scenario (see :func:`maglab.compare.log.load_step_log`).
    ScenarioError
        An unknown or invalid scenario.
    """
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    first = twin_setup(scenario, scenario.duration_s, rig=rig)
    log = load_step_log(log_path, first)
    span_s = float(log.time_s[-1])
    if span_s < 2.0 * first.period_s:
        raise DataError(f"The log '{log.source}' ends at {span_s:g} s, before two of the scenario's periods "
                        f"({first.period_s:g} s).")
    quantized = twin_setup(scenario, span_s + first.period_s, rig=rig)
    model = twin_setup(scenario, span_s + first.period_s, rig=rig, noise_rms=0.0, quantized=False)
    names = fit_names(fit, quantized)
    start = nominal_offsets(quantized)
    gap, control, reference = twin_signals(quantized, start, log.time_s)
    gap_res, control_res = residuals(quantized, log, start)
    rig_fit = fit_rig(model, quantized, log, names, start)
    fitted_gap, fitted_control, _ = twin_signals(model, rig_fit.offsets, log.time_s)
    series = {"time_s": log.time_s, "reference_m": reference, "log_gap_m": log.gap_m, "twin_gap_m": gap,
              "fitted_gap_m": fitted_gap, "log_control_V": log.control_V, "twin_control_V": control,
              "fitted_control_V": fitted_control}
    return Comparison(
        scenario_name=scenario.name, rig=quantized.rig, sensor_kind=quantized.sensor_kind, log=log, period_s=quantized.period_s,
        metrics_log=signal_metrics(log.time_s, reference, log.gap_m, log.control_V, quantized),
        metrics_twin=signal_metrics(log.time_s, reference, gap, control, quantized),
        residual_rms_gap_m=float(np.sqrt(np.mean(gap_res**2))),
        residual_rms_control_V=float(np.sqrt(np.mean(control_res**2))), fit=rig_fit,
        fitted=_in_rig_units(rig_fit, quantized), series=series)


def _pm(value, sigma, digits=4):
    return f"{value:.{digits}g} +- {sigma:.2g}"


def fragment_toml(comparison):
    """The fitted rig values as a rig TOML fragment (tables of a rig file, [sources] saying where they come
    from); the loop delay, which a rig file does not hold, is a comment naming the scenario key to set. A fitted
    sensor gain is written as the rig's [sensor] table (whole) with the gain applied to its calibration, when
    the scenario uses the rig's own sensor."""
    f = comparison.fitted
    note = f"fitted by maglab compare to {comparison.log.source} (scenario {comparison.scenario_name})"
    tables, sources = {}, {}
    if "mass_kg" in f:
        tables["ball"] = {"mass_kg": f["mass_kg"][0]}
        sources["ball.mass_kg"] = f"{note}: {_pm(*f['mass_kg'][:2])} kg"
    if "coil_resistance_ohm" in f:
        tables["coil"] = {"resistance_ohm": f["coil_resistance_ohm"][0]}
        sources["coil.resistance_ohm"] = f"{note}: {_pm(*f['coil_resistance_ohm'][:2])} ohm"
    lines = [f"# Rig parameters {note}.",
             "# Merge these tables into the rig file (the [sensor] table replaces the whole table)."]
    if "sensor_gain" in f and comparison.sensor_kind == "rig":
        gain = f["sensor_gain"][0]
        sensor = rig_to_dict(comparison.rig)["sensor"]
        sensor["slopes_V_per_m"] = [gain * v for v in sensor["slopes_V_per_m"]]
        sensor["intercepts_V"] = [gain * v for v in sensor["intercepts_V"]]
        tables["sensor"] = sensor
        sources["sensor.slopes_V_per_m"] = sources["sensor.intercepts_V"] = \
            f"{note}: the calibration times the fitted gain {_pm(*f['sensor_gain'][:2])}"
    if "delay_samples" in f:
        d, s, _ = f["delay_samples"]
        lines.append(f"# Loop delay: {_pm(d, s, 3)} samples ({_pm(f['delay_s'][0], f['delay_s'][1], 3)} s); a rig "
                     f"file has no delay: set the scenario's [sensor] delay_samples = {max(0, math.floor(d + 0.5))}.")
    if sources:
        tables["sources"] = sources
    return "\n".join(lines) + "\n\n" + tomli_w.dumps(tables)
