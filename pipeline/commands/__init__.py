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
