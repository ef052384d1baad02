"""``maglab track --rig RIG --step M``: a loop designed on the sampled loop tracking a planned move fed forward
(two degrees of freedom), on the twin, beside the same loop alone and the rig's minimum-time bound."""

from maglab.cli.common import add_json_flag, emit, write_bytes_atomic
from maglab.design.auto import ALL_KINDS
from maglab.errors import DesignError
from maglab.judge.trajectory import track_step
from maglab.judge.plots import tracked_step_figure
from maglab.plotting import figure_bytes
from maglab.rig import DEFAULT_RIG, load_rig
from maglab.validate import check_real

OWNER = "maglab track"


def _ms(value):
    return "-" if value is None else f"{value * 1e3:.1f} ms"


def _pct(value):
    return "-" if value is None else f"{value:.2f} %"


def _render(result):
    loop, tracked, alone = result["loop"], result["tracked"], result["loop_alone"]
    freq = loop["sampled"]["frequency"]
    ratio = result["ratio_to_bound"]
    return "\n".join([
        f"rig {result['rig']}: {result['step_m'] * 1e3:g} mm step at Ts = {result['period_s'] * 1e3:g} ms",
        f"loop ({loop['kind']}): C(s) = {loop['design']['expression']}",
        f"  sampled loop: PM {freq['phase_margin_deg']:.3g} deg, Ms {freq['Ms_db']:.3g} dB"
        + ("" if loop["meets"] else " (does NOT meet the margins asked)"),
        f"planned move: {result['input_fraction']:g} of the driver range, {_ms(result['planned_move']['move_time_s'])} "
        "into its band (0.2 %)",
        f"twin, move fed forward: settling {_ms(tracked['settling_time_s'])} (2 % band), overshoot "
        f"{_pct(tracked['overshoot_pct'])}, peak coil voltage "
        + ("- (current driver)" if tracked["peak_coil_voltage_V"] is None else f"{tracked['peak_coil_voltage_V']:.3g} V"),
        f"twin, loop alone:       settling {_ms(alone['settling_time_s'])}, overshoot {_pct(alone['overshoot_pct'])}",
        f"minimum-time bound: {_ms(result['bound_minimum_time_s'])}; fed forward = "
        + ("-" if ratio is None else f"{ratio:.2f} x the bound"),
    ])


def _run(args):
    check_real(args.input_fraction, "--input-fraction", OWNER, DesignError, minimum=0.0, maximum=1.0,
               strict_min=True)
    if args.plot and not args.plot.lower().endswith((".png", ".svg")):
        raise DesignError(f"The '--plot' parameter of {OWNER} must be a file ending in .png or .svg. "
                          f"Got {args.plot!r} instead.")
    rig = load_rig(args.rig)
    result = track_step(rig, args.step, kind=args.kind, input_fraction=args.input_fraction,
                        sensor_bandwidth_Hz=args.sensor_bandwidth, pm_min_deg=args.pm, ms_max_db=args.ms_db,
                        seed=args.seed)
    if args.plot:
        fmt = args.plot.lower().rsplit(".", 1)[1]
        write_bytes_atomic(args.plot, figure_bytes(tracked_step_figure(result), fmt))
    emit(args, result.to_dict(), _render)


def register(subparsers):
    """Add ``maglab track``."""
    p = subparsers.add_parser("track", help="a sampled-loop design tracking a planned move (2-DOF) on the twin")
    p.add_argument("--rig", default=DEFAULT_RIG, help=f"bundled name or TOML path (default {DEFAULT_RIG})")
    p.add_argument("--step", type=float, default=0.001, metavar="M", help="gap step in metres (default 0.001)")
    p.add_argument("--kind", default="bmethod-i", choices=ALL_KINDS, help="the loop's designer (default bmethod-i)")
    p.add_argument("--input-fraction", type=float, default=0.8, metavar="F",
                   help="share of the driver's range the planned move may use (default 0.8)")
    p.add_argument("--sensor-bandwidth", type=float, metavar="HZ",
                   help="the sensor's first-order bandwidth (Hz; default: the rig's)")
    p.add_argument("--pm", type=float, default=35.0, metavar="DEG", help="smallest phase margin (default 35)")
    p.add_argument("--ms-db", type=float, default=6.0, metavar="DB", help="largest Ms in dB (default 6)")
    p.add_argument("--seed", type=int, default=0, help="seed of the loop's search (default 0)")
    p.add_argument("--plot", metavar="FILE", help="write the figure (.png or .svg)")
    add_json_flag(p)
    p.set_defaults(handler=_run)
