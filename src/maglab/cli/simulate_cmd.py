"""``maglab simulate SCENARIO [--json] [--out DIR]``: run a scenario on the nonlinear digital twin."""

import sys
from pathlib import Path

from maglab.cli.common import add_json_flag, dumps, emit, write_outputs
from maglab.errors import SimulationError
from maglab.sim.scenario import bundled_scenario_names
from maglab.sim.setup import BYTES_PER_SAMPLE, MAX_SAMPLES


def _fmt(value, scale=1.0, unit="", digits=4):
    return "n/a" if value is None else f"{value * scale:.{digits}g}{unit}"


def _contacts_line(m):
    """The contact summary: how the run ends, then the contacts over the whole run."""
    ends = "ball in flight at the end" if m["levitated"] else f"ball on the {m['final_contact']} at the end"
    parts = [ends]
    if m["lift_off_s"] is not None:
        parts.append(f"left the support at {m['lift_off_s']:g} s")
    if m["contact_count"]:
        first = "" if m["first_contact_s"] is None else \
            f", first hit the {m['hit_stop']} at {m['first_contact_s']:g} s"
        parts.append(f"{m['contact_count']} contact interval(s), {m['contact_time_s']:g} s on a stop{first}")
    else:
        parts.append("no contact with a stop")
    return "; ".join(parts)


def _step_line(m):
    if m["reason"] is not None and m["step_m"] == 0.0:
        return f"no step metrics: {m['reason']}; static error {_fmt(m['static_error_m'], 1e6, ' um')}"
    head = f"step {_fmt(m['step_m'], 1e3, ' mm')} at {m['step_time_s']:g} s: "
    if m["reason"] is not None:
        return head + f"settling, overshoot and static error n/a: {m['reason']}" if m["static_error_m"] is None \
            else head + f"settling and overshoot n/a: {m['reason']}; static error " \
                        f"{_fmt(m['static_error_m'], 1e6, ' um')}"
    return (head + f"settling (2 %) {_fmt(m['settling_time_2pct_s'], 1e3, ' ms')}, (5 %) "
            f"{_fmt(m['settling_time_5pct_s'], 1e3, ' ms')}, overshoot {_fmt(m['overshoot_pct'], 1, ' %', 3)}, "
            f"static error {_fmt(m['static_error_m'], 1e6, ' um')}")


def _render(result):
    m = result["metrics"]
    lines = [
        f"scenario {result['scenario']} on rig {result['rig']}: T = {result['period_s'] * 1e3:g} ms, "
        f"{result['duration_s']:g} s, {result['n_substeps']} RK4 substeps/sample"
        f"{'' if result['compiled'] else ' (Python path)'}",
        _step_line(m),
        f"coil voltage peak {_fmt(m['peak_coil_voltage_V'], 1, ' V')}, RMS {_fmt(m['rms_coil_voltage_V'], 1, ' V')}; "
        f"current peak {_fmt(m['peak_current_A'], 1, ' A')}, RMS {_fmt(m['rms_current_A'], 1, ' A')}; "
        f"controller output RMS {_fmt(m['rms_control_V'], 1, ' V')}",
        f"time in saturation: driver {m['driver_saturation_s']:g} s, DAC {m['dac_saturation_s']:g} s, "
        f"ADC {m['adc_clipping_s']:g} s; limiters active {m['limiter_active_s']:g} s",
        _contacts_line(m),
    ]
    if result.get("outputs"):
        lines.append("wrote " + ", ".join(result["outputs"]))
    return "\n".join(lines)


def _run(args):
    from maglab.sim.output import parquet_bytes, png_bytes, series_csv_text  # loads numba: only when run
    from maglab.sim.simulator import simulate

    result = simulate(args.scenario, max_samples=args.max_samples)
    for message in result.warnings:
        sys.stderr.write(f"maglab: warning: {message}\n")
    data = result.to_dict()
    if args.out:
        out = Path(args.out)
        contents = {"series.csv": series_csv_text(result).encode(), "series.parquet": parquet_bytes(result),
                    "trajectory.png": png_bytes(result)}
        data["outputs"] = [str(out / name) for name in ("metrics.json", *contents)]
        files = {out / name: payload for name, payload in contents.items()}
        write_outputs({**files, out / "metrics.json": dumps(result.to_dict()) + "\n"}, out, SimulationError)
    emit(args, data, _render)


def register(subparsers):
    """Add ``maglab simulate``."""
    parser = subparsers.add_parser(
        "simulate", help="run a scenario on the nonlinear digital twin",
        description="Run a scenario (TOML path, or a bundled name: " + ", ".join(bundled_scenario_names()) + ").")
    parser.add_argument("scenario", metavar="SCENARIO", help="scenario TOML file or bundled scenario name")
    parser.add_argument("--out", metavar="DIR", help="write series.csv, metrics.json, trajectory.png "
                                                     "(and series.parquet if pyarrow is installed) into DIR")
    parser.add_argument("--max-samples", type=int, default=MAX_SAMPLES, metavar="N",
                        help=f"refuse runs longer than N samples (default {MAX_SAMPLES}: about "
                             f"{MAX_SAMPLES * BYTES_PER_SAMPLE / 1e9:.2g} GB of memory)")
    add_json_flag(parser)
    parser.set_defaults(handler=_run)
