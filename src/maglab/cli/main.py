"""Entry point of the ``maglab`` command: builds the parser from the command modules and maps errors to exit codes."""

import argparse
import importlib
import sys

from maglab import __version__
from maglab.errors import MaglabError

# Each command module exposes register(subparsers); its parsers set a `handler(args) -> int | None` default.
# Command name -> module, in the order of the data flow: the main job, the rig, identification, analysis, design,
# discretization, twin, hardware. A command line that names its command imports only that module (start-up time).
COMMANDS = {
    "report": "report_cmd", "lab": "lab_cmd", "reproduce": "reproduce_cmd", "rig": "rig_cmd",
    "linearize": "linearize_cmd", "identify": "identify_cmd", "analyze": "analyze_cmd", "design": "design_cmd",
    "tune": "tune_cmd", "prefilter": "prefilter_cmd", "bound": "bound_cmd", "track": "track_cmd",
    "discretize": "discretize_cmd", "simulate": "simulate_cmd", "robust": "robust_cmd", "run": "run_cmd",
    "emulate": "run_cmd", "firmware": "firmware_cmd", "compare": "compare_cmd", "designer": "designer_cmd",
}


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


def build_parser(command=None):
    """The ``maglab`` argument parser: every command, or only ``command`` (a key of :data:`COMMANDS`)."""
    parser = _Parser(prog="maglab", description="maglab: from a maglev rig's measurements to a running digital "
                     "controller. Start with 'maglab report'; every command has --help and --json.")
    parser.add_argument("--version", action="version", version=f"maglab {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    modules = [COMMANDS[command]] if command is not None else list(dict.fromkeys(COMMANDS.values()))
    for module in modules:
        importlib.import_module(f"maglab.cli.{module}").register(subparsers)
    return parser


def main(argv=None):
    """Run ``maglab`` with ``argv`` (default: sys.argv); return the exit status."""
    try:
        argv = sys.argv[1:] if argv is None else list(argv)
        parser = build_parser(argv[0] if argv and argv[0] in COMMANDS else None)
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
