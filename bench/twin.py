"""Benchmark (b) of issue 7: the compiled twin against a per-sample solve_ivp loop, same scenario and trajectory.

    python bench/twin.py [--runs 5] [--scenario default-1khz] [--scenario default] [--long 10]

For each scenario: the compiled kernel alone, the whole ``simulate()`` (scenario parsing, controller design and
discretization, loop check, kernel, metrics), and the Python loop that integrates each sample interval with
``solve_ivp`` (DOP853) on the plant's derivatives at rtol 1e-10 (the accuracy reference) and at rtol 1e-6.
Prints medians of ``--runs`` runs (CPU time of this process), the real-time factors, the speed ratios, and the
largest gap difference between the twin and the reference (closed loop, and interval by interval with the twin's
held inputs).
"""

import os

# Single-threaded code on small matrices: OpenBLAS's worker threads only contend for the (shared) cores and make
# each small expm/solve up to 10x slower here. Set before NumPy is imported; an explicit setting wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402

import numpy as np  # noqa: E402

from maglab.discrete import SamplingRuleWarning  # noqa: E402
from maglab.sim import kernel as K  # noqa: E402
from maglab.sim.loops import replay_intervals, run_compiled, run_python  # noqa: E402
from maglab.sim.scenario import load_scenario  # noqa: E402
from maglab.sim.setup import prepare  # noqa: E402
from maglab.sim.simulator import simulate  # noqa: E402


def _median_time(func, runs):
    """Median CPU time (s) of ``runs`` calls: on a shared machine the wall clock also counts other processes'
    time slices; the process's CPU time does not (single-threaded code, so CPU time <= wall time)."""
    times = []
    for _ in range(runs):
        start = time.process_time()
        func()
        times.append(time.process_time() - start)
    return statistics.median(times)


def bench(name, runs, duration_s=None):
    """Timings (s) and accuracy (m) for one scenario (optionally lengthened to ``duration_s``), as a dict."""
    scenario = load_scenario(name)
    if duration_s is not None:
        scenario = scenario.replace(scenario={"duration_s": duration_s})
    setup = prepare(scenario)
    run_compiled(setup)  # JIT (or cache load) outside the timings
    kernel_s = _median_time(lambda: run_compiled(setup), max(runs, 20))
    controlled = prepare(scenario.replace(integration={"tolerance_m": 1e-9}))
    run_compiled(controlled)
    controlled_s = _median_time(lambda: run_compiled(controlled), max(runs, 20))
    simulate_s = _median_time(lambda: simulate(scenario), max(runs, 20))
    prepare_s = _median_time(lambda: prepare(scenario), max(runs, 20))
    reference_s = _median_time(lambda: run_python(setup, rtol=1e-10, atol_m=1e-13), runs)
    loose_s = _median_time(lambda: run_python(setup, rtol=1e-6, atol_m=1e-10), runs)
    twin, _ = run_compiled(setup)
    reference, _ = run_python(setup, rtol=1e-10, atol_m=1e-13)
    loose, _ = run_python(setup, rtol=1e-6, atol_m=1e-10)
    replayed = replay_intervals(setup, twin, rtol=1e-10)
    simulated_s = setup.n_samples * setup.period_s
    return {
        "scenario": name, "period_s": setup.period_s, "simulated_s": simulated_s, "substeps": setup.n_substeps,
        "kernel_s": kernel_s, "controlled_s": controlled_s, "simulate_s": simulate_s, "prepare_s": prepare_s,
        "reference_s": reference_s, "loose_s": loose_s,
        "closed_loop_gap_diff_m": float(np.abs(twin[:, K.R_Z] - reference[:, K.R_Z]).max()),
        "loose_gap_diff_m": float(np.abs(loose[:, K.R_Z] - reference[:, K.R_Z]).max()),
        "interval_gap_diff_m": float(np.abs(replayed[:, 0] - twin[1:, K.R_Z]).max()),
    }


def report(row):
    """Human-readable lines for one :func:`bench` row."""
    sim = row["simulated_s"]
    return "\n".join([
        f"scenario {row['scenario']}: {sim:g} s simulated at T = {row['period_s'] * 1e3:g} ms, "
        f"{row['substeps']} RK4 substeps per sample",
        f"  compiled kernel      {row['kernel_s'] * 1e3:9.2f} ms   {sim / row['kernel_s']:8.0f} x real time",
        f"  kernel, tol 1e-9 m   {row['controlled_s'] * 1e3:9.2f} ms   {sim / row['controlled_s']:8.0f} x real time"
        f"   (step-doubling error control)",
        f"  simulate() end to end{row['simulate_s'] * 1e3:9.2f} ms   {sim / row['simulate_s']:8.0f} x real time",
        f"  (of which prepare()  {row['prepare_s'] * 1e3:9.2f} ms: scenario, rig, design, discretize, loop check)",
        f"  solve_ivp loop 1e-10 {row['reference_s'] * 1e3:9.2f} ms   {sim / row['reference_s']:8.1f} x real time"
        f"   ratio: loop/kernel {row['reference_s'] / row['kernel_s']:5.0f}x, with prepare() on both sides "
        f"{(row['reference_s'] + row['prepare_s']) / row['simulate_s']:5.0f}x",
        f"  solve_ivp loop 1e-6  {row['loose_s'] * 1e3:9.2f} ms   {sim / row['loose_s']:8.1f} x real time"
        f"   ratio: loop/kernel {row['loose_s'] / row['kernel_s']:5.0f}x, with prepare() on both sides "
        f"{(row['loose_s'] + row['prepare_s']) / row['simulate_s']:5.0f}x",
        f"  max |gap twin - reference|: closed loop {row['closed_loop_gap_diff_m'] * 1e6:.3g} um, "
        f"per interval (same held inputs) {row['interval_gap_diff_m'] * 1e6:.3g} um; "
        f"rtol 1e-6 loop vs reference {row['loose_gap_diff_m'] * 1e6:.3g} um",
        f"  goals: >= 50x the solve_ivp loop: kernel {_met(row['reference_s'] / row['kernel_s'] >= 50)}, "
        f"end to end {_met((row['reference_s'] + row['prepare_s']) / row['simulate_s'] >= 50)}; "
        f">= 200x real time: kernel "
        f"{_met(sim / row['kernel_s'] >= 200)}, simulate() {_met(sim / row['simulate_s'] >= 200)}; "
        f"1 um accuracy {_met(row['interval_gap_diff_m'] < 1e-6)}",
    ])


def _met(ok):
    return "met" if ok else "NOT met"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5, help="timed runs per measurement (median; default 5)")
    parser.add_argument("--scenario", action="append", help="bundled name or TOML path (repeatable; "
                                                           "default: default-1khz and default)")
    parser.add_argument("--long", type=float, default=10.0, metavar="SECONDS",
                        help="also run the first scenario lengthened to SECONDS (0: skip; default 10)")
    args = parser.parse_args(argv)
    warnings.simplefilter("ignore", SamplingRuleWarning)  # the default scenario breaks it on purpose (thesis Ts)
    print(f"machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}, "
          f"{platform.system()} {platform.release()}")
    names = args.scenario or ["default-1khz", "default"]
    rows = [bench(name, args.runs) for name in names]
    if args.long > 0:
        rows.append(bench(names[0], args.runs, args.long))
    for row in rows:
        print(report(row))
    return 0 if all(row["interval_gap_diff_m"] < 1e-6 for row in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
