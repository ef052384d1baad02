"""The Monte Carlo's runs on a Dask cluster: the prepared run is sent to every worker once, the runs go out in
whole batches (one task per chunk of runs, each on one thread of its worker), and the metrics come back in run
order, so a seed gives the same numbers here and on the local runner (docs/scale.md).
"""

import math
import os

import dask
import numpy as np
from distributed import Client, LocalCluster

from maglab.errors import MaglabError
from maglab.sim import batch as B

LOCAL = "local"
TASKS_PER_WORKER = 4
CONNECT_TIMEOUT_S = 10.0
WORKER_ENV = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}  # a local worker process uses one core


class ClusterError(MaglabError):
    """A Dask scheduler address that cannot be reached or used."""


def _run_chunk(setup, overrides):
    """One task: a batch on one thread (the serial kernel: a task never spreads over its worker's cores)."""
    return B.run_batch(setup, overrides, parallel=False)


class DaskRunner:
    """``runner(setup, overrides, chunk_runs) -> metrics`` on the cluster of ``client`` (see
    :func:`maglab.robust.montecarlo.monte_carlo`)."""

    def __init__(self, client):
        self.client = client
        self.workers = len(client.scheduler_info()["workers"])
        self.where = f"dask {client.scheduler.address} ({self.workers} workers)"

    def __call__(self, setup, overrides, chunk_runs):
        # At most chunk_runs per task, and at least TASKS_PER_WORKER tasks per worker so that all are busy.
        chunk_runs = max(1, min(chunk_runs, math.ceil(overrides.runs / (TASKS_PER_WORKER * max(self.workers, 1)))))
        shared = self.client.scatter(setup, broadcast=True, hash=False)  # a new key: no race with a released one
        chunks = [overrides.select(start, min(start + chunk_runs, overrides.runs))
                  for start in range(0, overrides.runs, chunk_runs)]
        futures = self.client.map(_run_chunk, [shared] * len(chunks), chunks, pure=False)
        results = self.client.gather(futures)
        return np.concatenate(results) if results else np.zeros((0, B.N_METRICS))


def _local_cluster(workers):
    """A LocalCluster of ``workers`` single-threaded processes. WORKER_ENV is set before the processes are spawned
    (a spawned worker imports numba before a Nanny's ``env`` applies), through Dask's pre-spawn environment, which
    writes it into this process's environment too: the values it had are put back once the workers run (numba
    refuses a changed NUMBA_NUM_THREADS here once its threads are up)."""
    saved = {key: os.environ.get(key) for key in WORKER_ENV}
    environ = {**dask.config.get("distributed.nanny.pre-spawn-environ", {}), **WORKER_ENV}
    try:
        with dask.config.set({"distributed.nanny.pre-spawn-environ": environ}):
            return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def connect(address, workers=None, timeout_s=CONNECT_TIMEOUT_S):
    """A Dask ``(client, cluster)``: ``address`` "local" starts an in-process LocalCluster of ``workers``
    single-threaded worker processes (default: the machine's cores; one Dask thread and one numba thread each,
    so N workers use N cores); any other address is a running scheduler (``tcp://host:8786``) reached within
    ``timeout_s`` seconds, cluster None. Close both when done (:func:`close`)."""
    if address == LOCAL:
        cluster = _local_cluster(workers or os.cpu_count() or 1)
        return Client(cluster), cluster
    try:
        return Client(address, timeout=f"{timeout_s}s"), None
    except (OSError, TimeoutError, ValueError) as error:
        raise ClusterError(f"The '--scheduler' parameter of maglab robust names no reachable Dask scheduler. "
                           f"Got {address!r} instead ({error}).") from None


def close(client, cluster):
    """Close a client and the LocalCluster :func:`connect` started (if any)."""
    client.close()
    if cluster is not None:
        cluster.close()
