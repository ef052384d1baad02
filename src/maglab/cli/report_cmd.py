"""``maglab report [--rig RIG] [--out DIR]``: the main job, from measurements to a compared, simulated controller."""

import sys
import time
from pathlib import Path

import tomli_w

from maglab.cli.common import dumps, write_bytes_atomic, write_text_atomic
from maglab.errors import MaglabError
from maglab.report.document import render_html, render_markdown
from maglab.report.pipeline import run_report
from maglab.report.render import report_sections
from maglab.rig import DEFAULT_RIG

TITLE = "maglab report"


def _progress_printer():
    start = time.perf_counter()

    def progress(message):
        sys.stderr.write(f"[{time.perf_counter() - start:6.1f} s] {message}\n")
        sys.stderr.flush()

    return progress


def write_report(result, out_dir):
    """Write report.html, report.json, summary.md, figures/*.png and scenarios/*.toml into ``out_dir``."""
    out = Path(out_dir)
    title = f"{TITLE}: {result.data['rig']['name']}"
    sections = report_sections(result)
    files = {"report.html": render_html(title, sections).encode("utf-8"),
             "report.json": (dumps(result.data) + "\n").encode("utf-8"),
             "summary.md": render_markdown(title, sections).encode("utf-8")}
    files.update({f"figures/{name}.png": png for name, (_, png) in result.figures.items()})
    for design, kinds in result.data["scenarios"].items():
        slug = "-".join("".join(c if c.isalnum() else " " for c in design.lower()).split())
        for kind, scenario in kinds.items():
            files[f"scenarios/{slug}-{kind}.toml"] = tomli_w.dumps(scenario).encode("utf-8")
    try:
        for name, data in files.items():
            write_bytes_atomic(out / name, data)
    except OSError as error:
        raise MaglabError(f"Cannot write the report into '{out}': {error.strerror or error}.") from None
    return [out / name for name in files]


def _run(args):
    progress = _progress_printer()
    result = run_report(args.rig, progress=progress)
    written = write_report(result, args.out)
    progress(f"wrote {len(written)} files into {args.out}/ (open {Path(args.out) / 'report.html'})")
    designs = result.data["designs"]
    lines = [f"{'design':28} {'settling (2 %)':>15} {'overshoot':>10} {'Cmax':>9} {'twin settling':>14}"]
    for name, design in designs.items():
        a, twin = design["analysis"], result.data["twin"][name]["step"]
        lines.append(f"{name:28} {a['settling_time_s'] * 1e3:12.1f} ms {a['overshoot_pct']:8.1f} % "
                     f"{a['Cmax_db']:6.1f} dB {(twin['settling_time_2pct_s'] or float('nan')) * 1e3:11.0f} ms")
    write_text_atomic(Path(args.out) / "designs.txt", "\n".join(lines) + "\n")
    sys.stdout.write("\n".join(lines) + "\n")


def register(subparsers):
    """Add ``maglab report``."""
    parser = subparsers.add_parser("report", help="the main job: identify, design, analyse, discretize, simulate")
    parser.add_argument("--rig", default=DEFAULT_RIG, help=f"bundled name or TOML path (default {DEFAULT_RIG})")
    parser.add_argument("--out", default="maglab-report", help="output folder (default maglab-report)")
    parser.set_defaults(handler=_run)
