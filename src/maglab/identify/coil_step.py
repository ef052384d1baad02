"""Coil voltage-step record (Mudry 3.2): i(t) = i_inf (1 - exp(-(t - t_step)/tau)) gives tau, R = U/i_inf, L0 = tau R.

Record it with the ball removed (or far away) so the coil inductance is L0. The exponential is fitted by
nonlinear least squares to the samples from the step time on.
"""

from dataclasses import dataclass, field

import numpy as np

from maglab.errors import DataError
from maglab.identify.csvdata import read_table, require_increasing, require_rows
from maglab.identify.fitting import line_fit, nonlinear_fit, propagate
from maglab.validate import check_positive, check_real

COLUMNS = ("time_s", "current_A")
_OWNER = "maglab identify coil-step"


@dataclass(frozen=True)
class CoilStepResult:
    """Step amplitude, fitted final current and time constant, R and L0, one-sigma uncertainties, residuals."""

    file: str
    step_voltage_V: float
    step_time_s: float
    i_inf_A: float
    tau_s: float
    resistance_ohm: float
    L0_H: float
    uncertainties: dict
    rms_A: float
    n_points: int
    time_s: tuple = field(repr=False)
    current_A: tuple = field(repr=False)
    residuals_A: tuple = field(repr=False)

    def to_dict(self):
        return {"method": "coil-step", "file": self.file,
                "model": "i = i_inf (1 - exp(-(t - t_step)/tau)); R = U/i_inf; L0 = tau R",
                "step_voltage_V": self.step_voltage_V, "step_time_s": self.step_time_s, "i_inf_A": self.i_inf_A,
                "tau_s": self.tau_s, "resistance_ohm": self.resistance_ohm, "L0_H": self.L0_H,
                "uncertainties": dict(self.uncertainties), "rms_A": self.rms_A, "n_points": self.n_points,
                "residuals_A": list(self.residuals_A)}


def _initial_guess(t, i):
    """i_inf from the last fifth of the record; tau from the slope of log(1 - i/i_inf) over the rise."""
    tail = max(1, len(i) // 5)
    i_inf = float(np.mean(i[-tail:]))
    fraction = i / i_inf
    rising = (fraction > 0.05) & (fraction < 0.9)
    if np.count_nonzero(rising) >= 2:
        slope = line_fit(t[rising], np.log(1.0 - fraction[rising])).params[0]
        if slope < 0:
            return i_inf, -1.0 / slope
    return i_inf, (t[-1] - t[0]) / 5.0


def identify_coil_step(path, *, step_voltage_V, step_time_s=0.0):
    """Fit the current rise after a voltage step of ``step_voltage_V`` (V) applied at ``step_time_s`` (s)."""
    U = check_positive(step_voltage_V, "step_voltage_V", _OWNER, DataError)
    t0 = check_real(step_time_s, "step_time_s", _OWNER, DataError)
    table = read_table(path, COLUMNS)
    require_rows(table, 4, "the coil step (2 parameters)")
    require_increasing(table, "time_s")
    after = table.subset(table["time_s"] >= t0)
    require_rows(after, 4, f"the coil step after t_step = {t0:g} s")
    t = after["time_s"] - t0
    i = after["current_A"]
    i_inf0, tau0 = _initial_guess(t, i)
    if not i_inf0 > 0:
        raise DataError(f"{table.name}: the current does not rise after the step (final mean {i_inf0:.4g} A).")

    def model(p):
        return p[0] * (1.0 - np.exp(-t / p[1]))

    def jacobian(p):
        e = np.exp(-t / p[1])
        return np.column_stack([1.0 - e, -p[0] * t * e / p[1] ** 2])

    fit = nonlinear_fit(model, jacobian, i, (i_inf0, tau0))
    i_inf, tau = (float(v) for v in fit.params)
    if not (i_inf > 0 and tau > 0):
        raise DataError(f"{table.name}: the exponential fit gives i_inf = {i_inf:.4g} A, tau = {tau:.4g} s; "
                        "not a first-order rise.")
    (R, L0), cov = propagate(lambda p: [U / p[0], p[1] * U / p[0]], fit.params, fit.cov)
    std = np.sqrt(np.diag(cov))
    return CoilStepResult(
        str(path), U, t0, i_inf, tau, float(R), float(L0),
        {"i_inf_A": float(fit.std[0]), "tau_s": float(fit.std[1]), "resistance_ohm": float(std[0]),
         "L0_H": float(std[1])},
        fit.rms, len(after), tuple(after["time_s"].tolist()), tuple(i.tolist()), tuple(fit.residuals.tolist()))
