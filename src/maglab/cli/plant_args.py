"""Systems from the command line: ``--plant EXPR`` or ``--rig RIG [--z0 M]`` (the rig's linearization), and any
``--controller/--loop/--prefilter/...`` expression, all through :func:`maglab.lti.as_system` (one error type).

The numerics are imported inside the functions that need them: a command registers its options without loading
python-control, and ``maglab tune`` on its default plant never does (its start-up time, docs/benchmarks.md)."""

from maglab.errors import MaglabError


def add_plant_arguments(parser, purpose="P(s)"):
    """Add ``--plant EXPR``, ``--rig RIG`` and ``--z0 M`` to ``parser``; ``purpose`` says what the plant is for."""
    parser.add_argument("--plant", metavar="EXPR",
                        help=f"plant for {purpose}, e.g. 'zpk([], [30.51, -31.34, -184.38], -7817.5)'")
    parser.add_argument("--rig", metavar="RIG", help=f"linearize this rig (bundled name or TOML path) for {purpose}")
    parser.add_argument("--z0", type=float, metavar="M", help="operating gap in metres for --rig (default: the rig's)")


def plant_from_args(args, error=MaglabError, required=True):
    """The plant TransferFunction named by ``--plant`` or ``--rig/--z0``; None when neither is given and not
    ``required``; ``error`` (a MaglabError subclass) when both, or neither and required."""
    from maglab.lti import as_system
    from maglab.plant import linearize
    from maglab.rig import load_rig

    if args.plant and args.rig:
        raise error("Give the plant once: --plant EXPR or --rig RIG, not both.")
    if args.plant:
        return as_system(args.plant, "--plant").to_tf()
    if args.rig:
        return linearize(load_rig(args.rig), args.z0).tf
    if required:
        raise error("This command needs a plant: give --plant EXPR or --rig RIG [--z0 M].")
    return None


def system_from_option(args, option):
    """The Zpk given by the expression option ``option`` (e.g. ``"--controller"``), or None when it is absent;
    an ExpressionError naming the option when it cannot be read."""
    from maglab.lti import as_system

    text = getattr(args, option.lstrip("-").replace("-", "_"))
    return None if text is None else as_system(text, option)
