"""The `fisheye` subcommands, one module each: `add_arguments(parser)` and `main(args) -> int`.

A command parses, loads its config once, calls its stage and prints; the work is in the
stages (pipeline.workflow, pipeline.adjust, pipeline.synth, pipeline.use).
"""


def config_arguments(parser, many=False):
    """CONFIG.yaml (one, or several with many) and --out DIR."""
    if many:
        parser.add_argument("configs", nargs="+", metavar="CONFIG.yaml")
    else:
        parser.add_argument("config", metavar="CONFIG.yaml")
    parser.add_argument("--out", metavar="DIR", help="output folder (overrides output.dir)")


def map_arguments(parser):
    """`fisheye uncertainty` and `fisheye diff` (docs/uncertainty.md): --out and the grid."""
    parser.add_argument("--out", metavar="DIR", help="output folder [beside the first file]")
    parser.add_argument("--grid", type=int, default=50, metavar="N",
                        help="N x N pixel grid over the sensor [50]")
    parser.add_argument("--max-incidence-deg", type=float, metavar="DEG",
                        help="field of the map [uncertainty: the calibrated field + 10 deg; "
                             "diff: the smaller calibrated field]")


def check_map_arguments(args):
    """InputError (exit 2) for a grid or field that makes no map."""
    from pipeline.errors import InputError

    if not 2 <= args.grid <= 2000:
        raise InputError(f"--grid {args.grid}: give 2 to 2000 nodes a side")
    deg = args.max_incidence_deg
    if deg is not None and not 0 < deg <= 180:
        raise InputError(f"--max-incidence-deg {deg}: give 0 < deg <= 180")
