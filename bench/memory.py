"""Benchmark (c) of issue 7: peak memory while 10^6 candidates stream through the batch evaluator.

    python bench/memory.py [--count 1000000] [--chunk 1024]

A grid search (thesis program 2, Table 4.1's family, Cmax < 60 dB) over ``--count`` candidates: the grid is built
chunk by chunk and only the best candidates and the Pareto front are kept. Reports the tracemalloc peak of Python
and NumPy allocations during the search (numba's own allocations inside the kernels are not traced), the
process' maximum resident set size (``resource.getrusage``) before and after the search, the time (slowed by
tracemalloc) and the throughput.
"""

import argparse
import math
import resource
import time
import tracemalloc

import numpy as np

from maglab.design.tune import thesis_program2
from maglab.design.thesis import thesis_plant


def grid_for(count):
    """Axes ks x w2 x k (k = 2, 3, 4) with about ``count`` points over Table 4.1's region."""
    side = max(2, int(round(math.sqrt(count / 3))))
    ks = np.linspace(20.0, 400.0, side)
    w2 = np.linspace(100.0, 3000.0, max(2, int(round(count / 3 / side))))
    return ks, w2, [2, 3, 4]


def run(count=1_000_000, chunk=1024):
    ks, w2, k = grid_for(count)
    plant = thesis_plant(6)
    thesis_program2(plant, 1000.0, ks[:32], w2[:32], k, chunk_size=chunk)  # warm-up: imports, compiled kernels
    rss_before_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    tracemalloc.start()
    start = time.perf_counter()
    result = thesis_program2(plant, 1000.0, ks, w2, k, chunk_size=chunk)
    elapsed = time.perf_counter() - start
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    rss_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return {"candidates": result.evaluated, "chunk": chunk, "tracemalloc_peak_MiB": peak / 2**20,
            "max_rss_MiB": rss_kib / 1024, "max_rss_before_MiB": rss_before_kib / 1024, "seconds": elapsed,
            "candidates_per_s": result.evaluated / elapsed,
            "best": result.best["parameters"], "best_ts_s": result.best["metrics"]["settling_time_2pct_s"]}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=1_000_000, help="candidates (default 10^6)")
    parser.add_argument("--chunk", type=int, default=1024, help="candidates per chunk (default 1024)")
    args = parser.parse_args(argv)
    r = run(args.count, args.chunk)
    print(f"memory: {r['candidates']:,} candidates in chunks of {r['chunk']}: tracemalloc peak "
          f"{r['tracemalloc_peak_MiB']:.1f} MiB, max RSS {r['max_rss_MiB']:.1f} MiB (before the search, after a "
          f"warm-up: {r['max_rss_before_MiB']:.1f} MiB), {r['seconds']:.1f} s "
          f"({r['candidates_per_s']:,.0f} candidates/s); best {r['best']} ts {1e3 * r['best_ts_s']:.2f} ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
