"""``maglab run [RUN.toml] [--scenario SCENARIO] [--backend dry|emulator]`` and ``maglab emulate``: the controller
in a real-time loop against the twin (simulated time, or a real-time emulator process over UDP), with the safety
supervisor. A run file (:mod:`maglab.rt.runfile`) gives every setting; the flags override it."""

import os
import sys

from maglab.cli.common import add_json_flag, emit
from maglab.rt.emulator import LOOPBACK, serve
from maglab.rt.errors import RealTimeError
from maglab.rt.faults import FAULT_KINDS
from maglab.rt.firmware import DEFAULT_BAUD
from maglab.rt.log import FORMATS
from maglab.rt.runfile import load_run_file
from maglab.rt.serial_backend import MODES, check_serial, serial_options
from maglab.rt.session import BACKENDS, execute, plan_run
from maglab.sim.scenario import bundled_scenario_names, load_scenario

DEFAULT_WARMUP = 100
# a real-time backend asks for these unless --normal, the run file or a flag says otherwise (refusals are stated)
REALTIME_SCHEDULING = {"fifo_priority": 50, "cpu": max(os.sched_getaffinity(0)), "lock_memory": True,
                       "halt_poll_us": 10_000.0}


def _ms(value):
    return "n/a" if value is None else f"{value * 1e3:.3g} ms"


def _render(result):
    t = result["timing"]
    lines = [f"scenario {result['scenario']} on rig {result['rig']}, backend {result['backend']}: "
             f"{t['executed_cycles']} cycles of {_ms(t['period_s'])} ({t['scheduling']})",
             f"period mean {_ms(t['period_mean_s'])} (the samples' clock {t['sample_clock_ppm']:+.4g} ppm from the "
             f"host's, deadlines paced to it); lateness p50 {_ms(t['jitter_p50_s'])}, p99 "
             f"{_ms(t['jitter_p99_s'])}, p99.9 {_ms(t['jitter_p999_s'])}, max {_ms(t['jitter_max_s'])}; execution "
             f"p99 {_ms(t['execution_p99_s'])}; after {t['warmup_cycles']} warm-up cycles "
             f"{t['overruns_after_warmup']} overruns and {t['missed_cycles_after_warmup']} missed cycles "
             f"({t['overruns']} and {t['missed_cycles']} in the whole run)"]
    for fault in result["faults"]:
        lines.append(f"fault {fault['kind']} at cycle {fault['cycle']} ({fault['time_s']:.4g} s): safe state from "
                     f"cycle {fault['safe_state_cycle']}; {fault['detail']}")
    if result["stopped_by"] is not None:
        lines.append(f"stopped by {result['stopped_by']}")
    lines.append("safe state latched at the end" if result["safe_state"] else "no fault: the loop ran to the end")
    lines.append(f"log {result['log_path']}: {result['samples_logged']} samples, {result['samples_lost']} lost")
    m = result["metrics"]
    if m is not None and m["settling_time_2pct_s"] is not None:
        lines.append(f"settling (2 %) {_ms(m['settling_time_2pct_s'])}, overshoot {m['overshoot_pct']:.3g} %")
    return "\n".join(lines)


def _given(*values):
    """The first of ``values`` that is not None: the flag, then the run file's value, then the default."""
    return next((value for value in values if value is not None), None)


def _run(args):
    spec = load_run_file(args.run_file) if args.run_file else None
    if spec is None and args.scenario is None:
        raise RealTimeError("maglab run needs a run file (maglab run RUN.toml) or --scenario SCENARIO.")
    if args.scenario is not None:   # the flag replaces the run file's whole [controller]
        scenario, controller = load_scenario(args.scenario), None
    else:
        scenario, controller = spec.scenario, spec.controller
    loop_options = dict(spec.loop_options) if spec else {}
    for key, flag in (("fifo_priority", args.fifo), ("cpu", args.cpu), ("spin_us", args.spin_us),
                      ("watchdog_timeout_s", None if args.watchdog_ms is None else args.watchdog_ms * 1e-3),
                      ("lock_memory", True if args.mlock else None), ("halt_poll_us", args.halt_poll_us)):
        if flag is not None:
            loop_options[key] = flag
    backend = _given(args.backend, spec and spec.backend, "dry")
    line = spec.serial if spec and backend == "serial" else {}
    serial = serial_options(backend, _given(args.port, line.get("port")),
                            _given(args.mcu_mode, line.get("mode"), "io"),
                            _given(args.baud, line.get("baud"), DEFAULT_BAUD))
    if backend != "dry" and not (args.normal or (spec and spec.normal)):
        loop_options = {**REALTIME_SCHEDULING, **loop_options}
    plan = plan_run(scenario, duration_s=_given(args.duration, spec and spec.duration_s),
                    faults=args.fault if args.fault else (spec.faults if spec else ()),
                    warmup_cycles=_given(args.warmup, spec and spec.warmup_cycles, DEFAULT_WARMUP),
                    soft_start=spec and spec.soft_start, limits=spec and spec.limits, controller=controller,
                    twin_clock_ppm=_given(args.twin_clock_ppm, spec and spec.twin_clock_ppm, 0.0), **loop_options)
    if serial is not None:
        check_serial(plan, serial)
    result = execute(plan, backend, serial=serial,
                     log_dir=_given(args.log_dir, spec and spec.log_dir),
                     log_format=_given(args.log_format, spec and spec.log_format, "parquet"))
    emit(args, result, _render)
    if result["stopped_by"] is not None:
        sys.stderr.write(f"maglab: stopped by {result['stopped_by']}: coil off (safe command written), logs "
                         "flushed\n")
        return 130


def _emulate(args):
    plan = plan_run(load_scenario(args.scenario), duration_s=args.duration, faults=args.fault or (),
                    twin_clock_ppm=args.twin_clock_ppm or 0.0)
    sys.stderr.write(f"maglab emulate: {plan.setup.scenario.name} on UDP {LOOPBACK}:{args.port}, samples to "
                     f"{LOOPBACK}:{args.host_port}; Ctrl-C stops\n")
    try:
        serve(plan.twin, (LOOPBACK, args.host_port), port=args.port)
    except KeyboardInterrupt:
        return 130


def _add_common(parser, scenario_required=True):
    parser.add_argument("--scenario", required=scenario_required, metavar="SCENARIO",
                        help="scenario TOML file or bundled name: " + ", ".join(bundled_scenario_names()))
    parser.add_argument("--duration", type=float, metavar="S", help="run length in s (default: the scenario's)")
    parser.add_argument("--fault", action="append", metavar="KIND@TIME_S[:VALUE]",
                        help="inject a fault (repeatable); KIND one of " + ", ".join(FAULT_KINDS))
    parser.add_argument("--twin-clock-ppm", type=float, metavar="PPM",
                        help="the twin's sample clock error in ppm (a board's crystal: its samples come "
                             "T (1 + PPM 1e-6) apart; the host's deadlines follow them), default 0")


def register(subparsers):
    """Add ``maglab run`` and ``maglab emulate``."""
    parser = subparsers.add_parser(
        "run", help="run the controller in a real-time loop against the twin (dry) or the emulator",
        description="Run a scenario's controller in the real-time loop with the safety supervisor; "
                    "see docs/real-time.md. Flags override the run file.")
    parser.add_argument("run_file", nargs="?", metavar="RUN.toml",
                        help="run file: controller, backend, period, duration, timing, limits, supervisor, soft "
                             "start, faults (docs/real-time.md)")
    _add_common(parser, scenario_required=False)
    parser.add_argument("--backend", choices=BACKENDS,
                        help="dry: the twin in simulated time; emulator: the twin in real time in another "
                             "process over UDP on 127.0.0.1; serial: a microcontroller running 'maglab firmware'")
    parser.add_argument("--port", metavar="DEVICE", help="the microcontroller's serial device (--backend serial)")
    parser.add_argument("--mcu-mode", choices=MODES,
                        help="io: the MCU does the I/O, the host the controller; controller: the MCU runs the "
                             "controller, the host sends the reference and supervises (default io)")
    parser.add_argument("--baud", type=int, help=f"serial line speed (default {DEFAULT_BAUD})")
    parser.add_argument("--log-dir", metavar="DIR", help="log folder (default: maglab-runs/SCENARIO-BACKEND-TIME)")
    parser.add_argument("--log-format", choices=FORMATS)
    parser.add_argument("--warmup", type=int, metavar="N",
                        help=f"cycles left out of the timing statistics (default {DEFAULT_WARMUP})")
    parser.add_argument("--spin-us", type=float, metavar="US",
                        help="spin this long before each deadline after sleeping (default max(300 us, T/10))")
    parser.add_argument("--fifo", type=int, metavar="PRIO", help="request SCHED_FIFO at this priority")
    parser.add_argument("--cpu", type=int, metavar="N", help="pin the loop to CPU N")
    parser.add_argument("--mlock", action="store_true", help="lock the process's memory (mlockall)")
    parser.add_argument("--halt-poll-us", type=float, metavar="US",
                        help="on a KVM guest (haltpoll), idle vCPUs poll this long before halting during the run "
                             "(default with a real-time backend: 10000 us, longer than a 100 Hz loop sleeps; the "
                             "old value is put back)")
    parser.add_argument("--normal", action="store_true",
                        help="a real-time backend runs under SCHED_FIFO 50 on the last CPU with locked memory and "
                             "10 ms guest halt polling when permitted; --normal keeps SCHED_OTHER, no affinity, no "
                             "mlockall, the machine's halt polling")
    parser.add_argument("--watchdog-ms", type=float, metavar="MS",
                        help="deadline watchdog timeout (default max(5 periods, 10 ms))")
    add_json_flag(parser)
    parser.set_defaults(handler=_run)
    emulate = subparsers.add_parser(
        "emulate", help="serve the twin in real time over UDP on 127.0.0.1 (hardware-in-the-loop emulator)",
        description="Run the emulator on its own; a host sends command frames to --port and gets sample frames "
                    "on --host-port (docs/real-time.md, protocol).")
    _add_common(emulate)
    emulate.add_argument("--port", type=int, default=47000, help="UDP port the emulator listens on")
    emulate.add_argument("--host-port", type=int, default=47001, help="UDP port the samples go to")
    emulate.set_defaults(handler=_emulate)
