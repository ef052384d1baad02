"""``maglab report [LAB.toml] [--rig RIG] [--out DIR] [--json]``: the main job, from measurements to a compared,
simulated controller. The lab file (``maglab lab init``) says which rig, measurements, gap, specs and designs."""

import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import tomli_w

from maglab.cli.common import add_json_flag, dumps
from maglab.errors import MaglabError
from maglab.lab import default_lab, load_lab
from maglab.report.document import render_html, render_markdown
from maglab.report.pipeline import run_report
from maglab.report.render import report_sections

TITLE = "maglab report"


def _progress_printer():
    start = time.perf_counter()

    def progress(message):
        sys.stderr.write(f"[{time.perf_counter() - start:6.1f} s] {message}\n")
        sys.stderr.flush()

    return progress


def _slug(name):
    return "-".join("".join(c if c.isalnum() else " " for c in name.lower()).split())


def summary(result):
    """The report's summary object (``maglab report --json``): per design the continuous and sampled verdicts and
    the twin's step; the files are listed by :func:`write_report`'s caller."""
    data = result.data
    designs = {}
    for name, design in data["designs"].items():
        a, s, twin = design["analysis"], data["discretization"][name], data["twin"][name]["step"]
        designs[name] = {
            "kind": design["kind"], "controller": design["controller"], "prefilter": design["prefilter"],
            "closed_loop_stable": a["closed_loop_stable"], "settling_time_s": a["step"]["settling_time_s"],
            "overshoot_pct": a["step"]["overshoot_pct"], "phase_margin_deg": a["margins"]["phase_margin_deg"],
            "Ms_db": a["margins"]["Ms_db"], "Cmax_db": a["controller"]["hinf_db"],
            "sampled": {"stable": s["stable"], "max_pole_magnitude": s["max_pole_magnitude"],
                        "phase_margin_deg": s["phase_margin_deg"], "Ms_db": s["Ms_db"],
                        "settling_time_s": s["settling_time_s"], "sampling_rule": s["sampling_rule"],
                        **design["sampled_verdict"]},
            "twin_step": {**data["twin_step"][name], "levitated": twin["levitated"],
                          "ratio_to_bound": data["bound"]["ratio_to_bound"][name]},
        }
    return {"rig": data["rig"]["name"], "z0_m": data["rig"]["z0_m"], "lab": data["lab_source"],
            "identified": [m["method"] for m in data["identification"]["measurements"]],
            "bound_minimum_time_s": data["bound"]["minimum_time_s"], "designs": designs}


def _designs_text(summary_data):
    width = max([28, *(len(name) for name in summary_data["designs"])])
    lines = [f"{'design':{width}} {'settling (2 %)':>15} {'overshoot':>10} {'Cmax':>9} {'sampled PM':>11} "
             f"{'sampled Ms':>11} {'twin settling':>14} {'/ bound':>8}  sampled-loop verdict; twin"]
    for name, d in summary_data["designs"].items():
        def num(value, scale=1.0, spec=".1f"):
            return "-" if value is None else f"{value * scale:{spec}}"
        verdict = "POOR: " + "; ".join(d["sampled"]["reasons"]) if d["sampled"]["poor"] else "margins good"
        lines.append(f"{name:{width}} {num(d['settling_time_s'], 1e3):>12} ms {num(d['overshoot_pct']):>8} % "
                     f"{num(d['Cmax_db']):>6} dB {num(d['sampled']['phase_margin_deg']):>7} deg "
                     f"{num(d['sampled']['Ms_db']):>8} dB {num(d['twin_step']['settling_time_s'], 1e3, '.0f'):>11}"
                     f" ms {num(d['twin_step']['ratio_to_bound'], 1.0, '.2f'):>7}x  {verdict}" + (f"; twin: {d['twin_step']['reason']}" if d['twin_step']['reason'] else ""))
    return "\n".join(lines) + "\n"


def report_files(result):
    """Every output file (relative name -> bytes): report.html, report.json, summary.md, designs.txt,
    lab.toml (the job, resolved), rig.toml (the rig after identification), figures/*.png, scenarios/*.toml."""
    title = f"{TITLE}: {result.data['rig']['name']}"
    sections = report_sections(result)
    files = {"report.html": render_html(title, sections).encode("utf-8"),
             "report.json": (dumps(result.data) + "\n").encode("utf-8"),
             "summary.md": render_markdown(title, sections).encode("utf-8"),
             "designs.txt": _designs_text(summary(result)).encode("utf-8")}
    files.update({name: text.encode("utf-8") for name, text in result.texts.items()})
    files.update({f"figures/{name}.png": png for name, (_, png) in result.figures.items()})
    for design, kinds in result.data["scenarios"].items():
        for kind, scenario in kinds.items():
            files[f"scenarios/{_slug(design)}-{kind}.toml"] = tomli_w.dumps(scenario).encode("utf-8")
    return files


def check_out_dir(out_dir):
    """Refuse an ``--out`` that exists and is not a folder (before anything is computed)."""
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise MaglabError(f"The --out folder '{out}' exists and is not a folder.")


def write_files(files, out_dir):
    """Write ``files`` (name -> bytes) into ``out_dir`` so that an error or Ctrl-C leaves nothing half-written.

    Everything is first written into a temporary folder next to ``out_dir``; a new ``out_dir`` is then that folder,
    renamed; into an existing one each file is moved by an atomic rename (other files there are left alone).
    """
    out = Path(out_dir)
    check_out_dir(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp"))
    except OSError as error:
        raise MaglabError(f"Cannot write the report into '{out}': {error.strerror or error}.") from None
    try:
        for name, data in files.items():
            (staging / name).parent.mkdir(parents=True, exist_ok=True)
            (staging / name).write_bytes(data)
        if not out.exists():
            os.rename(staging, out)
        else:
            for name in files:
                (out / name).parent.mkdir(parents=True, exist_ok=True)
                os.replace(staging / name, out / name)
    except OSError as error:
        raise MaglabError(f"Cannot write the report into '{out}': {error.strerror or error}.") from None
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return [out / name for name in files]


def _lab(args):
    if args.lab is not None:
        return load_lab(args.lab, rig=args.rig)
    return default_lab() if args.rig is None else default_lab(args.rig)


def _run(args):
    check_out_dir(args.out)
    lab = _lab(args)
    progress = _progress_printer()
    result = run_report(lab, progress=progress)
    files = report_files(result)
    written = write_files(files, args.out)
    progress(f"wrote {len(written)} files into {args.out}/ (open {Path(args.out) / 'report.html'})")
    summary_data = summary(result) | {"out": str(args.out), "files": sorted(files)}
    if args.json:
        sys.stdout.write(dumps(summary_data) + "\n")
    else:
        sys.stdout.write(_designs_text(summary_data))


def register(subparsers):
    """Add ``maglab report``."""
    parser = subparsers.add_parser("report", help="the main job: identify, design, analyse, discretize, simulate")
    parser.add_argument("lab", nargs="?", default=None, metavar="LAB.toml",
                        help="lab file (maglab lab init writes a template); default: the default job on the "
                             "default rig")
    parser.add_argument("--rig", default=None, help="bundled name or TOML path; overrides the lab file's rig")
    parser.add_argument("--out", default="maglab-report", help="output folder (default maglab-report)")
    add_json_flag(parser)
    parser.set_defaults(handler=_run)
