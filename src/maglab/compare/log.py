"""Step logs from a rig, read and checked for ``maglab compare`` (format: docs/compare.md).

A log is a table with one row per control sample: ``time_s`` (s from the scenario's t = 0), the gap the
controller used (``measured_gap_m`` or ``gap_m``, m; or the sensor's output ``sensor_output_V``, or the
real-time runner's ``sensor_output`` in the sensor's unit, turned into a gap by the rig's calibration), and the
controller's output ``control_V`` (V, added to the equilibrium driver input). Files: a CSV with a header row, a
Parquet file, or a ``maglab run`` log folder (its ``samples-*.parquet`` chunks or ``samples.csv``). Other columns
are ignored. Every problem is one DataError naming the column and the row (rows count from 1 after the header).
"""

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from maglab.errors import DataError
from maglab.rt.log import LOG_COLUMNS, read_log
from maglab.sim.sensors import curve_gap_m

GAP_COLUMNS = ("measured_gap_m", "gap_m")
SENSOR_COLUMNS = ("sensor_output_V", "sensor_output")
GAP_MARGIN_M = 0.001      # a measured gap may lie this far outside the travel (noise, calibration)
PERIOD_RATIO_LIMIT = 100  # a log sampled 100x faster or slower than the scenario has its time in the wrong unit


@dataclass(frozen=True)
class StepLog:
    """A checked log: times (s), the gap the controller used (m), its output (V), and where each came from."""

    source: str
    time_s: np.ndarray
    gap_m: np.ndarray
    control_V: np.ndarray
    gap_column: str

    @property
    def n_rows(self):
        return self.time_s.size


def _read_csv(path):
    try:
        with open(path, newline="") as handle:
            rows = list(csv.reader(handle))
    except (OSError, UnicodeDecodeError) as error:
        raise DataError(f"Cannot read the log '{path}': {getattr(error, 'strerror', None) or error}.") from None
    if not rows:
        raise DataError(f"The log '{path}' is empty (a header row of column names is needed).")
    header = [name.strip() for name in rows[0]]
    columns = {name: [] for name in header}
    for r, row in enumerate(rows[1:], start=1):
        if len(row) != len(header):
            raise DataError(f"The log '{path}': row {r} has {len(row)} fields, the header {len(header)}.")
        for name, text in zip(header, row):
            columns[name].append(text)
    return columns


def _read_parquet(path):
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(path)
    except (OSError, ValueError) as error:   # pyarrow's ArrowInvalid is a ValueError
        raise DataError(f"Cannot read the log '{path}' as Parquet: {error}.") from None
    return {name: table.column(name).to_numpy(zero_copy_only=False) for name in table.column_names}


def read_columns(path):
    """The log's columns (name -> sequence) from a CSV file, a Parquet file or a ``maglab run`` log folder."""
    path = Path(path)
    if path.is_dir():
        if not (path / "samples.csv").exists() and not any(path.glob("samples-*.parquet")):
            raise DataError(f"The folder '{path}' holds no 'maglab run' log (samples-*.parquet or samples.csv).")
        rows = read_log(path)
        return {name: rows[:, j] for j, name in enumerate(LOG_COLUMNS)}
    if not path.is_file():
        raise DataError(f"The log '{path}' does not exist.")
    if path.suffix.lower() == ".parquet":
        return _read_parquet(path)
    if path.suffix.lower() == ".csv":
        return _read_csv(path)
    raise DataError(f"The log '{path}' must be a .csv or .parquet file or a 'maglab run' log folder.")


def _numbers(columns, name, source):
    values = columns[name]
    out = np.empty(len(values))
    for r, value in enumerate(values, start=1):
        try:
            out[r - 1] = float(value)
        except (TypeError, ValueError):
            raise DataError(f"The log '{source}': column '{name}' row {r} is {value!r}, not a number.") from None
        if not math.isfinite(out[r - 1]):
            raise DataError(f"The log '{source}': column '{name}' row {r} is {value!r}; every value must be "
                            f"finite (no NaN).")
    return out


def _first_present(columns, names):
    return next((name for name in names if name in columns), None)


def _check_range(values, name, low, high, source, hint):
    bad = np.flatnonzero((values < low) | (values > high))
    if bad.size:
        raise DataError(f"The log '{source}': column '{name}' row {bad[0] + 1} is {values[bad[0]]:.6g}, outside "
                        f"[{low:.6g}, {high:.6g}] ({hint}).")


def load_step_log(path, setup):
    """Read and check the log at ``path`` against a prepared twin run ``setup`` (maglab.sim.setup.TwinSetup):
    its travel, sensor calibration, ADC range and DAC span give the plausible values of each column.

    Returns
    -------
    StepLog

    Raises
    ------
    DataError
        A missing column, a value that is not a finite number, times that do not increase or are in the wrong
        unit, a gap outside the travel, a sensor output outside the ADC range, a control beyond the DAC span.
    """
    from maglab.sim import kernel as K

    source = str(path)
    columns = read_columns(path)
    if "time_s" not in columns:
        raise DataError(f"The log '{source}' has no 'time_s' column (columns: {', '.join(columns) or 'none'}).")
    if "control_V" not in columns:
        raise DataError(f"The log '{source}' has no 'control_V' column (columns: {', '.join(columns)}).")
    gap_name = _first_present(columns, GAP_COLUMNS)
    sensor_name = _first_present(columns, SENSOR_COLUMNS)
    if gap_name is None and sensor_name is None:
        raise DataError(f"The log '{source}' has no gap column: give one of "
                        f"{', '.join(GAP_COLUMNS + SENSOR_COLUMNS)} (columns: {', '.join(columns)}).")
    t = _numbers(columns, "time_s", source)
    if t.size < 3:
        raise DataError(f"The log '{source}' has {t.size} rows; a step log needs at least 3.")
    steps = np.diff(t)
    bad = np.flatnonzero(steps <= 0.0)
    if bad.size:
        raise DataError(f"The log '{source}': column 'time_s' must increase; row {bad[0] + 2} "
                        f"({t[bad[0] + 1]:.6g} s) does not come after row {bad[0] + 1} ({t[bad[0]]:.6g} s).")
    if t[0] < 0.0:
        raise DataError(f"The log '{source}': column 'time_s' row 1 is {t[0]:.6g} s; times count from the "
                        f"scenario's t = 0, so none is negative.")
    ratio = float(np.median(steps)) / setup.period_s
    if not 1.0 / PERIOD_RATIO_LIMIT < ratio < PERIOD_RATIO_LIMIT:
        raise DataError(f"The log '{source}': column 'time_s' steps by {np.median(steps):.6g} (median), "
                        f"{ratio:.3g} times the scenario's period {setup.period_s:g} s; is it in seconds?")
    rig = setup.rig
    if gap_name is None and (sensor_name == "sensor_output_V" or setup.sensor_unit == "V"):
        volts = _numbers(columns, sensor_name, source)
        low, high = setup.digital[K.D_ADC_LO], setup.digital[K.D_ADC_HI]
        _check_range(volts, sensor_name, low, high, source, "the scenario's ADC range, V")
        c = setup.curve
        gap = np.array([curve_gap_m(v, c.breakpoints_m, c.slopes_V_per_m, c.intercepts_V) for v in volts])
        gap_name = sensor_name
    else:
        gap_name = gap_name or sensor_name
        gap = _numbers(columns, gap_name, source)
    _check_range(gap, gap_name, -GAP_MARGIN_M, rig.z_max_m + GAP_MARGIN_M, source,
                 "the rig's travel in m, with a 1 mm margin")
    control = _numbers(columns, "control_V", source)
    span = float(setup.digital[K.D_DAC_HI] - setup.digital[K.D_DAC_LO])
    _check_range(control, "control_V", -span, span, source, "the DAC's span in V: the controller's output is added "
                 "to the equilibrium driver input")
    return StepLog(source=source, time_s=t, gap_m=gap, control_V=control, gap_column=gap_name)
