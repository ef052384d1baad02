"""Timing of the real-time loop against the emulator (issue 12): 60 s at 1 kHz (scenario default-1khz) and at the
rig's 100 Hz (scenario default), the emulator running as another process on the same machine, UDP on 127.0.0.1.

    python bench/rt_timing.py [--duration 60] [--fifo PRIO] [--cpu N] [--normal] [--no-mlock] [--spin-us US]
                              [--halt-poll-us US | --no-halt-poll] [--only 1khz|100hz] [--no-baseline]
                              [--scenario SCENARIO] [--twin-clock-ppm PPM]

``--scenario`` times that scenario (a bundled name or a TOML path, e.g. tests/rigs/humusoft-ce152-step.toml, a
rig of another lab at its own 1 kHz) instead of the two rates; ``--twin-clock-ppm`` runs the emulator's sample
clock that far off (a board's crystal; the loop's deadlines follow it).

Scheduling: as ``maglab run`` with a real-time backend, by default the loop asks for SCHED_FIFO 50 on the last CPU
and mlockall, the emulator for SCHED_FIFO 49 on the others, and on a KVM guest with the haltpoll cpuidle driver
idle vCPUs poll 10 ms before halting (maglab.rt.idle_poll; the old value is put back), the output's "scheduling"
line says what was granted; ``--normal`` runs both under SCHED_OTHER without affinity, mlockall or halt polling.

Prints, per rate, the Must-show figures against their targets (lateness p99 <= 50 us, missed cycles <= 0.1 %
after the 100-cycle warm-up), then p99.9, max, execution time, overruns, the scheduling that was in force, the
loop thread's context switches per cycle (voluntary: it blocked, on its sleep or on the GIL; involuntary: other
processes preempted it), the machine's load average before and after, the CPU time the hypervisor took from the
guest meanwhile (/proc/stat "steal"), the faults the supervisor latched and the
emulator's and the link's counters; then the whole result as JSON. The logs go to a temporary folder that is
removed afterwards.

Baseline (printed first, same duration, 1 kHz; under the machine's guest halt polling, then under the runs'):
the simplest loop a user would write, as the issue describes it: absolute deadlines on time.monotonic_ns, time.sleep until 300 us before each, then a spin, normal
scheduling, one UDP round trip per cycle to an echo process on 127.0.0.1 (a bare interpreter); its lateness is
measured the same way (wake-up minus deadline, after the same warm-up). What it lacks against maglab's loop is the
work: the twin's RK4 in the other process, the supervisor, the controller, the log writer, the watchdog thread.
"""

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from maglab.rt.idle_poll import apply_halt_poll, write_halt_poll_ns
from maglab.rt.session import execute, plan_run
from maglab.sim.scenario import load_scenario

RATES = {"1khz": "default-1khz", "100hz": "default"}
TARGET_LATENESS_P99_S = 50e-6
TARGET_MISSED_FRACTION = 0.001


ECHO = """
import socket
sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
sock.bind(("127.0.0.1", 0))
print(sock.getsockname()[1], flush=True)
while True:
    data, address = sock.recvfrom(2048)
    if data == b"stop":
        break
    sock.sendto(data, address)
"""


def plain_loop(duration_s, period_s=1e-3, spin_ns=300_000, warmup_cycles=100):
    """The baseline loop (module docstring): lateness p50/p99/p99.9/max (s) and the cycles woken more than a
    period late, after the warm-up."""
    echo = subprocess.Popen([sys.executable, "-c", ECHO], stdout=subprocess.PIPE, text=True)
    address = ("127.0.0.1", int(echo.stdout.readline()))
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.settimeout(1.0)
    period_ns = round(period_s * 1e9)
    n = round(duration_s / period_s)
    late = np.zeros(n, dtype=np.int64)
    start = time.monotonic_ns() + 10 * period_ns
    for k in range(n):
        deadline = start + k * period_ns
        remaining = deadline - time.monotonic_ns() - spin_ns
        if remaining > 0:
            time.sleep(remaining * 1e-9)
        while time.monotonic_ns() < deadline:
            pass
        late[k] = time.monotonic_ns() - deadline
        sock.sendto(b"x" * 40, address)
        sock.recv(2048)
    sock.sendto(b"stop", address)
    echo.wait(timeout=10)
    w = late[warmup_cycles:] * 1e-9
    return {"lateness_p50_s": float(np.percentile(w, 50)), "lateness_p99_s": float(np.percentile(w, 99)),
            "lateness_p999_s": float(np.percentile(w, 99.9)), "lateness_max_s": float(w.max()),
            "late_by_a_period": int(np.sum(w > period_s)), "cycles": int(w.size)}


def steal_s():
    """CPU time the hypervisor took from this guest so far, all CPUs (s): /proc/stat's "steal" column (None when
    the kernel does not report it)."""
    try:
        fields = Path("/proc/stat").read_text().splitlines()[0].split()
        return int(fields[8]) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return None


def _stolen(before):
    after = steal_s()
    return None if before is None or after is None else after - before


def _us(value):
    return "n/a" if value is None else f"{value * 1e6:.1f} us"


def summary(rate, scenario, duration_s, plan, result, load_before, load_after, stolen_s):
    """The Must-show figures of one run, as a dict."""
    timing = result["timing"]
    cycles = plan.options.n_cycles - timing["warmup_cycles"]
    missed = timing["missed_cycles_after_warmup"]
    executed = max(1, timing["executed_cycles"])
    period = np.array([timing["period_p99_s"] or np.nan]) - plan.setup.period_s
    return {"rate": rate, "scenario": scenario, "duration_s": duration_s, "timing": timing,
            "lateness_p99_s": timing["jitter_p99_s"], "period_p99_minus_T_s": float(period[0]),
            "missed_after_warmup": missed, "missed_fraction_after_warmup": missed / cycles,
            "meets_lateness_target": timing["jitter_p99_s"] is not None and
            timing["jitter_p99_s"] <= TARGET_LATENESS_P99_S,
            "meets_missed_target": missed / cycles <= TARGET_MISSED_FRACTION,
            "voluntary_switches_per_cycle": timing["voluntary_switches"] / executed,
            "involuntary_switches_per_cycle": timing["involuntary_switches"] / executed,
            "load_average_before": load_before, "load_average_after": load_after, "steal_s": stolen_s,
            "faults": result["faults"], "samples_logged": result["samples_logged"],
            "samples_lost": result["samples_lost"], "cycles_held": result["cycles_held"],
            "backend_health": result["backend_health"]}


def render(s):
    t = s["timing"]
    return "\n".join([
        f"== {s['rate']} ({s['scenario']}, {s['duration_s']:g} s, emulator on this machine) ==",
        f"scheduling: {t['scheduling']}",
        f"lateness p99 {_us(s['lateness_p99_s'])} (target <= 50 us: "
        f"{'met' if s['meets_lateness_target'] else 'NOT met'}); missed cycles after warm-up "
        f"{s['missed_after_warmup']} = {100 * s['missed_fraction_after_warmup']:.3f} % (target <= 0.1 %: "
        f"{'met' if s['meets_missed_target'] else 'NOT met'})",
        f"lateness p50 {_us(t['jitter_p50_s'])}, p99.9 {_us(t['jitter_p999_s'])}, max {_us(t['jitter_max_s'])}; "
        f"period p99 - T {_us(s['period_p99_minus_T_s'])}; execution p99 {_us(t['execution_p99_s'])}, max "
        f"{_us(t['execution_max_s'])}; {t['overruns_after_warmup']} overruns after warm-up "
        f"({t['overruns']} and {t['missed_cycles']} missed in all); {s['cycles_held']} held cycles; the samples' "
        f"clock {t['sample_clock_ppm']:+.4g} ppm from the host's (deadlines paced to it)",
        f"loop thread context switches per cycle: voluntary {s['voluntary_switches_per_cycle']:.3f}, "
        f"involuntary {s['involuntary_switches_per_cycle']:.3f}; load average before "
        f"{s['load_average_before']:.2f}, after {s['load_average_after']:.2f}; " + _steal_text(s["steal_s"]),
        "faults: " + (", ".join(f"{f['kind']} at cycle {f['cycle']} ({f['detail']})" for f in s["faults"])
                      or "none"),
        f"samples logged {s['samples_logged']}, lost {s['samples_lost']}"])


def baseline(duration_s, halt_poll_us):
    """The plain loop's figures (printed), under the machine's guest halt polling (``halt_poll_us`` None) or
    under ``halt_poll_us`` set for its duration."""
    restore, halt_poll = apply_halt_poll(halt_poll_us)
    try:
        load_before, steal_before = os.getloadavg()[0], steal_s()
        base = plain_loop(duration_s)
        base["steal_s"] = _stolen(steal_before)
    finally:
        if restore is not None:
            write_halt_poll_ns(restore)
    print(f"== baseline: plain loop, 1 kHz, {duration_s:g} s ({halt_poll or 'no guest halt polling'}; load "
          f"average {load_before:.2f} before, {os.getloadavg()[0]:.2f} after) ==\nlateness p50 "
          f"{_us(base['lateness_p50_s'])}, p99 {_us(base['lateness_p99_s'])}, p99.9 {_us(base['lateness_p999_s'])}, "
          f"max {_us(base['lateness_max_s'])}; {base['late_by_a_period']} of {base['cycles']} cycles woke more "
          f"than a period late; {_steal_text(base['steal_s'])}", flush=True)
    return {"rate": "baseline-1khz", "halt_polling": halt_poll, **base, "load_average_before": load_before}


def _steal_text(stolen):
    return "steal time n/a" if stolen is None else f"CPU time taken by the hypervisor (steal) {1e3 * stolen:.0f} ms"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0)
    parser.add_argument("--fifo", type=int, default=50, help="SCHED_FIFO priority of the loop (default 50)")
    parser.add_argument("--cpu", type=int, default=max(os.sched_getaffinity(0)),
                        help="pin the loop to CPU N, the emulator to the others (default: the last CPU)")
    parser.add_argument("--normal", action="store_true", help="SCHED_OTHER, no affinity")
    parser.add_argument("--no-mlock", action="store_true", help="do not lock the memory")
    parser.add_argument("--halt-poll-us", type=float, default=10_000.0,
                        help="guest halt polling during the runs (default 10000 us, as maglab run)")
    parser.add_argument("--no-halt-poll", action="store_true", help="leave the machine's guest halt polling")
    parser.add_argument("--spin-us", type=float, default=None, help="default: max(300 us, a tenth of the period)")
    parser.add_argument("--only", choices=sorted(RATES))
    parser.add_argument("--no-baseline", action="store_true", help="skip the plain-loop baseline")
    parser.add_argument("--scenario", help="time this scenario instead of the two rates")
    parser.add_argument("--twin-clock-ppm", type=float, default=0.0, help="the emulator's sample clock error (ppm)")
    args = parser.parse_args()
    lock_memory = not (args.normal or args.no_mlock)
    if args.normal or args.no_halt_poll:
        args.halt_poll_us = None
    if args.normal:
        args.fifo = args.cpu = None
    results = []
    baselines = [] if args.no_baseline else [None] + ([args.halt_poll_us] if args.halt_poll_us is not None else [])
    for halt_poll_us in baselines:   # the machine's setting, then the runs'
        results.append(baseline(args.duration, halt_poll_us))
    runs = {"scenario": args.scenario} if args.scenario else RATES
    for rate, scenario in runs.items():
        if args.only and rate != args.only:
            continue
        plan = plan_run(load_scenario(scenario), duration_s=args.duration, fifo_priority=args.fifo, cpu=args.cpu,
                        lock_memory=lock_memory, spin_us=args.spin_us, halt_poll_us=args.halt_poll_us,
                        twin_clock_ppm=args.twin_clock_ppm)
        load_before, steal_before = os.getloadavg()[0], steal_s()
        with tempfile.TemporaryDirectory() as folder:
            result = execute(plan, "emulator", log_dir=Path(folder) / "log")
        results.append(summary(rate, scenario, args.duration, plan, result, load_before, os.getloadavg()[0],
                               _stolen(steal_before)))
        print(render(results[-1]), flush=True)
    print(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
