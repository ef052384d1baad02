"""``maglab bound --rig RIG --step M [--period S | --continuous]``: the minimum-time bound of a step on a rig."""

from pathlib import Path

from maglab.bound import BoundError, bound_figure, minimum_time_bound
from maglab.cli.common import add_json_flag, emit, write_bytes_atomic
from maglab.plotting import figure_bytes
from maglab.rig import DEFAULT_RIG, load_rig

PLOT_FORMATS = ("png", "svg", "pdf")
# H 8.2: Method B measured on the McGill rig, 6.6 to 10 ms sampling; quoted beside that rig's bound
THESIS_SETTLING_S = {"mcgill-2015": 0.060}


def _render(result):
    grid = ("continuous input" if result["period_s"] is None
            else f"input held per {result['period_s'] * 1e3:g} ms sample ({result['samples']} samples)")
    bound_ms = result["minimum_time_s"] * 1e3
    delay = "" if not result["delay_samples"] else f", reacting {result['delay_samples']} sample(s) late"
    overshoot = delay + ("" if result["max_overshoot"] is None
                 else f", overshoot <= {100 * result['max_overshoot']:g} %")
    lines = [
        f"rig {result['rig']}: step {result['step_m'] * 1e3:g} mm from z0 = {result['z0_m'] * 1e3:g} mm, {grid}",
        f"minimum time to settle in the {100 * result['band']:g} % band{overshoot}: {bound_ms:.3f} ms "
        f"(held {result['hold_s'] * 1e3:g} ms, then at an equilibrium)",
        "driver input per piece (V): " + ", ".join(f"{u:.4g}" for u in result["input_V"][:12])
        + (" ..." if len(result["input_V"]) > 12 else ""),
        f"IPOPT: {result['solver_status']}, {result['solves']} solves, {result['iterations']} iterations, "
        f"{result['solve_time_s']:.2f} s",
    ]
    reference = THESIS_SETTLING_S.get(result["rig"])
    if reference is not None:
        lines.insert(2, f"the thesis' measured {reference * 1e3:g} ms (Method B, H 8.2) is "
                        f"{reference / result['minimum_time_s']:.2f} x this bound")
    return "\n".join(lines)


def _plot_format(path):
    suffix = Path(path).suffix.lower().lstrip(".")
    if suffix not in PLOT_FORMATS:
        raise BoundError(f"The '--plot' parameter of maglab bound must be a file ending in "
                         f"{', '.join('.' + f for f in PLOT_FORMATS)}. Got {path!r} instead.")
    return suffix


def _run(args):
    if args.period is not None and not args.period > 0.0:
        raise BoundError(f"The '--period' parameter of maglab bound must be a float > 0 (use --continuous for the "
                         f"continuous-input bound). Got {args.period!r} instead.")
    plot_format = _plot_format(args.plot) if args.plot else None
    rig = load_rig(args.rig)
    period = "continuous" if args.continuous else args.period
    bound = minimum_time_bound(rig, args.step, period_s=period, z0_m=args.z0, band=args.band,
                               max_overshoot=args.max_overshoot, delay_samples=args.delay)
    if plot_format:
        write_bytes_atomic(args.plot, figure_bytes(bound_figure(bound), plot_format))
    emit(args, bound.to_dict(), _render)


def register(subparsers):
    """Add ``maglab bound``."""
    parser = subparsers.add_parser("bound", help="minimum-time bound of a step (optimal control, CasADi + IPOPT)")
    parser.add_argument("--rig", default=DEFAULT_RIG, help=f"bundled name or TOML path (default {DEFAULT_RIG})")
    parser.add_argument("--step", type=float, required=True, metavar="M", help="gap step in metres (+ = down)")
    grid = parser.add_mutually_exclusive_group()
    grid.add_argument("--period", type=float, metavar="S",
                      help="input held per sample of S seconds (default: the rig's sampling period)")
    grid.add_argument("--continuous", action="store_true", help="the continuous-input bound")
    parser.add_argument("--z0", type=float, metavar="M", help="starting gap in metres (default: the rig's z0)")
    parser.add_argument("--band", type=float, default=0.02, metavar="B",
                        help="settling band as a fraction of the step (default 0.02)")
    parser.add_argument("--max-overshoot", type=float, metavar="F",
                        help="also keep the overshoot below this fraction of the step (e.g. 0.02)")
    parser.add_argument("--delay", type=int, default=0, metavar="N",
                        help="sampled bound: the input reacts N samples after the step (default 0)")
    parser.add_argument("--plot", metavar="FILE", help="write the figure (.png, .svg or .pdf)")
    add_json_flag(parser)
    parser.set_defaults(handler=_run)
