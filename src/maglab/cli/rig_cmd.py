"""``maglab rig show|list|new``: a rig's parameters and sources, the bundled rigs, a commented rig-file template."""

import sys
from pathlib import Path

from maglab.cli.common import add_json_flag, emit
from maglab.errors import RigError
from maglab.rig import DEFAULT_RIG, FORCE_LAWS, bundled_rig_names, load_rig
from maglab.rig.summary import rig_summary
from maglab.rig.template import rig_template


def _value_text(value):
    if isinstance(value, str):
        return value
    return "-" if value is None else f"{value:.5g}"


def _render(summary):
    lines = [f"rig {summary['name']}: {summary['description']}",
             f"  ball        mass {summary['mass_kg'] * 1e3:.4g} g, g = {summary['gravity_m_per_s2']} m/s^2"]
    magnet = summary["magnet"]
    params = ", ".join(f"{k} = {_value_text(v)}" for k, v in magnet.items() if k != "law")
    lines.append(f"  magnet      {magnet['law']} law: {params}")
    resistance = summary["coil_resistance_ohm"]
    lines.append("  coil        " + ("none (current driver)" if resistance is None else f"R = {resistance:.5g} ohm"))
    driver = summary["driver"]
    lines.append("  driver      " + driver["mode"] + ": " +
                 ", ".join(f"{k} = {_value_text(v)}" for k, v in driver.items() if k != "mode"))
    lines.append(f"  travel      0 < z < {summary['z_max_m'] * 1e3:.4g} mm; operating point z0 = "
                 f"{summary['z0_m'] * 1e3:.4g} mm; sample period {summary['sample_period_s'] * 1e3:.4g} ms")
    if summary["sensor"]:
        sensor = summary["sensor"]
        lines.append(f"  sensor      {sensor['kind']}, {len(sensor['slopes_V_per_m'])} zones, "
                     f"bandwidth {sensor['bandwidth_Hz']:g} Hz")
    if summary["uncertainty"]:
        lines.append("  uncertainty (maglab robust)")
        lines.extend(f"    {key}: " + ", ".join(f"{kind} {value}" for kind, value in spec.items())
                     for key, spec in summary["uncertainty"].items())
    if summary["sources"]:
        lines.append("  sources")
        lines.extend(f"    {key}: {text}" for key, text in summary["sources"].items())
    return "\n".join(lines)


def _show(args):
    emit(args, rig_summary(load_rig(args.rig)), _render)


def _list(args):
    names = bundled_rig_names()
    emit(args, {"rigs": names, "default": DEFAULT_RIG},
         lambda r: "\n".join(f"{n}{' (default)' if n == DEFAULT_RIG else ''}" for n in r["rigs"]))


def _new(args):
    text = rig_template(args.law, args.driver)
    if args.out is None:
        sys.stdout.write(text)
        return
    path = Path(args.out)
    if path.exists():
        raise RigError(f"The '--out' file '{path}' already exists; maglab rig new does not overwrite it.")
    try:
        path.write_text(text, encoding="utf-8")
    except OSError as error:
        raise RigError(f"The '--out' file '{path}' cannot be written: {error}.") from None
    print(f"wrote {path}")


def register(subparsers):
    """Add ``maglab rig show|list|new``."""
    rig = subparsers.add_parser("rig", help="show a rig's parameters, list the bundled rigs, write a rig template")
    actions = rig.add_subparsers(dest="rig_command", metavar="ACTION", required=True)
    show = actions.add_parser("show", help="show a bundled rig or a rig file")
    show.add_argument("rig", nargs="?", default=DEFAULT_RIG, help=f"bundled name or TOML path (default {DEFAULT_RIG})")
    add_json_flag(show)
    show.set_defaults(handler=_show)
    listing = actions.add_parser("list", help="list the bundled rigs")
    add_json_flag(listing)
    listing.set_defaults(handler=_list)
    new = actions.add_parser("new", help="write a commented rig-file template (it loads as written)")
    new.add_argument("--law", required=True, choices=sorted(FORCE_LAWS), help="the magnet's force law")
    new.add_argument("--driver", default="voltage", choices=["voltage", "current"],
                     help="the coil driver (default voltage)")
    new.add_argument("--out", metavar="FILE", help="write the template to FILE (default: standard output)")
    new.set_defaults(handler=_new)
