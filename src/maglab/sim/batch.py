"""The batched twin: one prepared :class:`~maglab.sim.setup.TwinSetup`, many runs with per-run overrides of the
rig's parameters, in one compiled loop (numba, parallel over runs), returning per-run metrics only.

Each run is the twin's own sample loop (the same :func:`maglab.sim.kernel.digital_step`,
:func:`~maglab.sim.kernel.driver_output` and :func:`~maglab.sim.kernel.controlled_interval`, in the order of
:func:`~maglab.sim.kernel.run_loop`) on an overridden kernel parameter vector, with three additions a single run
does not need:

- the moving mass is the scenario's per-sample mass plus ``mass_kg - rig.mass_kg`` (added masses still act);
- the analog sensor reads ``gain * curve(z) + offset`` while the controller inverts the *nominal* curve (a
  calibration error), and the noise is ``noise_rms`` times the run's standard-normal sequence;
- the loop delay (samples) is per run.

What the controller knows stays nominal: the equilibrium driver input ``u0`` it adds to its output, the start
state (the nominal equilibrium, or the support) and the inverse calibration. Only three per-sample series are
kept per run (gap, driver output, contact code) while it runs; the metrics follow the definitions of
:mod:`maglab.sim.metrics` (settling time in the 2 % band around the final gap, from the last reference change).
"""

from dataclasses import dataclass

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from numba import njit, prange

from maglab.errors import SimulationError
from maglab.plant import physics as ph
from maglab.sim import kernel as K
from maglab.sim.metrics import FINAL_WINDOW
from maglab.sim.sensors import curve_output

SETTLING_BAND = 0.02
# Columns of the per-run metrics array (NaN where a metric does not apply, as None in SimulationMetrics).
(M_HELD, M_LEVITATED, M_SETTLING_2PCT_S, M_OVERSHOOT_PCT, M_STATIC_ERROR_M, M_PEAK_COIL_VOLTAGE_V,
 M_FINAL_GAP_M) = range(7)
METRIC_NAMES = ("held", "levitated", "settling_time_2pct_s", "overshoot_pct", "static_error_m",
                "peak_coil_voltage_V", "final_gap_m")
N_METRICS = len(METRIC_NAMES)


@dataclass(frozen=True)
class RunOverrides:
    """Per-run values for a batch of ``runs`` runs (arrays of length ``runs``; ``params`` is (runs, N_PARAMS)).

    ``params``: the kernel parameter vector (:mod:`maglab.sim.kernel` P_*, starting with the plant's
    :mod:`maglab.plant.physics` Q_*: coil resistance, driver gain/offset, force-law constants, ...);
    ``mass_kg``: the ball's mass (kg); ``sensor_gain`` (-) and ``sensor_offset`` (sensor unit: V or m): the analog
    sensor reads ``gain * curve(z) + offset``; ``noise_rms``: sensor noise (sensor unit); ``delay_samples``: the
    measurement delay (samples, integer >= 0).
    """

    params: np.ndarray
    mass_kg: np.ndarray
    sensor_gain: np.ndarray
    sensor_offset: np.ndarray
    noise_rms: np.ndarray
    delay_samples: np.ndarray

    @property
    def runs(self):
        return self.mass_kg.size

    def select(self, start, stop):
        """The runs ``start:stop`` as a new RunOverrides."""
        return RunOverrides(*(getattr(self, name)[start:stop] for name in OVERRIDE_FIELDS))


OVERRIDE_FIELDS = ("params", "mass_kg", "sensor_gain", "sensor_offset", "noise_rms", "delay_samples")


def nominal_overrides(setup, runs=1):
    """``runs`` copies of the setup's own values (the nominal rig, no calibration error)."""
    noise_rms = scenario_noise_rms(setup)
    return RunOverrides(params=np.tile(setup.params, (runs, 1)), mass_kg=np.full(runs, setup.rig.mass_kg),
                        sensor_gain=np.ones(runs), sensor_offset=np.zeros(runs), noise_rms=np.full(runs, noise_rms),
                        delay_samples=np.full(runs, setup.delay_samples, dtype=np.int64))


def scenario_noise_rms(setup):
    """The scenario's sensor noise level (sensor unit), as prepare() applied it."""
    table = setup.scenario.sensor
    return float(table.get("noise_rms_V" if setup.sensor_unit == "V" else "noise_rms_m", 0.0))


def scenario_unit_noise(setup):
    """The scenario's standard-normal noise sequence (n, 2): the one :func:`~maglab.sim.setup.prepare` scales."""
    return np.random.default_rng(setup.scenario.seed).standard_normal((setup.n_samples, 2))


def _check(setup, overrides):
    if not setup.compiled:
        raise SimulationError(f"The batched twin needs a compiled force law; rig '{setup.rig.name}' uses "
                              f"'{setup.rig.magnet.name}'.")
    if overrides.params.shape != (overrides.runs, K.N_PARAMS):
        raise SimulationError(f"The 'params' overrides of the batched twin must be ({overrides.runs}, "
                              f"{K.N_PARAMS}). Got {overrides.params.shape} instead.")
    for name in OVERRIDE_FIELDS[1:]:
        if getattr(overrides, name).shape != (overrides.runs,):
            raise SimulationError(f"The '{name}' overrides of the batched twin must have {overrides.runs} values.")
    if np.any(overrides.mass_kg <= 0.0) or np.any(overrides.delay_samples < 0) or np.any(overrides.noise_rms < 0):
        raise SimulationError("The batched twin's overrides need mass_kg > 0, delay_samples >= 0, noise_rms >= 0.")


def run_batch(setup, overrides, unit_noise=None, parallel=True):
    """Run ``overrides.runs`` twin runs of ``setup`` and return their metrics.

    Parameters
    ----------
    setup : TwinSetup
        A prepared run (:func:`maglab.sim.setup.prepare`) with a compiled force law and fixed substeps or a
        step-doubling tolerance (as the setup says).
    overrides : RunOverrides
        Per-run rig values.
    unit_noise : ndarray, optional
        Standard-normal sensor noise, (n, 2) shared by every run or (runs, n, 2) one per run; scaled by each run's
        ``noise_rms``. Default: the scenario's own sequence (:func:`scenario_unit_noise`), as ``simulate()`` uses.
    parallel : bool
        Spread the runs over numba's threads (False: one thread, e.g. inside a Dask worker's task).

    Returns
    -------
    ndarray
        (runs, N_METRICS) float64, columns METRIC_NAMES (held and levitated as 0/1; NaN where a metric does not
        apply: no step metrics for a run that ends on a stop, no coil voltage with a current driver).
    """
    _check(setup, overrides)
    if unit_noise is None:
        unit_noise = scenario_unit_noise(setup)
    unit_noise = np.asarray(unit_noise, float)
    if unit_noise.ndim == 2:
        unit_noise = unit_noise[np.newaxis]
    if unit_noise.shape[1:] != (setup.n_samples, 2) or unit_noise.shape[0] not in (1, overrides.runs):
        raise SimulationError(f"The 'unit_noise' of the batched twin must be (n, 2) or (runs, n, 2) with n = "
                              f"{setup.n_samples}. Got {unit_noise.shape} instead.")
    b, a, low, high = setup.sections
    c = setup.curve
    n = setup.n_samples
    step_valid = setup.step_m != 0.0 and setup.step_time_s <= (n - 1) * setup.period_s
    n_final = max(1, int(round(FINAL_WINDOW * n)))
    step_valid = step_valid and setup.step_time_s <= (n - n_final) * setup.period_s
    out = np.zeros((overrides.runs, N_METRICS))
    kernel = _batch_parallel if parallel else _batch_serial
    kernel(setup.x0, setup.reference_m, setup.force_N, setup.mass_kg, setup.rig.mass_kg, unit_noise,
           overrides.params, overrides.mass_kg, overrides.sensor_gain, overrides.sensor_offset, overrides.noise_rms,
           overrides.delay_samples.astype(np.int64), setup.digital, c.breakpoints_m, c.slopes_V_per_m,
           c.intercepts_V, b, a, low, high, setup.period_s, setup.n_substeps, setup.tolerance_m,
           setup.step_time_s, setup.step_m, step_valid, n_final, setup.rig.driver.mode == "voltage", out)
    return out


@njit(cache=True, error_model="numpy")
def _run_one(x, reference_m, force_N, mass_kg, mass_delta_kg, noise, p, dig, bp, slopes, intercepts, true_slopes,
             true_intercepts, b, a, low, high, period_s, n_sub, tol_m, delay_samples, z_out, drive_out, contact_out):
    """One run in the order of :func:`maglab.sim.kernel.run_loop`, keeping gap, driver output and contact."""
    n = reference_m.size
    cstate = np.zeros((b.shape[0], 2))
    delay_buf = np.zeros(delay_samples + 1)
    coarse = np.zeros(x.size)
    fine = np.zeros(x.size)
    rec = np.zeros(K.N_RECORD)
    for k in range(n):
        t = k * period_s
        if p[K.P_SENS_WB] <= 0.0:
            x[4] = curve_output(x[0], bp, true_slopes, true_intercepts)
        u_held = K.digital_step(k, x, reference_m, noise, dig, bp, slopes, intercepts, b, a, low, high, cstate,
                                delay_buf, rec)
        out, _ = K.driver_output(x, u_held, t, p)
        if ph.is_static_current(p):
            x[2] = out
        z_out[k] = x[0]
        drive_out[k] = out
        at_stop = -1 if x[0] <= 0.0 else (1 if x[0] >= p[K.P_ZMAX] else 0)
        touched, _, _ = K.controlled_interval(t, x, u_held, force_N[k], mass_kg[k] + mass_delta_kg, period_s, n_sub,
                                              tol_m, p, bp, true_slopes, true_intercepts, coarse, fine)
        contact_out[k] = touched if touched != 0 else at_stop


@njit(cache=True, error_model="numpy")
def _numpy_sum(a, start, n):
    """``a[start:start + n].sum()`` in NumPy's pairwise order (8 partial sums in blocks of up to 128 values,
    halves beyond: numpy's ``pairwise_sum``), so a mean here equals ``np.mean`` of the twin's record bit for bit."""
    if n < 8:
        total = 0.0
        for k in range(start, start + n):
            total += a[k]
        return total
    if n <= 128:
        partial = a[start:start + 8].copy()
        k = 8
        while k < n - n % 8:
            for j in range(8):
                partial[j] += a[start + k + j]
            k += 8
        total = ((partial[0] + partial[1]) + (partial[2] + partial[3])) + \
            ((partial[4] + partial[5]) + (partial[6] + partial[7]))
        for rest in range(k, n):
            total += a[start + rest]
        return total
    half = n // 2
    half -= half % 8
    return _numpy_sum(a, start, half) + _numpy_sum(a, start + half, n - half)


@njit(cache=True, error_model="numpy")
def _run_metrics(z, drive, contact, reference_end_m, period_s, step_time_s, step_m, step_valid, n_final, voltage,
                 row):
    """The metrics of one run into ``row`` (definitions of :mod:`maglab.sim.metrics`, 2 % band)."""
    n = z.size
    final = _numpy_sum(z, n - n_final, n_final) / n_final
    first_flight = -1
    for k in range(n):
        if contact[k] == 0:
            first_flight = k
            break
    held = first_flight >= 0
    if held:
        for k in range(first_flight, n):
            if contact[k] != 0:
                held = False
                break
    levitated = contact[n - 1] == 0
    row[M_HELD] = 1.0 if held else 0.0
    row[M_LEVITATED] = 1.0 if levitated else 0.0
    row[M_FINAL_GAP_M] = final
    row[M_STATIC_ERROR_M] = reference_end_m - final if levitated else np.nan
    peak = 0.0
    for k in range(n):
        peak = max(peak, abs(drive[k]))
    row[M_PEAK_COIL_VOLTAGE_V] = peak if voltage else np.nan
    row[M_SETTLING_2PCT_S] = np.nan
    row[M_OVERSHOOT_PCT] = np.nan
    if not (step_valid and levitated):
        return
    size = abs(step_m)
    sign = 1.0 if step_m > 0.0 else -1.0
    threshold = step_time_s - 1e-12 * max(abs(step_time_s), 1.0)
    last_outside = -1
    beyond = -np.inf
    for k in range(n):
        if k * period_s >= threshold:
            if abs(z[k] - final) - SETTLING_BAND * size > 0.0:
                last_outside = k
            beyond = max(beyond, (z[k] - final) * sign)
    if last_outside < 0:
        row[M_SETTLING_2PCT_S] = 0.0
    elif last_outside < n - 1:
        k = last_outside
        e0 = abs(z[k] - final) - SETTLING_BAND * size
        e1 = abs(z[k + 1] - final) - SETTLING_BAND * size
        t0, t1 = k * period_s, (k + 1) * period_s
        row[M_SETTLING_2PCT_S] = t0 + e0 / (e0 - e1) * (t1 - t0) - step_time_s
    row[M_OVERSHOOT_PCT] = max(0.0, beyond) * 100.0 / size


def _batch(x0, reference_m, force_N, mass_kg, nominal_mass_kg, unit_noise, params, run_mass_kg, sensor_gain,
           sensor_offset, noise_rms, delay_samples, dig, bp, slopes, intercepts, b, a, low, high, period_s, n_sub,
           tol_m, step_time_s, step_m, step_valid, n_final, voltage, out):
    n = reference_m.size
    for r in prange(run_mass_kg.size):
        x = x0.copy()
        true_slopes = slopes * sensor_gain[r]
        true_intercepts = intercepts * sensor_gain[r] + sensor_offset[r]
        x[4] = curve_output(x[0], bp, true_slopes, true_intercepts)
        source = np.int64(r) if unit_noise.shape[0] > 1 else np.int64(0)
        noise = unit_noise[source] * noise_rms[r]
        z = np.empty(n)
        drive = np.empty(n)
        contact = np.empty(n, dtype=np.int64)
        _run_one(x, reference_m, force_N, mass_kg, run_mass_kg[r] - nominal_mass_kg, noise, params[r], dig, bp,
                 slopes, intercepts, true_slopes, true_intercepts, b, a, low, high, period_s, n_sub, tol_m,
                 delay_samples[r], z, drive, contact)
        _run_metrics(z, drive, contact, reference_m[n - 1], period_s, step_time_s, step_m, step_valid, n_final,
                     voltage, out[r])


_batch_parallel = njit(cache=True, parallel=True, error_model="numpy")(_batch)
_batch_serial = njit(cache=True, error_model="numpy")(_batch)


def metrics_table(metrics, first_run=0, parameters=None):
    """A pyarrow Table of per-run metrics (columns METRIC_NAMES, ``run`` index from ``first_run``), with the
    sampled parameter values beside them when ``parameters`` ({name: array}) is given."""
    columns = {"run": np.arange(first_run, first_run + metrics.shape[0])}
    columns |= {name: metrics[:, j] for j, name in enumerate(METRIC_NAMES)}
    columns["held"] = metrics[:, M_HELD] > 0.5
    columns["levitated"] = metrics[:, M_LEVITATED] > 0.5
    if parameters:
        columns |= {name: np.asarray(values) for name, values in parameters.items()}
    return pa.table(columns)


def run_batch_to_parquet(setup, overrides, path, chunk_runs=4096, unit_noise=None, parameters=None):
    """Run the batch in chunks of ``chunk_runs`` and append each chunk's metrics to the Parquet file ``path``
    (no run's time series is kept, only its metrics); returns the metrics of every run, as :func:`run_batch`.

    ``parameters`` ({name: array of length runs}) are written beside the metrics; ``unit_noise`` as in
    :func:`run_batch` ((runs, n, 2) arrays are sliced per chunk)."""
    writer = None
    chunks = []
    try:
        for start in range(0, overrides.runs, chunk_runs):
            stop = min(start + chunk_runs, overrides.runs)
            noise = unit_noise
            if noise is not None and np.ndim(noise) == 3:
                noise = noise[start:stop]
            metrics = run_batch(setup, overrides.select(start, stop), unit_noise=noise)
            chunks.append(metrics)
            chunk_parameters = None if parameters is None else {k: np.asarray(v)[start:stop]
                                                                for k, v in parameters.items()}
            table = metrics_table(metrics, first_run=start, parameters=chunk_parameters)
            if writer is None:
                writer = pq.ParquetWriter(path, table.schema)
            writer.write_table(table)
    finally:
        if writer is not None:
            writer.close()
    return np.concatenate(chunks) if chunks else np.zeros((0, N_METRICS))
