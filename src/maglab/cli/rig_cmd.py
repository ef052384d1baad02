"""``maglab rig show [RIG]``: a rig's parameters, both magnet parameterizations, and where each value comes from."""

from maglab.cli.common import add_json_flag, emit
from maglab.rig import DEFAULT_RIG, bundled_rig_names, load_rig
from maglab.rig.summary import rig_summary


def _render(summary):
    lines = [f"rig {summary['name']}: {summary['description']}",
             f"  ball        mass {summary['mass_kg'] * 1e3:.4g} g, g = {summary['gravity_m_per_s2']} m/s^2"]
    magnet = summary["magnet"]
    params = ", ".join(f"{k} = {v:.5g}" for k, v in magnet.items() if k != "law")
    lines.append(f"  magnet      {magnet['law']} law: {params}")
    lines.append(f"  coil        R = {summary['coil_resistance_ohm']:.5g} ohm")
    driver = summary["driver"]
    lines.append("  driver      " + driver["mode"] + ": " +
                 ", ".join(f"{k} = {v:.5g}" for k, v in driver.items() if k != "mode"))
    lines.append(f"  travel      0 < z < {summary['z_max_m'] * 1e3:.4g} mm; operating point z0 = "
                 f"{summary['z0_m'] * 1e3:.4g} mm; sample period {summary['sample_period_s'] * 1e3:.4g} ms")
    if summary["sensor"]:
        sensor = summary["sensor"]
        lines.append(f"  sensor      {sensor['kind']}, {len(sensor['slopes_V_per_m'])} zones, "
                     f"bandwidth {sensor['bandwidth_Hz']:g} Hz")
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


def register(subparsers):
    """Add ``maglab rig show|list``."""
    rig = subparsers.add_parser("rig", help="show a rig's parameters")
    actions = rig.add_subparsers(dest="rig_command", metavar="ACTION", required=True)
    show = actions.add_parser("show", help="show a bundled rig or a rig file")
    show.add_argument("rig", nargs="?", default=DEFAULT_RIG, help=f"bundled name or TOML path (default {DEFAULT_RIG})")
    add_json_flag(show)
    show.set_defaults(handler=_show)
    listing = actions.add_parser("list", help="list the bundled rigs")
    add_json_flag(listing)
    listing.set_defaults(handler=_list)
