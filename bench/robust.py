"""Benchmarks of issue 14: the batched twin's throughput as a whole process, and Dask's scaling.

    python bench/robust.py [--samples 100000] [--dask-samples 8000] [--skip-throughput] [--skip-dask]

(a) Throughput: ``maglab robust --scenario default-1khz --duration 1.0 --samples N --linear-samples 0 --out DIR``
    as a child process (Python start, imports, numba cache load, scenario, sampling, N nonlinear twin runs of
    1 s at 1 kHz on numba's threads, robust.json and runs-scenario.parquet written). Prints the wall time, the
    child's CPU time, and nonlinear runs per minute of wall time.
(b) Dask: the same Monte Carlo (default-1khz, 1 s, ``--dask-samples`` runs, tasks of 256 runs) on an in-process
    LocalCluster of 1 worker process and of 2, each worker single-threaded (one Dask thread, NUMBA_NUM_THREADS=1,
    the serial kernel: 1 worker = 1 core), after a warm-up run on each cluster (so the workers have loaded the
    compiled kernel); prints the Monte Carlo's wall time on each, the workers' CPU time, and the ratio; beside
    it the same Monte Carlo in this process on 1 and on 2 numba threads (prange over runs).
Both are wall-clock figures: on a shared machine other processes' load shows in them, so the load average is
printed beside them.
"""

import argparse
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numba
import pyarrow.parquet as pq

from maglab.robust import cluster
from maglab.robust.montecarlo import CHUNK_RUNS, monte_carlo
from maglab.robust.uncertainty import run_uncertainty
from maglab.sim.scenario import load_scenario
from maglab.sim.setup import prepare

SCENARIO = "default-1khz"
DURATION_S = 1.0
DASK_CHUNK_RUNS = 256


def _machine():
    load = os.getloadavg()
    return (f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python "
            f"{platform.python_version()}; load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")


def throughput(samples):
    """Whole-process runs per minute of ``maglab robust`` (see module docstring)."""
    with tempfile.TemporaryDirectory() as out:
        command = [sys.executable, "-m", "maglab", "robust", "--scenario", SCENARIO, "--duration", str(DURATION_S),
                   "--samples", str(samples), "--linear-samples", "0", "--out", out, "--json"]
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
        wall = time.perf_counter() - start
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        rows = pq.read_metadata(Path(out) / "runs-scenario.parquet").num_rows
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    substeps = prepare(load_scenario(SCENARIO).replace(scenario={"duration_s": DURATION_S})).n_substeps
    print(f"(a) {' '.join(command[1:-3])} ... ({substeps} RK4 substeps per sample)")
    print(f"    {rows} runs written; wall {wall:.2f} s, CPU {cpu:.2f} s -> {rows / wall * 60:,.0f} nonlinear runs "
          f"of {DURATION_S:g} s at 1 kHz per minute (target >= 100,000); CPU per run {cpu / rows * 1e3:.3f} ms")


def _worker_cpu_s(client):
    """CPU seconds (user + system) each worker process has used so far, summed over the workers."""
    def cpu():
        usage = resource.getrusage(resource.RUSAGE_SELF)
        return usage.ru_utime + usage.ru_stime
    return sum(client.run(cpu).values())


def _dask_time(setup, uncertainty, samples, workers):
    """(wall s, workers' CPU s, numba threads per worker) of the Monte Carlo on a LocalCluster of ``workers``."""
    client, local_cluster = cluster.connect(cluster.LOCAL, workers=workers)
    try:
        runner = cluster.DaskRunner(client)
        threads = set(client.run(numba.get_num_threads).values())
        monte_carlo(setup, uncertainty, 2 * workers, seed=1, linear_runs=0, chunk_runs=1, runner=runner)
        cpu = _worker_cpu_s(client)
        start = time.perf_counter()
        monte_carlo(setup, uncertainty, samples, seed=0, linear_runs=0, chunk_runs=DASK_CHUNK_RUNS, runner=runner)
        return time.perf_counter() - start, _worker_cpu_s(client) - cpu, threads
    finally:
        cluster.close(client, local_cluster)


def _local_time(setup, uncertainty, samples, threads):
    """Wall time of the same Monte Carlo in this process on ``threads`` numba threads (prange over runs)."""
    numba.set_num_threads(threads)
    try:
        monte_carlo(setup, uncertainty, 2 * threads, seed=1, linear_runs=0)
        start = time.perf_counter()
        monte_carlo(setup, uncertainty, samples, seed=0, linear_runs=0)
        return time.perf_counter() - start
    finally:
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)


def dask_scaling(samples):
    """Wall time of the same Monte Carlo on LocalClusters of 1 and 2 single-threaded workers, and in this process
    on 1 and 2 numba threads."""
    setup = prepare(load_scenario(SCENARIO).replace(scenario={"duration_s": DURATION_S}))
    uncertainty = run_uncertainty(setup)
    (one, one_cpu, one_threads), (two, two_cpu, two_threads) = (_dask_time(setup, uncertainty, samples, w)
                                                               for w in (1, 2))
    print(f"(b) Dask LocalCluster, the same {samples} runs of {DURATION_S:g} s (seed 0) in tasks of "
          f"{DASK_CHUNK_RUNS} runs, workers of 1 Dask thread and {one_threads | two_threads} numba thread(s):")
    print(f"    1 worker {one:.2f} s wall ({one_cpu:.2f} CPU-s in the worker), 2 workers {two:.2f} s wall "
          f"({two_cpu:.2f} CPU-s in the workers) -> {one / two:.2f}x (target >= 1.7x)")
    local_one, local_two = (_local_time(setup, uncertainty, samples, t) for t in (1, 2))
    print(f"    beside it, in this process (numba prange over runs, chunks of {CHUNK_RUNS}): 1 thread "
          f"{local_one:.2f} s, 2 threads {local_two:.2f} s -> {local_one / local_two:.2f}x; 2 Dask workers "
          f"against 2 threads: {local_two / two:.2f}x")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=100_000)
    parser.add_argument("--dask-samples", type=int, default=8000)
    parser.add_argument("--skip-throughput", action="store_true")
    parser.add_argument("--skip-dask", action="store_true")
    args = parser.parse_args()
    print("machine:", _machine())
    if not args.skip_throughput:
        throughput(args.samples)
    if not args.skip_dask:
        dask_scaling(args.dask_samples)
    print("after:", _machine())


if __name__ == "__main__":
    main()
