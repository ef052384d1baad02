"""``maglab tune FAMILY ...``: constrained tuning by grid (the thesis' programs) or seeded differential evolution.

Parameters: ``--param NAME=MIN:STEP:MAX`` or ``NAME=V1,V2,...`` (grid), ``--param NAME=LOW:HIGH`` (search bounds);
the family's defaults are used for the others. ``--json`` prints TuneResult.to_dict(); ``--out DIR`` writes
tune.json, ranked.csv, pareto.csv, pareto.png (and closest.csv when nothing is feasible). When no candidate meets
the constraints the report (with the closest candidates) is still printed and written, then one error line goes
to stderr and the exit status is 2. Progress goes to stderr (``--quiet`` silences it).
"""

import sys
import time
from pathlib import Path

import numpy as np

from maglab.cli.common import add_json_flag, dumps, emit, write_bytes_atomic, write_text_atomic
from maglab.cli.plant_args import add_plant_arguments, plant_from_args
from maglab.design.tune import (MAX_GRID_CANDIDATES, Constraints, InfeasibleSpecError,
                                differential_evolution_search, grid_search, matlab_range)
from maglab.design.tune_families import MethodBStaticErrorFamily, MethodBZeroErrorFamily, PIDFamily
from maglab.design.tune_report import candidates_csv, pareto_png
from maglab.errors import DesignError
from maglab.design.thesis import thesis_plant_zpk

# family -> (grid defaults as start:step:stop or lists, search bounds, integer parameters)
DEFAULTS = {
    "bmethod-static": ({"ks": "20:5:400", "omega2_rad_s": "100:20:3000", "k": "3"},
                       {"ks": "20:400", "omega2_rad_s": "100:3000", "k": "3:3"}, ("k",)),
    "bmethod-zero-error": ({"loop_dc_gain": "100:20:1500", "s1_rad_s": "1:0.5:10", "p1_rad_s": "0.005:0.005:0.05"},
                           {"loop_dc_gain": "100:1500", "s1_rad_s": "1:10", "p1_rad_s": "0.005:0.05"}, ()),
    "pid": ({}, {}, ()),
}


def _family(args, plant):
    if args.family == "bmethod-static":
        return MethodBStaticErrorFamily(plant)
    if args.family == "bmethod-zero-error":
        lead = None
        if args.lead:
            try:
                lead = tuple(float(v) for v in args.lead.split(","))
            except ValueError:
                lead = ()
            if len(lead) != 2:
                raise DesignError(f"--lead must be 'S2,P2' (two corners in rad/s). Got {args.lead!r} instead.")
        return MethodBZeroErrorFamily(plant, omega2_rad_s=args.w2, k=args.k, lead=lead)
    return PIDFamily(plant)


def _number(text, name):
    try:
        return float(text)
    except ValueError:
        raise DesignError(f"The --param {name} value {text!r} is not a number.") from None


def _parse_params(items, names):
    out = {}
    for item in items or ():
        name, sep, spec = item.partition("=")
        if not sep or name not in names:
            raise DesignError(f"--param must be NAME=SPEC with NAME one of {', '.join(names)}. Got {item!r} instead.")
        out[name] = spec
    return out


def _grid_axis(name, spec):
    if "," in spec:
        return np.array([_number(v, name) for v in spec.split(",")])
    parts = spec.split(":")
    if len(parts) == 1:
        return np.array([_number(parts[0], name)])
    if len(parts) != 3:
        raise DesignError(f"The grid of --param {name} must be MIN:STEP:MAX or V1,V2,... Got {spec!r} instead.")
    return matlab_range(*(_number(p, name) for p in parts), name=name)


def _bounds(name, spec):
    parts = spec.split(":")
    if len(parts) == 1:
        parts = parts * 2
    if len(parts) != 2:
        raise DesignError(f"The bounds of --param {name} must be LOW:HIGH. Got {spec!r} instead.")
    return tuple(_number(p, name) for p in parts)


def _constraints(args):
    if args.cmax is not None and args.cmax_db is not None:
        raise DesignError("Give the Cmax limit once: --cmax (absolute) or --cmax-db.")
    cmax = 10 ** (args.cmax_db / 20) if args.cmax_db is not None else args.cmax
    ms = 10 ** (args.ms_max_db / 20) if args.ms_max_db is not None else None
    return Constraints(cmax_max=cmax, overshoot_max_pct=args.overshoot_max, pm_min_deg=args.pm_min,
                       gm_min_db=args.gm_min_db, ms_max=ms, u_peak_max=args.u_max, step_size=args.step)


class _Progress:
    """A counter on stderr: rewritten in place (carriage return) on a terminal, at most every 0.5 s; one line per
    update (at most every 5 s) when stderr is captured, so logs do not run together."""

    def __init__(self, label, quiet, stream=None):
        self.label, self.quiet, self.last = label, quiet, 0.0
        self.stream = stream or sys.stderr
        self.terminal = bool(getattr(self.stream, "isatty", lambda: False)())

    def __call__(self, done, total):
        now = time.monotonic()
        interval = 0.5 if self.terminal else 5.0
        if self.quiet or (now - self.last < interval and done < total):
            return
        self.last = now
        if self.terminal:
            self.stream.write(f"\r{self.label} {done}/{total}" + ("\n" if done >= total else ""))
        else:
            self.stream.write(f"{self.label} {done}/{total}\n")
        self.stream.flush()


def _fmt_candidate(c, objective):
    m = c["metrics"]
    params = ", ".join(f"{k}={v:.6g}" for k, v in c["parameters"].items())
    return (f"{params}: ts={1e3 * m[objective]:.4g} ms, overshoot={m['overshoot_pct']:.3g} %, "
            f"Cmax={20 * np.log10(m['cmax']):.2f} dB, PM={m['phase_margin_deg']:.3g} deg, "
            f"Ms={20 * np.log10(m['ms']):.3g} dB, u_peak/unit={m['peak_control_per_unit']:.4g}")


def _render(result):
    d = result.to_dict() if hasattr(result, "to_dict") else result
    lines = [f"tune {d['family']['name']} ({d['method']}): {d['evaluated']} candidates, "
             f"{d['feasible_count']} feasible; objective {d['objective']}"]
    if d["best"] is not None:
        lines.append("best: " + _fmt_candidate(d["best"], d["objective"]))
        lines.append("ranked:")
        lines += [f"  {i:2d}. " + _fmt_candidate(c, d["objective"]) for i, c in enumerate(d["ranked"][:10], 1)]
    else:
        lines.append("no candidate meets the constraints; closest:")
        lines += [f"  {i:2d}. " + _fmt_candidate(c, d["objective"]) + f" violates {', '.join(c['violated'])}"
                  for i, c in enumerate(d["closest"][:10], 1)]
    lines.append(f"Pareto front (settling time vs Cmax): {len(d['pareto'])} designs")
    lines += [f"note: {n}" for n in d["notes"]]
    return "\n".join(lines)


def _write_outputs(result, out_dir):
    out = Path(out_dir)
    files = {"tune.json": dumps(result.to_dict()) + "\n", "ranked.csv": candidates_csv(result.ranked),
             "pareto.csv": candidates_csv(result.pareto)}
    if not result.feasible:
        files["closest.csv"] = candidates_csv(result.closest)
    png = pareto_png(result)
    for name, text in files.items():
        write_text_atomic(out / name, text)
    write_bytes_atomic(out / "pareto.png", png)
    return sorted([*files, "pareto.png"])


def _specs(family, defaults, given, need):
    """Every parameter's spec: the given ones over the family's defaults; DesignError naming any missing one."""
    specs = {**defaults, **given}
    missing = [n for n in family.parameter_names if n not in specs]
    if missing:
        raise DesignError(f"The {family.name} {need} for {', '.join(missing)}.")
    return specs


def _run(args):
    plant = plant_from_args(args, DesignError) if (args.plant or args.rig) else thesis_plant_zpk(6)
    family = _family(args, plant)
    grid_defaults, bound_defaults, integer = DEFAULTS[args.family]
    given = _parse_params(args.param, family.parameter_names)
    constraints = _constraints(args)
    objective = f"settling_time_{args.band}pct_s"
    if args.method == "grid":
        specs = _specs(family, grid_defaults, given, "grid needs --param")
        axes = {n: _grid_axis(n, specs[n]) for n in family.parameter_names}
        result = grid_search(family, axes, constraints, objective, keep=args.keep, max_candidates=args.max_candidates,
                             progress=_Progress("evaluated", args.quiet))
    else:
        specs = _specs(family, bound_defaults, given, "search needs --param bounds")
        bounds = {n: _bounds(n, specs[n]) for n in family.parameter_names}
        result = differential_evolution_search(family, bounds, constraints, objective, seed=args.seed,
                                               integer=integer, maxiter=args.maxiter, popsize=args.popsize,
                                               keep=args.keep, progress=_Progress("generation", args.quiet))
    written = _write_outputs(result, args.out) if args.out else []
    emit(args, result.to_dict(), lambda d: _render(result) + (f"\nwrote {', '.join(written)} to {args.out}"
                                                               if written else ""))
    try:
        result.require_feasible()
    except InfeasibleSpecError as error:
        sys.stderr.write(f"maglab: error: {error}\n")
        return 2
    return 0


def register(subparsers):
    """Add ``maglab tune``."""
    p = subparsers.add_parser("tune", help="tune a design family under constraints (grid or search)")
    p.add_argument("family", choices=sorted(DEFAULTS), help="design family")
    add_plant_arguments(p)
    p.add_argument("--w2", type=float, default=3000.0, help="J3 corner for bmethod-zero-error (rad/s, default 3000)")
    p.add_argument("--k", type=int, default=3, help="J3 order for bmethod-zero-error (default 3)")
    p.add_argument("--lead", metavar="S2,P2", help="fixed lead J2 for bmethod-zero-error (rad/s)")
    p.add_argument("--param", action="append", metavar="NAME=SPEC",
                   help="grid MIN:STEP:MAX or V1,V2,..; search LOW:HIGH (repeatable)")
    p.add_argument("--method", choices=("grid", "search"), default="grid", help="grid (thesis) or search (DE)")
    p.add_argument("--seed", type=int, default=0, help="seed of the search (default 0)")
    p.add_argument("--maxiter", type=int, default=60, help="search generations (default 60)")
    p.add_argument("--popsize", type=int, default=20, help="search population per parameter (default 20)")
    p.add_argument("--cmax", type=float, help="limit on ||C||inf (absolute)")
    p.add_argument("--cmax-db", type=float, help="limit on ||C||inf in dB (60 dB = 1000)")
    p.add_argument("--overshoot-max", type=float, help="overshoot limit (%%)")
    p.add_argument("--pm-min", type=float, help="minimum phase margin (deg)")
    p.add_argument("--gm-min-db", type=float, help="both gain margins at least this far from 0 dB")
    p.add_argument("--ms-max-db", type=float, help="limit on Ms (dB)")
    p.add_argument("--u-max", type=float, help="limit on the peak control signal for a step of --step")
    p.add_argument("--step", type=float, default=1.0, help="reference step size for --u-max (plant output units)")
    p.add_argument("--band", type=int, choices=(2, 5), default=2, help="settling band in %% (default 2)")
    p.add_argument("--max-candidates", type=int, default=MAX_GRID_CANDIDATES,
                   help=f"largest grid evaluated (default {MAX_GRID_CANDIDATES}); raise it to run a bigger grid")
    p.add_argument("--keep", type=int, default=20, help="length of the ranked table (default 20)")
    p.add_argument("--out", metavar="DIR", help="write tune.json, ranked.csv, pareto.csv, pareto.png here")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    add_json_flag(p)
    p.set_defaults(handler=_run)
