"""Benchmark: the batch evaluator as a whole ``maglab tune bmethod-static`` process on the 60,000-candidate grid,
against the python-control loop a user would write on the same candidates.

    python bench/tune_process.py [--runs 3] [--naive-count 200] [--seed 0]

Grid: Ks 1:1:300, omega2 10:10:2000 rad/s, k = 3 (Table 4.1's family on P(s) of eq. 3.61), 60,000 candidates.
The process is timed from its start to its exit (interpreter start, imports, numba's cached kernels loaded, the
evaluation, the ranking and the text report), after one untimed run that fills numba's on-disk cache; the median
of ``--runs`` runs is kept. The naive loop, per candidate: ``control.feedback(J, 1)``, skip the candidate when a
closed-loop pole has Re >= 0, else ``control.step_response`` on the thesis programs' grid ``0:1e-4:1`` s and
``control.step_info`` of that response. It runs on ``--naive-count`` candidates drawn at random (seeded) from the
grid, and its time for the whole grid is extrapolated linearly (said in the output).
"""

import argparse
import statistics
import subprocess
import sys
import time
import warnings

import control
import numpy as np

from maglab.design.thesis import THESIS_POLES_6MM

GRID = {"ks": (1, 1, 300), "omega2_rad_s": (10, 10, 2000), "k": (3, 1, 3)}
TIME_GRID_S = np.arange(0.0, 1.0 + 1e-4, 1e-4)
COMMAND = [sys.executable, "-m", "maglab", "tune", "bmethod-static", "--param", "ks=1:1:300",
           "--param", "omega2_rad_s=10:10:2000", "--param", "k=3", "--quiet"]


def grid():
    """(60000, 3) rows (ks, omega2, k) in the tune command's order."""
    axes = [np.arange(lo, hi + step / 2, step, dtype=float) for lo, step, hi in GRID.values()]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def whole_process_s():
    """Wall time (s) of one ``maglab tune`` process, start to exit."""
    start = time.perf_counter()
    subprocess.run(COMMAND, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def naive_candidate(ks, w2, k):
    """One candidate the python-control way; None when the closed loop is unstable (skipped)."""
    s = control.tf("s")
    J = ks * (w2 / (s + w2)) ** int(k) / (s - THESIS_POLES_6MM[0])
    T = control.feedback(J, 1)
    if np.any(T.poles().real >= 0):
        return None
    response = control.step_response(T, T=TIME_GRID_S)
    return control.step_info(response.outputs, T=response.time)


def run(runs=3, naive_count=200, seed=0):
    rows = grid()
    whole_process_s()            # fills numba's cache; not timed
    process = [whole_process_s() for _ in range(runs)]
    sample = rows[np.random.default_rng(seed).choice(rows.shape[0], naive_count, replace=False)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        start = time.perf_counter()
        skipped = sum(naive_candidate(*row) is None for row in sample)
        naive_s = (time.perf_counter() - start) * rows.shape[0] / naive_count
    process_s = statistics.median(process)
    return {"candidates": rows.shape[0], "process_s": process_s, "process_runs_s": process,
            "batch_candidates_per_s": rows.shape[0] / process_s, "naive_count": naive_count,
            "naive_skipped": skipped, "naive_s_extrapolated": naive_s,
            "naive_candidates_per_s": rows.shape[0] / naive_s, "ratio": naive_s / process_s}


def report(r):
    runs = ", ".join(f"{t:.2f}" for t in r["process_runs_s"])
    process = (f"  whole maglab tune process  {r['process_s']:.2f} s (median of {runs})  "
               f"{r['batch_candidates_per_s']:,.0f} candidates/s")
    naive = (f"  python-control loop        {r['naive_s_extrapolated']:,.0f} s  {r['naive_candidates_per_s']:,.1f} "
             f"candidates/s (measured on {r['naive_count']} random candidates, {r['naive_skipped']} skipped as "
             f"unstable, extrapolated linearly)")
    return "\n".join([f"tune bmethod-static on {r['candidates']:,} candidates (Ks 1:1:300, omega2 10:10:2000, k = 3)",
                      process, naive, f"  ratio                      {r['ratio']:,.0f} x"])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3, help="timed processes (median; default 3)")
    parser.add_argument("--naive-count", type=int, default=200, help="candidates run through the naive loop")
    parser.add_argument("--seed", type=int, default=0, help="seed of the naive loop's sample")
    args = parser.parse_args(argv)
    print(report(run(args.runs, args.naive_count, args.seed)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
