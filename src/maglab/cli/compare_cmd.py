"""``maglab compare LOG --scenario SCENARIO [--rig RIG] [--fit ...] [--json] [--out DIR]``: a rig's step log
against the twin run of the same scenario, with the rig parameters fitted to it (docs/compare.md)."""

from pathlib import Path

from maglab.cli.common import add_json_flag, dumps, emit, write_outputs
from maglab.errors import DataError
from maglab.sim.scenario import bundled_scenario_names

OUTPUTS = ("compare.json", "residual.png", "rig-fragment.toml")
METRIC_ROWS = (("settling_time_2pct_s", "settling (2 %)", 1e3, "ms"), ("settling_time_5pct_s", "settling (5 %)", 1e3,
               "ms"), ("overshoot_pct", "overshoot", 1.0, "%"), ("static_error_m", "static error", 1e6, "um"),
               ("final_gap_m", "final gap", 1e3, "mm"), ("rms_control_V", "control RMS", 1.0, "V"))


def _fmt(value, scale, unit):
    return "n/a" if value is None else f"{value * scale:.4g} {unit}"


def _render(d):
    head = (f"log {d['log']} ({d['rows']} rows, gap from '{d['gap_column']}') against the twin of scenario "
            f"{d['scenario']} on rig {d['rig']}")
    lines = [head, f"{'':16s}{'log':>14s}{'twin':>14s}"]
    for key, label, scale, unit in METRIC_ROWS:
        lines.append(f"{label:16s}{_fmt(d['metrics']['log'][key], scale, unit):>14s}"
                     f"{_fmt(d['metrics']['twin'][key], scale, unit):>14s}")
    r, rf = d["residual_rms"], d["fitted_residual_rms"]
    lines.append(f"residual RMS: gap {r['gap_m'] * 1e6:.4g} um, control {r['control_V']:.4g} V (nominal twin); "
                 f"gap {rf['gap_m'] * 1e6:.4g} um, control {rf['control_V']:.4g} V (fitted twin)")
    lines.append("fitted (1 sigma): " + ", ".join(f"{p['name']} = {p['value']:.5g} +- {p['sigma']:.2g} {p['unit']}"
                                                  for p in d["fitted"]))
    if d.get("fragment"):
        lines.append("wrote " + ", ".join(d["outputs"]))
    return "\n".join(lines)


def _run(args):
    # loads numba and scipy: only when run
    from maglab.compare import compare_log, fragment_toml
    from maglab.compare.plots import residual_figure
    from maglab.plotting import figure_bytes
    from maglab.rig import load_rig

    rig = load_rig(args.rig) if args.rig else None
    fit = None if args.fit is None else [name.strip() for name in args.fit.split(",") if name.strip()]
    comparison = compare_log(args.log, args.scenario, rig=rig, fit=fit)
    data = comparison.to_dict() | {"fragment": None}
    if args.out:
        out = Path(args.out)
        paths = {name: out / name for name in OUTPUTS}
        data["fragment"] = str(paths["rig-fragment.toml"])
        data["outputs"] = [str(p) for p in paths.values()]
        files = {paths["compare.json"]: dumps(data) + "\n",
                 paths["residual.png"]: figure_bytes(residual_figure(comparison)),
                 paths["rig-fragment.toml"]: fragment_toml(comparison)}
        write_outputs(files, out, DataError)
    emit(args, data, _render)


def register(subparsers):
    """Add ``maglab compare``."""
    parser = subparsers.add_parser(
        "compare", help="compare a rig's step log with the twin and fit the rig to it",
        description="Align a step log (CSV, Parquet or a 'maglab run' log folder: time_s, measured_gap_m or "
                    "sensor_output_V, control_V; docs/compare.md) with the twin run of the same scenario, show the "
                    "metrics side by side, and fit the loop delay, ball mass, coil resistance and sensor gain that "
                    "best explain the difference.")
    parser.add_argument("log", metavar="LOG", help="step log: .csv, .parquet or a 'maglab run' log folder")
    parser.add_argument("--scenario", required=True, metavar="SCENARIO",
                        help="scenario TOML file or bundled name: " + ", ".join(bundled_scenario_names()))
    parser.add_argument("--rig", metavar="RIG", help="rig file or bundled name replacing the scenario's rig")
    parser.add_argument("--fit", metavar="NAMES", help="what to fit, comma-separated among delay, mass, "
                                                       "resistance, sensor_gain (default: all that apply)")
    parser.add_argument("--out", metavar="DIR", help="write " + ", ".join(OUTPUTS) + " into DIR")
    add_json_flag(parser)
    parser.set_defaults(handler=_run)
