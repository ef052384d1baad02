"""``maglab firmware --scenario SCENARIO --out DIR``: the microcontroller firmware of the ``serial`` backend as C
sources (the scenario's controller, framing, host-silence timeout, the HAL interface, a host HAL and an
ATmega328P HAL) and a Makefile (``make host``, ``make avr``)."""

from pathlib import Path

from maglab.cli.common import add_json_flag, emit, write_files_atomic
from maglab.rt.errors import RealTimeError
from maglab.rt.firmware import DEFAULT_BAUD, FirmwareDesign, signature, sources
from maglab.rt.session import plan_run
from maglab.sim.scenario import bundled_scenario_names, load_scenario
from maglab.validate import check_int, check_real


def _render(result):
    lines = [(f"firmware for scenario {result['scenario']}: period {result['period_s'] * 1e3:g} ms, host-silence "
              f"timeout {result['timeout_s'] * 1e3:g} ms, {result['baud']} baud, signature {result['signature']}")]
    lines += [f"wrote {path}" for path in result["written"]]
    lines.append(f"build: make -C {result['out']} host (this machine) | avr (avr-gcc, ATmega328P)")
    return "\n".join(lines)


def _run(args):
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise RealTimeError(f"The '--out' option must be a directory. Got the file {str(out)!r}.")
    plan = plan_run(load_scenario(args.scenario))
    timeout_s = None
    if args.timeout_ms is not None:
        check_real(args.timeout_ms, "--timeout-ms", "maglab firmware", RealTimeError,
                   minimum=plan.setup.period_s * 1e3, strict_min=True)
        timeout_s = args.timeout_ms * 1e-3
    check_int(args.baud, "--baud", "maglab firmware", RealTimeError, minimum=300)
    design = FirmwareDesign.from_plan(plan, timeout_s=timeout_s, baud=args.baud)
    files = sources(design)
    write_files_atomic({out / name: text for name, text in files.items()})
    emit(args, {"scenario": plan.setup.scenario.name, "out": str(out), "signature": f"0x{signature(design):04X}",
                "period_s": design.period_s, "timeout_s": design.timeout_s, "baud": design.baud,
                "written": [str(out / name) for name in files]}, _render)


def register(subparsers):
    """Add ``maglab firmware``."""
    parser = subparsers.add_parser(
        "firmware", help="write the microcontroller firmware (C) of the serial backend for a scenario",
        description="Generate the firmware run by 'maglab run --backend serial': the scenario's controller, COBS "
                    "+ CRC-16 framing, the host-silence timeout, a HAL interface with a host and an ATmega328P "
                    "implementation; see docs/real-time.md.")
    parser.add_argument("--scenario", required=True, metavar="SCENARIO",
                        help="scenario TOML file or bundled name: " + ", ".join(bundled_scenario_names()))
    parser.add_argument("--out", required=True, metavar="DIR", help="folder for the sources and the Makefile")
    parser.add_argument("--timeout-ms", type=float, metavar="MS",
                        help="host silence after which the MCU latches the coil off (default max(5 periods, 10 ms))")
    parser.add_argument("--baud", type=int, default=DEFAULT_BAUD, help=f"serial line speed (default {DEFAULT_BAUD})")
    add_json_flag(parser)
    parser.set_defaults(handler=_run)
