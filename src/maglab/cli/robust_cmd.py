"""``maglab robust (LAB.toml | --scenario SCENARIO [--design NAME ...]) [--samples N] [--seed S] [--duration S]
[--uncertainty FILE] [--scheduler ADDRESS] [--out DIR] [--json]``: Monte Carlo over the rig's uncertainty."""

import os
from argparse import ArgumentTypeError
from pathlib import Path

from maglab.cli.common import add_json_flag, dumps, emit, write_files_atomic
from maglab.errors import SimulationError
from maglab.sim.scenario import bundled_scenario_names

DEFAULT_SAMPLES = 1000
LAB_DURATION_S = 1.0
LAB_KINDS = ("step", "disturbance")


def _slug(name):
    """A file-name form of a design's name ("Method B (thesis J21)" -> "method-b-thesis-j21")."""
    return "-".join("".join(c if c.isalnum() else " " for c in name.lower()).split())


def _fmt(stats, scale=1.0, unit=""):
    if stats is None:
        return "n/a"
    return ", ".join(f"{name} {value * scale:.4g}{unit}" for name, value in stats.items())


def _render_one(r):
    linear = r["linear"]
    pm = linear["phase_margin_deg"]
    lines = [
        f"{r['design']} on {r['scenario']} ({r['rig']}): {r['runs']} runs of {r['duration_s']:g} s, seed {r['seed']}, "
        f"{r['where']}, {r['elapsed_s']:.3g} s",
        f"  holds the ball in {100 * r['hold_fraction']:.1f} % of the runs (ends in flight: "
        f"{100 * r['levitated_fraction']:.1f} %, settles in the 2 % band: {100 * r['settled_fraction']:.1f} %)",
        f"  settling time (2 %): {_fmt(r['settling_time_s'], 1e3, ' ms')}",
        f"  overshoot: {_fmt(r['overshoot_pct'], 1.0, ' %')}",
        "  most sensitive: " + ", ".join(f"{s['parameter']} ({s['effect']:.2f})" for s in r["sensitivity"][:3]),
    ]
    if linear["runs"]:
        lines.append(f"  linear sampled loop over {linear['runs']} rigs: stable {100 * linear['stable_fraction']:.0f} %"
                     + ("" if pm is None else f", phase margin {pm['min']:.3g} .. {pm['max']:.3g} deg "
                                              f"(p50 {pm['p50']:.3g})"))
    return "\n".join(lines)


def _render(result):
    lines = [_render_one(r) for r in result["results"]]
    if result.get("outputs"):
        lines.append("wrote " + ", ".join(result["outputs"]))
    return "\n".join(lines)


def _lab_setups(args):
    """("design, kind", prepared run) of every design of the lab file: the report's designs on the lab's rig
    (measurements merged in), each in the report's two twin scenarios (a 1 mm step and a 10 mN force step;
    ``--duration``, default 1 s)."""
    from maglab.lab import identify_rig, load_lab
    from maglab.plant import linearize
    from maglab.report.designs import report_designs
    from maglab.report.twin import twin_scenario
    from maglab.sim.setup import prepare

    lab = load_lab(args.lab)
    rig = identify_rig(lab).rig
    designs, _, _ = report_designs(linearize(rig).tf, lab.specs, lab.designs, seed=lab.seed)
    duration = LAB_DURATION_S if args.duration is None else args.duration
    return [(f"{name}, {kind}", prepare(twin_scenario(rig, design, kind, duration)))
            for name, design in designs.items() for kind in LAB_KINDS]


def _setups(args):
    """(design name, prepared run) for every design asked (default: the scenario's own controller)."""
    from maglab.sim.designs import design_controller
    from maglab.sim.scenario import load_scenario
    from maglab.sim.setup import prepare

    if args.lab is not None:
        if args.scenario is not None or args.design:
            raise SimulationError("maglab robust takes a lab file or --scenario (with --design), not both.")
        return _lab_setups(args)
    if args.scenario is None:
        raise SimulationError("maglab robust needs a lab file (LAB.toml) or --scenario SCENARIO.")
    scenario = load_scenario(args.scenario)
    if args.duration is not None:
        scenario = scenario.replace(scenario={"duration_s": args.duration})
    z0 = scenario.operating_point.get("z0_m", scenario.rig.z0_m)
    if not args.design:
        return [("scenario", prepare(scenario))]
    return [(name, prepare(scenario, controller=design_controller(name, scenario.rig, z0))) for name in args.design]


def _run(args):
    from maglab.plotting import figure_bytes
    from maglab.robust import cluster
    from maglab.robust.montecarlo import monte_carlo
    from maglab.robust.plots import monte_carlo_figure
    from maglab.robust.uncertainty import read_uncertainty_table, run_uncertainty

    setups = _setups(args)
    table = read_uncertainty_table(args.uncertainty) if args.uncertainty else None
    jobs = [(name, setup, run_uncertainty(setup, table, args.uncertainty)) for name, setup in setups]
    client = cluster_handle = runner = None
    if args.scheduler:
        client, cluster_handle = cluster.connect(args.scheduler, args.workers)
        runner = cluster.DaskRunner(client)
    out = Path(args.out) if args.out else None
    runs_files = {name: out / f"runs-{_slug(name)}.parquet" for name, _, _ in jobs} if out else {}
    temporaries = {name: path.with_name(f".{path.name}.tmp") for name, path in runs_files.items()}
    try:
        if out:
            out.mkdir(parents=True, exist_ok=True)
        runs = [monte_carlo(setup, uncertainty, args.samples, args.seed, design=name, runner=runner,
                            linear_runs=args.linear_samples, parquet_path=temporaries.get(name))
                for name, setup, uncertainty in jobs]
        results = [run.to_dict() for run in runs]
        data = {"results": results} | (results[0] if len(results) == 1 else {})
        if out:
            figures = {out / f"robust-{_slug(run.design)}.png": figure_bytes(monte_carlo_figure(run)) for run in runs}
            data["outputs"] = [str(out / "robust.json"), *map(str, runs_files.values()), *map(str, figures)]
            write_files_atomic({out / "robust.json": dumps({"results": results}) + "\n", **figures})
            for name, path in runs_files.items():
                os.replace(temporaries[name], path)
    except OSError as error:
        raise SimulationError(f"Cannot write the outputs into '{args.out}': {error.strerror or error}.") from None
    finally:
        for path in temporaries.values():
            path.unlink(missing_ok=True)
        if client is not None:
            cluster.close(client, cluster_handle)
    emit(args, data, _render)


def _positive_int(text):
    try:
        value = int(text)
    except ValueError:
        raise ArgumentTypeError(f"must be an integer >= 1, got {text!r}") from None
    if value < 1:
        raise ArgumentTypeError(f"must be an integer >= 1, got {text!r}")
    return value


def register(subparsers):
    """Add ``maglab robust``."""
    parser = subparsers.add_parser(
        "robust", help="Monte Carlo over the rig's uncertainty on the batched twin",
        description="Run a scenario over sampled rigs (the [uncertainty] table of --uncertainty FILE, or "
                    "the rig file's own, docs/robust.md): hold fraction, settling-time and overshoot percentiles, "
                    "worst runs, sensitivity, and the linear sampled-loop spread. Bundled scenarios: "
                    + ", ".join(bundled_scenario_names()) + ".")
    parser.add_argument("lab", nargs="?", metavar="LAB.toml",
                        help="a lab file: its designs (as maglab report makes them) in the report's twin scenarios "
                             "(a 1 mm step, a force step) on its rig")
    parser.add_argument("--scenario", metavar="SCENARIO", help="scenario TOML file or bundled scenario name")
    parser.add_argument("--design", action="append", metavar="NAME",
                        help="a named controller instead of the scenario's (repeat for several; names as in "
                             "[controller] design of a scenario)")
    parser.add_argument("--samples", type=_positive_int, default=DEFAULT_SAMPLES, metavar="N",
                        help=f"sampled rigs per design (default {DEFAULT_SAMPLES})")
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the sampled rigs (default 0)")
    parser.add_argument("--duration", type=float, metavar="S", help="run length (s) instead of the scenario's")
    parser.add_argument("--uncertainty", metavar="FILE", help="TOML file with an [uncertainty] table (replaces the rig file's own)")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="run on Dask: 'local' starts an in-process LocalCluster, or a scheduler address such "
                             "as tcp://host:8786 (default: numba threads in this process)")
    parser.add_argument("--workers", type=_positive_int, metavar="N",
                        help="worker processes of --scheduler local (default: the machine's cores)")
    parser.add_argument("--linear-samples", type=int, default=50, metavar="N",
                        help="sampled rigs given the linear sampled-loop analysis (default 50; 0: none)")
    parser.add_argument("--out", metavar="DIR", help="write robust.json and, per design, runs-DESIGN.parquet (every "
                                                     "run's metrics and sampled parameters) and robust-DESIGN.png "
                                                     "into DIR")
    add_json_flag(parser)
    parser.set_defaults(handler=_run)
