"""Step metrics of a logged (or twin) gap signal, with ``maglab simulate --json``'s definitions and keys.

The log holds the gap the controller used, not the true gap, so the twin side is measured on the same signal
(its measured gap at the log's times) and both go through :func:`maglab.sim.metrics.compute_metrics`: settling
time for the 2 % and 5 % bands of the step, overshoot in % of the step, the final gap averaged over the last 5 %
of the rows, static error = reference - final gap. Only the keys a log can give are kept (no current, coil
voltage or saturation flags); a gap at or beyond a stop counts as a contact.
"""

import numpy as np

from maglab.sim import kernel as K
from maglab.sim.metrics import compute_metrics

SHARED_KEYS = ("step_time_s", "step_m", "final_gap_m", "static_error_m", "settling_time_2pct_s",
               "settling_time_5pct_s", "overshoot_pct", "peak_gap_deviation_m", "peak_control_V", "rms_control_V",
               "levitated", "reason")


def signal_metrics(time_s, reference_m, gap_m, control_V, setup):
    """The SHARED_KEYS metrics (dict) of a gap signal ``gap_m`` (m) tracking ``reference_m`` with controller
    output ``control_V`` at ``time_s``, for the step of the prepared run ``setup``."""
    record = np.zeros((time_s.size, K.N_RECORD))
    record[:, K.R_T], record[:, K.R_REF], record[:, K.R_Z], record[:, K.R_UCTRL] = time_s, reference_m, gap_m, \
        control_V
    record[:, K.R_CONTACT] = np.where(gap_m <= 0.0, -1.0, np.where(gap_m >= setup.rig.z_max_m, 1.0, 0.0))
    record[:, K.R_ERR_EST] = -1.0
    metrics = compute_metrics(record, setup.period_s, setup.rig.driver.mode == "voltage", setup.step_time_s,
                              setup.step_m).to_dict()
    return {key: metrics[key] for key in SHARED_KEYS}
