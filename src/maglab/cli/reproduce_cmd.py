"""``maglab reproduce``: the sources' numbers next to maglab's; exit status 1 if any row is outside tolerance."""

from maglab.cli.common import add_json_flag, emit
from maglab.report.reproduce import reproduction_rows


def _format_difference(row):
    if row.relative:
        return f"{row.difference * 100:+.2f} %"
    return f"{row.difference:+.3g}"


def _format_tolerance(row):
    if row.at_least:
        return ">= source"
    return f"{row.tolerance * 100:.1f} %" if row.relative else f"{row.tolerance:g}"


def render_rows(result):
    """The side-by-side table as text."""
    header = f"{'source':24} {'quantity':46} {'unit':6} {'source':>10} {'maglab':>10} {'diff':>9} {'tol':>9}  ok"
    lines = [header, "-" * len(header)]
    for row in result["rows_objects"]:
        lines.append(f"{row.source:24} {row.quantity:46} {row.unit:6} {row.source_value:10.5g} "
                     f"{row.maglab_value:10.5g} {_format_difference(row):>9} {_format_tolerance(row):>9}  "
                     f"{'yes' if row.within_tolerance else 'NO'}")
    lines.append(f"{result['within_tolerance']} of {result['rows_total']} rows within tolerance "
                 "(settling times use the 2 % band).")
    return "\n".join(lines)


def _run(args):
    rows = reproduction_rows()
    ok = sum(row.within_tolerance for row in rows)
    result = {"rows": [row.to_dict() for row in rows], "rows_total": len(rows), "within_tolerance": ok}
    if args.json:
        emit(args, result, None)
    else:
        emit(args, {**result, "rows_objects": rows}, render_rows)
    return 0 if ok == len(rows) else 1


def register(subparsers):
    """Add ``maglab reproduce``."""
    parser = subparsers.add_parser("reproduce", help="the sources' reference numbers next to maglab's")
    add_json_flag(parser)
    parser.set_defaults(handler=_run)
