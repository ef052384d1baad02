"""Monte Carlo over the rig's uncertainty: sample N rigs, run them on the batched twin (here, or on Dask), and
summarize: the fraction that lift and hold the ball, settling-time and overshoot percentiles, the worst runs with
their parameters, a sensitivity ranking, and the linear sampled-loop view beside it (docs/robust.md).

Every random number comes from the seed: the rigs from ``numpy.random.default_rng(seed)`` (one column per key),
the sensor noise from the scenario's own seed (one realization, scaled by each run's noise level). The runs do
not depend on how they are chunked or where they are computed.
"""

import time
from dataclasses import dataclass

import numpy as np
import pyarrow.parquet as pq
from scipy.stats import rankdata

from maglab.errors import SimulationError
from maglab.robust.linear import linear_spread
from maglab.robust.uncertainty import overrides_for, sample_values
from maglab.sim import batch as B
from maglab.validate import check_int

PERCENTILES = (50, 90, 99)
WORST_RUNS = 5
CHUNK_RUNS = 2048      # runs per batch (one Dask task, one Parquet row group)
LINEAR_RUNS = 50       # sampled rigs given the linear analysis


@dataclass(frozen=True)
class MonteCarloResult:
    """The sampled parameter values ({key: (runs,)}), the per-run metrics ((runs, N_METRICS), columns
    :data:`maglab.sim.batch.METRIC_NAMES`), the linear view and how it was computed."""

    scenario_name: str
    rig_name: str
    design: str
    seed: int
    duration_s: float
    uncertainty: object
    values: dict
    metrics: np.ndarray
    linear: object
    elapsed_s: float
    where: str

    @property
    def runs(self):
        return self.metrics.shape[0]

    def to_dict(self):
        """The ``maglab robust --json`` record (settling time: 2 % band around the final gap, from the step)."""
        m = self.metrics
        held = m[:, B.M_HELD] > 0.5
        settling = m[:, B.M_SETTLING_2PCT_S]
        return {
            "scenario": self.scenario_name, "rig": self.rig_name, "design": self.design, "seed": self.seed,
            "duration_s": self.duration_s, "runs": self.runs, "where": self.where,
            "hold_fraction": float(np.mean(held)),
            "levitated_fraction": float(np.mean(m[:, B.M_LEVITATED] > 0.5)),
            "settled_fraction": float(np.mean(np.isfinite(settling))),
            "settling_band": B.SETTLING_BAND,
            "settling_time_s": percentiles(settling),
            "overshoot_pct": percentiles(m[:, B.M_OVERSHOOT_PCT]),
            "static_error_m": percentiles(np.abs(m[:, B.M_STATIC_ERROR_M])),
            "peak_coil_voltage_V": percentiles(m[:, B.M_PEAK_COIL_VOLTAGE_V]),
            "worst": self.worst(),
            "sensitivity": sensitivity(self.values, m),
            "linear": self.linear.to_dict(),
            "uncertainty": self.uncertainty.to_dict(), "uncertainty_source": self.uncertainty.source,
            "uncertainty_not_applied": list(self.uncertainty.not_applied),
            "elapsed_s": self.elapsed_s,
        }

    def worst(self, count=WORST_RUNS):
        """The ``count`` worst runs: those that do not hold first, then the slowest to settle (unsettled first)."""
        m = self.metrics
        settling = np.where(np.isfinite(m[:, B.M_SETTLING_2PCT_S]), m[:, B.M_SETTLING_2PCT_S], np.inf)
        order = np.lexsort((-settling, m[:, B.M_HELD]))[:count]
        return [{"run": int(k), "parameters": {key: float(v[k]) for key, v in self.values.items()},
                 "metrics": run_metrics(m[k])} for k in order]


def run_metrics(row):
    """One metrics row as a dict (None for NaN; held/levitated as bools)."""
    out = {}
    for j, name in enumerate(B.METRIC_NAMES):
        value = float(row[j])
        out[name] = bool(value > 0.5) if j in (B.M_HELD, B.M_LEVITATED) else (None if np.isnan(value) else value)
    return out


def percentiles(values):
    """{p50, p90, p99} of the finite values (None when there are none)."""
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return None
    return {f"p{q}": float(np.percentile(finite, q)) for q in PERCENTILES}


def _rank_correlation(x, y):
    """Spearman's rank correlation of ``x`` and ``y`` (ties averaged); None when either is constant."""
    rx, ry = rankdata(x), rankdata(y)
    if np.ptp(rx) == 0.0 or np.ptp(ry) == 0.0:
        return None
    return float(np.corrcoef(rx, ry)[0, 1])


def sensitivity(values, metrics):
    """Parameters ranked by their effect: Spearman rank correlation of each sampled parameter with the
    settling time (a run that does not settle or hold counts as the slowest) and with holding; sorted by the
    larger magnitude of the two, parameters without spread last."""
    held = metrics[:, B.M_HELD]
    settling = np.where(np.isfinite(metrics[:, B.M_SETTLING_2PCT_S]) & (held > 0.5),
                        metrics[:, B.M_SETTLING_2PCT_S], np.inf)
    rows = []
    for key, column in values.items():
        with_settling, with_hold = _rank_correlation(column, settling), _rank_correlation(column, held)
        effect = max(abs(with_settling or 0.0), abs(with_hold or 0.0))
        rows.append({"parameter": key, "rank_correlation_settling": with_settling,
                     "rank_correlation_hold": with_hold, "effect": effect})
    rows.sort(key=lambda r: -r["effect"])
    return rows


def run_local(setup, overrides, chunk_runs=CHUNK_RUNS, parquet_path=None, values=None):
    """The metrics of every run, computed here in chunks (numba threads over the runs of a chunk); with
    ``parquet_path`` each chunk is also appended to that Parquet file with its parameter ``values``."""
    if parquet_path is not None:
        return B.run_batch_to_parquet(setup, overrides, parquet_path, chunk_runs=chunk_runs, parameters=values)
    chunks = [B.run_batch(setup, overrides.select(start, min(start + chunk_runs, overrides.runs)))
              for start in range(0, overrides.runs, chunk_runs)]
    return np.concatenate(chunks) if chunks else np.zeros((0, B.N_METRICS))


def monte_carlo(setup, uncertainty, samples, seed=0, design="scenario", runner=None, linear_runs=LINEAR_RUNS,
                chunk_runs=CHUNK_RUNS, parquet_path=None):
    """Run ``samples`` sampled rigs of ``setup`` and return a :class:`MonteCarloResult`.

    Parameters
    ----------
    setup : TwinSetup
        The nominal run (scenario, controller, duration), from :func:`maglab.sim.setup.prepare`.
    uncertainty : Uncertainty
        The validated distributions (:func:`maglab.robust.uncertainty.uncertainty_from_table`).
    samples : int
        Number of runs (>= 1).
    seed : int
        Seed of the sampled rigs.
    design : str
        The controller's name, for the record.
    runner : callable, optional
        ``runner(setup, overrides, chunk_runs) -> metrics`` (e.g. :func:`maglab.robust.cluster.dask_runner`);
        default: here, on numba's threads.
    linear_runs : int
        How many of the sampled rigs get the linear sampled-loop analysis (0: none).
    chunk_runs : int
        Runs per batch (and per Dask task).
    parquet_path : str or path-like, optional
        Write the per-run metrics and sampled parameters to this Parquet file (streamed chunk by chunk by the
        local runner; written once gathered from a Dask runner).

    Returns
    -------
    MonteCarloResult
    """
    start = time.perf_counter()
    samples = check_int(samples, "samples", "monte_carlo", SimulationError, minimum=1)
    seed = check_int(seed, "seed", "monte_carlo", SimulationError, minimum=0)
    values = sample_values(uncertainty, samples, seed)
    overrides = overrides_for(setup, values, samples)
    if runner is None:
        metrics, where = run_local(setup, overrides, chunk_runs, parquet_path, values), "local"
    else:
        metrics, where = runner(setup, overrides, chunk_runs), getattr(runner, "where", "custom")
        if parquet_path is not None:
            pq.write_table(B.metrics_table(metrics, parameters=values), parquet_path)
    linear = linear_spread(setup, values, linear_runs)
    return MonteCarloResult(scenario_name=setup.scenario.name, rig_name=setup.rig.name, design=design, seed=seed,
                            duration_s=setup.scenario.duration_s, uncertainty=uncertainty, values=values,
                            metrics=metrics, linear=linear, elapsed_s=time.perf_counter() - start, where=where)
