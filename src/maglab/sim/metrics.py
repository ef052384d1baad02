"""Metrics of one twin run, computed on the true gap (not the measurement).

Step metrics refer to the last change of the reference (time ``step_time_s``, size ``step_m``):
``final_gap_m`` is the mean gap over the last 5 % of the run; the settling time is the last time, after the step,
that ``|z - final_gap| > band * |step|`` (reported for the 2 % and 5 % bands; None if the run ends outside
the band); overshoot ``100 * max((z - final) * sign(step)) / |step|`` (>= 0); static error ``r_final - final_gap``.
With a step-doubling tolerance, ``integration_error_estimate_m`` is the largest per-interval estimate (else None).
"""

from dataclasses import asdict, dataclass

import numpy as np

from maglab.lti.trajectory import trajectory_metrics
from maglab.sim import kernel as K

FINAL_WINDOW = 0.05  # fraction of the run averaged for the final value


@dataclass(frozen=True)
class SimulationMetrics:
    """Summary numbers of a run (SI units; None when not applicable)."""

    step_time_s: float
    step_m: float
    final_gap_m: float
    static_error_m: float
    settling_time_2pct_s: object
    settling_time_5pct_s: object
    overshoot_pct: object
    peak_gap_deviation_m: float
    peak_coil_voltage_V: object
    rms_coil_voltage_V: object
    peak_current_A: float
    rms_current_A: float
    peak_control_V: float
    rms_control_V: float
    driver_saturation_s: float
    dac_saturation_s: float
    adc_clipping_s: float
    limiter_active_s: float
    levitated: bool
    hit_stop: object
    first_contact_s: object
    lift_off_s: object
    max_substeps: int
    integration_error_estimate_m: object

    def to_dict(self):
        return asdict(self)


def _contacts(t, contact):
    """(levitated, hit_stop, first_contact_s, lift_off_s) from the per-sample contact codes."""
    in_flight = np.flatnonzero(contact == 0)
    if in_flight.size == 0:
        stop = "support" if contact[0] > 0 else "magnet"
        return False, stop, float(t[0]), None
    first_flight = in_flight[0]
    lift_off = float(t[first_flight]) if first_flight > 0 else None
    later = np.flatnonzero(contact[first_flight:] != 0)
    if later.size == 0:
        return True, None, None, lift_off
    k = first_flight + later[0]
    return False, ("support" if contact[k] > 0 else "magnet"), float(t[k]), lift_off


def compute_metrics(record, period_s, voltage_driver=True, step_time_s=0.0, step_m=0.0):
    """:class:`SimulationMetrics` from a run's record (see :mod:`maglab.sim.kernel` R_* columns).

    ``step_time_s`` and ``step_m``: the last change of the reference *command* (before any prefilter), from the
    scenario; settling and overshoot are measured from it, relative to ``|step_m|``.
    """
    t, r, z = record[:, K.R_T], record[:, K.R_REF], record[:, K.R_Z]
    t_step, step = float(step_time_s), float(step_m)
    n_final = max(1, int(round(FINAL_WINDOW * t.size)))
    final = float(np.mean(z[-n_final:]))
    if step != 0.0:
        two, five = (trajectory_metrics(t, z, step, final, band, t_step) for band in (0.02, 0.05))
        settle2, settle5, overshoot = two.settling_time_s, five.settling_time_s, two.overshoot_pct
    else:
        settle2 = settle5 = overshoot = None
    out = record[:, K.R_DRV_OUT]
    current, control = record[:, K.R_I], record[:, K.R_UCTRL]
    levitated, stop, first_contact, lift_off = _contacts(t, record[:, K.R_CONTACT])
    estimates = record[:, K.R_ERR_EST]

    def duration(column):
        return float(np.sum(record[:, column] > 0.5) * period_s)

    return SimulationMetrics(
        step_time_s=t_step, step_m=step, final_gap_m=final, static_error_m=float(r[-1] - final),
        settling_time_2pct_s=settle2, settling_time_5pct_s=settle5, overshoot_pct=overshoot,
        peak_gap_deviation_m=float(np.max(np.abs(z - r))),
        peak_coil_voltage_V=float(np.max(np.abs(out))) if voltage_driver else None,
        rms_coil_voltage_V=float(np.sqrt(np.mean(out**2))) if voltage_driver else None,
        peak_current_A=float(np.max(np.abs(current))), rms_current_A=float(np.sqrt(np.mean(current**2))),
        peak_control_V=float(np.max(np.abs(control))), rms_control_V=float(np.sqrt(np.mean(control**2))),
        driver_saturation_s=duration(K.R_SAT_DRIVER), dac_saturation_s=duration(K.R_SAT_DAC),
        adc_clipping_s=duration(K.R_SAT_ADC), limiter_active_s=duration(K.R_LIMITER),
        levitated=levitated, hit_stop=stop, first_contact_s=first_contact, lift_off_s=lift_off,
        max_substeps=int(np.max(record[:, K.R_SUBSTEPS])),
        integration_error_estimate_m=float(np.max(estimates)) if np.any(estimates >= 0.0) else None)
