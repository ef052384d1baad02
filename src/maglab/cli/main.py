"""Entry point of the ``maglab`` command: builds the parser from the command modules and maps errors to exit codes."""

import argparse
import sys

from maglab import __version__
from maglab.cli import (analyze_cmd, bound_cmd, compare_cmd, design_cmd, designer_cmd, discretize_cmd,
                        firmware_cmd, identify_cmd, lab_cmd, linearize_cmd, prefilter_cmd, report_cmd, reproduce_cmd,
                        rig_cmd, robust_cmd, run_cmd, simulate_cmd, track_cmd, tune_cmd)
from maglab.errors import MaglabError

# Each module exposes register(subparsers); its parsers set a `handler(args) -> int | None` default.
# In the order of the data flow: the main job, the rig, identification, analysis, design, discretization, twin.
COMMAND_MODULES = [report_cmd, lab_cmd, reproduce_cmd, rig_cmd, linearize_cmd, identify_cmd, analyze_cmd, design_cmd,
                   tune_cmd, prefilter_cmd, bound_cmd, track_cmd, discretize_cmd, simulate_cmd, robust_cmd, run_cmd,
                   firmware_cmd, compare_cmd, designer_cmd]


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line on stderr and exit status 2."""

    def error(self, message):
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def expression_options(parser):
    """The option strings of every (sub)command that take a transfer-function expression (metavar ``EXPR``)."""
    found = set()
    for action in parser._actions:   # argparse keeps no public list of a parser's arguments
        if action.metavar == "EXPR":
            found.update(action.option_strings)
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                found |= expression_options(sub)
    return found


def join_expression_values(argv, options):
    """``argv`` with ``--plant -7817/(s-30)`` written ``--plant=-7817/(s-30)`` for every option in ``options``:
    argparse would otherwise take an expression that starts with a minus sign for an option."""
    out = []
    argv = list(argv)
    i = 0
    while i < len(argv):
        token = argv[i]
        following = argv[i + 1] if i + 1 < len(argv) else None
        if token in options and following is not None and following.startswith("-") \
                and not following.startswith("--"):
            out.append(f"{token}={following}")
            i += 2
        else:
            out.append(token)
            i += 1
    return out


def build_parser():
    """The full ``maglab`` argument parser."""
    parser = _Parser(prog="maglab", description="maglab: from a maglev rig's measurements to a running digital "
                     "controller. Start with 'maglab report'; every command has --help and --json.")
    parser.add_argument("--version", action="version", version=f"maglab {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for module in COMMAND_MODULES:
        module.register(subparsers)
    return parser


def main(argv=None):
    """Run ``maglab`` with ``argv`` (default: sys.argv); return the exit status."""
    try:
        parser = build_parser()
        argv = sys.argv[1:] if argv is None else argv
        args = parser.parse_args(join_expression_values(argv, expression_options(parser)))
        handler = getattr(args, "handler", None)
        if handler is None:
            parser.print_help()
            return 2
        status = handler(args)
    except MaglabError as error:
        sys.stderr.write(f"maglab: error: {error}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("maglab: interrupted (Ctrl-C); no file was left half-written.\n")
        return 130
    return 0 if status is None else status


if __name__ == "__main__":
    sys.exit(main())
